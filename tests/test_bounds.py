"""Divergence detection and bounded rewards (issue 10 item 1)."""

from __future__ import annotations

import numpy as np
import pytest

import uuv_marl
from uuv_marl.envs.batch import BatchEnv
from uuv_marl.envs.reward import (
    ERR_CLIP,
    N_TERMS,
    PENALTY_CAP,
    REWARD_BOUND,
    TERM_CAP,
    TERM_NAMES,
    failure_penalty,
)
from uuv_marl.scenario import ScenarioError, load_scenario
from uuv_marl.sim import FAILURES


def test_issue_reproducer_ends_by_divergence_with_bounded_rewards():
    """Direct mode, seed 1, N(0, 1) actions clipped to ±1: the yaw rate used to blow up
    (reward −5e39 = −inf in float32 at step 1236); now the episode ends by divergence."""
    env = uuv_marl.parallel_env("paper_v0", mode="direct")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    worst = 0.0
    steps = 0
    while env.agents:
        acts = {a: np.clip(rng.normal(size=3), -1, 1) for a in env.agents}
        _, rew, term, trunc, info = env.step(acts)
        r = np.array(list(rew.values()))
        assert np.isfinite(r.astype(np.float32)).all()
        worst = max(worst, float(np.abs(r).max()))
        steps += 1
    assert term["uuv_0"] and not trunc["uuv_0"]
    assert info["uuv_0"]["failure"] == "divergence"
    assert steps < env.batch.n_steps
    assert worst <= REWARD_BOUND
    # the penalty is charged, and the terms still add up to the reward
    assert info["uuv_0"]["reward_terms"]["failure"] < 0
    assert sum(info["uuv_1"]["reward_terms"].values()) == pytest.approx(rew["uuv_1"])


def test_bound_constants_add_up():
    assert N_TERMS * TERM_CAP + PENALTY_CAP == REWARD_BOUND
    assert REWARD_BOUND < 1e-30 * float(np.finfo(np.float32).max)


def test_failure_penalty_is_capped():
    assert failure_penalty(100.0, 9) == 1000.0
    assert failure_penalty(100.0, -5) == 100.0  # at least one step's worth
    assert failure_penalty(1e6, 10**9) == PENALTY_CAP


def test_long_episode_huge_weights_and_penalty_stay_bounded():
    """Weights 1e300, penalty 1e300 per step, a 1e6 s episode, starts 1e4 m off the path:
    every cap binds and the reward is exactly −REWARD_BOUND, not −inf."""
    sc = load_scenario("paper_v0")
    ov = {f"reward.{k}": 1e300 for k in TERM_NAMES}
    ov.update(
        {
            "duration": 1e6,
            "episode.failure_penalty": 1e300,
            "vehicles[0].eta0": [1e4, 1e4, 1e4, 0.0, 0.0],
        }
    )
    env = BatchEnv(sc.replace(**ov), 2, mode="direct")
    rng = np.random.default_rng(0)
    env.reset(rng)
    _, rew, term, _, fail = env.step(rng, np.full((2, env.N, 3), 1e300))
    assert term.all()
    assert FAILURES[fail[0, 0]] == "path_distance"
    assert np.isfinite(rew).all()
    assert np.abs(rew).max() <= REWARD_BOUND
    # vehicle 0: capped terms and the capped penalty
    assert env.terms[0, 0, 0] == -TERM_CAP  # cross-track: clipped error, capped term
    assert env.terms[0, 0, 6] == -TERM_CAP  # energy: |a| = 1e300 clipped, τ capped
    assert rew[0, 0] == pytest.approx(env.terms[0, 0].sum() - PENALTY_CAP)


def test_errors_clipped_before_squaring():
    """A 5e3 m cross-track error with unit weight costs ERR_CLIP², not 2.5e7."""
    sc = load_scenario("paper_v0").replace(
        **{"vehicles[0].eta0": [0.0, 5e3, 0.0, 0.0, 0.0], "episode.max_path_distance": 1e5}
    )
    env = BatchEnv(sc, 1, mode="reference")
    rng = np.random.default_rng(0)
    env.reset(rng)
    env.step(rng)
    w = sc.reward.cross_track
    assert env.terms[0, 0, 0] == pytest.approx(-w * ERR_CLIP**2)


@pytest.mark.parametrize(
    "nu0, cause",
    [
        ([40.0, 0, 0, 0, 0], "divergence"),  # surge above max_speed after one step
        ([2.0, 0, -30.0, 0, 0], "divergence"),  # heave
        ([2.0, 0, 0, 0, 25.0], "divergence"),  # yaw rate above max_rate
        ([2.0, 0, 0, 0, 0], ""),  # plausible: no failure
    ],
)
def test_divergence_envelope(nu0, cause):
    sc = load_scenario("paper_v0").replace(**{"vehicles[1].nu0": nu0})
    env = BatchEnv(sc, 1, mode="reference")
    rng = np.random.default_rng(0)
    env.reset(rng)
    env.step(rng)
    assert env.failure_names(0)[1] == cause


def test_divergence_bounds_are_scenario_keys():
    sc = load_scenario("paper_v0")
    assert (sc.episode.max_speed, sc.episode.max_rate) == (20.0, 10.0)
    tight = sc.replace(episode__max_speed=1.0)
    env = BatchEnv(tight, 1, mode="reference")
    rng = np.random.default_rng(0)
    env.reset(rng)
    env.step(rng)
    assert "divergence" in env.failure_names(0)
    for key in ("max_speed", "max_rate"):
        for bad in (0.0, -1.0, float("inf"), "fast"):
            with pytest.raises(ScenarioError) as exc:
                sc.replace(**{f"episode.{key}": bad})
            assert exc.value.field == f"episode.{key}"
            assert f"episode.{key}" in str(exc.value)


def test_simulator_aborts_on_divergence():
    from uuv_marl.sim import run_closed_loop

    sc = load_scenario("paper_v0").replace(duration=1.0, **{"vehicles[2].nu0": [30.0, 0, 0, 0, 0]})
    traj = run_closed_loop(sc)
    assert traj.aborted and traj.abort_reason == "divergence (vehicles 3)"
