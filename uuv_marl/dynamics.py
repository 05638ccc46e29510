"""Corrected 5-DOF UUV plant: kinematics (1), dynamics (2), RK4 integration.

Fossen notation: pose η = [x, y, z, θ, ψ] in NED (z down, roll φ = 0), body velocity
ν = [u, v, w, q, r] *relative to the water*, control τ = [T_x, M_y, M_z].

Every equation is written once, as a scalar numba kernel.  The batched driver
:func:`rk4_batch` loops over ``(batch, vehicle)`` inside compiled code, so one code path
serves a single environment and thousands of them.  With ``NUMBA_DISABLE_JIT=1`` the very
same functions run as plain Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from uuv_marl import params as P_


@njit(cache=True, inline="always")
def kinematics(theta, psi, u, v, w, q, r):
    """Exact φ = 0 kinematics, the corrected paper eq. (1) (docs/model.md, Parameters).

    Returns (ẋ, ẏ, ż, θ̇, ψ̇) for body velocities relative to the water.  The paper's (1)
    has ṙ where r is meant and a sign error in ż.
    """
    ct = np.cos(theta)
    st = np.sin(theta)
    cp = np.cos(psi)
    sp = np.sin(psi)
    xd = u * cp * ct - v * sp + w * cp * st
    yd = u * sp * ct + v * cp + w * sp * st
    zd = -u * st + w * ct
    return xd, yd, zd, q, r / ct


@njit(cache=True, inline="always")
def damping(P, u, v, w, q, r, theta):
    """Damping and restoring terms d_u, d_v, d_w, d_q, d_r of eq. (2) (docs/model.md, Parameters)."""
    d_u = -P[P_.X_UU] * u * abs(u) - P[P_.X_VV] * v * v - P[P_.X_WW] * w * w - P[P_.X_QQ] * q * q
    d_v = -P[P_.Y_UV] * u * v - P[P_.Y_VV] * abs(v) * v
    d_w = -P[P_.Z_UW] * u * w - P[P_.Z_WW] * abs(w) * w - P[P_.M] * P[P_.Z_G] * q * q
    d_r = -P[P_.N_UV] * u * v - P[P_.N_VV] * abs(v) * v - P[P_.N_UR] * u * r
    d_q = (
        -P[P_.M_QQ] * abs(q) * q
        - P[P_.M_UQ] * u * q
        - P[P_.M_UW] * u * w
        + (P[P_.Z_G] * P[P_.W_] - P[P_.Z_B] * P[P_.B_]) * np.sin(theta)
        + P[P_.M] * P[P_.Z_G] * (w * q - v * r)
    )
    return d_u, d_v, d_w, d_q, d_r


@njit(cache=True, inline="always")
def masses(P):
    """Added-mass terms m_u, m_v, m_w, m_q, m_r, m_ur, m_uq of eq. (2)."""
    m = P[P_.M]
    return (
        m - P[P_.X_UD],
        m - P[P_.Y_VD],
        m - P[P_.Z_WD],
        P[P_.I_Y] - P[P_.M_QD],
        P[P_.I_Z] - P[P_.N_RD],
        m - P[P_.Y_UR],
        m - P[P_.Z_UQ],
    )


@njit(cache=True, inline="always")
def sway_heave_accel(P, u, v, w, q, r, theta):
    """Unactuated sway and heave accelerations v̇, ẇ of eq. (2), corrected u·q sign."""
    m_u, m_v, m_w, m_q, m_r, m_ur, m_uq = masses(P)
    d_u, d_v, d_w, d_q, d_r = damping(P, u, v, w, q, r, theta)
    vd = (-m_ur * u * r - d_v) / m_v
    wd = (m_uq * u * q - d_w) / m_w
    return vd, wd


@njit(cache=True, inline="always")
def accelerations(P, u, v, w, q, r, theta, Tx, My, Mz):
    """Body accelerations (u̇, v̇, ẇ, q̇, ṙ) of the corrected dynamics, eq. (2).

    m_u u̇ = T_x − d_u;  m_v v̇ = −m_ur u r − d_v;  m_w ẇ = +m_uq u q − d_w;
    m_q q̇ = M_y − d_q;  m_r ṙ = M_z − d_r.
    """
    m_u, m_v, m_w, m_q, m_r, m_ur, m_uq = masses(P)
    d_u, d_v, d_w, d_q, d_r = damping(P, u, v, w, q, r, theta)
    ud = (Tx - d_u) / m_u
    vd = (-m_ur * u * r - d_v) / m_v
    wd = (m_uq * u * q - d_w) / m_w
    qd = (My - d_q) / m_q
    rd = (Mz - d_r) / m_r
    return ud, vd, wd, qd, rd


@njit(cache=True, inline="always")
def state_derivative(P, s, Tx, My, Mz, cx, cy, cz):
    """ẋ of the 10-state plant s = (η, ν) with an NED current (cx, cy, cz) in m/s."""
    xd, yd, zd, thd, psd = kinematics(s[3], s[4], s[5], s[6], s[7], s[8], s[9])
    ud, vd, wd, qd, rd = accelerations(P, s[5], s[6], s[7], s[8], s[9], s[3], Tx, My, Mz)
    return (xd + cx, yd + cy, zd + cz, thd, psd, ud, vd, wd, qd, rd)


@njit(cache=True, inline="always")
def _axpy(s, k, h):
    return (
        s[0] + h * k[0],
        s[1] + h * k[1],
        s[2] + h * k[2],
        s[3] + h * k[3],
        s[4] + h * k[4],
        s[5] + h * k[5],
        s[6] + h * k[6],
        s[7] + h * k[7],
        s[8] + h * k[8],
        s[9] + h * k[9],
    )


@njit(cache=True, inline="always")
def rk4_step(P, s, Tx, My, Mz, cx, cy, cz, dt):
    """One classical RK4 step of the plant with zero-order-hold inputs."""
    k1 = state_derivative(P, s, Tx, My, Mz, cx, cy, cz)
    k2 = state_derivative(P, _axpy(s, k1, 0.5 * dt), Tx, My, Mz, cx, cy, cz)
    k3 = state_derivative(P, _axpy(s, k2, 0.5 * dt), Tx, My, Mz, cx, cy, cz)
    k4 = state_derivative(P, _axpy(s, k3, dt), Tx, My, Mz, cx, cy, cz)
    h = dt / 6.0
    return (
        s[0] + h * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + h * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        s[2] + h * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        s[3] + h * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        s[4] + h * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        s[5] + h * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        s[6] + h * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        s[7] + h * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
        s[8] + h * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
        s[9] + h * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
    )


@njit(cache=True, inline="always")
def saturate(x, lim):
    """Symmetric saturation; ``lim <= 0`` or ``inf`` means no limit."""
    if lim > 0.0 and lim < np.inf:
        if x > lim:
            return lim
        if x < -lim:
            return -lim
    return x


@njit(cache=True, inline="always")
def rk4_vehicle(P, eta, nu, tau, cur, tau_lim, dt):
    """Advance one vehicle in place: η (5,), ν (5,) with τ (3,) clipped to ``tau_lim``."""
    Tx = saturate(tau[0], tau_lim[0])
    My = saturate(tau[1], tau_lim[1])
    Mz = saturate(tau[2], tau_lim[2])
    s = (eta[0], eta[1], eta[2], eta[3], eta[4], nu[0], nu[1], nu[2], nu[3], nu[4])
    s = rk4_step(P, s, Tx, My, Mz, cur[0], cur[1], cur[2], dt)
    eta[0] = s[0]
    eta[1] = s[1]
    eta[2] = s[2]
    eta[3] = s[3]
    eta[4] = s[4]
    nu[0] = s[5]
    nu[1] = s[6]
    nu[2] = s[7]
    nu[3] = s[8]
    nu[4] = s[9]


@njit(cache=True, inline="always")
def plant_params(P, b, i):
    """Parameter row of vehicle i in environment b: ``P`` is (B, N, n_params) per vehicle,
    or (1, 1, n_params) shared by all (then row [0, 0])."""
    if P.shape[0] == 1 and P.shape[1] == 1:
        return P[0, 0]
    return P[b, i]


@njit(cache=True, parallel=True)
def rk4_batch(eta, nu, tau, P, cur, tau_lim, dt):
    """Advance a batch in place.

    Shapes: η, ν (B, N, 5); τ (B, N, 3); P (B, N, n_params), or (1, 1, n_params) shared
    (:func:`plant_params`); current (B, 3) in NED; tau_lim (3,) actuator limits
    (``inf`` = none).
    """
    B, N = eta.shape[0], eta.shape[1]
    for b in prange(B):
        for i in range(N):
            rk4_vehicle(plant_params(P, b, i), eta[b, i], nu[b, i], tau[b, i], cur[b], tau_lim, dt)


def eta_dot(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Vectorised η̇ = J(η) ν for arrays shaped (..., 5) (convenience wrapper)."""
    eta = np.asarray(eta, dtype=np.float64)
    nu = np.asarray(nu, dtype=np.float64)
    out = np.empty(np.broadcast_shapes(eta.shape, nu.shape))
    e2 = np.broadcast_to(eta, out.shape).reshape(-1, 5)
    n2 = np.broadcast_to(nu, out.shape).reshape(-1, 5)
    _eta_dot_loop(e2, n2, out.reshape(-1, 5))
    return out


@njit(cache=True)
def _eta_dot_loop(eta, nu, out):
    for k in range(eta.shape[0]):
        r = kinematics(eta[k, 3], eta[k, 4], nu[k, 0], nu[k, 1], nu[k, 2], nu[k, 3], nu[k, 4])
        for j in range(5):
            out[k, j] = r[j]


def nu_dot(params: np.ndarray, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Vectorised body accelerations for arrays shaped (..., 5), τ (..., 3)."""
    eta, nu, tau = (np.asarray(a, dtype=np.float64) for a in (eta, nu, tau))
    shape = np.broadcast_shapes(eta.shape[:-1], nu.shape[:-1], tau.shape[:-1])
    e2 = np.broadcast_to(eta, shape + (5,)).reshape(-1, 5)
    n2 = np.broadcast_to(nu, shape + (5,)).reshape(-1, 5)
    t2 = np.broadcast_to(tau, shape + (3,)).reshape(-1, 3)
    out = np.empty((e2.shape[0], 5))
    _nu_dot_loop(np.asarray(params, dtype=np.float64), e2, n2, t2, out)
    return out.reshape(shape + (5,))


@njit(cache=True)
def _nu_dot_loop(P, eta, nu, tau, out):
    for k in range(eta.shape[0]):
        r = accelerations(
            P,
            nu[k, 0],
            nu[k, 1],
            nu[k, 2],
            nu[k, 3],
            nu[k, 4],
            eta[k, 3],
            tau[k, 0],
            tau[k, 1],
            tau[k, 2],
        )
        for j in range(5):
            out[k, j] = r[j]


def simulate_open_loop(
    params: np.ndarray,
    eta0: np.ndarray,
    nu0: np.ndarray,
    tau_seq: np.ndarray,
    dt: float,
    tau_lim: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate one or more vehicles under a given control sequence.

    ``eta0``/``nu0`` are (N, 5), ``tau_seq`` is (steps, N, 3).  Returns η, ν of shape
    (steps + 1, N, 5).
    """
    eta = np.array(eta0, dtype=np.float64).reshape(1, -1, 5)
    nu = np.array(nu0, dtype=np.float64).reshape(1, -1, 5)
    n = eta.shape[1]
    tau_seq = np.asarray(tau_seq, dtype=np.float64).reshape(-1, n, 3)
    Pb = np.broadcast_to(np.asarray(params, dtype=np.float64), (1, n, P_.N_PARAMS)).copy()
    lim = np.full(3, np.inf) if tau_lim is None else np.asarray(tau_lim, dtype=np.float64)
    cur = np.zeros((1, 3))
    etas = [eta[0].copy()]
    nus = [nu[0].copy()]
    for k in range(tau_seq.shape[0]):
        rk4_batch(eta, nu, np.ascontiguousarray(tau_seq[k : k + 1]), Pb, cur, lim, dt)
        etas.append(eta[0].copy())
        nus.append(nu[0].copy())
    return np.array(etas), np.array(nus)
