"""The compiled path kernels: segment lookup, p/p′/p″, path angles and curvatures, the local
closest-point search, and the array loops the :class:`~uuv_marl.paths.base.Path` methods call."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uuv_marl.paths.layout import KIND_POLY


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
