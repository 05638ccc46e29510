"""The packed piecewise :class:`Path` every kind builds, and :class:`PathBank` (several
paths padded into arrays for the batched kernels).

The compiled kernels and scipy are imported on first use, so that declaring or validating a
path kind (:mod:`uuv_marl.paths.registry`, the scenario parser) does not load numba."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


class Path:
    """A packed piecewise path.  Subclasses only build segments.

    Attributes ``breaks`` (S+1,), ``kinds`` (S,), ``coef`` (S, 3, 5) are what the numba
    kernels read; ``tau_max`` is the end of the path parameter range [0, τ_max].
    """

    kind = "path"

    def __init__(self, breaks, kinds, coef, spec: Mapping | None = None, n_cells: int = 4000):
        from scipy.interpolate import CubicHermiteSpline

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
        from uuv_marl.paths.kernels import _eval_many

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
        from uuv_marl.paths.kernels import _geometry_many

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
        from uuv_marl.paths.kernels import _closest_many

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


def _arc_coef(center, radius, omega, phase, zrate):
    c = np.zeros((3, 5))
    c[0, :] = [center[0], center[1], center[2], radius, omega]
    c[1, 0] = phase
    c[1, 1] = zrate
    return c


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
