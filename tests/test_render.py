"""Rendering: rgb_array frames, human mode on a headless backend, GIF recording."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numba
import numpy as np
import pytest

import uuv_marl
from uuv_marl.envs.viewer import FormationViewer, record_episode, save_episode_gif


@pytest.fixture(autouse=True, scope="module")
def _one_numba_thread():
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


def _is_frame(f):
    return isinstance(f, np.ndarray) and f.ndim == 3 and f.shape[2] == 3 and f.dtype == np.uint8


def test_rgb_array_parallel_env():
    env = uuv_marl.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    f0 = env.render()
    assert _is_frame(f0) and f0.shape == (480, 640, 3)
    assert f0.std() > 0  # not a blank canvas
    for _ in range(40):
        env.step({a: np.zeros(3, np.float32) for a in env.agents})
    f1 = env.render()
    assert _is_frame(f1) and f1.shape == f0.shape
    assert not np.array_equal(f0, f1)  # vehicles moved, trail and clock drawn
    env.close()
    env.close()  # closing twice is fine


@pytest.mark.parametrize("env_id", ["uuv_marl/PathFollowing-v0", "uuv_marl/Formation-v0"])
def test_rgb_array_gym_envs(env_id):
    env = gym.make(env_id, scenario="helix3_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert _is_frame(env.render())
    env.close()


def test_aec_env_renders():
    env = uuv_marl.env(render_mode="rgb_array")
    env.reset(seed=0)
    assert _is_frame(env.render())
    env.close()


def test_human_mode_headless():
    import matplotlib

    matplotlib.use("Agg", force=True)
    env = uuv_marl.parallel_env("line8_v0", render_mode="human")
    env.reset(seed=0)
    env.step({a: np.zeros(3, np.float32) for a in env.agents})  # renders in step
    assert env.render() is None
    env.close()


def test_render_without_mode_warns_and_returns_none():
    env = uuv_marl.parallel_env()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_record_two_second_gif(tmp_path):
    from PIL import Image

    env = uuv_marl.parallel_env(render_mode="rgb_array")
    path = tmp_path / "episode.gif"
    frames = record_episode(env, seconds=2.0, path=path, seed=0)
    assert len(frames) == 41  # initial frame + 40 steps at dt = 0.05 s
    assert path.is_file() and path.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames > 1
        assert im.size == (640, 480)
        assert im.info.get("duration") == 50  # real time at 20 fps


def test_save_episode_gif_from_frames_and_env(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (32, 48, 3), dtype=np.uint8) for _ in range(3)]
    p = save_episode_gif(frames, tmp_path / "f.gif", fps=10)
    with Image.open(p) as im:
        assert im.n_frames == 3 and im.size == (48, 32)
    env = gym.make("uuv_marl/PathFollowing-v0", render_mode="rgb_array", duration=0.5)
    p2 = save_episode_gif(env, tmp_path / "g.gif", fps=20, seed=1)  # plays the episode
    with Image.open(p2) as im:
        assert im.n_frames == 11
    with pytest.raises(ValueError, match="no frames"):
        save_episode_gif([], tmp_path / "empty.gif")


def test_record_requires_rgb_array():
    with pytest.raises(ValueError, match="rgb_array"):
        record_episode(uuv_marl.parallel_env(), seconds=1.0)


def test_viewer_survives_non_finite_state():
    env = uuv_marl.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    env.batch.sim.nu[0, 2, :] = np.nan
    env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert _is_frame(env.render())


def test_viewer_rejects_bad_mode():
    with pytest.raises(ValueError, match="render_mode"):
        FormationViewer([], mode="ansi")


def test_import_is_light():
    """``import uuv_marl`` registers the gym envs without importing matplotlib, numba or
    the simulator."""
    code = (
        "import sys, uuv_marl, gymnasium\n"
        "assert 'uuv_marl/Formation-v0' in gymnasium.registry\n"
        "heavy = [m for m in ('matplotlib', 'numba', 'uuv_marl.sim', 'pettingzoo')"
        " if m in sys.modules]\n"
        "print('HEAVY=' + ','.join(heavy))\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(uuv_marl.__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert "HEAVY=\n" in res.stdout, res.stdout
