"""Viewer for the environments (matplotlib, 2-D panels, blitted) and episode recording.

:class:`FormationViewer` draws one environment in an x (north) – y (east) – z (down) frame (NED, docs/model.md, Conventions):

- **plan view** (top left) and **elevation view** (below it, depth down) from a
  :class:`~uuv_marl.envs.camera.FollowCamera` that frames the formation; both panels share
  one scale (metres per pixel), so the three axes are equal.  They show the desired paths
  near the vehicles (dashed), a world grid, a scale bar, the trails of the last
  ``trail_seconds`` and a glyph per vehicle ``vehicle_length`` metres long, oriented by its
  pitch θ and yaw ψ;
- **overview** (top right): the whole paths from above, the vehicles and the camera's view;
- **information strips** (bottom right; ``info``, on when there are errors to show): per vehicle the true cross-track
  (y₁, solid) and vertical (z₁, dashed) errors over time, and the coordination error
  max|γᵢ − γⱼ|, on a symmetric-log scale; failures are marked in the strips and the views
  (which vehicle, which cause).  The errors, γ and failures are read from the
  :class:`~uuv_marl.envs.batch.BatchEnv` given to :meth:`FormationViewer.attach` (the envs
  of this package do this), or passed to :meth:`FormationViewer.record`.

Only the moving artists are redrawn each frame, over a cached background (matplotlib
blitting); the figure is built once.  The viewer only reads state: it never changes the
simulation.

- ``mode="rgb_array"`` renders off-screen on an Agg canvas (no pyplot, no display needed)
  and returns an (H, W, 3) ``uint8`` array;
- ``mode="human"`` opens a pyplot window and updates it live.  With a non-interactive
  backend (e.g. ``MPLBACKEND=Agg`` on CI) it draws without showing.

:func:`record_episode` plays an episode and :func:`save_episode_gif` writes frames as a GIF
(Pillow) or an MP4 (``pip install 'uuv-marl[video]'``).  matplotlib is imported only when a
viewer draws, so ``import uuv_marl`` stays fast.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from uuv_marl.envs.camera import FollowCamera, nice_step
from uuv_marl.validators import _arg_num

__all__ = ["FormationViewer", "record_episode", "save_episode_gif"]

#: Default frame size (pixels).
WIDTH, HEIGHT = 640, 480
#: Panel rectangles (figure fractions: left, bottom, width, height).
PLAN_RECT = (0.006, 0.285, 0.60, 0.655)
ELEV_RECT = (0.006, 0.035, 0.60, 0.235)
OVERVIEW_RECT = {True: (0.625, 0.64, 0.365, 0.30), False: (0.625, 0.30, 0.365, 0.64)}
STRIPS_RECT = (0.625, 0.075, 0.365, 0.52)
#: Linear range of the symmetric-log error strips (m).
STRIP_LINEAR = 0.1
FAIL_COLOR = "#d62728"


def _colors(n: int) -> list:
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _symlog(v: np.ndarray, lim: float, lin: float = STRIP_LINEAR) -> np.ndarray:
    """Signed log scale of ``v`` mapped to [−1, 1] (±``lim`` → ±1)."""
    v = np.asarray(v, dtype=np.float64)
    return np.clip(np.sign(v) * np.log1p(np.abs(v) / lin) / math.log1p(lim / lin), -1.0, 1.0)


class _History:
    """Growing per-step record: time, positions, path errors and the coordination error."""

    def __init__(self, n: int):
        self.n = n
        self._alloc(1024)

    def _alloc(self, cap: int) -> None:
        self.t = np.empty(cap)
        self.pos = np.empty((cap, self.n, 3))
        self.err = np.empty((cap, self.n, 2))
        self.coord = np.empty(cap)
        self.k = 0

    def clear(self) -> None:
        self.k = 0

    def append(self, t: float, pos: np.ndarray, err: np.ndarray, coord: float) -> None:
        k = self.k
        if k == self.t.shape[0]:
            old = (self.t, self.pos, self.err, self.coord)
            self._alloc(2 * k)
            for new, o in zip((self.t, self.pos, self.err, self.coord), old, strict=True):
                new[:k] = o
        self.t[k] = t
        self.pos[k] = pos
        self.err[k] = err
        self.coord[k] = coord
        self.k = k + 1


class FormationViewer:
    """Draws one environment: ``paths`` (list of :class:`uuv_marl.paths.Path`) and, on each
    :meth:`render`, the vehicles with their trails, the overview and the info strips.

    Call :meth:`reset` at the start of an episode (clears the history) and :meth:`record`
    after every step (cheap: stores the state); :meth:`render` draws.

    ``trail_seconds`` — length of the trails (simulated s); ``info`` — draw the information
    strips (default ``None``: if the viewer is attached to a batch or was given errors
    before its first frame); ``duration`` — time span of the strips (s; default: the attached scenario's
    duration, else 60; doubled when exceeded); ``vehicle_length`` — glyph length (m);
    ``camera`` — keyword arguments of :class:`~uuv_marl.envs.camera.FollowCamera`
    (``margin``, ``min_view``, ``tau_centre``...).
    """

    def __init__(
        self,
        paths: Sequence[Any],
        mode: str = "rgb_array",
        width: int = WIDTH,
        height: int = HEIGHT,
        title: str = "",
        names: Sequence[str] | None = None,
        *,
        trail_seconds: float = 20.0,
        info: bool | None = None,
        duration: float | None = None,
        vehicle_length: float = 4.0,
        camera: dict | None = None,
    ):
        if mode not in ("human", "rgb_array"):
            raise ValueError(f"render_mode: must be 'human' or 'rgb_array', got {mode!r}")
        for name, v, lo in (("width", width, 160), ("height", height, 120)):
            if not (isinstance(v, (int, np.integer)) and lo <= v <= 8192):
                raise ValueError(f"{name}: must be an integer in [{lo}, 8192] pixels, got {v!r}")
        for name, v in (("trail_seconds", trail_seconds), ("vehicle_length", vehicle_length)):
            if not (math.isfinite(float(v)) and float(v) >= 0.0):
                raise ValueError(f"{name}: must be finite and >= 0, got {v!r}")
        if duration is not None and not (math.isfinite(float(duration)) and duration > 0):
            raise ValueError(f"duration: must be finite and > 0 s, got {duration!r}")
        self.paths = list(paths)
        self.n = len(self.paths)
        self.mode = mode
        self.width, self.height = int(width), int(height)
        self.title = title
        self.names = list(names) if names is not None else [f"uuv_{i}" for i in range(self.n)]
        if len(self.names) != self.n:
            raise ValueError(f"names: expected {self.n} names, got {len(self.names)}")
        self.trail_seconds = float(trail_seconds)
        self.info = None if info is None else bool(info)
        self.vehicle_length = float(vehicle_length)
        self._duration = None if duration is None else float(duration)
        self.camera = FollowCamera(**(camera or {}))
        self._hist = _History(self.n)
        self._eta = np.full((self.n, 5), np.nan)
        self._time = 0.0
        self._source = None
        self._fail_names: tuple[str, ...] = ()
        #: Failures seen so far: ``(t, vehicle index, cause, position (3,))``.
        self.failures: list[tuple[float, int, str, np.ndarray]] = []
        self._fig = None
        self._bg = None
        self._last_h = None

    # ------------------------------------------------------------------ state
    def attach(self, batch: Any, index: int = 0) -> FormationViewer:
        """Read the path errors, γ and failure codes of environment ``index`` of ``batch``
        (a :class:`~uuv_marl.envs.batch.BatchEnv`) on every :meth:`record`; returns self."""
        from uuv_marl.kernel import FAILURES

        self._source = (batch, int(index))
        self._fail_names = tuple(FAILURES)
        if self._duration is None:
            self._duration = float(batch.scenario.duration)
        return self

    def reset(self, eta: np.ndarray, t: float = 0.0) -> None:
        """Start a new episode at positions ``eta`` (N, ≥3)."""
        self._hist.clear()
        self.failures = []
        self.camera.reset()
        self._bg = None
        self.record(eta, t, errors=np.full((self.n, 2), np.nan), failures=())

    def record(
        self,
        eta: np.ndarray,
        t: float,
        gamma: np.ndarray | None = None,
        errors: np.ndarray | None = None,
        failures: Sequence[str] | None = None,
    ) -> None:
        """Remember the state after a step: ``eta`` (N, 5) pose, time ``t``; optionally
        ``gamma`` (N,) coordination states, ``errors`` (N, 2) cross-track and vertical
        errors (m) and ``failures`` (N causes, "" for none).  Values not given are read from
        the attached batch (:meth:`attach`), else left blank."""
        eta = np.asarray(eta, dtype=np.float64)
        src = self._source
        if src is not None:
            batch, b = src
            if gamma is None:
                gamma = batch.sim.gamma[b]
            if errors is None:
                errors = batch.extra[b, :, 3:5]
            if failures is None:
                failures = [self._fail_names[c] for c in batch.failure[b]]
        pos = eta[:, :3]
        self._eta = eta[:, :5].copy() if eta.shape[1] >= 5 else _pad5(eta)
        self._time = t = float(t)
        if errors is None:
            errors = np.full((self.n, 2), np.nan)
        coord = np.nan
        if gamma is not None:
            g = np.asarray(gamma, dtype=np.float64)
            g = g[np.isfinite(g)]
            if g.size:
                coord = float(g.max() - g.min())
        self._hist.append(t, pos, errors, coord)
        if failures:
            seen = {f[1] for f in self.failures}
            for i, cause in enumerate(failures):
                if cause and i not in seen:
                    self.failures.append((t, i, str(cause), self._last_finite(i)))
                    self._bg = None  # failure markers in the strips are static

    def _last_finite(self, i: int) -> np.ndarray:
        h = self._hist
        p = h.pos[: h.k, i]
        ok = np.flatnonzero(np.isfinite(p).all(axis=1))
        return p[ok[-1]].copy() if ok.size else np.full(3, np.nan)

    # ------------------------------------------------------------------ figure
    def _build(self) -> None:
        from matplotlib.collections import LineCollection, PolyCollection

        dpi = 100.0 * min(self.width / WIDTH, self.height / HEIGHT)
        size = (self.width / dpi, self.height / dpi)
        if self.mode == "human":
            import matplotlib.pyplot as plt

            plt.ion()
            fig = plt.figure(figsize=size, dpi=dpi)
            fig.canvas.mpl_connect("resize_event", self._on_resize)
            if _interactive_backend():  # pragma: no cover - needs a display
                plt.show(block=False)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=size, dpi=dpi)
            FigureCanvasAgg(fig)
        self._fig = fig
        if self.info is None:
            self.info = self._source is not None or bool(
                np.isfinite(self._hist.err[: self._hist.k]).any()
            )
        self._col = col = _colors(self.n)
        fs = 6.5
        self._fs = fs
        dyn = []

        def anim(a):
            a.set_animated(True)
            dyn.append(a)
            return a

        # -- samples of the paths, uniform in arc length (~0.5 m apart)
        self._path_pts = []
        for p in self.paths:
            k = int(np.clip(math.ceil(float(p.length) / 0.5), 200, 20000))
            tau = p.tau_of_s(np.linspace(0.0, float(p.length), k))
            self._path_pts.append(np.asarray(p.point(tau), dtype=np.float64))

        # -- plan and elevation views (pixel coordinates; the camera projects)
        self._views = {}
        for key, rect in (("plan", PLAN_RECT), ("elev", ELEV_RECT)):
            ax = fig.add_axes(rect)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_facecolor("#f4f8fb")
            v = {"ax": ax}
            v["grid"] = anim(LineCollection([], colors="#c9d3dc", linewidths=0.6, zorder=1))
            v["paths"] = anim(
                LineCollection([], colors=col, linewidths=1.0, linestyles="--", zorder=2)
            )
            v["trails"] = anim(LineCollection([], colors=col, linewidths=1.4, zorder=3))
            v["glyphs"] = anim(
                PolyCollection([], facecolors=col, edgecolors="k", linewidths=0.5, zorder=4)
            )
            v["dots"] = anim(ax.plot([], [], "o", color="k", ms=1.8, mew=0, zorder=5)[0])
            (v["fail"],) = ax.plot([], [], "x", color=FAIL_COLOR, ms=9, mew=2, zorder=6)
            anim(v["fail"])
            for a in (v["grid"], v["paths"], v["trails"], v["glyphs"]):
                ax.add_collection(a)
            # grid labels (depths) in the elevation view only: text is the costliest artist
            v["labels"] = [
                anim(ax.text(0, 0, "", fontsize=fs - 1, color="#6b7b8a", ha="left", va="bottom"))
                for _ in range(3 if key == "elev" else 0)
            ]
            self._views[key] = v
        pv, ev = self._views["plan"], self._views["elev"]
        pv["ax"].text(
            0.99, 0.985, "plan (N ↑, E →)", transform=pv["ax"].transAxes, fontsize=fs,
            ha="right", va="top", color="#44525e",
        )  # fmt: skip
        ev["ax"].text(
            0.99, 0.96, "elevation (depth ↓, E →)", transform=ev["ax"].transAxes, fontsize=fs,
            ha="right", va="top", color="#44525e",
        )  # fmt: skip
        (self._scale_bar,) = pv["ax"].plot([], [], "-", color="k", lw=2.0, solid_capstyle="butt")
        anim(self._scale_bar)
        # the scale label sits at a fixed place and is static (new background when the
        # grid step changes, which is rare): text is the costliest artist to redraw
        self._scale_txt = pv["ax"].text(4.0, 5.0, "", fontsize=fs, ha="left", va="bottom")
        self._step = None
        self._fail_txt = anim(
            pv["ax"].text(
                0.01, 0.985, "", transform=pv["ax"].transAxes, fontsize=fs, ha="left",
                va="top", color=FAIL_COLOR, fontweight="bold",
            )
        )  # fmt: skip
        # the title is static (background); only the clock is redrawn
        fig.text(0.13, 0.992, self.title, fontsize=fs + 1, ha="left", va="top", color="#333")
        self._time_txt = anim(fig.text(0.006, 0.992, "", fontsize=fs + 1.5, ha="left", va="top"))

        # -- overview: the whole paths from above
        ax = fig.add_axes(OVERVIEW_RECT[self.info])
        ax.set_xticks([])
        ax.set_yticks([])
        allp = []
        for i, pts in enumerate(self._path_pts):
            ax.plot(pts[:, 1], pts[:, 0], "-", color=col[i], lw=0.7, alpha=0.8)
            allp.append(pts)
        e = self._eta[:, :3]
        allp.append(e[np.isfinite(e).all(axis=1)])
        allp = np.concatenate(allp) if allp else np.zeros((1, 3))
        if allp.size == 0:
            allp = np.zeros((1, 3))
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        # equal scale: widen the shorter side to the panel's aspect ratio
        r = OVERVIEW_RECT[self.info]
        aspect = (r[3] * self.height) / (r[2] * self.width)  # height / width
        span = 1.12 * max(float(hi[1] - lo[1]), float(hi[0] - lo[0]) / aspect, 20.0)
        ce, cn = 0.5 * (lo[1] + hi[1]), 0.5 * (lo[0] + hi[0])
        ax.set_xlim(ce - 0.5 * span, ce + 0.5 * span)
        ax.set_ylim(cn - 0.5 * span * aspect, cn + 0.5 * span * aspect)
        ax.set_title("overview (top)", fontsize=fs, pad=2)
        self._ov = {
            "ax": ax,
            "dots": anim(ax.scatter([], [], s=10, c=[], zorder=5, linewidths=0.3)),
            "view": anim(ax.plot([], [], "-", color="k", lw=0.9)[0]),
        }
        self._ov["dots"].set_facecolors(col)
        self._ov["dots"].set_edgecolors("k")
        if not self.info:
            for i, name in enumerate(self.names[:12]):
                fig.text(0.63, 0.25 - 0.02 * i, name, color=col[i], fontsize=fs, va="top")

        # -- information strips: one band per vehicle, then the coordination error
        self._strip = None
        if self.info:
            ax = fig.add_axes(STRIPS_RECT)
            ax.set_ylim(0.0, self.n + 1.0)
            ax.set_yticks([])
            ax.tick_params(axis="x", labelsize=fs - 0.5, pad=1, length=2)
            ax.set_xlabel("t (s)", fontsize=fs, labelpad=0)
            for k in range(1, self.n + 1):
                ax.axhline(k, color="#b0b8c0", lw=0.5)
            for i in range(self.n):
                ax.axhline(self.n - i + 0.5, color="#e0e4e8", lw=0.5, zorder=0)
            sty = ["-", "--"] * self.n + ["-"]
            cols = [c for c in col for _ in (0, 1)] + ["k"]
            self._strip = {
                "ax": ax,
                "lines": anim(LineCollection([], colors=cols, linestyles=sty, linewidths=0.8)),
                "cursor": anim(ax.axvline(0.0, color="#888888", lw=0.6)),
                "static": [],
                "lim": 1.0,
            }
            ax.add_collection(self._strip["lines"])
            self._strip_title = ax.set_title("", fontsize=fs, pad=2)
            for i, name in enumerate(self.names):
                ax.text(
                    0.005, self.n - i + 0.97, name, color=col[i], fontsize=fs - 1, va="top",
                    ha="left", transform=ax.get_yaxis_transform(),
                )  # fmt: skip
            ax.text(
                0.005, 0.97, "coord. max|γi−γj| (m)", fontsize=fs - 1, va="top", ha="left",
                transform=ax.get_yaxis_transform(),
            )  # fmt: skip
        self._dyn = dyn
        self._layout_panels()

    def _on_resize(self, event) -> None:  # pragma: no cover - needs a GUI backend
        self._bg = None

    def _layout_panels(self) -> None:
        """Plan / elevation data coordinates = display pixels; tell the camera the sizes."""
        for key in ("plan", "elev"):
            ax = self._views[key]["ax"]
            bb = ax.get_window_extent()
            ax.set_xlim(0.0, bb.width)
            ax.set_ylim(0.0, bb.height)
        pb = self._views["plan"]["ax"].get_window_extent()
        eb = self._views["elev"]["ax"].get_window_extent()
        self.camera.set_panels((pb.width, pb.height), eb.height)

    def _static_update(self) -> None:
        """Refresh what lives in the cached background, then capture it."""
        fig = self._fig
        self._layout_panels()
        st = self._strip
        if st is not None:
            ax = st["ax"]
            horizon = self._horizon()
            ax.set_xlim(0.0, horizon)
            ax.set_xticks(np.arange(0.0, horizon + 1e-9, nice_step(horizon, 4)))
            self._strip_title.set_text(f"error y₁ —, z₁ - -  (symlog, ±{st['lim']:g} m)")
            for a in st["static"]:
                a.remove()
            st["static"] = []
            for t, i, cause, _ in self.failures:
                y0 = self.n - i
                st["static"].append(ax.plot([t, t], [y0, y0 + 1], color=FAIL_COLOR, lw=1.5)[0])
                st["static"].append(
                    ax.text(
                        t, y0 + 0.5, f" {cause}", color=FAIL_COLOR, fontsize=self._fs - 1,
                        va="center", ha="right" if t > 0.6 * horizon else "left",
                    )
                )  # fmt: skip
        fig.canvas.draw()
        self._bg = fig.canvas.copy_from_bbox(fig.bbox)

    def _horizon(self) -> float:
        h = self._duration or 60.0
        while h < self._time:
            h *= 2.0
        return h

    # ------------------------------------------------------------------ per frame
    def _visible_pts(self) -> np.ndarray:
        e = self._eta[:, :3]
        return e[np.isfinite(e).all(axis=1)]

    def _update(self) -> None:
        cam = self.camera
        h = self._hist
        k = h.k
        t_now = self._time
        cam.update(self._visible_pts(), t_now)
        step = nice_step(cam.mpp * cam.plan_px[0], 5)
        if step != self._step:
            self._step = step
            self._scale_txt.set_text(f"{step:g} m")
            self._bg = None
        # strips: grow the error range if needed (static labels change → new background)
        st = self._strip
        if st is not None and k:
            m = np.nanmax(np.abs(h.err[:k]), initial=0.0)
            m = max(m, np.nanmax(h.coord[:k], initial=0.0))
            if m > st["lim"]:
                st["lim"] = 10.0 ** math.ceil(math.log10(m))
                self._bg = None
        horizon = self._horizon()
        if horizon != self._last_h:
            self._bg = None
            self._last_h = horizon
        if self._bg is None:
            self._static_update()
        w, hh = cam.plan_px
        b = cam.bounds()
        self._update_grid(b, w, hh)
        # the paths near the vehicles (NaN outside breaks the lines): the plan view shows
        # the stretch under its window at any depth, the elevation view only the stretch
        # inside the camera's box (not far-away parts that project onto the same east)
        n_lo, n_hi = b["north"]
        e_lo, e_hi = b["east"]
        d_lo, d_hi = b["depth"]
        pad = 0.1 * (e_hi - e_lo)
        plan_seg, elev_seg = [], []
        for pts in self._path_pts:
            sel_p = (pts[:, 1] >= e_lo - pad) & (pts[:, 1] <= e_hi + pad)
            sel_p &= (pts[:, 0] >= n_lo - pad) & (pts[:, 0] <= n_hi + pad)
            sel_e = sel_p & (pts[:, 2] >= d_lo - pad) & (pts[:, 2] <= d_hi + pad)
            plan_seg.append(self._masked(pts, sel_p, cam.plan_xy(pts[:, 0], pts[:, 1])))
            elev_seg.append(self._masked(pts, sel_e, cam.elev_xy(pts[:, 1], pts[:, 2])))
        pv, ev = self._views["plan"], self._views["elev"]
        pv["paths"].set_segments(plan_seg)
        ev["paths"].set_segments(elev_seg)
        # trails of the last trail_seconds
        i0 = int(np.searchsorted(h.t[:k], t_now - self.trail_seconds, side="left"))
        tr = h.pos[i0:k]
        pu, pvv = cam.plan_xy(tr[:, :, 0], tr[:, :, 1])
        eu, evv = cam.elev_xy(tr[:, :, 1], tr[:, :, 2])
        pv["trails"].set_segments([np.column_stack((pu[:, i], pvv[:, i])) for i in range(self.n)])
        ev["trails"].set_segments([np.column_stack((eu[:, i], evv[:, i])) for i in range(self.n)])
        # vehicle glyphs (metres → pixels)
        pg, eg = self._glyphs()
        pv["glyphs"].set_verts(pg)
        ev["glyphs"].set_verts(eg)
        e = self._eta[:, :3]
        ok = np.isfinite(e).all(axis=1)
        u, v = cam.plan_xy(e[ok, 0], e[ok, 1])
        pv["dots"].set_data(u, v)
        u, v = cam.elev_xy(e[ok, 1], e[ok, 2])
        ev["dots"].set_data(u, v)
        # failures
        if self.failures:
            fp = np.array([f[3] for f in self.failures])
            pv["fail"].set_data(*cam.plan_xy(fp[:, 0], fp[:, 1]))
            ev["fail"].set_data(*cam.elev_xy(fp[:, 1], fp[:, 2]))
            self._fail_txt.set_text(
                "\n".join(
                    f"FAILED {self.names[i]}: {c} at t = {t:.1f} s"
                    for t, i, c, _ in self.failures[:3]
                )
            )
        else:
            pv["fail"].set_data([], [])
            ev["fail"].set_data([], [])
            self._fail_txt.set_text("")
        # overview
        ov = self._ov
        ov["dots"].set_offsets(np.column_stack((e[:, 1], e[:, 0]))[ok])
        ov["view"].set_data(
            [e_lo, e_hi, e_hi, e_lo, e_lo], [n_lo, n_lo, n_hi, n_hi, n_lo]
        )  # fmt: skip
        # strips
        if st is not None:
            self._update_strips(st, k)
        self._time_txt.set_text(f"t = {t_now:.1f} s")

    @staticmethod
    def _masked(pts, sel, uv) -> np.ndarray:
        """Projected path points of the visible runs ``sel`` (plus one point beyond each end,
        so lines reach the panel edge); NaN elsewhere (breaks the line)."""
        idx = np.flatnonzero(sel)
        if idx.size == 0:
            return np.zeros((0, 2))
        lo, hi = max(idx[0] - 1, 0), min(idx[-1] + 2, pts.shape[0])
        s = sel[lo:hi]
        keep = s.copy()
        keep[:-1] |= s[1:]
        keep[1:] |= s[:-1]
        u, v = uv
        out = np.column_stack((u[lo:hi], v[lo:hi]))
        out[~keep] = np.nan
        return out

    def _update_grid(self, b, w, h) -> None:
        cam = self.camera
        step = self._step
        n_lo, n_hi = b["north"]
        e_lo, e_hi = b["east"]
        d_lo, d_hi = b["depth"]
        es = np.arange(math.ceil(e_lo / step), math.floor(e_hi / step) + 1) * step
        ns = np.arange(math.ceil(n_lo / step), math.floor(n_hi / step) + 1) * step
        ds = np.arange(math.ceil(d_lo / step), math.floor(d_hi / step) + 1) * step
        eh = cam.elev_px
        seg_p = [((u, 0.0), (u, h)) for u in cam.plan_xy(0.0, es)[0]]
        seg_p += [((0.0, v), (w, v)) for v in cam.plan_xy(ns, 0.0)[1]]
        seg_e = [((u, 0.0), (u, eh)) for u in cam.elev_xy(es, 0.0)[0]]
        seg_e += [((0.0, v), (w, v)) for v in cam.elev_xy(0.0, ds)[1]]
        self._views["plan"]["grid"].set_segments(seg_p)
        self._views["elev"]["grid"].set_segments(seg_e)
        # grid labels: north values in the plan view, depths in the elevation view
        vs = cam.elev_xy(0.0, ds)[1]
        for j, lab in enumerate(self._views["elev"]["labels"]):
            if j < len(ds):
                lab.set_position((2.0, vs[j] + 1.0))
                lab.set_text(f"z {round(float(ds[j]), 6):g} m")
            else:
                lab.set_text("")
        # scale bar: one grid step, bottom left of the plan view
        px = step / cam.mpp
        x0, y0 = 40.0, 8.0
        self._scale_bar.set_data([x0, x0 + px], [y0, y0])

    def _glyphs(self) -> tuple[list, list]:
        """Vehicle outlines (plan and elevation, pixels): a hull ``vehicle_length`` long and
        a quarter as wide, pointing along the body x axis given by θ and ψ."""
        cam = self.camera
        L = self.vehicle_length
        W = 0.25 * L
        a = np.array([0.5, 0.25, -0.5, -0.5, 0.25]) * L  # along the hull
        s = np.array([0.0, 0.5, 0.5, -0.5, -0.5]) * W  # across
        plan, elev = [], []
        for x, y, z, th, psi in self._eta:
            if not np.isfinite([x, y, z, th, psi]).all():
                continue
            f = np.array(
                [math.cos(th) * math.cos(psi), math.cos(th) * math.sin(psi), -math.sin(th)]
            )
            side = np.array([-math.sin(psi), math.cos(psi)])  # starboard, (north, east)
            pn = x + a * f[0] + s * side[0]
            pe = y + a * f[1] + s * side[1]
            plan.append(np.column_stack(cam.plan_xy(pn, pe)))
            fe, fd = f[1], f[2]
            norm = math.hypot(fe, fd)
            ue, ud = (fe / norm, fd / norm) if norm > 1e-9 else (0.0, 1.0)
            qe = y + a * fe + s * (-ud)
            qd = z + a * fd + s * ue
            elev.append(np.column_stack(cam.elev_xy(qe, qd)))
        return plan, elev

    def _update_strips(self, st, k) -> None:
        h = self._hist
        if k == 0:
            st["lines"].set_segments([])
            return
        stride = max(1, -(-k // 300))  # at most 300 points per line (~1 per pixel)
        t = h.t[:k:stride]
        err = h.err[:k:stride]
        lim = st["lim"]
        segs = []
        for i in range(self.n):
            yc = self.n - i + 0.5
            for j in (0, 1):
                segs.append(np.column_stack((t, yc + 0.45 * _symlog(err[:, i, j], lim))))
        c = h.coord[:k:stride]
        segs.append(np.column_stack((t, 0.05 + 0.9 * _symlog(np.abs(c), lim))))
        st["lines"].set_segments(segs)
        st["cursor"].set_xdata([self._time, self._time])

    # ------------------------------------------------------------------ output
    def _draw(self) -> None:
        if self._fig is None:
            self._build()
        self._update()
        canvas = self._fig.canvas
        canvas.restore_region(self._bg)
        for a in self._dyn:
            self._fig.draw_artist(a)

    def render(self) -> np.ndarray | None:
        """Draw the current state; returns (H, W, 3) uint8 in ``rgb_array`` mode."""
        self._draw()
        canvas = self._fig.canvas
        if self.mode == "rgb_array":
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()
        canvas.blit(self._fig.bbox)
        if _interactive_backend():
            canvas.flush_events()
            canvas.start_event_loop(1e-3)
        return None

    def view_bounds(self) -> dict[str, tuple[float, float]]:
        """World extent of the last frame, ``{"north": (lo, hi), "east": ..., "depth":
        ...}`` (m); see :meth:`FollowCamera.bounds`."""
        return self.camera.bounds()

    def close(self) -> None:
        """Release the figure (safe to call twice)."""
        if self._fig is not None and self.mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None
        self._bg = None


def _pad5(eta: np.ndarray) -> np.ndarray:
    out = np.zeros((eta.shape[0], 5))
    out[:, : eta.shape[1]] = eta
    return out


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
    given at ``fps`` (default: real time).  Returns the frames (all in memory: for long
    videos use ``uuv-marl render``, which streams them to the file).
    """
    if seconds is not None:
        seconds = _arg_num(seconds, "seconds", "the simulated time to record (None: the whole "
                           "episode)", gt=0.0)  # fmt: skip
    if fps is not None:
        from uuv_marl.envs.video_writer import MAX_FPS

        fps = _arg_num(fps, "fps", "the frame rate (None: real time)", gt=0.0, le=MAX_FPS)
    if (
        isinstance(frame_every, bool)
        or not isinstance(frame_every, (int, np.integer))
        or (frame_every < 1)
    ):
        raise ValueError(f"frame_every: must be an integer >= 1, got {frame_every!r}")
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
    ``.gif`` is written with Pillow (looping); ``.mp4`` needs the ``video`` extra
    (``imageio`` and ``imageio-ffmpeg``; ImportError otherwise).
    """
    from uuv_marl.envs.video_writer import VideoWriter

    if hasattr(env_or_frames, "render"):
        frames = record_episode(env_or_frames, **record_kwargs)
    else:
        frames = list(env_or_frames)
    if not frames:
        raise ValueError("save_episode_gif: no frames")
    with VideoWriter(path, fps=fps, fallback=False) as w:
        for f in frames:
            w.append(f)
    return w.path
