"""``uuv-marl evaluate --selection D``: the model-selection score of training, for any agent."""

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

# Full-length mixed_v1 episodes (90-200 s of simulated time): about 4 min of the CI's
# uncompiled stage for code that only wraps run_episodes; the compiled stage runs them.
pytestmark = pytest.mark.jit_only

from uuv_marl.cli import main  # noqa: E402
from uuv_marl.rl.evaluate import load_agent  # noqa: E402
from uuv_marl.rl.selection import format_score, score_agent  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def tiny_agent(tmp_path_factory):
    """A 256-step gated agent on mixed_v1, selected on 2 draws x 1 episode; not zero-initialised,
    so that its residual (and its score) is not the base law's."""
    from uuv_marl.rl.train_mixed import train_mixed

    out = tmp_path_factory.mktemp("sel") / "agent"
    cfg = train_mixed(
        distribution="mixed_v1",
        out=str(out),
        timesteps=256,
        progress=False,
        hp_overrides={"slot_vehicles": [2, 3], "slot_repeats": 1, "n_steps": 32,
                      "batch_size": 80, "n_epochs": 1, "eval_freq": 128,
                      "select_scenarios": 2, "select_episodes": 1, "zero_init": False},
    )  # fmt: skip
    return out, cfg


def test_score_agent_reproduces_the_training_selection_score(tiny_agent):
    out, cfg = tiny_agent
    hist = json.loads((out / "evaluations.json").read_text())["history"]
    best = next(h for h in hist if h["timesteps"] == cfg["eval"]["best_timesteps"])
    seeds = tuple(cfg["eval"]["episode_seeds"])
    rec = score_agent(load_agent(str(out)), "mixed_v1", n_draws=2, episode_seeds=seeds)
    assert rec["select_seeds"] == [200_000, 200_001] and rec["episode_seeds"] == list(seeds)
    assert rec["cost_vs_base"] == best["cost_vs_base"] and rec["cost_vs_base"] != 0.0
    for key in ("worst_cost_vs_base", "max_failure_rate_excess", "max_ss_excess_m"):
        assert rec[key] == best[key], key
    assert [p["mean_cost"] for p in rec["per_scenario"]] == [
        p["mean_cost"] for p in best["per_scenario"]
    ]
    assert "selection score" in format_score(rec) and "over 2 draws" in format_score(rec)
    # another distribution's draws give another score
    other = score_agent(load_agent(str(out)), "mixed_v2", n_draws=2, episode_seeds=seeds)
    assert [p["base_cost"] for p in other["per_scenario"]] != [
        p["base_cost"] for p in rec["per_scenario"]
    ]


def test_cli_selection_writes_json_and_refuses_bad_flags(tiny_agent, tmp_path, capsys):
    out, cfg = tiny_agent
    js = tmp_path / "s.json"
    rc = main(["evaluate", "--agent", str(out), "--selection", "mixed_v1", "--draws", "1",
               "--episodes", "1", "--json", str(js)])  # fmt: skip
    assert rc == 0
    rec = json.loads(js.read_text())
    assert len(rec["per_scenario"]) == 1 and rec["distribution"] == "mixed_v1"
    assert "selection score" in capsys.readouterr().out
    assert main(["evaluate", "--selection", "mixed_v1"]) == 2
    assert "--selection needs --agent" in capsys.readouterr().err
    assert main(["evaluate", "--draws", "3"]) == 2
    assert "--draws belongs to --selection" in capsys.readouterr().err
    rc = main(["evaluate", "--agent", str(out), "--selection", "mixed_v1", "--tuned", "x.json"])
    assert rc == 2
    assert "--tuned: file not found" in capsys.readouterr().err
    assert main(["evaluate", "--agent", str(out), "--selection", "nope_v9"]) == 2


def test_reference_law_changes_only_the_comparison(tiny_agent, tmp_path):
    """``--tuned FILE`` with --selection: the score compares with that law, while the agent
    still runs on its own base gains (round 12 scores agents on two base laws against one)."""
    out, cfg = tiny_agent
    seeds = tuple(cfg["eval"]["episode_seeds"])
    agent = load_agent(str(out))
    own = json.loads((out / "base_gains.json").read_text())
    zone = json.loads((ROOT / "agents/tuned/mixed_v1_zone.json").read_text())
    rec = score_agent(agent, "mixed_v1", n_draws=2, episode_seeds=seeds)
    same = score_agent(agent, "mixed_v1", n_draws=2, episode_seeds=seeds, reference=own)
    other = score_agent(agent, "mixed_v1", n_draws=2, episode_seeds=seeds, reference=zone)
    assert "reference_gains" not in rec and other["reference_gains"] == zone["gains"]
    per = (rec["per_scenario"], same["per_scenario"], other["per_scenario"])
    for a, b, c in zip(*per, strict=True):
        assert a["mean_cost"] == b["mean_cost"] == c["mean_cost"]  # the agent is the same
        assert a["base_cost"] == b["base_cost"]
        assert c["base_cost"] != a["base_cost"]  # another law to compare with
    assert same["cost_vs_base"] == rec["cost_vs_base"] != other["cost_vs_base"]
    js = tmp_path / "z.json"
    rc = main(["evaluate", "--agent", str(out), "--selection", "mixed_v1", "--draws", "2",
               "--episodes", "1", "--seed0", str(seeds[0]), "--tuned",
               str(ROOT / "agents/tuned/mixed_v1_zone.json"), "--json", str(js)])  # fmt: skip
    assert rc == 0
    got = json.loads(js.read_text())
    assert got["reference_file"].endswith("mixed_v1_zone.json")
    assert [p["base_cost"] for p in got["per_scenario"]] == [
        p["base_cost"] for p in other["per_scenario"]
    ]
