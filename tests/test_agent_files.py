"""Agent files resolve through the package or the agent directory, never the cwd."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from uuv_marl.cli import main
from uuv_marl.rl import agent_files as AF

ROOT = Path(__file__).resolve().parents[1]
AGENT = ROOT / "agents" / "paper_disturbed_ppo"


def test_bundled_files_found_from_any_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    hp = AF.hyperparams_file("ppo")
    assert hp.is_absolute() and hp.is_file() and hp.parent.name == "hyperparams"
    assert hp.read_bytes() == (ROOT / "agents" / "hyperparams" / "ppo.yml").read_bytes()
    t = AF.tuned_gains_file("paper_disturbed_v0")
    assert t == AF.bundled_tuned_file("paper_disturbed_v0") and t.is_file()
    with pytest.raises(FileNotFoundError, match="nope.yml"):
        AF.hyperparams_file("nope")


def test_wheel_ships_the_bundled_agent_files():
    text = (ROOT / "pyproject.toml").read_text()
    assert '"agents/hyperparams" = "uuv_marl/_agents/hyperparams"' in text
    assert '"agents/tuned" = "uuv_marl/_agents/tuned"' in text


def test_tuned_gains_resolution_order_and_warnings(tmp_path):
    agent = tmp_path / "agent"
    agent.mkdir()
    # no config: the bundled file
    assert AF.tuned_gains_file("paper_v0", agent=agent) == AF.bundled_tuned_file("paper_v0")
    # the recorded copy wins over the bundled file
    rel = AF.record_tuned_gains(agent, "paper_v0")
    (agent / AF.CONFIG).write_text(json.dumps({"tuned_gains": {"paper_v0": rel}}))
    assert AF.tuned_gains_file("paper_v0", agent=agent) == agent / rel
    assert AF.tuned_gains_file("paper_v0", agent=agent / AF.MODEL) == agent / rel
    # explicit wins; a missing explicit file is an error naming it
    other = tmp_path / "mine.json"
    shutil.copyfile(agent / rel, other)
    assert AF.tuned_gains_file("paper_v0", other, agent) == other
    with pytest.raises(FileNotFoundError, match="missing.json"):
        AF.tuned_gains_file("paper_v0", tmp_path / "missing.json", agent)
    # a recorded file that is gone: warning naming it, bundled fallback
    (agent / rel).unlink()
    with pytest.warns(UserWarning, match="paper_v0.json recorded in"):
        assert AF.tuned_gains_file("paper_v0", agent=agent) == AF.bundled_tuned_file("paper_v0")
    # nothing anywhere: warning naming the bundled path
    with pytest.warns(UserWarning, match=r"helix3_v0\.json not found"):
        assert AF.tuned_gains_file("helix3_v0", agent=agent) is None


def test_shipped_agent_records_its_tuned_gains():
    cfg = json.loads((AGENT / AF.CONFIG).read_text())
    for sc in ("paper_disturbed_v0", "paper_v0"):
        rec = AGENT / cfg["tuned_gains"][sc]
        assert rec.read_bytes() == (ROOT / "agents" / "tuned" / f"{sc}.json").read_bytes()


def _evaluate(cwd: Path, monkeypatch, out: Path) -> dict:
    monkeypatch.chdir(cwd)
    args = ["evaluate", "--agent", str(AGENT), "--scenario", "paper_disturbed_v0"]
    args += ["--episodes", "2", "--seed0", "1000", "--duration", "3", "--json", str(out)]
    assert main([*args, "--no-plots"]) == 0
    return json.loads(out.read_text())


def test_evaluate_identical_from_any_cwd(tmp_path, monkeypatch):
    here = _evaluate(ROOT, monkeypatch, tmp_path / "a.json")
    elsewhere = _evaluate(tmp_path, monkeypatch, tmp_path / "b.json")
    assert set(elsewhere["policies"]) == {"analytic", "analytic_tuned", "residual"}
    assert elsewhere["policies"] == here["policies"]
    assert elsewhere["tuned_file"] == here["tuned_file"]
    assert Path(elsewhere["tuned_file"]) == AGENT / "tuned_gains" / "paper_disturbed_v0.json"


def test_train_from_another_cwd_uses_bundled_hyperparams(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    args = ["train", "--scenario", "paper_v0", "--timesteps", "64", "--n-envs", "1"]
    args += ["--duration", "1.0", "--eval-episodes", "1", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    cfg = json.loads((out / AF.CONFIG).read_text())
    assert cfg["tuned_gains"] == {"paper_v0": "tuned_gains/paper_v0.json"}
    assert (out / cfg["tuned_gains"]["paper_v0"]).is_file()
    from uuv_marl.rl.train import load_hyperparams

    hp = load_hyperparams(str(AF.hyperparams_file("ppo")), "paper_v0")
    assert cfg["hyperparams"]["n_steps"] == hp["n_steps"]
