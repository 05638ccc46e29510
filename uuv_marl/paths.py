"""Parametric 3D paths p(τ) and their Serret-Frenet-like path frame (docs/model.md, Path frame).

Every path is stored as piecewise segments so that one numba kernel evaluates all kinds:

* kind 0 — polynomial of degree ≤ 4 per coordinate in the local variable t = τ − τ_k
  (paper polynomials, straight lines, cubic splines, lawnmower legs);
* kind 1 — helical arc (center, radius R, angular rate ω, phase φ0, depth rate):
  p = (c_x + R cos(φ0 + ω t), c_y + R sin(φ0 + ω t), c_z + ż t)  (helix, lawnmower turns).

τ is *not* arc length in general; ds/dτ = |p′(τ)|.  The path frame is
R_F = R_z(ψ_F) R_y(θ_F) with ψ_F = atan2(y′, x′), θ_F = −atan2(z′, h), h = √(x′² + y′²).
Beyond [0, τ_max] the first/last segment is extrapolated smoothly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numba import njit
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly, make_smoothing_spline

from uuv_marl.errors import PathSpecError  # noqa: F401  (re-exported: its old home)

KIND_POLY = 0
KIND_ARC = 1
MAX_DEG = 5  # number of polynomial coefficients (degree ≤ 4)


# --------------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def find_segment(breaks, nseg, tau):
    """Index k of the segment containing τ (clamped to [0, nseg−1]) by bisection."""
    lo = 0
    hi = nseg - 1
    if tau <= breaks[1] or nseg == 1:
        return 0
    if tau >= breaks[nseg - 1]:
        return nseg - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if breaks[mid] <= tau:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def path_eval(breaks, kinds, coef, nseg, tau):
    """p, p′, p″ at τ for one packed path; returns 9 scalars (x, y, z, x′, …, z″)."""
    k = find_segment(breaks, nseg, tau)
    t = tau - breaks[k]
    c = coef[k]
    if kinds[k] == KIND_POLY:
        t2 = t * t
        t3 = t2 * t
        t4 = t3 * t
        px = c[0, 0] + c[0, 1] * t + c[0, 2] * t2 + c[0, 3] * t3 + c[0, 4] * t4
        py = c[1, 0] + c[1, 1] * t + c[1, 2] * t2 + c[1, 3] * t3 + c[1, 4] * t4
        pz = c[2, 0] + c[2, 1] * t + c[2, 2] * t2 + c[2, 3] * t3 + c[2, 4] * t4
        dx = c[0, 1] + 2.0 * c[0, 2] * t + 3.0 * c[0, 3] * t2 + 4.0 * c[0, 4] * t3
        dy = c[1, 1] + 2.0 * c[1, 2] * t + 3.0 * c[1, 3] * t2 + 4.0 * c[1, 4] * t3
        dz = c[2, 1] + 2.0 * c[2, 2] * t + 3.0 * c[2, 3] * t2 + 4.0 * c[2, 4] * t3
        ddx = 2.0 * c[0, 2] + 6.0 * c[0, 3] * t + 12.0 * c[0, 4] * t2
        ddy = 2.0 * c[1, 2] + 6.0 * c[1, 3] * t + 12.0 * c[1, 4] * t2
        ddz = 2.0 * c[2, 2] + 6.0 * c[2, 3] * t + 12.0 * c[2, 4] * t2
    else:
        R = c[0, 3]
        om = c[0, 4]
        ph = c[1, 0] + om * t
        cph = np.cos(ph)
        sph = np.sin(ph)
        px = c[0, 0] + R * cph
        py = c[0, 1] + R * sph
        pz = c[0, 2] + c[1, 1] * t
        dx = -R * om * sph
        dy = R * om * cph
        dz = c[1, 1]
        ddx = -R * om * om * cph
        ddy = -R * om * om * sph
        ddz = 0.0
    return px, py, pz, dx, dy, dz, ddx, ddy, ddz


@njit(cache=True, inline="always")
def path_geometry(dx, dy, dz, ddx, ddy, ddz):
    """Path angles and curvatures w.r.t. arc length (docs/model.md, Path frame).

    Returns (ψ_F, θ_F, c1, c2, |p′|) with
    c1 = dψ_F/ds = (x′y″ − y′x″)/(h²|p′|) and
    c2 = dθ_F/ds = −(h² z″ − z′(x′x″ + y′y″))/(h |p′|³).
    """
    h = math.sqrt(dx * dx + dy * dy)
    psi_f = math.atan2(dy, dx)
    theta_f = -math.atan2(dz, h)
    c1, c2, sp = path_curvature(dx, dy, dz, ddx, ddy, ddz)
    return psi_f, theta_f, c1, c2, sp


@njit(cache=True, inline="always")
def path_curvature(dx, dy, dz, ddx, ddy, ddz):
    """(c1, c2, |p′|) of :func:`path_geometry` without the path angles (no atan2)."""
    h2 = dx * dx + dy * dy
    h = math.sqrt(h2)
    sp = math.sqrt(h2 + dz * dz)
    hh = max(h2, 1e-300)
    c1 = (dx * ddy - dy * ddx) / (hh * sp)
    c2 = -(h2 * ddz - dz * (dx * ddx + dy * ddy)) / (max(h, 1e-150) * sp * sp * sp)
    return c1, c2, sp


@njit(cache=True)
def closest_tau(breaks, kinds, coef, nseg, tau_lo, tau_hi, qx, qy, qz, tau0, window, nsamp):
    """Local closest-point search on one path around τ0 (docs/controller.md "true errors").

    Coarse sampling of [τ0 − window, τ0 + window] ∩ [τ_lo, τ_hi] followed by a few
    safeguarded Newton steps on f(τ) = (p(τ) − q)·p′(τ).
    """
    a = max(tau_lo, tau0 - window)
    b = min(tau_hi, tau0 + window)
    if b < a:
        a = b
    best = a
    bestd = np.inf
    for j in range(nsamp):
        tj = a + (b - a) * j / (nsamp - 1) if nsamp > 1 else a
        r = path_eval(breaks, kinds, coef, nseg, tj)
        d = (r[0] - qx) ** 2 + (r[1] - qy) ** 2 + (r[2] - qz) ** 2
        if d < bestd:
            bestd = d
            best = tj
    step = (b - a) / max(nsamp - 1, 1)
    t = best
    for _ in range(20):
        r = path_eval(breaks, kinds, coef, nseg, t)
        ex = r[0] - qx
        ey = r[1] - qy
        ez = r[2] - qz
        f = ex * r[3] + ey * r[4] + ez * r[5]
        fp = r[3] ** 2 + r[4] ** 2 + r[5] ** 2 + ex * r[6] + ey * r[7] + ez * r[8]
        if fp <= 0.0:
            break
        dt = -f / fp
        if dt > step:
            dt = step
        elif dt < -step:
            dt = -step
        tn = min(max(t + dt, tau_lo), tau_hi)
        if abs(tn - t) < 1e-13 * (1.0 + abs(t)):
            t = tn
            break
        t = tn
    return t


@njit(cache=True)
def _eval_many(breaks, kinds, coef, nseg, taus, out):
    for j in range(taus.shape[0]):
        r = path_eval(breaks, kinds, coef, nseg, taus[j])
        for m in range(9):
            out[j, m] = r[m]


@njit(cache=True)
def _geometry_many(breaks, kinds, coef, nseg, taus, out):
    for j in range(taus.shape[0]):
        r = path_eval(breaks, kinds, coef, nseg, taus[j])
        g = path_geometry(r[3], r[4], r[5], r[6], r[7], r[8])
        for m in range(5):
            out[j, m] = g[m]


@njit(cache=True)
def _closest_many(breaks, kinds, coef, nseg, lo, hi, q, tau0, window, nsamp, out):
    for j in range(q.shape[0]):
        out[j] = closest_tau(
            breaks, kinds, coef, nseg, lo, hi, q[j, 0], q[j, 1], q[j, 2], tau0[j], window[j], nsamp
        )


# --------------------------------------------------------------------------- classes
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


class Path:
    """A packed piecewise path.  Subclasses only build segments.

    Attributes ``breaks`` (S+1,), ``kinds`` (S,), ``coef`` (S, 3, 5) are what the numba
    kernels read; ``tau_max`` is the end of the path parameter range [0, τ_max].
    """

    kind = "path"

    def __init__(self, breaks, kinds, coef, spec: Mapping | None = None, n_cells: int = 4000):
        self.breaks = np.ascontiguousarray(breaks, dtype=np.float64)
        self.kinds = np.ascontiguousarray(kinds, dtype=np.int64)
        self.coef = np.ascontiguousarray(coef, dtype=np.float64)
        self.nseg = int(self.kinds.shape[0])
        self.tau_max = float(self.breaks[-1])
        self.spec = dict(spec or {})
        assert self.breaks.shape == (self.nseg + 1,) and self.coef.shape == (self.nseg, 3, 5)
        # Arc-length table: 8-point Gauss-Legendre on cells aligned with the segments.
        per = max(4, n_cells // self.nseg)
        grid = np.unique(
            np.concatenate(
                [np.linspace(self.breaks[k], self.breaks[k + 1], per + 1) for k in range(self.nseg)]
            )
        )
        a, b = grid[:-1], grid[1:]
        x = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * _GL_X[None, :]
        speed = self.ds_dtau(x)
        cell = 0.5 * (b - a) * (speed * _GL_W[None, :]).sum(axis=1)
        self._tau_grid = grid
        self._s_grid = np.concatenate([[0.0], np.cumsum(cell)])
        self.length = float(self._s_grid[-1])
        self._tau_of_s = CubicHermiteSpline(
            self._s_grid, self._tau_grid, 1.0 / self.ds_dtau(self._tau_grid), extrapolate=True
        )

    # -- evaluation -------------------------------------------------------------------
    def _eval(self, tau) -> tuple[np.ndarray, tuple]:
        tau = np.asarray(tau, dtype=np.float64)
        flat = np.ascontiguousarray(tau.reshape(-1))
        out = np.empty((flat.shape[0], 9))
        _eval_many(self.breaks, self.kinds, self.coef, self.nseg, flat, out)
        return out, tau.shape

    def eval(self, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p(τ), p′(τ), p″(τ), each shaped ``tau.shape + (3,)``."""
        out, shape = self._eval(tau)
        return (
            out[:, 0:3].reshape(shape + (3,)),
            out[:, 3:6].reshape(shape + (3,)),
            out[:, 6:9].reshape(shape + (3,)),
        )

    def point(self, tau) -> np.ndarray:
        return self.eval(tau)[0]

    def _geometry(self, tau):
        tau = np.asarray(tau, dtype=np.float64)
        flat = np.ascontiguousarray(tau.reshape(-1))
        out = np.empty((flat.shape[0], 5))
        _geometry_many(self.breaks, self.kinds, self.coef, self.nseg, flat, out)
        return [out[:, j].reshape(tau.shape) for j in range(5)]

    def ds_dtau(self, tau) -> np.ndarray:
        """Arc-length rate |p′(τ)|."""
        return self._geometry(tau)[4]

    def angles(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """Path angles (ψ_F, θ_F)."""
        g = self._geometry(tau)
        return g[0], g[1]

    def curvature(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """Curvatures (c1, c2) = (dψ_F/ds, dθ_F/ds)."""
        g = self._geometry(tau)
        return g[2], g[3]

    def frame(self, tau) -> np.ndarray:
        """R_F = R_z(ψ_F) R_y(θ_F), shaped ``tau.shape + (3, 3)``; columns t̂, n̂, b̂."""
        psi, th = self.angles(tau)
        cp, sp, ct, st = np.cos(psi), np.sin(psi), np.cos(th), np.sin(th)
        R = np.empty(psi.shape + (3, 3))
        R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cp * ct, -sp, cp * st
        R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = sp * ct, cp, sp * st
        R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -st, 0.0, ct
        return R

    def arc_length(self, tau) -> np.ndarray:
        """s(τ) = ∫_0^τ |p′| dτ (exact to quadrature accuracy inside [0, τ_max])."""
        tau = np.asarray(tau, dtype=np.float64)
        t = np.clip(tau, 0.0, self.tau_max)
        i = np.clip(
            np.searchsorted(self._tau_grid, t, side="right") - 1, 0, len(self._tau_grid) - 2
        )
        a = self._tau_grid[i]
        x = a[..., None] + 0.5 * (t - a)[..., None] * (_GL_X + 1.0)
        part = 0.5 * (t - a) * (self.ds_dtau(x) * _GL_W).sum(axis=-1)
        s = self._s_grid[i] + part
        # linear extrapolation outside the range with the end speeds
        s = np.where(tau < 0.0, tau * self.ds_dtau(0.0), s)
        s = np.where(
            tau > self.tau_max, self.length + (tau - self.tau_max) * self.ds_dtau(self.tau_max), s
        )
        return s

    def tau_of_s(self, s) -> np.ndarray:
        """Inverse of :meth:`arc_length` (Hermite interpolation plus one Newton step)."""
        s = np.asarray(s, dtype=np.float64)
        tau = self._tau_of_s(np.clip(s, 0.0, self.length))
        tau = tau - (self.arc_length(tau) - np.clip(s, 0.0, self.length)) / self.ds_dtau(tau)
        tau = np.where(s < 0.0, s / self.ds_dtau(0.0), tau)
        tau = np.where(
            s > self.length, self.tau_max + (s - self.length) / self.ds_dtau(self.tau_max), tau
        )
        return tau

    def closest_point(self, p, tau_guess, window=None, nsamp: int = 41) -> np.ndarray:
        """τ* of the closest point to ``p`` (…, 3) near ``tau_guess`` (…) on this path.

        ``window`` is the half width in τ; by default it covers ±40 m of arc length.
        """
        p = np.asarray(p, dtype=np.float64)
        tg = np.broadcast_to(np.asarray(tau_guess, dtype=np.float64), p.shape[:-1])
        if window is None:
            window = 40.0 / np.maximum(self.ds_dtau(tg), 1e-9)
        win = np.broadcast_to(np.asarray(window, dtype=np.float64), tg.shape)
        q = np.ascontiguousarray(p.reshape(-1, 3))
        out = np.empty(q.shape[0])
        _closest_many(
            self.breaks, self.kinds, self.coef, self.nseg, 0.0, self.tau_max, q,
            np.ascontiguousarray(tg.reshape(-1)), np.ascontiguousarray(win.reshape(-1)),
            nsamp, out,
        )  # fmt: skip
        return out.reshape(tg.shape)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(segments={self.nseg}, tau_max={self.tau_max:g}, length={self.length:.1f} m)"


def _vec3(spec, key, field):
    try:
        v = np.asarray(spec[key], dtype=np.float64)
    except KeyError:
        raise PathSpecError(f"{field}.{key}", "missing required key") from None
    except (TypeError, ValueError):
        raise PathSpecError(f"{field}.{key}", "must be a list of 3 numbers") from None
    if v.shape != (3,):
        raise PathSpecError(f"{field}.{key}", f"must have 3 entries, got shape {v.shape}")
    return v


def _pos(spec, key, field, default=None, allow_zero=False):
    if key not in spec:
        if default is None:
            raise PathSpecError(f"{field}.{key}", "missing required key")
        return float(default)
    val = spec[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise PathSpecError(f"{field}.{key}", f"must be a number, got {type(val).__name__}")
    if not (val > 0 or (allow_zero and val == 0)) or not math.isfinite(val):
        raise PathSpecError(
            f"{field}.{key}", f"must be {'>= 0' if allow_zero else '> 0'}, got {val}"
        )
    return float(val)


class PolynomialPath(Path):
    """Paper family: p(τ) = Σ_k c_k τ^k + offset, degree ≤ 4, τ ∈ [0, τ_max] (paper §5)."""

    kind = "polynomial"

    def __init__(self, coeffs: Sequence[Sequence[float]], tau_max: float, offset=(0.0, 0.0, 0.0)):
        c = np.zeros((1, 3, 5))
        if len(coeffs) != 3:
            raise PathSpecError("path.coeffs", "must have 3 rows (x, y, z)")
        for d in range(3):
            row = np.asarray(coeffs[d], dtype=np.float64)
            if row.ndim != 1 or not 1 <= row.shape[0] <= MAX_DEG:
                raise PathSpecError("path.coeffs", f"row {d} must have 1..{MAX_DEG} coefficients")
            c[0, d, : row.shape[0]] = row
        c[0, :, 0] += np.asarray(offset, dtype=np.float64)
        spec = {"kind": self.kind, "coeffs": [list(map(float, r)) for r in coeffs],
                "tau_max": float(tau_max), "offset": [float(x) for x in offset]}  # fmt: skip
        super().__init__([0.0, float(tau_max)], [KIND_POLY], c, spec)


class LinePath(Path):
    """Straight line p(τ) = start + τ d̂, τ ∈ [0, length] (τ is arc length)."""

    kind = "line"

    def __init__(self, start, direction, length: float):
        d = np.asarray(direction, dtype=np.float64)
        n = np.linalg.norm(d)
        if not n > 0:
            raise PathSpecError("path.direction", "must be a nonzero vector")
        d = d / n
        c = np.zeros((1, 3, 5))
        c[0, :, 0] = start
        c[0, :, 1] = d
        spec = {"kind": self.kind, "start": [float(x) for x in start],
                "direction": [float(x) for x in direction], "length": float(length)}  # fmt: skip
        super().__init__([0.0, float(length)], [KIND_POLY], c, spec)


def _arc_coef(center, radius, omega, phase, zrate):
    c = np.zeros((3, 5))
    c[0, :] = [center[0], center[1], center[2], radius, omega]
    c[1, 0] = phase
    c[1, 1] = zrate
    return c


class HelixPath(Path):
    """Helix about a vertical axis; τ is the turning angle (rad), so |p′| = √(R² + (pitch/2π)²).

    ``pitch`` is the depth gained per turn (z down, may be negative or zero).
    """

    kind = "helix"

    def __init__(self, center, radius, pitch, turns, phase=0.0, clockwise=False):
        om = -1.0 if clockwise else 1.0
        c = _arc_coef(center, radius, om, phase, pitch / (2 * np.pi))
        c[0, 0] = center[0]
        spec = {"kind": self.kind, "center": [float(x) for x in center], "radius": float(radius),
                "pitch": float(pitch), "turns": float(turns), "phase": float(phase),
                "clockwise": bool(clockwise)}  # fmt: skip
        super().__init__([0.0, 2 * np.pi * turns], [KIND_ARC], c[None], spec)


class LawnmowerPath(Path):
    """Survey pattern: ``n_legs`` straight legs joined by semicircular turns (radius spacing/2).

    Turns alternate starboard/port; τ is arc length.  ``depth_step`` is added per leg and
    ramped linearly through the turns.
    """

    kind = "lawnmower"

    def __init__(self, origin, leg_length, spacing, n_legs, heading=0.0, depth_step=0.0):
        R = spacing / 2.0
        breaks = [0.0]
        kinds, coefs = [], []
        p = np.asarray(origin, dtype=np.float64).copy()
        h = float(heading)
        arc_len = np.pi * R
        for leg in range(int(n_legs)):
            d = np.array([np.cos(h), np.sin(h), 0.0])
            c = np.zeros((3, 5))
            c[:, 0] = p
            c[:, 1] = d
            kinds.append(KIND_POLY)
            coefs.append(c)
            breaks.append(breaks[-1] + leg_length)
            p = p + leg_length * d
            if leg == n_legs - 1:
                break
            right = leg % 2 == 0
            n = np.array([-np.sin(h), np.cos(h), 0.0]) * (1.0 if right else -1.0)
            center = p + R * n
            om = (1.0 if right else -1.0) / R
            phase = np.arctan2(-n[1], -n[0])
            kinds.append(KIND_ARC)
            coefs.append(_arc_coef(center, R, om, phase, depth_step / arc_len))
            breaks.append(breaks[-1] + arc_len)
            p = center + R * n
            p[2] = center[2] + depth_step
            h = h + np.pi
        spec = {"kind": self.kind, "origin": [float(x) for x in origin],
                "leg_length": float(leg_length), "spacing": float(spacing),
                "n_legs": int(n_legs), "heading": float(heading),
                "depth_step": float(depth_step)}  # fmt: skip
        super().__init__(breaks, kinds, np.array(coefs), spec)


class SplinePath(Path):
    """C² cubic spline through (``smoothing`` = 0) or near waypoints, chord-length τ.

    Interpolation uses :class:`scipy.interpolate.CubicSpline` (not-a-knot); smoothing
    uses :func:`scipy.interpolate.make_smoothing_spline` with ``lam = smoothing``.
    """

    kind = "spline"

    def __init__(self, waypoints, smoothing: float = 0.0):
        W = np.asarray(waypoints, dtype=np.float64)
        if W.ndim != 2 or W.shape[1] != 3 or W.shape[0] < 4:
            raise PathSpecError("path.waypoints", "must be a list of at least 4 points [x, y, z]")
        chord = np.linalg.norm(np.diff(W, axis=0), axis=1)
        if np.any(chord <= 0):
            raise PathSpecError("path.waypoints", "consecutive waypoints must differ")
        t = np.concatenate([[0.0], np.cumsum(chord)])
        if smoothing > 0:
            pp = [
                PPoly.from_spline(make_smoothing_spline(t, W[:, d], lam=smoothing))
                for d in range(3)
            ]
        else:
            pp = [CubicSpline(t, W[:, d]) for d in range(3)]
        x = pp[0].x
        keep = np.nonzero(np.diff(x) > 0)[0]  # drop zero-length knot intervals
        breaks = np.concatenate([x[keep], [x[keep[-1] + 1]]])
        coefs = np.zeros((len(keep), 3, 5))
        for d in range(3):
            assert np.array_equal(pp[d].x, x)
            c = pp[d].c[:, keep]  # highest power first, local variable (τ − x_k)
            k = c.shape[0]
            for j in range(k):
                coefs[:, d, j] = c[k - 1 - j]
        spec = {"kind": self.kind, "waypoints": W.tolist(), "smoothing": float(smoothing)}
        super().__init__(breaks, [KIND_POLY] * len(keep), coefs, spec)


PATH_CLASSES = {
    "polynomial": PolynomialPath,
    "line": LinePath,
    "helix": HelixPath,
    "lawnmower": LawnmowerPath,
    "spline": SplinePath,
}


def make_path(spec: Mapping, field: str = "path") -> Path:
    """Build a path from a spec mapping with a ``kind`` key (see ``PATH_CLASSES``)."""
    spec = dict(spec)
    kind = spec.pop("kind", None)
    if kind not in PATH_CLASSES:
        raise PathSpecError(
            f"{field}.kind", f"unknown path kind {kind!r}; allowed: {sorted(PATH_CLASSES)}"
        )
    try:
        if kind == "polynomial":
            return PolynomialPath(
                spec["coeffs"], _pos(spec, "tau_max", field), spec.get("offset", (0, 0, 0))
            )
        if kind == "line":
            return LinePath(
                _vec3(spec, "start", field),
                _vec3(spec, "direction", field),
                _pos(spec, "length", field),
            )
        if kind == "helix":
            return HelixPath(
                _vec3(spec, "center", field), _pos(spec, "radius", field), float(spec.get("pitch", 0.0)),
                _pos(spec, "turns", field), float(spec.get("phase", 0.0)), bool(spec.get("clockwise", False)),
            )  # fmt: skip
        if kind == "lawnmower":
            return LawnmowerPath(
                _vec3(spec, "origin", field), _pos(spec, "leg_length", field), _pos(spec, "spacing", field),
                int(_pos(spec, "n_legs", field)), float(spec.get("heading", 0.0)),
                float(spec.get("depth_step", 0.0)),
            )  # fmt: skip
        return SplinePath(
            spec["waypoints"], _pos(spec, "smoothing", field, default=0.0, allow_zero=True)
        )
    except KeyError as e:
        raise PathSpecError(f"{field}.{e.args[0]}", "missing required key") from None
    except PathSpecError as e:
        if e.field.startswith("path.") and field != "path":
            raise PathSpecError(field + e.field[4:], e.detail) from None
        raise


class PathBank:
    """Several paths packed into padded arrays for the batched kernels (one per vehicle)."""

    def __init__(self, paths: Sequence[Path]):
        self.paths = list(paths)
        n = len(self.paths)
        smax = max(p.nseg for p in self.paths)
        self.breaks = np.full((n, smax + 1), np.inf)
        self.kinds = np.zeros((n, smax), dtype=np.int64)
        self.coef = np.zeros((n, smax, 3, 5))
        self.nseg = np.array([p.nseg for p in self.paths], dtype=np.int64)
        self.tau_max = np.array([p.tau_max for p in self.paths])
        for i, p in enumerate(self.paths):
            self.breaks[i, : p.nseg + 1] = p.breaks
            self.kinds[i, : p.nseg] = p.kinds
            self.coef[i, : p.nseg] = p.coef

    def __len__(self) -> int:
        return len(self.paths)
