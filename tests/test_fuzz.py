"""Seeded fuzz of the environment core and the PettingZoo adapter (issue 10 item 2).

Random bundled scenarios with far-off initial positions, attitudes and speeds, random
durations, both learning modes, batch sizes 1 / 16 / 128, uniform, ±1e6, ±1e300 and zero
actions, and random partial resets.  Every observation must be finite and inside the
observation space, every reward float32-finite and within ``REWARD_BOUND``; nothing may
raise.  In the PettingZoo env, NaN / inf / wrong-shape / non-numeric actions must raise
``ValueError``.

Size: ``FUZZ_STEPS`` ≈ 1e5 vehicle-steps in the default suite (split over both modes) and
1e6 vehicle-steps per mode under ``-m slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

import uuv_marl
from uuv_marl.envs.batch import BatchEnv
from uuv_marl.envs.observation import OBS_CLIP
from uuv_marl.envs.reward import REWARD_BOUND
from uuv_marl.scenario import list_scenarios, load_scenario
from uuv_marl.sim import FAILURES

MODES = ("residual", "direct")
BATCH_SIZES = (1, 16, 128)
ACTION_KINDS = ("uniform", "1e6", "1e300", "zero")
FUZZ_STEPS = 100_000  # vehicle-steps in the default suite (both modes together)
SLOW_STEPS = 1_000_000  # vehicle-steps per mode under -m slow
F32_MAX = float(np.finfo(np.float32).max)


def random_scenario(rng: np.random.Generator):
    """A bundled scenario with far-off starts and speeds and a random duration."""
    name = str(rng.choice(list_scenarios()))
    sc = load_scenario(name)
    ov: dict = {"duration": float(rng.uniform(0.5, 60.0))}
    for i, v in enumerate(sc.vehicles):
        if rng.random() < 0.7:
            eta = np.array(v.eta0, dtype=float)
            eta[:3] += rng.uniform(-60.0, 60.0, 3)  # may start beyond max_path_distance
            eta[3] = rng.uniform(-1.39, 1.39)  # up to ±79.6°: just inside the 80° pitch limit
            eta[4] = rng.uniform(-np.pi, np.pi)
            # speeds and rates partly beyond the divergence envelope (20 m/s, 10 rad/s)
            nu = np.concatenate([rng.uniform(-25.0, 25.0, 3), rng.uniform(-12.0, 12.0, 2)])
            ov[f"vehicles[{i}].eta0"] = eta.tolist()
            ov[f"vehicles[{i}].nu0"] = nu.tolist()
    if rng.random() < 0.5:
        ov["disturbances.init.pos"] = float(rng.uniform(0.0, 40.0))
        ov["disturbances.init.heading_deg"] = float(rng.uniform(0.0, 180.0))
    return sc.replace(**ov)


def random_actions(rng: np.random.Generator, kind: str, shape) -> np.ndarray:
    if kind == "uniform":
        return rng.uniform(-1.0, 1.0, shape)
    if kind == "zero":
        return np.zeros(shape)
    big = 1e6 if kind == "1e6" else 1e300
    return big * rng.choice([-1.0, 1.0], shape)


def check_obs(obs: np.ndarray) -> None:
    assert obs.dtype == np.float32
    assert np.isfinite(obs).all()
    assert (np.abs(obs) <= OBS_CLIP).all()


def check_rewards(rew) -> float:
    r = np.asarray(rew, dtype=np.float64)
    r32 = r.astype(np.float32)
    assert np.isfinite(r32).all(), "reward overflows float32"
    m = float(np.abs(r).max())
    assert m <= REWARD_BOUND, f"|reward| {m:g} above REWARD_BOUND"
    return m


def fuzz_batch(rng, mode: str, batch_size: int, budget: int, stats: dict) -> None:
    """One random scenario in a BatchEnv until ``budget`` vehicle-steps are done."""
    env = BatchEnv(random_scenario(rng), batch_size, mode=mode)
    check_obs(env.reset(rng))
    done_steps = 0
    while done_steps < budget:
        kind = str(rng.choice(ACTION_KINDS))
        obs, rew, term, trunc, fail = env.step(rng, random_actions(rng, kind, (env.B, env.N, 3)))
        check_obs(obs)
        stats["max_abs_reward"] = max(stats["max_abs_reward"], check_rewards(rew))
        assert ((fail >= 0) & (fail < len(FAILURES))).all()
        assert not (term & trunc).any()
        for c in np.unique(fail[term][fail[term] > 0]):
            stats["failures"][FAILURES[c]] = stats["failures"].get(FAILURES[c], 0) + 1
        done_steps += env.B * env.N
        done = term | trunc
        if rng.random() < 0.05:  # also reset some running environments
            done = done | (rng.random(env.B) < 0.3)
        if done.any():
            check_obs(env.reset(rng, np.nonzero(done)[0]))
    stats["vehicle_steps"] += done_steps


def fuzz_parallel(rng, mode: str, budget: int, stats: dict) -> None:
    """The PettingZoo env (B = 1) with the same kinds of actions, plus bad actions."""
    env = uuv_marl.parallel_env(random_scenario(rng), mode=mode)
    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    done_steps = 0
    while done_steps < budget:
        if not env.agents:
            obs, _ = env.reset()
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, o)
        if rng.random() < 0.05:
            check_bad_actions_raise(env, rng)
        kind = str(rng.choice(ACTION_KINDS))
        acts = random_actions(rng, kind, (env.n_agents, 3)).astype(
            np.float32 if kind == "uniform" else np.float64
        )
        obs, rew, term, trunc, info = env.step(dict(zip(env.agents, acts, strict=True)))
        stats["max_abs_reward"] = max(stats["max_abs_reward"], check_rewards(list(rew.values())))
        for a in rew:
            terms = info[a]["reward_terms"]
            assert sum(terms.values()) == pytest.approx(rew[a], rel=1e-9, abs=1e-6)
        done_steps += env.n_agents
    stats["vehicle_steps"] += done_steps


BAD_ACTIONS = {
    "nan": lambda n: np.array([np.nan, 0.0, 0.0]),
    "inf": lambda n: np.array([0.0, -np.inf, 0.0]),
    "short": lambda n: np.zeros(2),
    "long": lambda n: np.zeros(4),
    "matrix": lambda n: np.zeros((3, 1)),
    "string": lambda n: "abc",
    "none": lambda n: None,
    "object": lambda n: object(),
    "list_of_str": lambda n: ["a", "b", "c"],
}


def check_bad_actions_raise(env, rng) -> None:
    """Every kind of bad action for one random agent raises ValueError, and the env
    state is untouched (the next good step still works)."""
    victim = env.agents[int(rng.integers(len(env.agents)))]
    for make in BAD_ACTIONS.values():
        acts = {a: np.zeros(3, dtype=np.float32) for a in env.agents}
        acts[victim] = make(env.n_agents)
        with pytest.raises(ValueError, match=victim):
            env.step(acts)


def run_fuzz(seed: int, modes, steps_per_mode: int) -> dict:
    rng = np.random.default_rng(seed)
    stats = {"vehicle_steps": 0, "max_abs_reward": 0.0, "failures": {}}
    for mode in modes:
        start = stats["vehicle_steps"]
        while stats["vehicle_steps"] - start < steps_per_mode:
            left = steps_per_mode - (stats["vehicle_steps"] - start)
            B = int(rng.choice(BATCH_SIZES))
            chunk = min(left, int(rng.integers(2_000, 40_000)))
            if B == 1 and rng.random() < 0.5:
                fuzz_parallel(rng, mode, min(chunk, 3_000), stats)
            else:
                fuzz_batch(rng, mode, B, chunk, stats)
    return stats


def test_fuzz_default():
    stats = run_fuzz(0, MODES, FUZZ_STEPS // len(MODES))
    assert stats["vehicle_steps"] >= FUZZ_STEPS
    assert stats["max_abs_reward"] <= REWARD_BOUND
    # the fuzz really reaches the failure paths it is meant to exercise
    assert {"divergence", "path_distance"} <= set(stats["failures"])


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
def test_fuzz_slow(mode):
    stats = run_fuzz(1 + MODES.index(mode), (mode,), SLOW_STEPS)
    print(f"fuzz {mode}: {stats}")
    assert stats["vehicle_steps"] >= SLOW_STEPS
    assert stats["max_abs_reward"] <= REWARD_BOUND


@pytest.mark.parametrize("name", sorted(BAD_ACTIONS))
def test_bad_action_raises_value_error(name):
    env = uuv_marl.parallel_env("paper_v0", mode="residual")
    env.reset(seed=0)
    acts = {a: np.zeros(3, dtype=np.float32) for a in env.agents}
    acts["uuv_2"] = BAD_ACTIONS[name](env.n_agents)
    with pytest.raises(ValueError, match="uuv_2"):
        env.step(acts)
    acts["uuv_2"] = np.zeros(3)
    env.step(acts)  # the env still works after the refused step


def test_huge_finite_actions_are_clipped_not_refused():
    """±1.7e308 is finite, although the sum of several overflows to inf."""
    import gymnasium as gym

    big = np.finfo(np.float64).max
    env = uuv_marl.parallel_env("paper_v0", mode="direct")
    env.reset(seed=0)
    _, rew, _, _, info = env.step({a: np.array([big, -big, big]) for a in env.agents})
    assert info["uuv_0"]["residual"].tolist() == (env.batch.sim.tau_max * [1, -1, 1]).tolist()
    check_rewards(list(rew.values()))
    for name, shape in (("uuv_marl/PathFollowing-v0", (3,)), ("uuv_marl/Formation-v0", (15,))):
        genv = gym.make(name, scenario="paper_v0", mode="direct")
        genv.reset(seed=0)
        genv.step(np.full(shape, big))
        with pytest.raises(ValueError, match="not finite"):
            genv.step(np.full(shape, np.nan))
