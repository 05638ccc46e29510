"""Path-frame (Serret-Frenet) errors, computed geometrically (DESIGN.md §3).

The position error is [x1, y1, z1] = R_Fᵀ (p − p_d(τ)) with R_F = R_z(ψ_F) R_y(θ_F).
Orientation errors use the velocity direction:

* a = u cθ + w sθ (horizontal forward), b = −u sθ + w cθ (down), β_e = atan2(v, a);
* ψ_e = wrap(ψ + β_e − ψ_F);
* χ = atan2(−b, √(a² + v²)) is the flight-path angle (positive up), θ_e = χ − θ_F.

These replace the paper's error kinematics (3), which drop the −c1 sin θ_F component of the
frame's angular velocity.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uuv_marl.paths import path_eval, path_geometry


@njit(cache=True, inline="always")
def wrap(a):
    """Wrap an angle to (−π, π]."""
    return math.atan2(np.sin(a), np.cos(a))


@njit(cache=True, inline="always")
def position_error(x, y, z, px, py, pz, psi_f, theta_f):
    """[x1, y1, z1] = R_Fᵀ (p − p_d): along-track, cross-track (starboard +), vertical (down +)."""
    dx = x - px
    dy = y - py
    dz = z - pz
    cp = np.cos(psi_f)
    sp = np.sin(psi_f)
    ct = np.cos(theta_f)
    st = np.sin(theta_f)
    x1 = cp * ct * dx + sp * ct * dy - st * dz
    y1 = -sp * dx + cp * dy
    z1 = cp * st * dx + sp * st * dy + ct * dz
    return x1, y1, z1


@njit(cache=True, inline="always")
def velocity_angles(theta, u, v, w):
    """(β_e, χ, a, b, h): sideslip in the horizontal plane and flight-path angle."""
    ct = np.cos(theta)
    st = np.sin(theta)
    a = u * ct + w * st
    b = -u * st + w * ct
    h = math.sqrt(a * a + v * v)
    return math.atan2(v, a), math.atan2(-b, h), a, b, h


@njit(cache=True, inline="always")
def frame_errors(x, y, z, theta, psi, u, v, w, px, py, pz, psi_f, theta_f):
    """Path-frame errors (x1, y1, z1, ψ_e, θ_e, β_e, χ) at one virtual-target point."""
    x1, y1, z1 = position_error(x, y, z, px, py, pz, psi_f, theta_f)
    beta, chi, a, b, h = velocity_angles(theta, u, v, w)
    return x1, y1, z1, wrap(psi + beta - psi_f), chi - theta_f, beta, chi


@njit(cache=True)
def _errors_many(breaks, kinds, coef, nseg, eta, nu, tau, out):
    for j in range(eta.shape[0]):
        r = path_eval(breaks, kinds, coef, nseg, tau[j])
        g = path_geometry(r[3], r[4], r[5], r[6], r[7], r[8])
        e = frame_errors(
            eta[j, 0], eta[j, 1], eta[j, 2], eta[j, 3], eta[j, 4], nu[j, 0], nu[j, 1], nu[j, 2],
            r[0], r[1], r[2], g[0], g[1],
        )  # fmt: skip
        for m in range(7):
            out[j, m] = e[m]


def path_errors(path, eta, nu, tau) -> dict[str, np.ndarray]:
    """Errors of vehicles (η, ν shaped (…, 5)) w.r.t. ``path`` at virtual-target τ (…).

    Returns a dict with keys ``x1, y1, z1, psi_e, theta_e, beta_e, chi``.
    """
    eta = np.asarray(eta, dtype=np.float64)
    nu = np.asarray(nu, dtype=np.float64)
    tau = np.broadcast_to(np.asarray(tau, dtype=np.float64), eta.shape[:-1])
    out = np.empty((int(np.prod(tau.shape, dtype=np.int64)), 7))
    _errors_many(
        path.breaks, path.kinds, path.coef, path.nseg,
        np.ascontiguousarray(eta.reshape(-1, 5)), np.ascontiguousarray(nu.reshape(-1, 5)),
        np.ascontiguousarray(tau.reshape(-1)), out,
    )  # fmt: skip
    keys = ("x1", "y1", "z1", "psi_e", "theta_e", "beta_e", "chi")
    return {k: out[:, j].reshape(tau.shape) for j, k in enumerate(keys)}
