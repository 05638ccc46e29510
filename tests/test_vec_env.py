"""SB3 VecEnv contract of uuv_marl.rl.vec_env.UUVVecEnv."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from uuv_marl.rl.vec_env import UUVVecEnv  # noqa: E402

SHORT = {"sim.duration": 1.0}  # 20 steps at dt = 0.05


def _zeros(v):
    return np.zeros((v.num_envs, 3), dtype=np.float32)


def test_spaces_and_reset():
    v = UUVVecEnv("paper_disturbed_v0", n_envs=2, seed=0)
    assert v.num_envs == 2 * v.N
    obs = v.reset()
    assert obs.shape == (v.num_envs, 29) and obs.dtype == np.float32
    assert len(v.reset_infos) == v.num_envs
    assert v.observation_space.contains(obs[0])
    assert v.action_space.shape == (3,)


def test_truncation_terminal_observation_and_autoreset():
    v = UUVVecEnv("paper_v0", n_envs=2, seed=0, overrides=SHORT)
    v.reset()
    n = v.env.n_steps
    for t in range(n):
        before = v.env.obs.reshape(v.num_envs, -1).copy()
        obs, rew, dones, infos = v.step(_zeros(v))
        assert rew.shape == (v.num_envs,) and rew.dtype == np.float32
        if t < n - 1:
            assert not dones.any()
            assert all(i == {} for i in infos)
    assert dones.all()
    for k, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        term = info["terminal_observation"]
        assert term.shape == (29,)
        assert not np.array_equal(term, before[k])  # last step's obs, not the previous one
        assert set(info["episode_cost_terms"]) >= {"cross_track", "vertical", "energy"}
    # auto-reset: steps counters back to zero, obs = fresh episode (time fraction 0)
    assert (v.env.sim.steps == 0).all()
    assert np.allclose(obs[:, 28], 0.0)
    assert not np.allclose(obs, np.stack([i["terminal_observation"] for i in infos]))


def test_termination_not_truncated():
    # a tiny distance bound makes every environment fail on the first step
    v = UUVVecEnv("paper_v0", n_envs=2, seed=0, overrides={"episode.max_path_distance": 1e-3})
    v.reset()
    obs, rew, dones, infos = v.step(_zeros(v))
    assert dones.all()
    assert all(i["TimeLimit.truncated"] is False for i in infos)
    assert all("terminal_observation" in i for i in infos)
    assert (rew < -50).all()  # failure penalty
    assert any(i["failure"] for i in infos)


def _rollout(seed, n=200):
    v = UUVVecEnv("paper_disturbed_v0", n_envs=2)
    v.seed(seed)
    obs = [v.reset()]
    rews = []
    rng = np.random.default_rng(123)
    for _ in range(n):
        o, r, _, _ = v.step(rng.uniform(-0.2, 0.2, (v.num_envs, 3)).astype(np.float32))
        obs.append(o)
        rews.append(r)
    return np.array(obs), np.array(rews)


def test_seeding_determinism():
    o1, r1 = _rollout(7)
    o2, r2 = _rollout(7)
    o3, _ = _rollout(8)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert not np.array_equal(o1, o3)


def test_seed_applies_at_next_reset():
    v = UUVVecEnv("paper_disturbed_v0", n_envs=1)
    v.seed(3)
    a = v.reset()
    v.reset()  # continues the stream: a different episode
    v.seed(3)
    b = v.reset()
    np.testing.assert_array_equal(a, b)


def test_set_options_alpha():
    v = UUVVecEnv("paper_v0", n_envs=1, alpha=1.0)
    v.set_options({"alpha": 0.3})
    assert v.env.sim.alpha == 1.0
    v.reset()
    assert v.env.sim.alpha == 0.3
    with pytest.raises(ValueError):
        v.set_options({"nope": 1})


def test_attr_methods():
    v = UUVVecEnv("paper_v0", n_envs=2, seed=0)
    assert v.get_attr("N") == [v.N] * v.num_envs
    assert v.get_attr("n_steps", [0, 3]) == [v.env.n_steps] * 2
    assert v.env_method("get_wrapper_attr", "render_mode", indices=[1]) == [None]
    v.set_attr("render_mode", "rgb_array")
    assert v.get_attr("render_mode", 0) == ["rgb_array"]
    names = v.env_method("failure_names", 0, indices=[0, 1])
    assert names == [[""] * v.N] * 2
    assert v.env_is_wrapped(object) == [False] * v.num_envs
    with pytest.raises(AttributeError):
        v.get_attr("no_such_attribute")
    v.close()


def test_render_rgb_array():
    pytest.importorskip("matplotlib")
    v = UUVVecEnv("paper_v0", n_envs=1, seed=0, render_mode="rgb_array")
    v.reset()
    img = v.render()
    assert img is not None and img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    v.step(np.zeros((v.num_envs, 3), dtype=np.float32))
    assert v.render().shape == img.shape
    v.close()


def test_vecnormalize_vecmonitor():
    v = UUVVecEnv("paper_v0", n_envs=2, seed=0, overrides=SHORT)
    env = VecNormalize(VecMonitor(v), norm_obs=True, norm_reward=True)
    obs = env.reset()
    assert obs.shape == (v.num_envs, 29)
    for _ in range(v.env.n_steps):
        obs, rew, dones, infos = env.step(np.zeros((v.num_envs, 3)))
    assert dones.all()
    assert all("episode" in i for i in infos)
    assert infos[0]["episode"]["l"] == v.env.n_steps
    assert all(np.isfinite(i["terminal_observation"]).all() for i in infos)
    assert np.isfinite(obs).all() and np.isfinite(rew).all()


def test_action_penalty_shapes_reward_only():
    a = np.full((10, 3), 0.5, dtype=np.float32)
    v0 = UUVVecEnv("paper_v0", n_envs=2, seed=0)
    v1 = UUVVecEnv("paper_v0", n_envs=2, seed=0, action_penalty=2.0)
    v0.reset()
    v1.reset()
    _, r0, _, _ = v0.step(a)
    _, r1, _, _ = v1.step(a)
    np.testing.assert_allclose(r0 - r1, 2.0 * 0.75, rtol=1e-5)
    np.testing.assert_array_equal(v0.env.terms, v1.env.terms)


def test_unfinished_infos_are_one_shared_read_only_dict():
    from uuv_marl.rl.vec_env import EMPTY_INFO, EmptyInfo

    v = UUVVecEnv("paper_v0", n_envs=2, seed=0, overrides=SHORT)
    v.reset()
    _, _, dones, infos = v.step(_zeros(v))
    assert not dones.any()
    assert all(i is EMPTY_INFO for i in infos)
    info = infos[0]
    assert isinstance(info, dict) and info == {} and info.get("episode") is None
    for mutate in (
        lambda d: d.__setitem__("x", 1),
        lambda d: d.update(x=1),
        lambda d: d.setdefault("x", 1),
        lambda d: d.pop("x", None),
        lambda d: d.clear(),
    ):
        with pytest.raises(TypeError, match="copy it first"):
            mutate(info)
    assert EMPTY_INFO == {}  # nothing leaked in
    mine = dict(info)
    mine["x"] = 1  # a copy is an ordinary dict
    assert type(info.copy()) is dict
    import pickle

    assert isinstance(pickle.loads(pickle.dumps(info)), EmptyInfo)


def test_episode_sums_accumulated_in_the_kernel_match_the_steps():
    v = UUVVecEnv("paper_disturbed_v0", n_envs=2, seed=3, overrides=SHORT)
    v.reset()
    rng = np.random.default_rng(0)
    cost = np.zeros((v.num_envs, 7))
    energy = np.zeros(v.num_envs)
    for _ in range(v.env.n_steps):
        a = rng.uniform(-2, 2, (v.num_envs, 3)).astype(np.float32)
        obs, _, dones, infos = v.step(a)
        cost -= v.env.terms.reshape(v.num_envs, -1)
        energy += v.env.extra[:, :, 0].reshape(-1)
        if not dones.any():  # the previous action is observed, clipped to [-1, 1]
            np.testing.assert_array_equal(obs[:, 25:28], np.clip(a, -1, 1))
    assert dones.all()
    for k, info in enumerate(infos):
        got = np.array(list(info["episode_cost_terms"].values()))
        np.testing.assert_allclose(got, cost[k], rtol=1e-12, atol=1e-9)
        assert info["energy_J"] == pytest.approx(energy[k], rel=1e-12)
    assert np.array_equal(v.env.ep_cost, np.zeros_like(v.env.ep_cost))  # reset with the env
    np.testing.assert_array_equal(obs[:, 25:28], 0.0)  # fresh episodes: no previous action


def test_returned_observations_are_never_overwritten():
    v = UUVVecEnv("paper_v0", n_envs=2, seed=0, overrides=SHORT)
    o0 = v.reset()
    keep0 = o0.copy()
    o1, *_ = v.step(_zeros(v))
    keep1 = o1.copy()
    for _ in range(v.env.n_steps):  # includes the auto-reset at the end of the episode
        v.step(_zeros(v))
    v.reset()
    np.testing.assert_array_equal(o0, keep0)
    np.testing.assert_array_equal(o1, keep1)
    assert not np.shares_memory(o0, o1)
