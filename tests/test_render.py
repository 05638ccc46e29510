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


# --------------------------------------------------------------------------------------
# follow camera, overview, info strips (issue 14)
# --------------------------------------------------------------------------------------
def _zeros(env):
    return {a: np.zeros(3, np.float32) for a in env.agents}


def test_follow_camera_frames_the_formation_at_30s():
    """paper_v0 at t = 30 s: every vehicle is inside the view (plan and elevation, in
    pixels of the drawn panels) and the view is smaller than 200 m."""
    env = uuv_marl.parallel_env("paper_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    for k in range(600):
        env.step(_zeros(env))
        if k % 20 == 19:
            frame = env.render()
    assert _is_frame(frame)
    v = env.unwrapped._viewer
    eta = env.unwrapped.batch.sim.eta[0]
    assert abs(v._time - 30.0) < 1e-9
    b = v.view_bounds()
    spans = {k: hi - lo for k, (lo, hi) in b.items()}
    assert max(spans.values()) < 200.0, spans
    assert spans["east"] >= v.camera.min_view - 1e-9  # the minimum size holds
    for i in range(eta.shape[0]):
        n, e, d = eta[i, :3]
        assert b["north"][0] <= n <= b["north"][1] and b["east"][0] <= e <= b["east"][1]
        assert b["depth"][0] <= d <= b["depth"][1]
    # the same in the drawn panels' pixels
    w, h = v.camera.plan_px
    u, vv = v.camera.plan_xy(eta[:, 0], eta[:, 1])
    assert ((u > 0) & (u < w) & (vv > 0) & (vv < h)).all()
    u, vv = v.camera.elev_xy(eta[:, 1], eta[:, 2])
    assert ((vv > 0) & (vv < v.camera.elev_px)).all()
    # the formation (≈ 15 m across at t = 30 s) fills a good part of the view, not 1 %
    spread = np.ptp(eta[:, :2], axis=0).max()
    assert spread / spans["east"] > 0.15


def test_views_have_equal_scale_on_all_axes():
    """Plan and elevation panels: one data unit is one display pixel along both axes, and
    the camera uses one metres-per-pixel for north, east and depth."""
    env = uuv_marl.parallel_env("helix3_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    v = env.unwrapped._viewer
    for key in ("plan", "elev"):
        ax = v._views[key]["ax"]
        d = ax.transData.transform([[0.0, 0.0], [100.0, 100.0]])
        assert np.allclose(d[1] - d[0], [100.0, 100.0], atol=0.5), key
    cam = v.camera
    u0, v0 = cam.plan_xy(0.0, 0.0)
    u1, _ = cam.plan_xy(0.0, 10.0)  # 10 m east
    _, v1 = cam.plan_xy(10.0, 0.0)  # 10 m north
    _, w1 = cam.elev_xy(0.0, 10.0)  # 10 m deeper
    _, w0 = cam.elev_xy(0.0, 0.0)
    assert np.isclose(u1 - u0, v1 - v0) and np.isclose(u1 - u0, w0 - w1)
    env.close()


def test_camera_is_smooth_between_frames():
    """Frame to frame the scale changes by < 2 % and the centre moves no more than the
    vehicles do (no jitter from the bounding box)."""
    env = uuv_marl.parallel_env("paper_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    cam = env.unwrapped._viewer.camera
    sim = env.unwrapped.batch.sim
    prev_c, prev_m, prev_p = cam.centre.copy(), cam.mpp, sim.eta[0, :, :3].copy()
    for _ in range(120):
        env.step(_zeros(env))
        env.render()
        p = sim.eta[0, :, :3]
        move = np.abs(p - prev_p).max()
        assert abs(cam.mpp / prev_m - 1.0) < 0.02
        assert np.abs(cam.centre - prev_c).max() <= move + 1e-9
        prev_c, prev_m, prev_p = cam.centre.copy(), cam.mpp, p.copy()


def test_follow_camera_geometry():
    from uuv_marl.envs.camera import FollowCamera, nice_step

    cam = FollowCamera(plan_px=(400, 300), elev_px=100, margin=10, min_view=40)
    cam.update(np.array([[0.0, 0.0, 5.0]]), 0.0)  # one vehicle: the minimum size
    b = cam.bounds()
    assert np.isclose(b["north"][1] - b["north"][0], 40.0)
    assert np.isclose(b["east"][1] - b["east"][0], 40.0 * 400 / 300)
    # a wide formation: bounding box + margin, snapped on the first update after reset
    cam.reset()
    pts = np.array([[0.0, -50.0, 5.0], [0.0, 50.0, 5.0]])
    cam.update(pts, 0.0)
    b = cam.bounds()
    assert np.isclose(b["east"][1] - b["east"][0], 120.0)
    assert cam.contains(pts).all()
    # a vehicle jumps: the centre follows gradually, yet everything stays in view
    c0 = cam.centre.copy()
    jump = np.array([[0.0, -50.0, 5.0], [0.0, 250.0, 5.0]])
    cam.update(jump, 0.05)
    assert 0 < cam.centre[1] - c0[1] < 150.0 * 0.1
    assert cam.contains(jump).all()
    # non-finite positions are ignored; none at all leaves the camera where it is
    c1 = cam.centre.copy()
    cam.update(np.full((2, 3), np.nan), 0.1)
    assert np.array_equal(cam.centre, c1)
    assert [nice_step(x) for x in (40, 100, 7, 0.3)] == [10.0, 20.0, 2.0, 0.1]
    with pytest.raises(ValueError, match="min_view"):
        FollowCamera(min_view=0)
    with pytest.raises(ValueError, match="margin"):
        FollowCamera(margin=-1)


def test_info_strips_record_errors_and_coordination():
    env = uuv_marl.parallel_env("paper_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    b = env.unwrapped.batch
    for _ in range(20):
        env.step(_zeros(env))
    env.render()
    h = env.unwrapped._viewer._hist
    assert h.k == 21  # reset + 20 steps
    assert np.isnan(h.err[0]).all()  # no errors before the first step
    assert np.array_equal(h.err[20], b.extra[0, :, 3:5])
    g = b.sim.gamma[0]
    assert h.coord[20] == g.max() - g.min()
    segs = env.unwrapped._viewer._strip["lines"].get_segments()
    assert len(segs) == 2 * 5 + 1  # y1, z1 per vehicle + the coordination error


def test_failure_is_marked():
    """A vehicle whose state becomes NaN: the viewer records which vehicle and which cause
    and draws the marker (red text) in the frame."""
    env = uuv_marl.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    f0 = env.render()
    env.unwrapped.batch.sim.nu[0, 2, :] = np.nan
    _, _, term, _, infos = env.step(_zeros(env))
    assert term["uuv_2"]
    f1 = env.render()
    v = env.unwrapped._viewer
    assert [(i, cause) for _, i, cause, _ in v.failures] == [(2, "non_finite_state")]
    assert v._fail_txt.get_text().startswith("FAILED uuv_2: non_finite_state")
    red = (np.abs(f1.astype(int) - [214, 39, 40]).sum(axis=2) < 40).sum()
    red0 = (np.abs(f0.astype(int) - [214, 39, 40]).sum(axis=2) < 40).sum()
    assert red > red0 + 50
    v.reset(env.unwrapped.batch.sim.eta[0])
    assert v.failures == []


def test_rendering_does_not_change_the_simulation():
    def run(render_mode):
        env = uuv_marl.parallel_env("helix3_v0", render_mode=render_mode)
        env.reset(seed=3)
        for _ in range(40):
            env.step(_zeros(env))
            if render_mode:
                env.render()
        return env.unwrapped.batch.sim.eta.copy(), env.unwrapped.batch.sim.nu.copy()

    a, b = run(None), run("rgb_array")
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_frame_size_and_no_info_layout():
    env = uuv_marl.parallel_env("line8_v0", render_mode="rgb_array")
    env.reset(seed=0)
    v = FormationViewer(env.unwrapped.batch.sim.paths, width=1280, height=720, info=False)
    v.reset(env.unwrapped.batch.sim.eta[0])
    f = v.render()
    assert f.shape == (720, 1280, 3) and v._strip is None
    with pytest.raises(ValueError, match="width"):
        FormationViewer([], width=10)
    with pytest.raises(ValueError, match="trail_seconds"):
        FormationViewer([], trail_seconds=-1)


def test_trail_covers_the_last_seconds():
    env = uuv_marl.parallel_env("paper_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    v = env.unwrapped._viewer
    v.trail_seconds = 2.0
    for _ in range(100):  # 5 s
        env.step(_zeros(env))
    env.render()
    segs = v._views["plan"]["trails"].get_segments()
    assert len(segs) == 5 and all(len(s) == 41 for s in segs)  # t = 3 … 5 s at dt = 0.05


# --------------------------------------------------------------------------------------
# videos: `uuv-marl render`, VideoWriter, Gymnasium RecordVideo
# --------------------------------------------------------------------------------------
def _mp4_frames(path):
    import imageio.v2 as imageio

    with imageio.get_reader(str(path)) as r:
        return sum(1 for _ in r), r.get_meta_data()


def test_render_command_writes_requested_frames_mp4(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    from uuv_marl.cli import main

    out = tmp_path / "v.mp4"
    rc = main(
        ["render", "--scenario", "helix3_v0", "--seconds", "1.5", "--fps", "10",
         "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert rc == 0
    n, meta = _mp4_frames(out)
    assert n == 15
    assert tuple(meta["size"]) == (640, 480) and meta["fps"] == 10
    text = capsys.readouterr().out
    assert "drew 15 frames" in text and "simulated 1.40 s (28 steps)" in text
    # the video lasts 1.5 s although its last frame shows t = 1.40 s
    assert "(15 frames, 10 fps: 1.50 s of video, the last frame at t = 1.40 s)" in text


def test_render_command_gif_and_png(tmp_path, capsys):
    from PIL import Image

    from uuv_marl.cli import main

    gif = tmp_path / "v.gif"
    assert main(["render", "--scenario", "line8_v0", "--seconds", "0.5", "--out", str(gif),
                 "--no-progress", "--size", "320x240"]) == 0  # fmt: skip
    with Image.open(gif) as im:
        assert im.n_frames == 10 and im.size == (320, 240)
        assert im.info.get("duration") == 50
    png = tmp_path / "f.png"
    assert main(["render", "--scenario", "paper_v0", "--seconds", "1", "--out", str(png),
                 "--no-progress", "--no-info"]) == 0  # fmt: skip
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size == (640, 480)
    assert f"wrote {png} (1 frame: t = 1.00 s)" in capsys.readouterr().out


def test_render_episode_matches_the_env_and_stops_on_failure(tmp_path):
    """The episode shown is the seeded BatchEnv episode; the report counts frames."""
    from uuv_marl.video import render_episode

    rep = render_episode("helix3_v0", str(tmp_path / "a.png"), seconds=1.0, seed=5,
                         progress=False)  # fmt: skip
    assert rep["frames"] == 1 and rep["requested_frames"] == 20
    # a PNG is the state at t = seconds (20 steps of 0.05 s), not the video's last frame (t = 0.95 s)
    assert rep["steps"] == 20 and rep["sim_seconds"] == pytest.approx(1.0)
    gif = render_episode("helix3_v0", str(tmp_path / "a.gif"), seconds=1.0, seed=5, progress=False)
    assert gif["frames"] == 20 and gif["steps"] == 19  # frame k at t = k / fps
    assert rep["ended"] == ""
    with pytest.raises(ValueError, match="seconds"):
        render_episode("helix3_v0", str(tmp_path / "b.gif"), seconds=1e6, progress=False)


def test_gif_fallback_without_video_extra(tmp_path, monkeypatch):
    from PIL import Image

    import uuv_marl.envs.video_writer as video_writer
    import uuv_marl.video as video

    monkeypatch.setattr(video_writer, "mp4_available", lambda: False)
    w = video.VideoWriter(tmp_path / "x.mp4", fps=10)
    assert w.path.endswith("x.gif") and "pip install 'uuv-marl[video]'" in w.message
    with w:
        for k in range(3):
            w.append(np.full((48, 64, 3), 40 * k, np.uint8))
    with Image.open(w.path) as im:
        assert im.n_frames == 3
    with pytest.raises(ImportError, match="video extra"):
        video.VideoWriter(tmp_path / "y.mp4", fallback=False)
    with pytest.raises(ValueError, match="out: must end in"):
        video.VideoWriter(tmp_path / "y.avi")


def test_render_command_errors_and_help(capsys):
    from uuv_marl.cli import main

    assert main(["render", "--scenario", "helix3_v0", "--seconds", "1e4", "--out", "x.gif"]) == 2
    assert "--seconds must be in (0, 200]" in capsys.readouterr().err
    assert main(["render", "--out", "x.avi"]) == 2
    assert "--out must end in" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # an argparse usage error (uuv_marl.cli_types)
        main(["render", "--fps", "0", "--out", "x.gif"])
    assert e.value.code == 2
    assert "argument --fps: must be a finite number in (0, 60]" in capsys.readouterr().err
    assert main(["render", "--agent", "no/such/dir", "--out", "x.gif"]) == 2
    assert "not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["render", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "--agent" in out and "--seconds" in out and "examples:" in out


@pytest.mark.parametrize("env_id", ["uuv_marl/PathFollowing-v0", "uuv_marl/Formation-v0"])
def test_gymnasium_record_video(tmp_path, env_id):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make(env_id, scenario="helix3_v0", render_mode="rgb_array", duration=1.0)
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda ep: True, disable_logger=True
    )
    env.reset(seed=0)
    done = False
    steps = 0
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample() * 0)
        done = term or trunc
        steps += 1
    env.close()
    files = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(files) == 1 and files[0].stat().st_size > 1000
    if pytest.importorskip("imageio_ffmpeg"):
        n, _ = _mp4_frames(files[0])
        assert n == steps + 1  # the reset frame + one per step


@pytest.mark.slow
def test_render_command_with_the_shipped_agent(tmp_path, capsys):
    from uuv_marl.cli import main

    agent = os.path.join(os.path.dirname(__file__), "..", "agents", "paper_disturbed_ppo")
    out = tmp_path / "agent.gif"
    assert main(["render", "--scenario", "paper_disturbed_v0", "--agent", agent,
                 "--seed", "1000", "--seconds", "2", "--fps", "5", "--out", str(out),
                 "--no-progress"]) == 0  # fmt: skip
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 10


def test_render_is_deterministic(tmp_path):
    from uuv_marl.video import render_episode

    a, b = tmp_path / "a.gif", tmp_path / "b.gif"
    for p in (a, b):
        render_episode("paper_disturbed_v0", str(p), seconds=0.5, seed=7, progress=False,
                       size=(320, 240))  # fmt: skip
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.slow
def test_sixty_second_video_writes_all_frames_and_reports_its_timings(tmp_path):
    """Issue 14's workload: 60 s at 20 fps (1200 frames, 640×480).  Speed is measured, not
    asserted (machines are noisy): ``uuv-marl render`` prints the simulation, drawing and
    encoding times that the README's throughput table records."""
    pytest.importorskip("imageio_ffmpeg")
    from uuv_marl.video import render_episode

    rep = render_episode("paper_v0", str(tmp_path / "v.mp4"), seconds=60, progress=False)
    assert rep["frames"] == 1200
    for key in ("wall_sim_s", "wall_render_s", "wall_encode_s"):
        assert rep[key] > 0.0, (key, rep)
    print(f"sim {rep['wall_sim_s']:.2f} s, draw {rep['wall_render_s']:.2f} s, "
          f"encode {rep['wall_encode_s']:.2f} s")  # fmt: skip


def test_info_strips_default_on_when_there_is_data():
    env = uuv_marl.parallel_env("helix3_v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    assert env.unwrapped._viewer._strip is not None  # the envs attach their batch
    sim = env.unwrapped.batch.sim
    bare = FormationViewer(sim.paths)  # e.g. UUVVecEnv.render: positions only
    bare.reset(sim.eta[0])
    assert _is_frame(bare.render()) and bare._strip is None
    given = FormationViewer(sim.paths)
    given.reset(sim.eta[0])
    given.record(sim.eta[0], 0.05, errors=np.ones((3, 2)))
    given.render()
    assert given._strip is not None


def test_vehicle_glyphs_are_sized_in_metres_and_oriented_by_pitch_and_yaw():
    env = uuv_marl.parallel_env("helix3_v0")
    paths = env.unwrapped.batch.sim.paths
    v = FormationViewer(paths, vehicle_length=5.0)
    th, psi = 0.3, 0.8
    eta = np.array([[10.0, 20.0, 8.0, th, psi], [30.0, 0.0, 9.0, 0.0, 0.0], [0, 5, 8, 0, -1.0]])
    v.reset(eta)
    v.render()
    plan, elev = v._glyphs()
    mpp = v.camera.mpp
    nose, tail = plan[0][0], 0.5 * (plan[0][2] + plan[0][3])  # vertices: nose … tail corners
    d = (nose - tail) * mpp  # metres, (east, north)
    assert np.isclose(np.hypot(*d), 5.0 * np.cos(th))  # foreshortened by the pitch
    assert np.isclose(np.arctan2(d[0], d[1]), psi)  # yaw from north towards east
    nose, tail = elev[0][0], 0.5 * (elev[0][2] + elev[0][3])
    d = (nose - tail) * mpp  # (east, up)
    assert np.isclose(d[1], 5.0 * np.sin(th))  # nose up for θ > 0 (z is down)
    assert np.isclose(d[0], 5.0 * np.cos(th) * np.sin(psi))
