"""Videos of episodes: :class:`VideoWriter` (MP4 / GIF / PNG) and ``uuv-marl render``.

``uuv-marl render`` plays one episode of a scenario with the analytic law, or with a residual
RL agent on top of it, draws it with :class:`~uuv_marl.envs.viewer.FormationViewer` and
streams the frames to a file.  Episode ``--seed K`` is the episode ``uuv-marl evaluate
--episodes 1 --seed0 K`` scores: initial state, model mismatch and current from
``np.random.default_rng(K)``, per-step noise from ``np.random.default_rng([K, STEP_SALT])``.

MP4 needs the ``video`` extra (``pip install 'uuv-marl[video]'``: ``imageio`` and
``imageio-ffmpeg``, which ships its own ffmpeg).  Without it a ``.mp4`` request is written
as a GIF next to it (Pillow), with a message saying so.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Any

import numpy as np

from uuv_marl.cli_types import float_range, nonneg_float, nonneg_int, positive_float
from uuv_marl.envs.video_writer import MAX_FPS, SUFFIXES, VideoWriter, mp4_available

__all__ = ["VideoWriter", "mp4_available", "render_episode", "add_parser"]


# ---------------------------------------------------------------------------------------
# one episode → frames
# ---------------------------------------------------------------------------------------
def render_episode(
    scenario: Any,
    out: str,
    seconds: float = 60.0,
    fps: float = 20.0,
    seed: int = 0,
    agent: str | None = None,
    size: tuple[int, int] = (640, 480),
    trail_seconds: float = 20.0,
    info: bool = True,
    progress: bool = True,
) -> dict[str, Any]:
    """Play ``seconds`` of ``scenario`` (name, path or Scenario) and write ``out``.

    Frame ``k`` (k = 0 … round(seconds·fps) − 1) shows the state at the first control step
    at or after t = k / fps, so the video plays in real time (its last frame is at
    t = seconds − 1/fps, shown until t = seconds).  A ``.png`` ``out`` gets one frame, the
    state at t = ``seconds``.  The episode stops early if a vehicle fails (the last frame marks it).
    Returns a report: frames written, the file, simulated time, the wall times of the
    simulation, the drawing and the encoding and the CPU time of the drawing (s).
    """
    from uuv_marl.envs.batch import BatchEnv
    from uuv_marl.envs.viewer import FormationViewer
    from uuv_marl.rl.evaluate import STEP_SALT
    from uuv_marl.scenario import load_scenario

    sc = load_scenario(scenario) if isinstance(scenario, (str, os.PathLike)) else scenario
    seconds, fps = float(seconds), float(fps)
    if not (math.isfinite(seconds) and 0 < seconds <= sc.duration):
        raise ValueError(f"seconds: must be in (0, {sc.duration:g}] (the scenario duration)")
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ValueError(f"fps: must be in (0, {MAX_FPS}], got {fps:g}")
    policy, mode, alpha, gains, label = None, "reference", 1.0, None, "analytic law"
    if agent is not None:
        from uuv_marl.rl.evaluate import load_agent

        policy, ainfo = load_agent(agent)
        mode, alpha = ainfo["mode"], ainfo["alpha"]
        if ainfo["base_gains"] is not None and mode == "residual":
            from uuv_marl.rl.tune import gains_from_json

            gains = gains_from_json(sc, ainfo["base_gains"])
        label = f"{os.path.basename(os.path.normpath(agent))} ({ainfo['algo']}, {mode})"
    env = BatchEnv(sc, batch_size=1, mode=mode, alpha=alpha, gains=gains)
    N = env.N
    env.reset(np.random.default_rng(int(seed)))
    step_rng = np.random.default_rng([int(seed), STEP_SALT])
    names = [f"uuv_{i}" for i in range(N)]
    viewer = FormationViewer(
        env.sim.paths,
        width=int(size[0]),
        height=int(size[1]),
        title=f"{sc.name} · {label} · seed {seed}",
        names=names,
        trail_seconds=trail_seconds,
        info=info,
        duration=seconds,
    ).attach(env)
    viewer.reset(env.sim.eta[0], 0.0)
    dt = float(sc.dt)
    n_frames = max(int(round(seconds * fps)), 1)
    png = os.fspath(out).lower().endswith(".png")
    writer = VideoWriter(out, fps=fps)
    if writer.message:
        print(f"uuv-marl render: {writer.message}", file=sys.stderr)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_frames, unit="frame", desc="render", file=sys.stderr, leave=False)
    t_sim = t_draw = t_write = cpu_draw = 0.0
    step = 0
    ended = ""
    try:
        with writer:
            for k in range(n_frames):
                target = int(math.ceil(k / (fps * dt) - 1e-9))
                if png and k == n_frames - 1:  # the one picture: the state at t = seconds
                    target = int(round(seconds / dt))
                t0 = time.perf_counter()
                while step < target and not ended:
                    act = None
                    if policy is not None:
                        obs = env.obs.reshape(N, -1).astype(np.float32)
                        act = np.asarray(policy(obs), dtype=np.float64).reshape(1, N, 3)
                    _, _, term, trunc, _ = env.step(step_rng, act)
                    step += 1
                    viewer.record(env.sim.eta[0], float(env.sim.t[0]))
                    if term[0]:
                        causes = sorted({c for c in env.failure_names(0) if c})
                        ended = f"failure ({', '.join(causes)})"
                    elif trunc[0]:
                        ended = "end of the scenario"
                t1 = time.perf_counter()
                t_sim += t1 - t0
                last = k == n_frames - 1 or (ended and step < target)
                if png and not last:
                    if bar is not None:
                        bar.update(1)
                    continue
                c1 = time.process_time()
                frame = viewer.render()
                cpu_draw += time.process_time() - c1
                t2 = time.perf_counter()
                writer.append(frame)
                t3 = time.perf_counter()
                t_draw += t2 - t1
                t_write += t3 - t2
                if bar is not None:
                    bar.update(1)
                if ended and step < target:
                    break
            t4 = time.perf_counter()
        t_write += time.perf_counter() - t4  # flushing the encoder
    finally:
        if bar is not None:
            bar.close()
        viewer.close()
    return {
        "path": writer.path,
        "frames": writer.n_frames,
        "requested_frames": n_frames,
        "fps": fps,
        "size": [int(size[0]), int(size[1])],
        "sim_seconds": float(env.sim.t[0]),
        "steps": step,
        "ended": ended,
        "wall_sim_s": t_sim,
        "wall_render_s": t_draw,
        "cpu_render_s": cpu_draw,
        "wall_encode_s": t_write,
        "message": writer.message,
    }


# ---------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------
_EPILOG = """\
The video shows a follow camera (plan view and elevation view at one scale), an overview of
the whole paths and, unless --no-info, per-vehicle cross-track / vertical error strips and
the coordination error, with failures marked.  Frames are streamed to the file; the run
prints the simulation, drawing and encoding times.

examples:
  uuv-marl render --scenario paper_v0 --out paper.mp4
  uuv-marl render --scenario paper_disturbed_v0 --agent agents/paper_disturbed_ppo \\
      --seed 1000 --seconds 120 --out agent.mp4
  uuv-marl render --scenario helix3_v0 --seconds 20 --fps 10 --out helix.gif
  uuv-marl render --scenario paper_v0 --seconds 30 --out frame.png     # last frame only
"""


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT, e.g. 640x480; got {text!r}"
        ) from None
    if not (160 <= w <= 3840 and 120 <= h <= 2160 and w % 2 == 0 and h % 2 == 0):
        raise argparse.ArgumentTypeError(
            f"size: width must be in [160, 3840], height in [120, 2160], both even; got {text}"
        )
    return w, h


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "render",
        help="write a video (MP4/GIF) or a frame (PNG) of an episode",
        description=(
            "Play one episode with the analytic law, or a residual RL agent on top of it, "
            "and write it as a video (.mp4, .gif) or its last frame (.png)."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--scenario",
        default="paper_v0",
        metavar="NAME",
        help="bundled scenario name or path to a .toml file (default: paper_v0)",
    )
    p.add_argument(
        "--agent",
        metavar="DIR",
        default=None,
        help="agent directory (e.g. agents/paper_disturbed_ppo); default: the analytic law",
    )
    p.add_argument(
        "--seed",
        type=nonneg_int,
        default=0,
        metavar="K",
        help="episode seed, an integer >= 0, as in uuv-marl evaluate --seed0 K (default: 0)",
    )
    p.add_argument(
        "--seconds",
        type=positive_float,
        default=60.0,
        metavar="T",
        help="simulated seconds to show, at most the scenario duration (default: 60)",
    )
    p.add_argument(
        "--fps",
        type=float_range(gt=0.0, le=MAX_FPS),
        default=20.0,
        metavar="F",
        help=f"frames per simulated second, in (0, {MAX_FPS}]; the video plays in real time "
        "(default: 20)",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="output file: .mp4 (needs the video extra; else a .gif is written), .gif, "
        "or .png (the last frame)",
    )
    p.add_argument(
        "--size",
        type=_size,
        default=(640, 480),
        metavar="WxH",
        help="frame size in pixels (default: 640x480)",
    )
    p.add_argument(
        "--trail",
        type=nonneg_float,
        default=20.0,
        metavar="S",
        help="trail length, simulated seconds (default: 20)",
    )
    p.add_argument("--no-info", action="store_true", help="no error strips")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run)
    return p


def _run(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError
    from uuv_marl.scenario import load_scenario

    if os.path.splitext(args.out)[1].lower() not in SUFFIXES:
        raise CLIError(f"--out must end in {', '.join(SUFFIXES)}, got {args.out!r}")
    if args.agent is not None and not os.path.exists(args.agent):
        raise CLIError(f"--agent: not found: {args.agent}")
    sc = load_scenario(args.scenario)
    if args.seconds > sc.duration:
        raise CLIError(
            f"--seconds must be in (0, {sc.duration:g}] for {sc.name}, got {args.seconds:g}"
        )
    rep = render_episode(
        sc,
        args.out,
        seconds=args.seconds,
        fps=args.fps,
        seed=args.seed,
        agent=args.agent,
        size=args.size,
        trail_seconds=args.trail,
        info=not args.no_info,
        progress=not args.no_progress,
    )
    if rep["ended"] and rep["frames"] < rep["requested_frames"]:
        print(f"episode ended at t = {rep['sim_seconds']:.2f} s: {rep['ended']}", file=sys.stderr)
    n = max(rep["frames"], 1)
    frames = f"{rep['frames']} frame" + ("" if rep["frames"] == 1 else "s")
    print(
        f"simulated {rep['sim_seconds']:.2f} s ({rep['steps']} steps) in {rep['wall_sim_s']:.2f} s;"
        f" drew {frames} in {rep['wall_render_s']:.2f} s"
        f" ({1e3 * rep['wall_render_s'] / n:.1f} ms/frame, CPU {rep['cpu_render_s']:.2f} s);"
        f" encoded in {rep['wall_encode_s']:.2f} s"
    )
    if rep["frames"] > 1:  # a video plays each frame for 1/fps: its length is frames/fps
        length = f": {rep['frames'] / rep['fps']:.2f} s of video, the last frame at t = "
        print(
            f"wrote {rep['path']} ({frames}, {rep['fps']:g} fps{length}{rep['sim_seconds']:.2f} s)"
        )
    else:
        print(f"wrote {rep['path']} ({frames}: t = {rep['sim_seconds']:.2f} s)")
    return 0
