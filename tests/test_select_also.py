"""``select_also``: checkpoints of ``train --distribution`` judged on the selection draws of
further distributions as well (uuv_marl.rl.train_mixed module doc)."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from uuv_marl.errors import ConfigError  # noqa: E402
from uuv_marl.rl.evaluate import load_agent  # noqa: E402
from uuv_marl.rl.selection import score_agent  # noqa: E402
from uuv_marl.rl.train_mixed import train_mixed  # noqa: E402

TINY = {"slot_vehicles": [2, 3], "slot_repeats": 1, "n_steps": 32, "batch_size": 80,
        "n_epochs": 1, "eval_freq": 128, "select_scenarios": 1, "select_episodes": 1,
        "zero_init": False}  # fmt: skip


@pytest.mark.jit_only  # two full-length selection episodes per scoring
def test_selection_set_and_score_include_the_extra_distribution(tmp_path):
    out = tmp_path / "agent"
    cfg = train_mixed(distribution="mixed_v1", out=str(out), timesteps=256, progress=False,
                      hp_overrides=dict(TINY, select_also=["mixed_v1_full"]))  # fmt: skip
    names = [s["name"] for s in cfg["eval"]["selection_scenarios"]]
    assert names == ["mixed_v1_s200000", "mixed_v1_full_s200000"]
    hist = json.loads((out / "evaluations.json").read_text())["history"]
    best = next(h for h in hist if h["timesteps"] == cfg["eval"]["best_timesteps"])
    seeds = tuple(cfg["eval"]["episode_seeds"])
    agent = load_agent(str(out))
    parts = [score_agent(agent, d, n_draws=1, episode_seeds=seeds)["per_scenario"][0]
             for d in ("mixed_v1", "mixed_v1_full")]  # fmt: skip
    assert [p["mean_cost"] for p in best["per_scenario"]] == [p["mean_cost"] for p in parts]
    ratios = [p["mean_cost"] / p["base_cost"] - 1.0 for p in parts]
    assert ratios[0] != ratios[1]
    assert best["cost_vs_base"] == pytest.approx(float(np.mean(ratios)), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(
    ("value", "match"),
    [(["mixed_v9"], r"^select_also: unknown distribution 'mixed_v9' \(from --set\); allowed: .*mixed_v1_full"),
     ("mixed_v1_full", r"^select_also: expected a list of distribution names \(from --set\)"),
     ([3], r"^select_also: expected a list")],
)  # fmt: skip
def test_bad_select_also_is_refused_before_anything_is_written(tmp_path, value, match):
    out = tmp_path / "agent"
    with pytest.raises(ConfigError, match=match):
        train_mixed(distribution="mixed_v1", out=str(out), timesteps=256, progress=False,
                    hp_overrides=dict(TINY, select_also=value))  # fmt: skip
    assert not out.exists()


def test_select_also_needs_a_distribution(tmp_path):
    out = tmp_path / "agent"
    with pytest.raises(ConfigError, match=r"^select_also: needs train --distribution"):
        train_mixed(scenarios=["paper_v0"], out=str(out), timesteps=256, progress=False,
                    hp_overrides=dict(TINY, select_also=["mixed_v1_full"]))  # fmt: skip
    assert not out.exists()
