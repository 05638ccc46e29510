"""`uuv-marl train --distribution D --optimize`: a tiny real Optuna search over PPO
hyperparameters (2 trials of a few thousand steps), resume, output files, bad input."""

from __future__ import annotations

import json

import pytest
import yaml

pytest.importorskip("optuna")

from uuv_marl.cli import main  # noqa: E402
from uuv_marl.rl import agent_files as AF  # noqa: E402
from uuv_marl.rl.optimize import SPACE, default_params, trial_overrides  # noqa: E402
from uuv_marl.rl.train import load_hyperparams  # noqa: E402

# tiny trials: one 2-vehicle slot, short rollouts, one selection draw of 1 episode
TINY = ["--set", "slot_vehicles=[2]", "--set", "slot_repeats=1", "--set", "n_steps=32",
        "--set", "batch_size=32", "--set", "n_epochs=1", "--set", "select_scenarios=1",
        "--set", "select_episodes=1"]  # fmt: skip


def test_trial_overrides_cover_the_space():
    p = {"learning_rate": 3e-4, "n_epochs": 5, "gamma": 0.99, "gae_lambda": 0.95,
         "clip_range": 0.2, "log_std_init": -1.0, "abs_error_weight": 0.5}  # fmt: skip
    assert set(p) == set(SPACE)
    ov = trial_overrides(p, 1000)
    assert ov["learning_rate"] == "lin_0.0003" and ov["policy_kwargs"] == {"log_std_init": -1.0}
    assert ov["eval_freq"] == 500 and ov["max_wall_s"] == 0


def test_default_params_read_the_distribution_block_and_refuse_values_outside_the_space():
    hp = load_hyperparams(str(AF.hyperparams_file("ppo")), "mixed_v1")
    p = default_params(hp)
    assert p == {"learning_rate": 3e-4, "n_epochs": 5, "gamma": 0.99, "gae_lambda": 0.95,
                 "clip_range": 0.2, "log_std_init": -1.0, "abs_error_weight": 0.5}  # fmt: skip
    ov = trial_overrides(p, 1000)  # round trip to the block's own values
    assert ov["learning_rate"] == "lin_0.0003" and hp["learning_rate"] == "lin_3e-4"
    assert ov["n_epochs"] == hp["n_epochs"] and ov["gamma"] == hp["gamma"]
    with pytest.raises(ValueError, match="gamma=0.9 lies outside"):
        default_params(dict(hp, gamma=0.9))
    with pytest.raises(ValueError, match="log_std_init=0.0"):  # SB3's default, not searched
        default_params({})


@pytest.mark.slow  # ~2-5 min: 3 trials, each with two full-length selection episodes
def test_optimize_runs_resumes_and_writes_usable_hyperparams(tmp_path, capsys):
    out = tmp_path / "opt"
    args = ["train", "--distribution", "mixed_v1", "--optimize", "--trials", "2",
            "--timesteps", "128", "--out", str(out), "--no-progress", *TINY]  # fmt: skip
    assert main(args) == 0
    res = json.loads((out / "optimize.json").read_text())
    assert len(res["trials"]) == 2 and all(t["state"] == "complete" for t in res["trials"])
    scores = [t["score"] for t in res["trials"]]
    assert res["best"]["score"] == min(scores)
    # the first trial is the block's own hyperparameters, reported beside the best
    hp0 = load_hyperparams(str(AF.hyperparams_file("ppo")), "mixed_v1")
    assert res["trials"][0]["params"] == default_params(hp0)
    assert res["default"]["number"] == 0 and res["default"]["score"] == scores[0]
    assert res["best_vs_default"] == pytest.approx(res["best"]["score"] - scores[0])
    assert res["default_skipped"] is None
    for t in res["trials"]:  # each trial trained and was scored on its own selection runs
        cfg = json.loads((out / f"trial_{t['number']}" / "config.json").read_text())
        assert cfg["eval"]["best_cost_vs_base"] == pytest.approx(t["score"])
        assert cfg["hyperparams"]["n_epochs"] == 1  # --set wins over the trial's value
        assert cfg["hyperparams"]["gamma"] == t["params"]["gamma"]
    hp = load_hyperparams(str(out / "best_hyperparams.yml"), "mixed_v1")
    assert hp["gamma"] == res["best"]["params"]["gamma"]
    assert hp["policy_kwargs"]["log_std_init"] == res["best"]["params"]["log_std_init"]
    assert "net_arch" in hp["policy_kwargs"]  # the default block is the resolved file
    assert "mixed_v1" in yaml.safe_load((out / "best_hyperparams.yml").read_text())
    # the same --out resumes the study
    assert main([*args[:5], "1", *args[6:]]) == 0
    assert len(json.loads((out / "optimize.json").read_text())["trials"]) == 3
    # another trial length on the same storage is refused; --optimize needs a distribution
    capsys.readouterr()
    assert main([*args[:7], "256", *args[8:]]) == 2
    assert "trial_timesteps" in capsys.readouterr().err
    assert main(["train", "--optimize", "--out", str(tmp_path / "x")]) == 2
    assert "--distribution" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # an argparse usage error (uuv_marl.cli_types)
        main(["train", "--distribution", "mixed_v1", "--optimize", "--trials", "0",
              "--out", str(tmp_path / "y")])  # fmt: skip
    assert e.value.code == 2
    assert "argument --trials: must be an integer >= 1" in capsys.readouterr().err
