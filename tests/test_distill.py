"""The distillation script of the generalist (``agents/generalist/scripts/distill.py``,
agents/generalist/README.md "Round 19b"): its recorder and its fit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
AGENT = ROOT / "agents" / "generalist"


def _script():
    from conftest import load_script

    return load_script(AGENT / "scripts/distill.py")


@pytest.fixture(scope="module")
def teacher():
    from uuv_marl.rl.evaluate import load_agent

    return load_agent(str(AGENT))


@pytest.mark.jit_only  # six networks over 400 steps
def test_recorder_stores_the_ensembles_mean_action_and_the_applied_share(teacher):
    from uuv_marl.rl import gated as G
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import gains_from_json
    from uuv_marl.scenario import load_scenario

    ds = _script()
    pol, info = teacher
    sc = load_scenario("paper_disturbed_v0").replace(**{"sim.duration": 20.0})
    rec = ds._Recorder(pol, pol, stride=7)
    run_episodes(sc, [1000], pol, gains=gains_from_json(sc, info["base_gains"]))
    rec.restore()
    assert pol._action == rec._act  # the policy is back as it was
    X, Y, W = rec.arrays()
    assert len(X) == int(np.ceil(400 / 7)) * sc.n_vehicles
    np.testing.assert_allclose(Y, pol._action(X), rtol=0, atol=1e-6)  # batch-size rounding
    assert np.all(np.abs(Y) <= 1.0)
    # the weight: gate (last feature) × ρ hold, plus the floor; the start is far from
    # the path, so some samples carry the full weight
    h = G.hold_factor(X, pol.cfg)
    assert np.all(W >= ds.W_FLOOR - 1e-7) and np.all(W <= X[:, -1] * h + ds.W_FLOOR + 1e-6)
    assert W.max() > 0.5


def test_fit_moves_member0_towards_the_labels(teacher):
    from stable_baselines3 import PPO

    from uuv_marl.rl import agent_files as AF

    ds = _script()
    pol, info = teacher
    m0 = AGENT / info["members"][0]
    model = PPO.load(AF.model_zip(str(m0)), device="cpu")
    rng = np.random.default_rng(0)
    X = rng.normal(0.0, 0.3, (40_000, 32)).astype(np.float32)
    Y = pol._action(X).astype(np.float32)
    W = rng.uniform(0.02, 1.0, len(X)).astype(np.float32)
    rep = ds.fit(model, pol.members[0].vn, X, Y, W, epochs=30)
    assert rep["samples"] == 40_000 and rep["val_samples"] == 2000
    assert rep["val_wmse_after"] < 0.5 * rep["val_wmse_before"]


def test_fresh_student_has_the_new_actor_size_and_survives_save_and_load(teacher, tmp_path):
    import torch as th
    from stable_baselines3 import PPO

    from uuv_marl.rl import agent_files as AF
    from uuv_marl.rl.gated import GatedPolicy

    ds = _script()
    pol, info = teacher
    m0 = AGENT / info["members"][0]
    model = PPO.load(AF.model_zip(str(m0)), device="cpu")
    vf_before = [p.shape for p in model.policy.mlp_extractor.value_net.parameters()]
    ds.fresh_student(model, [96, 48])
    shapes = [tuple(p.shape) for p in model.policy.mlp_extractor.policy_net.parameters()]
    assert shapes == [(96, 32), (96,), (48, 96), (48,)]
    assert model.policy.action_net.weight.shape == (3, 48)
    assert [p.shape for p in model.policy.mlp_extractor.value_net.parameters()] == vf_before
    # a fresh network: not member 0's output
    X = np.random.default_rng(1).normal(0.0, 0.3, (64, 32)).astype(np.float32)
    fresh = GatedPolicy(model, pol.members[0].vn, pol.cfg).raw_action(X)
    assert not np.allclose(fresh, pol.members[0].raw_action(X), atol=1e-3)
    with th.no_grad():
        model.policy.action_net.bias.add_(0.25)  # a change that must survive the round trip
    path = tmp_path / "student.zip"
    model.save(path)
    back = PPO.load(path, device="cpu")
    np.testing.assert_array_equal(
        GatedPolicy(back, pol.members[0].vn, pol.cfg).raw_action(X),
        GatedPolicy(model, pol.members[0].vn, pol.cfg).raw_action(X),
    )
