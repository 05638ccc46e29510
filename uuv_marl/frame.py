"""Path-frame (Serret-Frenet) errors, computed geometrically (docs/model.md, Path frame).

The position error is [x1, y1, z1] = R_Fᵀ (p − p_d(τ)) with R_F = R_z(ψ_F) R_y(θ_F).
Orientation errors use the velocity direction:

* a = u cθ + w sθ (horizontal forward), b = −u sθ + w cθ (down), β_e = atan2(v, a);
* ψ_e = wrap(ψ + β_e − ψ_F);
* χ = atan2(−b, √(a² + v²)) is the flight-path angle (positive up), θ_e = χ − θ_F.

These replace the paper's error kinematics (3), which drop the −c1 sin θ_F component of the
frame's angular velocity.

The hot path needs no path angles: R_F comes from the tangent p′ (:func:`path_axes`) and
each orientation error is a single atan2 of rotated unit vectors
(:func:`orientation_errors`), which also yields the cosines and sines the controller and
the observations use (2 atan2 instead of 5 atan2 and 3 sin/cos pairs per vehicle-step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uuv_marl.paths import path_eval


@njit(cache=True, inline="always")
def wrap(a):
    """Wrap an angle to (−π, π]."""
    return math.atan2(np.sin(a), np.cos(a))


@njit(cache=True, inline="always")
def unit_angle(s, c):
    """The angle of a unit vector (c, s), i.e. atan2(s, c), via asin(s) where that is
    accurate (c > 0 and |s| ≤ 0.7: |angle| ≤ 44°, error ≤ 1.4 × that of s): asin costs a
    third of glibc's atan2, and path-following errors are small almost always."""
    if c > 0.0 and -0.7 <= s <= 0.7:
        return math.asin(s)
    return math.atan2(s, c)


@njit(cache=True, inline="always")
def path_axes(dx, dy, dz):
    """(cos ψ_F, sin ψ_F, cos θ_F, sin θ_F) of R_F = R_z(ψ_F) R_y(θ_F) straight from the
    tangent p′ = (dx, dy, dz): ψ_F = atan2(y′, x′), θ_F = −atan2(z′, h), h = √(x′² + y′²),
    without evaluating the angles (the same conventions at h = 0 and p′ = 0 as atan2)."""
    h = math.sqrt(dx * dx + dy * dy)
    sp = math.sqrt(h * h + dz * dz)
    if h > 0.0:
        cpf = dx / h
        spf = dy / h
    else:
        cpf = 1.0
        spf = 0.0
    if sp > 0.0:
        ctf = h / sp
        stf = -dz / sp
    else:
        ctf = 1.0
        stf = 0.0
    return cpf, spf, ctf, stf


@njit(cache=True, inline="always")
def position_error(x, y, z, px, py, pz, cpf, spf, ctf, stf):
    """[x1, y1, z1] = R_Fᵀ (p − p_d): along-track, cross-track (starboard +), vertical
    (down +); R_F given by :func:`path_axes`."""
    dx = x - px
    dy = y - py
    dz = z - pz
    x1 = cpf * ctf * dx + spf * ctf * dy - stf * dz
    y1 = -spf * dx + cpf * dy
    z1 = cpf * stf * dx + spf * stf * dy + ctf * dz
    return x1, y1, z1


@njit(cache=True, inline="always")
def velocity_components(ct, st, u, v, w):
    """(a, b, h): horizontal-forward a = u cθ + w sθ, down b = −u sθ + w cθ and the
    horizontal speed h = √(a² + v²) of the body velocity (roll φ = 0)."""
    a = u * ct + w * st
    b = -u * st + w * ct
    return a, b, math.sqrt(a * a + v * v)


@njit(cache=True, inline="always")
def orientation_errors(cps, sps, v, a, b, h, cpf, spf, ctf, stf):
    """Heading and flight-path errors from the velocity direction (module docstring):
    ψ_e = wrap(ψ + β_e − ψ_F) and θ_e = χ − θ_F, with their cosines and sines.

    Each error is one :func:`unit_angle` (atan2) of the rotated unit vectors (cos ψ = ``cps``, sin ψ = ``sps``,
    (a, b, h) from :func:`velocity_components`, R_F from :func:`path_axes`); at zero
    (horizontal) speed β_e = 0 (χ = 0), as atan2(0, 0).  Returns
    (ψ_e, θ_e, cos ψ_e, sin ψ_e, cos θ_e, sin θ_e)."""
    if h > 0.0:
        cb = a / h
        sb = v / h
    else:
        cb = 1.0
        sb = 0.0
    ch = cps * cb - sps * sb  # cos(ψ + β_e)
    sh = sps * cb + cps * sb  # sin(ψ + β_e)
    cpe = ch * cpf + sh * spf
    spe = sh * cpf - ch * spf
    vn = math.sqrt(h * h + b * b)
    if vn > 0.0:
        cx = h / vn  # cos χ
        sx = -b / vn  # sin χ
    else:
        cx = 1.0
        sx = 0.0
    cte = cx * ctf + sx * stf
    ste = sx * ctf - cx * stf
    return unit_angle(spe, cpe), unit_angle(ste, cte), cpe, spe, cte, ste


@njit(cache=True, inline="always")
def target_errors(x, y, z, theta, psi, u, v, w, pe):
    """The path-frame errors of a vehicle at its virtual target, shared by every law.

    ``pe`` is :func:`uuv_marl.paths.path_eval` at the target.  Returns
    (x1, y1, z1, ψ_e, θ_e, cos ψ_e, sin ψ_e, cos θ_e, sin θ_e, a, b, h, cos ψ_F, sin ψ_F,
    cos θ_F, sin θ_F, cos θ, sin θ)."""
    cpf, spf, ctf, stf = path_axes(pe[3], pe[4], pe[5])
    x1, y1, z1 = position_error(x, y, z, pe[0], pe[1], pe[2], cpf, spf, ctf, stf)
    ct = np.cos(theta)
    st = np.sin(theta)
    a, b, h = velocity_components(ct, st, u, v, w)
    psi_e, th_e, cpe, spe, cte, ste = orientation_errors(
        np.cos(psi), np.sin(psi), v, a, b, h, cpf, spf, ctf, stf
    )
    return (x1, y1, z1, psi_e, th_e, cpe, spe, cte, ste, a, b, h, cpf, spf, ctf, stf, ct, st)


@njit(cache=True, inline="always")
def frame_errors(x, y, z, theta, psi, u, v, w, pe):
    """Path-frame errors (x1, y1, z1, ψ_e, θ_e, β_e, χ) at one virtual-target point
    (``pe`` from :func:`uuv_marl.paths.path_eval`)."""
    r = target_errors(x, y, z, theta, psi, u, v, w, pe)
    a, b, h = r[9], r[10], r[11]
    return r[0], r[1], r[2], r[3], r[4], math.atan2(v, a), math.atan2(-b, h)


@njit(cache=True)
def _errors_many(breaks, kinds, coef, nseg, eta, nu, tau, out):
    for j in range(eta.shape[0]):
        r = path_eval(breaks, kinds, coef, nseg, tau[j])
        e = frame_errors(
            eta[j, 0], eta[j, 1], eta[j, 2], eta[j, 3], eta[j, 4], nu[j, 0], nu[j, 1], nu[j, 2], r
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
