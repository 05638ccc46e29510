"""Gymnasium VectorEnv contract of uuv_marl.envs.vector.VehicleVectorEnv (no ray needed)."""

import gymnasium as gym
import numpy as np
import pytest

import uuv_marl
from uuv_marl.envs.batch import BatchEnv
from uuv_marl.envs.vector import ENV_ID, GroupedVehicleVectorEnv, VehicleVectorEnv

SHORT = {"sim.duration": 0.2}  # 4 steps at dt = 0.05


def test_make_vec_registered_entry_point():
    assert uuv_marl.GYM_VECTOR_ID == ENV_ID
    envs = gym.make_vec(ENV_ID, num_envs=10, scenario="paper_v0", overrides=SHORT)
    assert isinstance(envs, VehicleVectorEnv)
    assert (envs.B, envs.N, envs.num_envs) == (2, 5, 10)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (10, 29) and obs.dtype == np.float32 and infos == {}
    assert envs.observation_space.contains(obs)
    assert envs.single_action_space.shape == (3,)


def test_matches_batch_env_and_next_step_autoreset():
    v = VehicleVectorEnv("paper_v0", num_envs=10, overrides=SHORT)
    ref = BatchEnv("paper_v0", batch_size=2, **SHORT)
    obs, _ = v.reset(seed=3)
    rng = np.random.default_rng(3)
    assert np.array_equal(obs, ref.reset(rng).reshape(10, -1))
    n = ref.n_steps
    act = np.random.default_rng(0).uniform(-1, 1, (n, 10, 3)).astype(np.float32)
    for t in range(n):
        obs, rew, term, trunc, infos = v.step(act[t])
        o2, r2, te2, tr2, _ = ref.step(rng, act[t].reshape(2, 5, 3).astype(np.float64))
        assert np.array_equal(obs, o2.reshape(10, -1))
        assert np.array_equal(rew, r2.reshape(-1).astype(np.float32)) and rew.dtype == np.float32
        assert not term.any()
        assert trunc.all() == (t == n - 1) and trunc.any() == (t == n - 1)
    # the step that ended the episodes reports their summed costs per vehicle
    assert infos["_episode_cost"].all() and (infos["episode_cost"] > 0).all()
    assert (infos["failure_code"] == 0).all()
    last = obs.copy()
    # next step: actions ignored, envs reset, reward 0, not done, first observation
    obs, rew, term, trunc, infos = v.step(np.full((10, 3), 0.7, np.float32))
    assert (rew == 0).all() and not term.any() and not trunc.any() and infos == {}
    assert np.allclose(obs[:, 28], 0.0) and not np.array_equal(obs, last)
    assert (v.env.sim.steps == 0).all()
    obs, rew, *_ = v.step(np.zeros((10, 3), np.float32))
    assert np.allclose(obs[:, 28], 1.0 / n) and (rew != 0).all()


def test_same_seed_bit_identical():
    def run(seed):
        v = VehicleVectorEnv("paper_disturbed_v0", num_envs=10, overrides=SHORT)
        out = [v.reset(seed=seed)[0]]
        for k in range(9):  # crosses an autoreset
            a = np.full((10, 3), 0.1 * (k % 3), np.float32)
            o, r, *_ = v.step(a)
            out += [o, r]
        return out

    a, b, c = run(7), run(7), run(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_termination_marks_all_vehicles_of_the_env():
    v = VehicleVectorEnv(
        "paper_v0", num_envs=10, mode="direct", overrides={"episode.max_pitch_deg": 0.5}
    )
    v.reset(seed=0)
    for _ in range(400):
        _, rew, term, trunc, infos = v.step(np.tile([1.0, 1.0, 0.0], (10, 1)).astype(np.float32))
        if term.any():
            break
    assert term.any(), "no failure provoked"
    tb = term.reshape(2, 5)
    assert (tb.all(axis=1) == tb.any(axis=1)).all()  # an env's vehicles end together
    assert not trunc[term].any()
    assert (infos["failure_code"][infos["_failure_code"]] >= 0).all()
    assert (infos["failure_code"][term] > 0).any()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 7}, "num_envs"),
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": True}, "num_envs"),
        ({"mode": "bogus"}, "mode"),
        ({"render_mode": "human"}, "render_mode"),
        ({"reward_scale": 0.0}, "reward_scale: must be > 0"),
        ({"reward_scale": float("nan")}, "reward_scale: must be finite"),
        ({"reward_clip": -1.0}, "reward_clip: must be > 0"),
        ({"reward_clip": "1"}, "reward_clip: expected a number"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VehicleVectorEnv("paper_v0", **kwargs)


@pytest.mark.parametrize("grouped", [False, True], ids=["per_vehicle", "grouped"])
def test_reward_scale_and_clip(grouped):
    """reward = clip(s·r, ±c) of the unscaled env's reward, on the same trajectory (the
    scaling touches the rewards only); episode ends (a failure's penalty) included."""
    cls = GroupedVehicleVectorEnv if grouped else VehicleVectorEnv
    n = 2 if grouped else 10
    kw = {"num_envs": n, "overrides": {"sim.duration": 3.0}}
    plain = cls("paper_disturbed_v0", **kw)
    scaled = cls("paper_disturbed_v0", reward_scale=0.01, reward_clip=0.05, **kw)
    o1, _ = plain.reset(seed=3)
    o2, _ = scaled.reset(seed=3)
    rng = np.random.default_rng(0)
    clipped = False
    for _ in range(80):
        a = rng.uniform(-1, 1, plain.action_space.shape).astype(np.float32)
        o1, r1, t1, u1, i1 = plain.step(a)
        o2, r2, t2, u2, i2 = scaled.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(t1, t2) and np.array_equal(u1, u2)
        v1 = i1["vehicle_reward"] if grouped else r1
        v2 = i2["vehicle_reward"] if grouped else r2
        want = np.clip(v1 * np.float32(0.01), -0.05, 0.05)
        np.testing.assert_array_equal(v2, want)
        clipped |= bool((np.abs(v1 * 0.01) > 0.05).any())
    assert clipped  # the clip was exercised


def test_bad_actions_and_step_before_reset():
    v = VehicleVectorEnv("paper_v0", num_envs=5)
    with pytest.raises(RuntimeError, match="before reset"):
        v.step(np.zeros((5, 3), np.float32))
    v.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((4, 3), np.float32))
    a = np.zeros((5, 3), np.float32)
    a[3, 1] = np.nan
    with pytest.raises(ValueError, match="sub-environment 3"):
        v.step(a)
    with pytest.raises(ValueError, match="options"):
        v.reset(options={"alpha": 0.5})


# ------------------------------------------------------------ GroupedVehicleVectorEnv
def test_grouped_env_is_the_vehicle_env_grouped_by_environment():
    """Same seed and actions: the grouped env's observations, per-vehicle rewards and
    episode ends are the per-vehicle env's, regrouped as (B, N, ·); reward = mean over
    the vehicles; the end-of-episode infos are per environment."""
    kw = {"scenario": "paper_disturbed_v0", "overrides": SHORT}
    v = VehicleVectorEnv(num_envs=10, **kw)
    g = GroupedVehicleVectorEnv(num_envs=2, **kw)
    assert (g.num_envs, g.B, g.N) == (2, 2, 5)
    assert g.single_observation_space.shape == (5, 29) and g.observation_space.shape == (2, 5, 29)
    assert g.single_action_space.shape == (5, 3) and g.action_space.shape == (2, 5, 3)
    o1, _ = v.reset(seed=4)
    o2, i2 = g.reset(seed=4)
    assert i2 == {} and g.observation_space.contains(o2)
    assert np.array_equal(o1.reshape(2, 5, 29), o2)
    act = np.random.default_rng(1).uniform(-1, 1, (9, 2, 5, 3)).astype(np.float32)
    ended = 0
    for t in range(9):  # crosses an episode end and the autoreset step
        o1, r1, te1, tr1, inf1 = v.step(act[t].reshape(10, 3))
        o2, r2, te2, tr2, inf2 = g.step(act[t])
        assert np.array_equal(o1.reshape(2, 5, 29), o2)
        assert (
            np.array_equal(inf2["vehicle_reward"], r1.reshape(2, 5))
            and inf2["_vehicle_reward"].all()
        )
        assert r2.shape == (2,) and r2.dtype == np.float32
        assert np.allclose(r2, r1.reshape(2, 5).mean(axis=1))
        assert np.array_equal(te2, te1.reshape(2, 5)[:, 0]) and np.array_equal(
            tr2, tr1.reshape(2, 5)[:, 0]
        )
        if tr2.any() or te2.any():
            ended += 1
            assert np.array_equal(inf2["_episode_cost"], te2 | tr2)
            assert np.array_equal(inf2["episode_cost"], inf1["episode_cost"].reshape(2, 5))
            assert np.array_equal(inf2["failure_code"], inf1["failure_code"].reshape(2, 5))
    assert ended == 2


def test_grouped_env_bad_input():
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="num_envs"):
            GroupedVehicleVectorEnv("paper_v0", num_envs=bad)
    g = GroupedVehicleVectorEnv("paper_v0", num_envs=2)
    with pytest.raises(RuntimeError, match="before reset"):
        g.step(np.zeros((2, 5, 3), np.float32))
    g.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: expected shape \(2, 5, 3\)"):
        g.step(np.zeros((2, 4, 3), np.float32))
    a = np.zeros((2, 5, 3), np.float32)
    a[1, 3, 0] = np.inf
    with pytest.raises(ValueError, match=r"sub-environment 1 \(vehicle 3\)"):
        g.step(a)


def test_reward_norm_is_sb3_vecnormalize():
    """reward_norm_gamma is SB3's VecNormalize(norm_reward=True) on the same rewards: the
    SB3 VecEnv of the project (same simulator, same seed and actions) wrapped in SB3's own
    VecNormalize gives the same normalised rewards, step for step, clip included."""
    from stable_baselines3.common.vec_env import VecNormalize

    from uuv_marl.rl.vec_env import UUVVecEnv

    kw = {"overrides": {"sim.duration": 20.0}}
    ours = VehicleVectorEnv("paper_v0", num_envs=10, reward_norm_gamma=0.9, reward_clip=1.0,
                            **kw)  # fmt: skip
    sb3 = VecNormalize(UUVVecEnv("paper_v0", n_envs=2, seed=5, **kw), norm_obs=False,
                       norm_reward=True, clip_reward=1.0, gamma=0.9, epsilon=1e-8)  # fmt: skip
    ours.reset(seed=5)
    sb3.reset()
    rng = np.random.default_rng(1)
    clipped = False
    for _ in range(60):
        a = rng.uniform(-1, 1, (10, 3)).astype(np.float32)
        _, r1, *_ = ours.step(a)
        _, r2, d2, _ = sb3.step(a)
        assert not d2.any()  # no episode end in this window: SB3 autoresets in the same step
        np.testing.assert_allclose(r1, r2, rtol=2e-6, atol=1e-7)
        clipped |= bool((np.abs(r2) >= 1.0).any())
    assert ours.return_rms.count == pytest.approx(sb3.ret_rms.count)
    assert clipped  # the clip after the normaliser was exercised


@pytest.mark.parametrize("grouped", [False, True], ids=["per_vehicle", "grouped"])
def test_reward_norm_restarts_returns_at_episode_end(grouped):
    """The discounted return restarts with each episode; the NEXT_STEP autoreset step (its
    rewards are 0) adds no samples; observations and episode ends are the plain env's."""
    cls = GroupedVehicleVectorEnv if grouped else VehicleVectorEnv
    n = 2 if grouped else 10
    kw = {"num_envs": n, "overrides": {"sim.duration": 1.0}}
    plain, normed = cls("paper_v0", **kw), cls("paper_v0", reward_norm_gamma=0.99, **kw)
    plain.reset(seed=0)
    normed.reset(seed=0)
    a = np.zeros(plain.action_space.shape, np.float32)
    samples, ended = 0, False
    for _ in range(60):
        o1, r1, t1, u1, _ = plain.step(a)
        o2, r2, t2, u2, _ = normed.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(u1, u2) and np.array_equal(t1, t2)
        if (r1 == 0).all() and ended:  # the autoreset step
            assert (normed._ret == 0).all()
        else:
            samples += normed.B * normed.N
            assert np.all(np.sign(r2) == np.sign(r1))
        ended = bool(u1.any())
        if ended:
            assert (normed._ret == 0).all()
    assert normed.return_rms.count == pytest.approx(samples + 1e-4)
    with pytest.raises(ValueError, match=r"reward_norm_gamma: must be in \(0, 1\]"):
        cls("paper_v0", reward_norm_gamma=1.5)


@pytest.mark.parametrize("grouped", [False, True], ids=["per_vehicle", "grouped"])
def test_obs_norm_is_the_fixed_affine_map(grouped):
    """obs_norm: every observation is clip((o − mean)/std, ±10) of the plain env's, on the
    same trajectory (rewards and episode ends untouched), resets included."""
    from uuv_marl.envs.observation import IX
    from uuv_marl.envs.vector import base_law_obs_stats

    stats = base_law_obs_stats("paper_disturbed_v0", num_envs=2, steps=50, seed=1)
    stats["std"][IX.y1] = 1e-3  # so that the clip at ±10 is reached
    mean, std = np.asarray(stats["mean"]), np.asarray(stats["std"])
    cls = GroupedVehicleVectorEnv if grouped else VehicleVectorEnv
    kw = {"num_envs": 2 if grouped else 10, "overrides": {"sim.duration": 2.0}}
    plain, normed = cls("paper_disturbed_v0", **kw), cls("paper_disturbed_v0", obs_norm=stats, **kw)
    o1, _ = plain.reset(seed=4)
    o2, _ = normed.reset(seed=4)
    rng = np.random.default_rng(0)
    clipped = False
    for k in range(60):
        want = np.clip((o1.astype(np.float32) - mean.astype(np.float32))
                       * (np.float32(1) / std.astype(np.float32)), -10, 10)  # fmt: skip
        np.testing.assert_allclose(o2, want, rtol=1e-6, atol=1e-6, err_msg=f"step {k}")
        clipped |= bool((np.abs(o2) == 10).any())
        a = rng.uniform(-1, 1, plain.action_space.shape).astype(np.float32)
        o1, r1, t1, u1, _ = plain.step(a)
        o2, r2, t2, u2, _ = normed.step(a)
        assert np.array_equal(r1, r2) and np.array_equal(t1, t2) and np.array_equal(u1, u2)
    assert clipped  # the clip at ±10 was exercised


def test_base_law_obs_stats():
    """The law's own statistics: deterministic for a seed, the constant entries (the
    previous residual action is 0 under the law) left as they are, the others centred."""
    from uuv_marl.envs.observation import IX
    from uuv_marl.envs.vector import base_law_obs_stats, check_obs_norm

    a = base_law_obs_stats("paper_disturbed_v0", num_envs=2, steps=40, seed=3)
    assert a == base_law_obs_stats("paper_disturbed_v0", num_envs=2, steps=40, seed=3)
    assert a != base_law_obs_stats("paper_disturbed_v0", num_envs=2, steps=40, seed=4)
    assert check_obs_norm(a, 29) == a
    for name in ("prev_a_Tx", "prev_a_My", "prev_a_Mz"):
        assert (a["mean"][getattr(IX, name)], a["std"][getattr(IX, name)]) == (0.0, 1.0)
    assert a["std"][IX.y1] > 0.01 and a["mean"][IX.y1] != 0.0  # a normalised entry
    for bad, msg in [({"mean": [0.0] * 29}, "keys 'mean' and 'std'"),
                     ({"mean": [0.0] * 28, "std": [1.0] * 29}, r"obs_norm.mean: expected 29"),
                     ({"mean": [0.0] * 29, "std": [1.0] * 28 + [0.0]}, r"std: entry 28 must be > 0"),
                     ({"mean": [float("nan")] + [0.0] * 28, "std": [1.0] * 29},
                      "mean: entry 0 is not finite")]:  # fmt: skip
        with pytest.raises(ValueError, match=msg):
            VehicleVectorEnv("paper_v0", obs_norm=bad)
