"""3D viewer for the environments (matplotlib) and episode recording helpers.

:class:`FormationViewer` draws the desired paths (dashed), the vehicles (dots with a short
heading stick) and their trails in an x (north) – y (east) – z (down) frame, with the z
axis inverted so that down is down (NED, docs/model.md, Conventions).

- ``mode="rgb_array"`` renders off-screen on an Agg canvas (no pyplot, no display needed)
  and returns an (H, W, 3) ``uint8`` array;
- ``mode="human"`` opens a pyplot window and updates it live (interactive mode).  With a
  non-interactive backend (e.g. ``MPLBACKEND=Agg`` on CI) it draws without showing.

:func:`record_episode` plays an episode and :func:`save_episode_gif` writes frames as a
GIF (Pillow) or, if ``imageio-ffmpeg`` is installed, an MP4.  matplotlib is imported only
when a viewer is created, so ``import uuv_marl`` stays fast.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["FormationViewer", "record_episode", "save_episode_gif"]

#: Default frame size (pixels) and trail length (samples kept per vehicle).
WIDTH, HEIGHT, TRAIL = 640, 480, 4000


def _colors(n: int) -> list:
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


class FormationViewer:
    """Draws one environment: ``paths`` (list of :class:`uuv_marl.paths.Path`) and, on each
    :meth:`render`, the vehicles at ``eta`` (N, 5) with their trails.

    Call :meth:`reset` at the start of an episode (clears the trails) and :meth:`record`
    after every step (cheap: stores the positions); :meth:`render` draws.
    """

    def __init__(
        self,
        paths: Sequence[Any],
        mode: str = "rgb_array",
        width: int = WIDTH,
        height: int = HEIGHT,
        trail: int = TRAIL,
        title: str = "",
        names: Sequence[str] | None = None,
    ):
        if mode not in ("human", "rgb_array"):
            raise ValueError(f"render_mode: must be 'human' or 'rgb_array', got {mode!r}")
        self.paths = list(paths)
        self.n = len(self.paths)
        self.mode = mode
        self.width, self.height = int(width), int(height)
        self.title = title
        self.names = list(names) if names is not None else [f"uuv_{i}" for i in range(self.n)]
        self._trail = deque(maxlen=int(trail))
        self._time = 0.0
        self._fig = None
        self._closed = False

    # ------------------------------------------------------------------ state
    def reset(self, eta: np.ndarray, t: float = 0.0) -> None:
        """Start a new episode at positions ``eta`` (N, ≥3)."""
        self._trail.clear()
        self.record(eta, t)

    def record(self, eta: np.ndarray, t: float) -> None:
        """Remember the vehicles' positions (the trail); cheap, call after every step."""
        self._trail.append(np.array(eta[:, :3], dtype=np.float64))
        self._eta = np.array(eta, dtype=np.float64)
        self._time = float(t)

    # ------------------------------------------------------------------ drawing
    def _build(self) -> None:
        import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)

        dpi = 100
        size = (self.width / dpi, self.height / dpi)
        if self.mode == "human":
            import matplotlib.pyplot as plt

            plt.ion()
            fig = plt.figure(figsize=size, dpi=dpi)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=size, dpi=dpi)
            FigureCanvasAgg(fig)
        fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.94)
        ax = fig.add_subplot(projection="3d")
        col = _colors(self.n)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for i, p in enumerate(self.paths):
            pts = np.asarray(p.point(np.linspace(0.0, p.tau_max, 400)), dtype=float)
            ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "--", color=col[i], lw=0.8, alpha=0.7)
            lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
        e = self._eta[:, :3]
        e = e[np.isfinite(e).all(axis=1)]
        if e.size:
            lo, hi = np.minimum(lo, e.min(0)), np.maximum(hi, e.max(0))
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            lo, hi = np.full(3, -1.0), np.full(3, 1.0)
        pad = 0.05 * max(float((hi - lo).max()), 1.0)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_zlim(lo[2] - pad, hi[2] + pad)
        ax.invert_zaxis()
        ax.set_xlabel("x (m, north)")
        ax.set_ylabel("y (m, east)")
        ax.set_zlabel("z (m, down)")
        self._stick = 0.04 * float((hi - lo).max() + 2 * pad)
        self._trails = [ax.plot([], [], [], "-", color=col[i], lw=1.2)[0] for i in range(self.n)]
        self._heads = [ax.plot([], [], [], "-", color=col[i], lw=2.5)[0] for i in range(self.n)]
        self._dots = [
            ax.plot([], [], [], "o", color=col[i], ms=5, label=self.names[i])[0]
            for i in range(self.n)
        ]
        if self.n <= 10:
            ax.legend(loc="upper left", fontsize="x-small")
        self._title = ax.set_title("")
        self._fig, self._ax = fig, ax

    def _draw(self) -> None:
        if self._fig is None:
            self._build()
        tr = np.stack(self._trail)  # (T, N, 3)
        e = self._eta
        for i in range(self.n):
            self._trails[i].set_data_3d(tr[:, i, 0], tr[:, i, 1], tr[:, i, 2])
            x, y, z, th, psi = e[i, :5]
            d = self._stick * np.array(
                [np.cos(th) * np.cos(psi), np.cos(th) * np.sin(psi), -np.sin(th)]
            )
            if not np.isfinite(d).all() or not np.isfinite([x, y, z]).all():
                self._heads[i].set_data_3d([], [], [])
                self._dots[i].set_data_3d([], [], [])
                continue
            self._heads[i].set_data_3d([x, x + d[0]], [y, y + d[1]], [z, z + d[2]])
            self._dots[i].set_data_3d([x], [y], [z])
        self._title.set_text(f"{self.title}  t = {self._time:6.1f} s".strip())

    def render(self) -> np.ndarray | None:
        """Draw the current state; returns (H, W, 3) uint8 in ``rgb_array`` mode."""
        self._draw()
        fig = self._fig
        if self.mode == "rgb_array":
            fig.canvas.draw()
            return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        import matplotlib.pyplot as plt

        fig.canvas.draw_idle()
        if _interactive_backend():
            plt.pause(1e-3)
        else:
            fig.canvas.draw()
        return None

    def close(self) -> None:
        """Release the figure (safe to call twice)."""
        if self._fig is not None and self.mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None


def _interactive_backend() -> bool:
    import matplotlib

    backend = matplotlib.get_backend().lower()
    return backend not in ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template") and (
        "inline" not in backend
    )


# --------------------------------------------------------------------------------------
# Recording
# --------------------------------------------------------------------------------------
def _is_parallel(env) -> bool:
    from pettingzoo import ParallelEnv

    return isinstance(env, ParallelEnv)


def record_episode(
    env,
    policy: Callable[[Any], Any] | None = None,
    seconds: float | None = None,
    path: str | os.PathLike | None = None,
    fps: int | None = None,
    seed: int | None = None,
    frame_every: int = 1,
) -> list[np.ndarray]:
    """Play one episode of ``env`` (render_mode="rgb_array") and collect frames.

    ``env`` is a :func:`uuv_marl.parallel_env` (``policy(obs_dict) -> action_dict``) or a
    Gymnasium env of this package (``policy(obs) -> action``).  ``policy=None`` sends
    zero actions: the reference controller alone in residual mode.  Plays at most
    ``seconds`` of simulated time (default: the whole episode), one frame every
    ``frame_every`` steps; writes ``path`` (GIF, or MP4 if the name ends in ``.mp4``) if
    given at ``fps`` (default: real time).  Returns the frames.
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("record_episode: create the env with render_mode='rgb_array'")
    base = env.unwrapped
    dt = float(base.scenario.dt)
    steps = None if seconds is None else max(int(round(float(seconds) / dt)), 1)
    parallel = _is_parallel(env)
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    k = 0
    while steps is None or k < steps:
        if parallel:
            if not env.agents:
                break
            if policy is None:
                act = {a: np.zeros(3, dtype=np.float32) for a in env.agents}
            else:
                act = policy(obs)
            obs, _, term, trunc, _ = env.step(act)
            done = not env.agents
        else:
            act = np.zeros(env.action_space.shape, np.float32) if policy is None else policy(obs)
            obs, _, term, trunc, _ = env.step(act)
            done = bool(term or trunc)
        k += 1
        if k % frame_every == 0 or done:
            frames.append(env.render())
        if done:
            break
    if path is not None:
        save_episode_gif(frames, path, fps=fps or max(int(round(1.0 / (dt * frame_every))), 1))
    return frames


def save_episode_gif(env_or_frames, path: str | os.PathLike, fps: int = 20, **record_kwargs) -> str:
    """Write frames ((H, W, 3) uint8 arrays) to ``path``; returns the path.

    Given an env (render_mode="rgb_array") instead of frames, plays one episode first via
    :func:`record_episode` (``record_kwargs``: ``policy``, ``seconds``, ``seed``...).
    ``.gif`` is written with Pillow (looping); ``.mp4`` needs ``imageio`` and
    ``imageio-ffmpeg`` (ImportError otherwise).
    """
    if hasattr(env_or_frames, "render"):
        frames = record_episode(env_or_frames, **record_kwargs)
    else:
        frames = list(env_or_frames)
    if not frames:
        raise ValueError("save_episode_gif: no frames")
    path = os.fspath(path)
    fps = max(int(fps), 1)
    if path.lower().endswith(".mp4"):
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError(
                "writing .mp4 needs `pip install imageio imageio-ffmpeg`; use .gif instead"
            ) from exc
        with imageio.get_writer(path, fps=fps, macro_block_size=1) as w:
            for f in frames:
                w.append_data(np.asarray(f, dtype=np.uint8))
        return path
    from PIL import Image

    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=int(round(1000.0 / fps)),
        loop=0,
        optimize=False,
    )
    return path
