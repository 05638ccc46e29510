"""Gymnasium envs uuv_marl/PathFollowing-v0 and uuv_marl/Formation-v0."""

from __future__ import annotations

import pickle
import re
import warnings

import gymnasium as gym
import numba
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import uuv_marl
from uuv_marl.envs.gym_envs import FormationEnv, PathFollowingEnv, single_vehicle_scenario
from uuv_marl.residual import TAU_MAX

IDS = ["uuv_marl/PathFollowing-v0", "uuv_marl/Formation-v0"]
SPACE_WORDS = re.compile(r"space|box|dtype|float32|float64|precision|bound", re.IGNORECASE)


@pytest.fixture(autouse=True, scope="module")
def _one_numba_thread():
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


def test_registered_without_time_limit():
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps is None
    assert gym.spec(IDS[0]).entry_point == "uuv_marl.envs.gym_envs:PathFollowingEnv"
    assert gym.spec(IDS[1]).entry_point == "uuv_marl.envs.gym_envs:FormationEnv"
    assert tuple(uuv_marl.GYM_IDS) == tuple(IDS)


@pytest.mark.parametrize("env_id, kwargs", [(IDS[0], {"vehicle": 2}), (IDS[0], {}), (IDS[1], {})])
def test_check_env_no_space_warnings(env_id, kwargs):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env = gym.make(env_id, **kwargs)
        check_env(env.unwrapped)
        env.close()
    bad = [str(w.message) for w in rec if SPACE_WORDS.search(str(w.message))]
    assert not bad, bad
    others = [f"{w.category.__name__}: {w.message}" for w in rec]
    assert not others, others


def test_spaces():
    pf = gym.make(IDS[0]).unwrapped
    assert pf.observation_space == gym.spaces.Box(-10.0, 10.0, (29,), np.float32)
    assert pf.action_space == gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    fm = gym.make(IDS[1], scenario="helix3_v0").unwrapped
    assert fm.observation_space == gym.spaces.Box(-10.0, 10.0, (3 * 29,), np.float32)
    assert fm.action_space == gym.spaces.Box(-1.0, 1.0, (9,), np.float32)


def test_path_following_is_one_uncoordinated_vehicle():
    sc = uuv_marl.load_scenario("paper_v0")
    one = single_vehicle_scenario(sc, 3)
    assert one.n_vehicles == 1 and one.vehicles[0] == sc.vehicles[3]
    assert one.coordination.adjacency == ((0.0,),) and one.coordination.K == (1.0,)
    env = PathFollowingEnv("paper_v0", vehicle=3)
    obs, info = env.reset(seed=0)
    assert info == {}
    assert obs.shape == (29,) and obs.dtype == np.float32
    np.testing.assert_array_equal(env.batch.sim.eta[0, 0], sc.vehicles[3].eta0)
    for _ in range(20):
        obs, rew, term, trunc, info = env.step(np.zeros(3, np.float32))
        assert np.all(obs[19:22] == 0.0)  # no neighbours: no coordination error
        assert info["reward_terms"]["coordination"] == 0.0
        assert sum(info["reward_terms"].values()) == pytest.approx(rew, rel=1e-12)
        assert isinstance(rew, float) and not term and not trunc
    for bad in (5, -1, 1.5, "0"):
        with pytest.raises(ValueError, match="vehicle"):
            PathFollowingEnv("paper_v0", vehicle=bad)


def test_path_following_other_scenario_vehicle():
    env = gym.make(IDS[0], scenario="lawnmower4_v0", vehicle=3)
    obs, _ = env.reset(seed=1)
    for _ in range(100):
        obs, rew, term, trunc, _ = env.step(env.action_space.sample() * 0.1)
        assert np.isfinite(obs).all() and np.isfinite(rew)
    assert not term


def test_formation_reward_is_sum_of_agents():
    env = gym.make(IDS[1]).unwrapped
    env.reset(seed=0)
    par = uuv_marl.parallel_env()
    par.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        a = rng.uniform(-1, 1, 15).astype(np.float32)
        obs, rew, term, trunc, info = env.step(a)
        pobs, prew, *_, pinfo = par.step({f"uuv_{i}": a[3 * i : 3 * i + 3] for i in range(5)})
        assert obs.shape == (145,) and obs.dtype == np.float32
        np.testing.assert_array_equal(obs[29:58], pobs["uuv_1"])
        np.testing.assert_array_equal(info["agent_rewards"], [prew[f"uuv_{i}"] for i in range(5)])
        assert rew == pytest.approx(sum(prew.values()), rel=1e-12)
        assert sum(info["reward_terms"].values()) == pytest.approx(rew, rel=1e-12)
        assert info["agent_reward_terms"]["cross_track"].shape == (5,)
        np.testing.assert_array_equal(info["residual"], a.reshape(5, 3) * TAU_MAX)
        np.testing.assert_array_equal(info["tau_ref"][2], pinfo["uuv_2"]["tau_ref"])
        assert info["failure"] == "" and info["failures"] == [""] * 5


def test_formation_blowup_names_vehicle():
    env = FormationEnv(mode="direct")
    env.reset(seed=0)
    a = np.zeros(15, np.float32)
    a[4:6] = 1.0  # uuv_1: full pitch and yaw moment
    for _ in range(2000):
        obs, rew, term, trunc, info = env.step(a)
        assert np.isfinite(obs).all() and np.isfinite(rew)
        if term or trunc:
            break
    assert term and not trunc
    assert info["failure"] == "pitch_limit (uuv_1)"
    assert info["failures"][1] == "pitch_limit"
    assert info["reward_terms"]["failure"] < 0


def test_bad_actions():
    pf = PathFollowingEnv(vehicle=2)
    pf.reset(seed=0)
    for bad in (np.array([np.nan, 0, 0]), np.array([0, np.inf, 0])):
        with pytest.raises(ValueError, match="uuv_2"):
            pf.step(bad)
    with pytest.raises(ValueError, match="uuv_2.*shape"):
        pf.step(np.zeros(4))
    obs, rew, *_, info = pf.step(np.array([1e6, -1e6, 1e6]))
    assert np.isfinite(obs).all() and np.isfinite(rew)
    np.testing.assert_array_equal(info["residual"], [2000.0, -5000.0, 5000.0])
    fm = FormationEnv()
    fm.reset(seed=0)
    a = np.zeros(15)
    a[10] = np.nan
    with pytest.raises(ValueError, match="uuv_3"):
        fm.step(a)
    with pytest.raises(ValueError, match="shape"):
        fm.step(np.zeros((5, 3)))


def test_truncation_by_env_itself():
    env = gym.make(IDS[0], duration=1.0)
    env.reset(seed=0)
    for k in range(20):
        _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        assert not term
        assert trunc == (k == 19)


def test_seeded_determinism_disturbed():
    def run(seed):
        env = gym.make(IDS[1], scenario="paper_disturbed_v0")
        env.action_space.seed(seed)
        out = [env.reset(seed=seed)]
        for _ in range(100):
            out.append(env.step(0.05 * env.action_space.sample()))
        return out

    assert data_equivalence(run(4), run(4), exact=True)
    assert not data_equivalence(run(4)[0][0], run(5)[0][0])


@pytest.mark.parametrize("cls, kwargs", [(PathFollowingEnv, {"vehicle": 1}), (FormationEnv, {})])
def test_pickle_roundtrip(cls, kwargs):
    env = cls("paper_disturbed_v0", alpha=0.3, **kwargs)
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    assert type(clone) is cls and clone.alpha == 0.3
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.1, 0.1, (50,) + env.action_space.shape).astype(np.float32)
    assert data_equivalence(env.reset(seed=7), clone.reset(seed=7), exact=True)
    for a in acts:
        assert data_equivalence(env.step(a), clone.step(a), exact=True)


def _make_pf():
    return gym.make("uuv_marl/PathFollowing-v0", vehicle=1)


def _make_fm():
    return gym.make("uuv_marl/Formation-v0", scenario="helix3_v0")


@pytest.mark.parametrize("make", [_make_pf, _make_fm])
def test_sb3_subproc_vec_env(make):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([make, make])
    try:
        venv.seed(0)
        obs = venv.reset()
        assert obs.shape == (2,) + make().observation_space.shape
        assert obs.dtype == np.float32
        for _ in range(5):
            act = np.stack([venv.action_space.sample() for _ in range(2)])
            obs, rew, done, infos = venv.step(act)
            assert np.isfinite(obs).all() and np.isfinite(rew).all()
            assert "reward_terms" in infos[0] and not done.any()
    finally:
        venv.close()
