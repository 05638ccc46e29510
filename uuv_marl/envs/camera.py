"""Follow camera for the viewer: which part of the world a frame shows (pure numpy).

The viewer draws two panels that share one scale (metres per pixel) and one centre:

- the *plan* (top) view: east to the right, north up, ``plan_px = (W, H)`` pixels;
- the *elevation* view below it: east to the right, depth down, ``elev_px`` pixels high.

So one metre is the same number of pixels along x (north), y (east) and z (depth): equal
scale on all three axes.  :class:`FollowCamera` frames the vehicles' bounding box with a
margin and a minimum size, and moves smoothly: the centre follows the box centre by
exponential smoothing (time constant ``tau_centre``, in simulated seconds), the scale grows
quickly (``tau_grow``) and shrinks slowly (``tau_shrink``), and a final clamp widens the
view just enough that every vehicle stays inside it.  Time steps are simulated seconds, so
the motion does not depend on how often frames are drawn.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FollowCamera", "nice_step"]


def nice_step(span: float, n: float = 4.0) -> float:
    """The 1-2-5 × 10^k step nearest (in ratio) to ``span / n``: about ``n`` intervals."""
    raw = max(float(span), 1e-9) / max(float(n), 1.0)
    k = math.floor(math.log10(raw))
    cands = [m * 10.0**e for e in (k, k + 1) for m in (1.0, 2.0, 5.0)]
    return min(cands, key=lambda c: abs(math.log(c / raw)))


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    v = float(value)
    ok = v >= 0.0 if allow_zero else v > 0.0
    if not (math.isfinite(v) and ok):
        rng = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name}: must be finite and {rng}, got {value!r}")
    return v


class FollowCamera:
    """Centre ``(north, east, depth)`` in metres and scale ``mpp`` (metres per pixel).

    ``margin`` (m) is kept around the vehicles in the plan view (``depth_margin`` in the
    elevation view); ``min_view`` (m) is the smallest extent of the plan view's shorter
    side; ``pad_px`` pixels at the panel edges are kept free by the containment clamp.
    """

    def __init__(
        self,
        plan_px: tuple[float, float] = (380.0, 310.0),
        elev_px: float = 100.0,
        margin: float = 10.0,
        depth_margin: float = 3.0,
        min_view: float = 40.0,
        tau_centre: float = 1.0,
        tau_grow: float = 0.3,
        tau_shrink: float = 3.0,
        pad_px: float = 6.0,
    ):
        self.margin = _positive("margin", margin, allow_zero=True)
        self.depth_margin = _positive("depth_margin", depth_margin, allow_zero=True)
        self.min_view = _positive("min_view", min_view)
        self.tau_centre = _positive("tau_centre", tau_centre, allow_zero=True)
        self.tau_grow = _positive("tau_grow", tau_grow, allow_zero=True)
        self.tau_shrink = _positive("tau_shrink", tau_shrink, allow_zero=True)
        self.pad_px = _positive("pad_px", pad_px, allow_zero=True)
        self.set_panels(plan_px, elev_px)
        self.centre = np.zeros(3)
        self.mpp = self.min_view / min(self.plan_px)
        self._t: float | None = None

    def set_panels(self, plan_px: tuple[float, float], elev_px: float) -> None:
        """Panel sizes in pixels (the viewer calls this when the figure is laid out)."""
        w, h = (float(x) for x in plan_px)
        e = float(elev_px)
        for name, v in (("plan width", w), ("plan height", h), ("elevation height", e)):
            if not v > 4 * self.pad_px + 1:
                raise ValueError(f"camera {name}: too small ({v:g} px)")
        self.plan_px = (w, h)
        self.elev_px = e

    # ------------------------------------------------------------------ geometry
    def half_px(self) -> np.ndarray:
        """Half sizes of the panels in pixels along (north, east, depth)."""
        w, h = self.plan_px
        return np.array([h / 2.0, w / 2.0, self.elev_px / 2.0])

    def target(self, pts: np.ndarray) -> tuple[np.ndarray, float]:
        """Centre and scale that frame the finite rows of ``pts`` (M, 3) (north, east,
        depth) with the margins and the minimum size; ``None`` if there are none."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        p = p[np.isfinite(p).all(axis=1)]
        if p.shape[0] == 0:
            return None
        lo, hi = p.min(axis=0), p.max(axis=0)
        centre = 0.5 * (lo + hi)
        half_m = 0.5 * (hi - lo) + np.array([self.margin, self.margin, self.depth_margin])
        mpp = max(float((half_m / self.half_px()).max()), self.min_view / min(self.plan_px))
        return centre, mpp

    def update(self, pts: np.ndarray, t: float) -> None:
        """Move towards the target for ``pts`` over the simulated time since the last
        update (snaps on the first call, after :meth:`reset` or if time went back)."""
        tgt = self.target(pts)
        t = float(t)
        if tgt is None:
            self._t = t
            return
        centre, mpp = tgt
        dt = None if self._t is None else t - self._t
        if dt is None or dt < 0.0:
            self.centre, self.mpp = centre.copy(), mpp
        else:
            self.centre = self.centre + _gain(dt, self.tau_centre) * (centre - self.centre)
            tau = self.tau_grow if mpp > self.mpp else self.tau_shrink
            self.mpp = self.mpp + _gain(dt, tau) * (mpp - self.mpp)
        self._t = t
        self._contain(pts)

    def _contain(self, pts: np.ndarray) -> None:
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        p = p[np.isfinite(p).all(axis=1)]
        if p.shape[0]:
            need = np.abs(p - self.centre).max(axis=0) / (self.half_px() - self.pad_px)
            self.mpp = max(self.mpp, float(need.max()))

    def reset(self) -> None:
        """Forget the motion: the next :meth:`update` snaps to its target."""
        self._t = None

    def bounds(self) -> dict[str, tuple[float, float]]:
        """World extent shown: ``{"north": (lo, hi), "east": ..., "depth": ...}`` in m."""
        half = self.half_px() * self.mpp
        lo, hi = self.centre - half, self.centre + half
        return {k: (float(lo[i]), float(hi[i])) for i, k in enumerate(("north", "east", "depth"))}

    def contains(self, pts: np.ndarray) -> np.ndarray:
        """(M,) bool: which rows of ``pts`` (north, east, depth) are inside the view."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        half = self.half_px() * self.mpp
        return (np.abs(p - self.centre) <= half).all(axis=1)

    # ------------------------------------------------------------------ projection
    def plan_xy(self, north, east) -> tuple[np.ndarray, np.ndarray]:
        """World (north, east) → plan-panel pixels (u right = east, v up = north)."""
        w, h = self.plan_px
        u = (np.asarray(east) - self.centre[1]) / self.mpp + 0.5 * w
        v = (np.asarray(north) - self.centre[0]) / self.mpp + 0.5 * h
        return u, v

    def elev_xy(self, east, depth) -> tuple[np.ndarray, np.ndarray]:
        """World (east, depth) → elevation-panel pixels (u right = east, v up = −depth)."""
        w, _ = self.plan_px
        u = (np.asarray(east) - self.centre[1]) / self.mpp + 0.5 * w
        v = 0.5 * self.elev_px - (np.asarray(depth) - self.centre[2]) / self.mpp
        return u, v


def _gain(dt: float, tau: float) -> float:
    """Exponential-smoothing gain 1 − exp(−dt/τ) (1 for τ = 0)."""
    if tau <= 0.0:
        return 1.0
    return 1.0 - math.exp(-dt / tau)
