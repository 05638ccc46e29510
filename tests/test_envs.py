"""PettingZoo environment (formation_v0): API conformance, determinism, composition,
bad actions, blow-ups, pickling and the other bundled scenarios."""

from __future__ import annotations

import pickle
import warnings

import numba
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import uuv_marl
from uuv_marl.envs.parallel import INFO_TERM_NAMES, FormationParallelEnv
from uuv_marl.residual import TAU_MAX
from uuv_marl.sim import run_closed_loop

NAMES = [f"uuv_{i}" for i in range(5)]


@pytest.fixture(autouse=True, scope="module")
def _one_numba_thread():
    """batch_size=1 gains nothing from threads; avoid their launch cost on busy CI."""
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


def zeros(env):
    return {a: np.zeros(3, np.float32) for a in env.agents}


def _no_warnings(record):
    msgs = [f"{w.category.__name__}: {w.message}" for w in record]
    assert not msgs, "\n".join(msgs)


# ------------------------------------------------------------------ PettingZoo API tests
def test_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        parallel_api_test(uuv_marl.parallel_env(), num_cycles=1000)
    _no_warnings(rec)


def test_aec_api_test():
    from pettingzoo import AECEnv
    from pettingzoo.test import api_test

    env = uuv_marl.env()
    assert isinstance(env, AECEnv)
    assert isinstance(env.unwrapped, FormationParallelEnv)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        api_test(env, num_cycles=300)
    _no_warnings(rec)


def test_seed_tests_disturbed():
    from pettingzoo.test import parallel_seed_test, seed_test

    parallel_seed_test(lambda: uuv_marl.parallel_env("paper_disturbed_v0"), num_cycles=100)
    seed_test(lambda: uuv_marl.env("paper_disturbed_v0"), num_cycles=100)


def test_formation_v0_module():
    from uuv_marl import formation_v0

    assert formation_v0.raw_env is FormationParallelEnv
    assert uuv_marl.raw_env is FormationParallelEnv
    assert isinstance(formation_v0.parallel_env(), FormationParallelEnv)
    aec = formation_v0.env()
    aec.reset(seed=0)
    assert aec.agent_selection == "uuv_0"
    assert type(aec).__name__ == "OrderEnforcingWrapper"


def test_agents_spaces_metadata():
    env = uuv_marl.parallel_env()
    assert env.metadata == {
        "name": "formation_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }
    assert env.possible_agents == NAMES
    assert env.agents == []
    obs, infos = env.reset(seed=1)
    assert env.agents == NAMES and env.agents is not env.possible_agents
    assert set(obs) == set(infos) == set(NAMES)
    for a in NAMES:
        osp, asp = env.observation_space(a), env.action_space(a)
        assert osp is env.observation_space(a) and asp is env.action_space(a)
        assert osp.shape == (29,) and osp.dtype == np.float32
        assert np.all(osp.low == -10.0) and np.all(osp.high == 10.0)
        assert asp.shape == (3,) and asp.dtype == np.float32
        assert np.all(asp.low == -1.0) and np.all(asp.high == 1.0)
        assert obs[a].dtype == np.float32 and obs[a] in osp
    for bad in ("uuv_5", "agent_0", 0):
        with pytest.raises(ValueError, match=repr(bad)):
            env.observation_space(bad)
        with pytest.raises(ValueError, match=repr(bad)):
            env.action_space(bad)
    s = env.state()
    assert s.shape == env.state_space.shape == (5 * 29 + 1,)
    assert s.dtype == np.float32 and s in env.state_space
    np.testing.assert_array_equal(s[:29], obs["uuv_0"])


def test_truncation_and_agents_empty():
    env = uuv_marl.parallel_env(duration=1.0)  # 20 steps
    env.reset(seed=0)
    for k in range(20):
        assert env.agents == NAMES
        obs, rew, term, trunc, info = env.step(zeros(env))
        assert set(obs) == set(rew) == set(term) == set(trunc) == set(info) == set(NAMES)
        assert not any(term.values())
        assert all(trunc.values()) == (k == 19)
    assert env.agents == []
    with pytest.raises(RuntimeError):
        env.step({})
    env.reset()
    assert env.agents == NAMES


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        uuv_marl.parallel_env().step({a: np.zeros(3) for a in NAMES})


# ------------------------------------------------------------------ info and composition
def test_info_composition_and_reward_terms():
    env = uuv_marl.parallel_env(alpha=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        acts = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}
        _, rew, _, _, info = env.step(acts)
        for a in NAMES:
            i = info[a]
            assert set(i) >= {"reward_terms", "tau_ref", "residual", "tau", "failure"}
            assert tuple(i["reward_terms"]) == INFO_TERM_NAMES
            assert all(isinstance(v, float) for v in i["reward_terms"].values())
            assert sum(i["reward_terms"].values()) == pytest.approx(rew[a], rel=1e-12)
            res = 0.5 * acts[a].astype(np.float64) * TAU_MAX
            np.testing.assert_array_equal(i["residual"], res)
            np.testing.assert_allclose(i["tau"], i["tau_ref"] + res, rtol=1e-12)
            assert i["failure"] == ""
            assert isinstance(rew[a], float)


def test_direct_mode_residual_is_action():
    env = uuv_marl.parallel_env(mode="direct")
    env.reset(seed=0)
    acts = {a: np.full(3, 0.25, np.float32) for a in NAMES}
    _, _, _, _, info = env.step(acts)
    for a in NAMES:
        np.testing.assert_array_equal(info[a]["residual"], 0.25 * TAU_MAX)
        np.testing.assert_array_equal(info[a]["tau"], 0.25 * TAU_MAX)


def test_zero_residual_reproduces_closed_loop():
    """mode="residual" with zero actions == the analytic controller, bit for bit."""
    n = 1000
    traj = run_closed_loop("paper_v0", t_end=n * 0.05)
    assert not traj.aborted and traj.eta.shape[0] == n + 1
    env = uuv_marl.parallel_env("paper_v0", mode="residual")
    env.reset(seed=123)
    sim = env.batch.sim
    act = zeros(env)
    eta = [sim.eta[0].copy()]
    for _ in range(n):
        env.step(act)
        eta.append(sim.eta[0].copy())
    eta = np.array(eta)
    assert np.array_equal(eta, traj.eta), np.abs(eta - traj.eta).max()


# ------------------------------------------------------------------ determinism
def _rollout(seed, actions, scenario="paper_disturbed_v0"):
    """len(actions) steps; an episode that ends is followed by an unseeded reset (the
    generator continues), so every seed covers the full number of steps."""
    env = uuv_marl.parallel_env(scenario)
    obs, _ = env.reset(seed=seed)
    out = [(obs, None, None)]
    eta = []
    for a in actions:
        if not env.agents:
            obs, info = env.reset()
            out.append((obs, None, info))
        obs, rew, term, trunc, info = env.step(dict(zip(NAMES, a, strict=True)))
        out.append((obs, rew, info))
        eta.append(env.batch.sim.eta[0].copy())
    return out, np.array(eta)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_multistep_determinism_all_disturbances(seed):
    sc = uuv_marl.load_scenario("paper_disturbed_v0")
    d = sc.disturbances
    assert d.noise.enabled and d.current.enabled and d.limits.enabled
    assert d.mismatch.p > 0 and d.comm.dropout > 0 and d.comm.delay > 0 and d.init.pos > 0
    actions = 0.05 * np.random.default_rng(100 + seed).uniform(-1, 1, (1000, 5, 3))
    actions = actions.astype(np.float32)
    r1, eta1 = _rollout(seed, actions)
    r2, eta2 = _rollout(seed, actions)
    assert len(r1) == len(r2) >= 1001 and eta1.shape == (1000, 5, 5)
    for (o1, w1, i1), (o2, w2, i2) in zip(r1, r2, strict=True):
        assert data_equivalence(o1, o2, exact=True)
        assert data_equivalence(w1, w2, exact=True)
        assert data_equivalence(i1, i2, exact=True)
    assert np.array_equal(eta1, eta2)
    r3, eta3 = _rollout(seed + 10, actions)
    assert not data_equivalence(r1[0][0], r3[0][0])  # perturbed initial state
    differs = np.abs(eta1 - eta3).max(axis=(1, 2)) > 0
    assert differs.all()  # noise / current / dropout make every step differ


def test_seed_none_continues_generator():
    env = uuv_marl.parallel_env("paper_disturbed_v0")
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset()
    o3, _ = env.reset(seed=5)
    assert data_equivalence(o1, o3, exact=True)
    assert not data_equivalence(o1, o2)


# ------------------------------------------------------------------ bad actions
def test_bad_actions_raise_naming_agent():
    env = uuv_marl.parallel_env()
    env.reset(seed=0)
    ok = zeros(env)
    cases = {
        "uuv_2": {**ok, "uuv_2": np.array([0.0, np.nan, 0.0])},
        "uuv_3": {**ok, "uuv_3": np.array([np.inf, 0.0, 0.0])},
        "uuv_1": {**ok, "uuv_1": np.zeros(4)},
        "uuv_0": {**ok, "uuv_0": np.zeros((1, 3))},
        "uuv_4": {k: v for k, v in ok.items() if k != "uuv_4"},
        "uuv_7": {**ok, "uuv_7": np.zeros(3)},
        "'ghost'": {**ok, "ghost": np.zeros(3)},
    }
    for name, acts in cases.items():
        with pytest.raises(ValueError, match=name):
            env.step(acts)
    with pytest.raises(ValueError, match="uuv_2"):
        env.step({**ok, "uuv_2": 0.5})  # scalar: wrong shape
    with pytest.raises(ValueError, match="uuv_0"):
        env.step({**ok, "uuv_0": None})
    # nothing was stepped by the rejected calls
    assert env.batch.sim.steps[0] == 0


def test_huge_actions_are_clipped():
    for mode in ("residual", "direct"):
        env = uuv_marl.parallel_env(mode=mode)
        env.reset(seed=0)
        sign = np.array([1.0, -1.0, 1.0], np.float32)
        for _ in range(30):
            if not env.agents:
                break
            obs, rew, _, _, info = env.step({a: 1e6 * sign for a in env.agents})
            for a in obs:
                assert np.isfinite(obs[a]).all() and np.isfinite(rew[a])
                np.testing.assert_array_equal(info[a]["residual"], sign * TAU_MAX)
        assert np.array_equal(env.batch.action[0], np.broadcast_to(sign, (5, 3)))


# ------------------------------------------------------------------ blow-ups
def test_forced_blowup_terminates_with_cause():
    env = uuv_marl.parallel_env(mode="direct")
    env.reset(seed=0)
    big = np.array([0.0, 1.0, 1.0], np.float32)
    for _ in range(2000):
        acts = {a: (big if a == "uuv_1" else np.zeros(3, np.float32)) for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())
        if not env.agents:
            break
    k = int(env.batch.sim.steps[0])
    assert k < 2000 and all(term.values()) and not any(trunc.values())
    assert info["uuv_1"]["failure"] == "pitch_limit"
    for a in NAMES:
        if a != "uuv_1":
            assert info[a]["failure"] == "pitch_limit (uuv_1)"
    # the failure penalty is charged for the remaining steps
    remaining = env.batch.n_steps - k + 1
    assert info["uuv_0"]["reward_terms"]["failure"] == -100.0 * remaining


def test_non_finite_state_terminates_without_nan():
    env = uuv_marl.parallel_env()
    env.reset(seed=0)
    env.step(zeros(env))
    env.batch.sim.nu[0, 3, :] = np.inf  # force a numerical blow-up of vehicle 3
    obs, rew, term, trunc, info = env.step(zeros(env))
    assert all(term.values()) and env.agents == []
    assert info["uuv_3"]["failure"] == "non_finite_state"
    assert info["uuv_0"]["failure"] == "non_finite_state (uuv_3)"
    for a in NAMES:
        assert np.isfinite(obs[a]).all() and obs[a] in env.observation_space(a)
        assert np.isfinite(rew[a])
    assert np.isfinite(env.state()).all()


# ------------------------------------------------------------------ pickling
def test_pickle_roundtrip_steps_identically():
    env = uuv_marl.parallel_env("paper_disturbed_v0", alpha=0.5, duration=30.0)
    env.reset(seed=3)
    env.step(zeros(env))
    clone = pickle.loads(pickle.dumps(env))
    assert isinstance(clone, FormationParallelEnv)
    assert clone.alpha == 0.5 and clone.batch.n_steps == 600
    acts = 0.1 * np.random.default_rng(0).uniform(-1, 1, (50, 5, 3))
    o1, _ = env.reset(seed=9)
    o2, _ = clone.reset(seed=9)
    assert data_equivalence(o1, o2, exact=True)
    for a in acts:
        s1 = env.step(dict(zip(NAMES, a, strict=True)))
        s2 = clone.step(dict(zip(NAMES, a, strict=True)))
        assert data_equivalence(s1, s2, exact=True)


# ------------------------------------------------------------------ other scenarios
@pytest.mark.parametrize("scenario", ["helix3_v0", "lawnmower4_v0", "line8_v0"])
def test_other_scenarios_run(scenario):
    env = uuv_marl.parallel_env(scenario)
    n = uuv_marl.load_scenario(scenario).n_vehicles
    obs, _ = env.reset(seed=0)
    assert env.possible_agents == [f"uuv_{i}" for i in range(n)]
    assert env.state().shape == (n * 29 + 1,)
    for _ in range(100):
        obs, rew, term, trunc, info = env.step(zeros(env))
        assert all(np.isfinite(o).all() for o in obs.values())
    assert env.agents and not any(term.values())


def test_reference_mode_ignores_actions():
    env = uuv_marl.parallel_env(mode="reference")
    env.reset(seed=0)
    _, _, _, _, info = env.step({a: np.ones(3, np.float32) for a in NAMES})
    for a in NAMES:
        np.testing.assert_array_equal(info[a]["residual"], np.zeros(3))
        np.testing.assert_array_equal(info[a]["tau"], info[a]["tau_ref"])


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="mode"):
        uuv_marl.parallel_env(mode="bogus")
    with pytest.raises(ValueError, match="render_mode"):
        uuv_marl.parallel_env(render_mode="ansi")


def test_max_cycles_pettingzoo_convention():
    from pettingzoo.test import max_cycles_test

    from uuv_marl import formation_v0

    max_cycles_test(formation_v0)
    env = uuv_marl.parallel_env("paper_v0", max_cycles=3)
    env.reset(seed=0)
    for k in range(3):
        assert env.agents
        _, _, term, trunc, _ = env.step({a: np.zeros(3, np.float32) for a in env.agents})
        assert all(trunc.values()) == (k == 2) and not any(term.values())
    assert env.agents == []
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="max_cycles"):
            uuv_marl.parallel_env(max_cycles=bad)


@pytest.mark.parametrize("B", [1, 128])  # many obs buffers per block; one per block
def test_batch_obs_is_fresh_every_step_and_never_overwritten(B):
    from uuv_marl.envs.batch import BatchEnv

    env = BatchEnv("paper_disturbed_v0", B, mode="residual")
    rng = np.random.default_rng(3)
    n = 2 * env._n_slots + 5  # crosses block boundaries
    kept = [env.reset(rng)]
    copies = [kept[0].copy()]
    for k in range(n):
        a = np.random.default_rng(k).uniform(-1, 1, (B, env.N, 3))
        obs = env.step(rng, a)[0]
        assert obs is env.obs and obs.shape == (B, env.N, env.obs_dim) and obs.flags.c_contiguous
        assert not np.shares_memory(obs, kept[-1])
        if k % 7 == 3:  # a partial reset rewrites rows of the current buffer only
            env.reset(rng, [0])
            assert env.obs is obs
        kept.append(obs)
        copies.append(obs.copy())
    for o, c in zip(kept, copies, strict=True):
        np.testing.assert_array_equal(o, c)
    assert env._n_slots == (1 if B == 128 else 65536 // (env.N * env.obs_dim * 4))
