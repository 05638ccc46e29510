"""The paper's controller, corrected (docs/controller.md): LOS guidance (4)-(5) and their
rates, the error rates (3), the sideslip and attack-angle rates, virtual target (8), kinematic
laws (6)-(7), dynamic-surface version of (24)-(25), speed law (26) and the coordination law
(40).

All functions are scalar numba kernels for one vehicle; the batched simulator calls them
inside a compiled loop.  The controller reads only what a real vehicle has: its own
measured η, ν and the coordination error built from its neighbours' γ.
"""

from __future__ import annotations

import math

from numba import njit

from uuv_marl.control import layout as L
from uuv_marl.dynamics import damping, kinematics, masses, saturate, sway_heave_accel
from uuv_marl.frame import target_errors
from uuv_marl.paths import path_curvature, path_eval


@njit(cache=True, inline="always")
def los_yaw(k1, eps1, y1):
    """LOS yaw angle (4): δψ = arcsin(−k1 y1 / (y1² + ε1)); returns (δψ, A_y, ∂A_y/∂y1)."""
    den = y1 * y1 + eps1
    A = k1 * y1 / den
    dA = k1 * (eps1 - y1 * y1) / (den * den)
    A = min(max(A, -1.0), 1.0)
    return math.asin(-A), A, dA


@njit(cache=True, inline="always")
def los_pitch(k2, eps2, z1):
    """LOS pitch angle (5): δθ = arcsin(k2 z1 / (z1² + ε2)); returns (δθ, A_z, ∂A_z/∂z1)."""
    den = z1 * z1 + eps2
    A = k2 * z1 / den
    dA = k2 * (eps2 - z1 * z1) / (den * den)
    A = min(max(A, -1.0), 1.0)
    return math.asin(A), A, dA


@njit(cache=True, inline="always")
def los_yaw_rate(dA, A, y1dot):
    """Time derivative of the LOS yaw angle (4), the δ̇ψ of (6):
    δ̇ψ = −(∂A_y/∂y1) ẏ1 / √(1 − A_y²) (docs/controller.md, LOS rates), with A_y and ∂A_y/∂y1
    from :func:`los_yaw` and ẏ1 from :func:`error_rates`."""
    return -dA * y1dot / math.sqrt(max(1.0 - A * A, 1e-12))


@njit(cache=True, inline="always")
def los_pitch_rate(dA, A, z1dot):
    """Time derivative of the LOS pitch angle (5), the δ̇θ of (7):
    δ̇θ = (∂A_z/∂z1) ż1 / √(1 − A_z²) (docs/controller.md, LOS rates), with A_z and ∂A_z/∂z1
    from :func:`los_pitch` and ż1 from :func:`error_rates`."""
    return dA * z1dot / math.sqrt(max(1.0 - A * A, 1e-12))


@njit(cache=True, inline="always")
def ilos_rate(eps, e, e_eff):
    """Integral-LOS state rate (not in the paper; docs/controller.md, Integral LOS):
    ẏ_int = √ε · y1 / (y_eff² + ε) with y_eff = y1 + σ y_int the error the LOS angle (4)
    (or (5), with z1) is evaluated at.  The rate is bounded and shrinks when the *effective*
    error is large, so the integrator does not wind up during a far-off approach (the form
    of Børhaug, Pavlov and Pettersen's integral LOS, with the look-ahead Δ = √ε)."""
    return math.sqrt(eps) * e / (e_eff * e_eff + eps)


@njit(cache=True, inline="always")
def ilos_zone(band, e):
    """Integrator zone of the integral LOS (not in the paper; docs/controller.md, Integral
    LOS): the factor 1 for |e| ≤ b, 1 − (|e| − b)/b between b and 2b, 0 beyond, that
    multiplies the integrator's rate (:func:`ilos_rate`).  b = ``band`` (m); b = ∞ is no
    zone (factor 1).  The integrators then only run near the path: a far-off approach, which
    crosses the path once on its way in, cannot wind them up, while a steady offset under a
    current (a fraction of a metre) is inside the zone and is integrated away.  The same
    factor on the error *rate* (e = ẏ1 or ż1, b = r in m/s, ``ilos_rate_band_m_s``) is the
    settle gate: the integrators run only while the error has stopped changing; on the
    difference of two low-pass filtered copies of the error (e = y_q − y_f, b = s in m,
    ``ilos_settle_m``) it is the settle test: they run only once the error has settled."""
    if band == math.inf:
        return 1.0
    return min(1.0, max(0.0, 2.0 - abs(e) / band))


@njit(cache=True, inline="always")
def ilos_deadband(dead, e_f):
    """Deadband of the integral LOS (not in the paper; docs/controller.md, Integral LOS):
    the factor h = 0 for |e_f| ≤ d, |e_f|/d − 1 between d and 2d, 1 beyond, on the
    integrator's rate, with e_f the low-pass filtered error; the rest, 1 − h, is the share
    of the leak −y_int/T_l.  Inside the deadband the integrators do not integrate but
    empty: measurement noise, whose filtered error stays small, cannot wind them up, and
    what they kept from an approach drains away, while a steady offset under a current,
    larger than 2d, is integrated down to the band.  d = ``dead`` (m); d = 0 is no
    deadband (h = 1)."""
    if dead <= 0.0:
        return 1.0
    return min(1.0, max(0.0, abs(e_f) / dead - 1.0))


@njit(cache=True, inline="always")
def cycle_weight(s0, share):
    """Weight of the cycle-triggered look-ahead (not in the paper; docs/controller.md,
    "Cycle-triggered look-ahead"): 0 while the share of time a rate command sat at its cap
    (the filtered controller state ``C_SAT``) is at most s0, rising linearly to 1 at 2 s0;
    both LOS ε are multiplied by 1 + (f − 1) times it.  A limit cycle keeps a rate command
    at its cap for a large share of the time; an approach or a turn does so briefly.
    The ramp is the deadband's (:func:`ilos_deadband` with d = s0; the share is >= 0)."""
    return ilos_deadband(s0, share)


@njit(cache=True, inline="always")
def error_rates(xd, yd, zd, dx, dy, dz, sp, sdot, c1, c2, cpf, spf, ctf, stf, x1, y1, z1):
    """Cross-track and vertical error rates (ẏ1, ż1) of the error kinematics (3), corrected
    (docs/model.md, Path frame and errors (3)): ė = R_Fᵀ(ṗ − t̂ ṡ) − ω_F × e with
    ω_F = ṡ(−c1 sin θ_F, c2, c1 cos θ_F).

    (xd, yd, zd) = ṗ is the NED velocity, (dx, dy, dz) = p′ and ``sp`` = |p′| at the target,
    so t̂ = p′/|p′|; (cpf, spf, ctf, stf) are cos/sin of ψ_F and θ_F; (x1, y1, z1) = e.
    """
    tx_ = dx / sp
    ty_ = dy / sp
    tz_ = dz / sp
    rx = xd - tx_ * sdot
    ry = yd - ty_ * sdot
    rz = zd - tz_ * sdot
    wx = -c1 * stf * sdot
    wy = c2 * sdot
    wz = c1 * ctf * sdot
    y1dot = -spf * rx + cpf * ry - (wz * x1 - wx * z1)
    z1dot = cpf * stf * rx + spf * stf * ry + ctf * rz - (wx * y1 - wy * x1)
    return y1dot, z1dot


@njit(cache=True, inline="always")
def sideslip_rates(udot, vdot, wdot, q, a, b, h, v, ct, st, vbar):
    """The sideslip-angle rate β̇ of (3)/(6) and the attack-angle rate α̇ of (3)/(7),
    analytic (docs/controller.md, Kinematic laws (6), (7)).

    With a = u cθ + w sθ, b = −u sθ + w cθ (:func:`uuv_marl.frame.target_errors`):
    ȧ = u̇ cθ + ẇ sθ + b q, β̇ = (a v̇ − v ȧ)/(a² + v²); with n = −b and h = √(a² + v²):
    ṅ = u̇ sθ − ẇ cθ + a q, ḣ = (a ȧ + v v̇)/h, χ̇ = (h ṅ − n ḣ)/v̄², α̇ = q − χ̇.
    Returns (β̇, α̇).
    """
    adot = udot * ct + wdot * st + b * q
    av2 = max(a * a + v * v, 1e-12)
    beta_dot = (a * vdot - v * adot) / av2
    n_up = -b
    ndot = udot * st - wdot * ct + a * q
    hh = max(h, 1e-9)
    hdot = (a * adot + v * vdot) / hh
    chi_dot = (hh * ndot - n_up * hdot) / max(vbar * vbar, 1e-12)
    alpha_dot = q - chi_dot
    return beta_dot, alpha_dot


@njit(cache=True, inline="always")
def virtual_target_speed(vbar, cos_psi_e, cos_theta_e, k5, x1):
    """Virtual-target law (8): ṡ = v̄ cos ψ_e cos θ_e + k5 x1 (may be negative); takes the
    cosines (:func:`uuv_marl.frame.orientation_errors` yields them)."""
    return vbar * cos_psi_e * cos_theta_e + k5 * x1


@njit(cache=True, inline="always")
def yaw_rate_law(cos_theta, k3, psi_e, dpsi, beta_dot, c1, sdot, dpsi_dot):
    """Kinematic yaw law (6)/(27): r1 = cθ(−k3(ψ_e − δψ) − β̇ + c1 ṡ + δ̇ψ)."""
    return cos_theta * (-k3 * (psi_e - dpsi) - beta_dot + c1 * sdot + dpsi_dot)


@njit(cache=True, inline="always")
def pitch_rate_law(k4, theta_e, dth, c2, sdot, dth_dot, alpha_dot):
    """Kinematic pitch law (7)/(28) with the α̇ sign corrected:
    q1 = −k4(θ_e − δθ) + c2 ṡ + δ̇θ + α̇."""
    return -k4 * (theta_e - dth) + c2 * sdot + dth_dot + alpha_dot


@njit(cache=True, inline="always")
def coordination_speed(v_D, sign, K, coord_err, v_min, v_max):
    """Coordination law (40), corrected: v̄_d = sat(v_D − K (D⁻¹Lγ)_i, v_min, v_max).

    ``sign`` = −1 is the corrected law; +1 reproduces the paper's printed (unstable) "+".
    """
    v = v_D + sign * K * coord_err
    return min(max(v, v_min), v_max)


@njit(cache=True, inline="always")
def speed_law(m_u, d_u, u, v, w, vbar, vbar_dot_des, vdot, wdot, u_guard):
    """Speed law (26), corrected coefficients (docs/controller.md):
    T_x = (m_u/u)[v̄ v̄̇_des − v v̇_model − w ẇ_model] + d_u, with |u| guarded ≥ u_guard."""
    ug = u
    if abs(u) < u_guard:
        ug = u_guard if u >= 0.0 else -u_guard
    udot_des = (vbar * vbar_dot_des - v * vdot - w * wdot) / ug
    return m_u * udot_des + d_u


@njit(cache=True, inline="always")
def surface_moment(m, x1f_dot, k, x, x1f, d):
    """Dynamic-surface layer replacing (24)/(25): M = m (ẋ1_f − k (x − x1_f)) + d."""
    return m * (x1f_dot - k * (x - x1f)) + d


@njit(cache=True, inline="always")
def advance_target(c, diag, dt, tau_p, sdot, c1, c2, sp, e, Ay, Az, vbard, r1, q1):
    """Advance the virtual target by forward Euler (τ̇ = ṡ/|p′|, ṡ from (8)) and write the
    sample's diagnostics (``e``: :func:`uuv_marl.frame.target_errors`); shared by the
    paper law and the PID autopilot."""
    c[L.C_TAU] = tau_p + dt * sdot / sp
    s_now = c[L.C_S]
    c[L.C_S] = s_now + dt * sdot
    diag[L.D_TAU] = tau_p
    diag[L.D_S] = s_now
    diag[L.D_X1] = e[0]
    diag[L.D_Y1] = e[1]
    diag[L.D_Z1] = e[2]
    diag[L.D_PSIE] = e[3]
    diag[L.D_THE] = e[4]
    diag[L.D_CPSIE] = e[5]
    diag[L.D_SPSIE] = e[6]
    diag[L.D_CTHE] = e[7]
    diag[L.D_STHE] = e[8]
    diag[L.D_C1] = c1
    diag[L.D_C2] = c2
    diag[L.D_SP] = sp
    diag[L.D_AY] = Ay
    diag[L.D_AZ] = Az
    diag[L.D_VBARD] = vbard
    diag[L.D_SDOT] = sdot
    diag[L.D_R1] = r1
    diag[L.D_Q1] = q1


@njit(cache=True, inline="always")
def paper_control(Pm, g, c, x, y, z, th, ps, u, v, w, q, r, coord_err, br, kd, cf, ns, dt, diag):
    """One 20 Hz step of the corrected paper controller for one vehicle.

    ``Pm``: nominal model parameters; ``g``: packed gains; ``c``: controller state,
    advanced in place by forward Euler; (x … r): measured state; ``coord_err``: (D⁻¹Lγ)_i
    from received γ; (br, kd, cf, ns): the vehicle's packed path.  Writes diagnostics to
    ``diag`` and returns (T_x, M_y, M_z).
    """
    tau_p = c[L.C_TAU]
    pe = path_eval(br, kd, cf, ns, tau_p)
    c1, c2, sp = path_curvature(pe[3], pe[4], pe[5], pe[6], pe[7], pe[8])
    e = target_errors(x, y, z, th, ps, u, v, w, pe)
    x1, y1, z1, psi_e, th_e, cpe, spe, cte, ste, a, b, h, cpf, spf, ctf, stf, ct, st = e
    vbar = math.sqrt(u * u + v * v + w * w)
    sdot = virtual_target_speed(vbar, cpe, cte, g[L.K5], x1)
    # integral LOS (off at σ = 0: y_eff = y1, z_eff = z1 exactly)
    s_y = g[L.ILOS_Y]
    s_z = g[L.ILOS_Z]
    y_eff = y1 + s_y * c[L.C_IY1]
    z_eff = z1 + s_z * c[L.C_IZ1]
    # cycle-triggered look-ahead (off at T_s = 0: the packed ε exactly)
    t_c = g[L.CYC_TS]
    fc = 1.0 + (g[L.CYC_F] - 1.0) * cycle_weight(g[L.CYC_S0], c[L.C_SAT]) if t_c > 0.0 else 1.0
    eps1 = g[L.EPS1] * fc
    eps2 = g[L.EPS2] * fc
    dpsi, Ay, dAy = los_yaw(g[L.K1], eps1, y_eff)
    dth, Az, dAz = los_pitch(g[L.K2], eps2, z_eff)

    m_u, m_v, m_w, m_q, m_r, m_ur, m_uq = masses(Pm)
    d_u, d_v, d_w, d_q, d_r = damping(Pm, u, v, w, q, r, th)
    vdm, wdm = sway_heave_accel(Pm, u, v, w, q, r, th)

    # speed law (26) with the filtered coordination speed (40)
    vd_cmd = coordination_speed(
        g[L.V_D], g[L.COORD_SIGN], g[L.KC], coord_err, g[L.V_MIN], g[L.V_MAX]
    )
    vdf = c[L.C_VDF]
    vdf_dot = (vd_cmd - vdf) / g[L.COORD_TAU]
    vbar_dot_des = vdf_dot - g[L.K8] * (vbar - vdf)
    Tx = speed_law(m_u, d_u, u, v, w, vbar, vbar_dot_des, vdm, wdm, g[L.U_GUARD])
    Tx = saturate(Tx, g[L.LIM_TX])
    udot = (Tx - d_u) / m_u  # from the thrust actually commanded

    beta_dot, alpha_dot = sideslip_rates(udot, vdm, wdm, q, a, b, h, v, ct, st, vbar)
    xd, yd, zd, thd, psd = kinematics(th, ps, u, v, w, q, r)
    y1dot, z1dot = error_rates(
        xd, yd, zd, pe[3], pe[4], pe[5], sp, sdot, c1, c2, cpf, spf, ctf, stf, x1, y1, z1
    )
    # the deadband reads the filtered errors (the raw ones without a filter, T_f = 0)
    t_f = g[L.ILOS_TF]
    yf = c[L.C_YF] if t_f > 0.0 else y1
    zf = c[L.C_ZF] if t_f > 0.0 else z1
    hy = ilos_deadband(g[L.ILOS_DEAD], yf)
    hz = ilos_deadband(g[L.ILOS_DEAD], zf)
    # the settle test compares a faster filtered copy with y_f (off at T_s = 0)
    t_s = g[L.ILOS_TS]
    yq = c[L.C_YQ]
    zq = c[L.C_ZQ]
    sy = ilos_zone(g[L.ILOS_SETTLE], yq - yf) if t_s > 0.0 else 1.0
    sz = ilos_zone(g[L.ILOS_SETTLE], zq - zf) if t_s > 0.0 else 1.0
    yi_dot = (
        ilos_rate(eps1, y1, y_eff)
        * ilos_zone(g[L.ILOS_BAND], y1)
        * ilos_zone(g[L.ILOS_RATE_BAND], y1dot)
        * hy
        * sy
        - (1.0 - hy) * c[L.C_IY1] / g[L.ILOS_LEAK]
    )
    zi_dot = (
        ilos_rate(eps2, z1, z_eff)
        * ilos_zone(g[L.ILOS_BAND], z1)
        * ilos_zone(g[L.ILOS_RATE_BAND], z1dot)
        * hz
        * sz
        - (1.0 - hz) * c[L.C_IZ1] / g[L.ILOS_LEAK]
    )
    dpsi_dot = los_yaw_rate(dAy, Ay, y1dot + s_y * yi_dot)
    dth_dot = los_pitch_rate(dAz, Az, z1dot + s_z * zi_dot)

    r1 = yaw_rate_law(ct, g[L.K3], psi_e, dpsi, beta_dot, c1, sdot, dpsi_dot)
    q1 = pitch_rate_law(g[L.K4], th_e, dth, c2, sdot, dth_dot, alpha_dot)
    if t_c > 0.0:
        cap = g[L.RATE_CAP]
        at_cap = 1.0 if (abs(r1) >= cap or abs(q1) >= cap) else 0.0
        c[L.C_SAT] += dt * (at_cap - c[L.C_SAT]) / t_c
    r1 = saturate(r1, g[L.RATE_CAP])
    q1 = saturate(q1, g[L.RATE_CAP])

    # dynamic-surface command filters
    r1f = c[L.C_R1F]
    q1f = c[L.C_Q1F]
    r1f_dot = (r1 - r1f) / g[L.TAU_F]
    q1f_dot = (q1 - q1f) / g[L.TAU_F]
    Mz = surface_moment(m_r, r1f_dot, g[L.K6], r, r1f, d_r)
    My = surface_moment(m_q, q1f_dot, g[L.K7], q, q1f, d_q)
    if g[L.CROSS] != 0.0:
        # backstepping cross terms cancelling (ψ_e − δψ) ε_r / cθ and (θ_e − δθ) ε_q in V̇
        Mz -= m_r * (psi_e - dpsi) / ct
        My -= m_q * (th_e - dth)
    My = saturate(My, g[L.LIM_MY])
    Mz = saturate(Mz, g[L.LIM_MZ])

    # forward-Euler update of the controller's own states
    c[L.C_R1F] = r1f + dt * r1f_dot
    c[L.C_Q1F] = q1f + dt * q1f_dot
    c[L.C_VDF] = vdf + dt * vdf_dot
    if s_y != 0.0:
        c[L.C_IY1] += dt * yi_dot
    if s_z != 0.0:
        c[L.C_IZ1] += dt * zi_dot
    if t_f > 0.0:
        c[L.C_YF] = yf + dt * (y1 - yf) / t_f
        c[L.C_ZF] = zf + dt * (z1 - zf) / t_f
    if t_s > 0.0:
        c[L.C_YQ] = yq + dt * (y1 - yq) / t_s
        c[L.C_ZQ] = zq + dt * (z1 - zq) / t_s
    advance_target(c, diag, dt, tau_p, sdot, c1, c2, sp, e, Ay, Az, vdf, r1, q1)
    return Tx, My, Mz
