"""Classical comparison autopilot for the paper's Fig. 9 ("traditional" controller).

A textbook decoupled autopilot on look-ahead LOS guidance, without the paper's
backstepping or sideslip/attack-angle compensation:

* guidance: ψ_d = ψ_F + atan(−y1/Δ), θ_d = θ_F + atan(z1/Δ) with look-ahead Δ
  (default 10 m), along the same virtual target (8) as the paper's law;
* heading PID: M_z = −k_p e_ψ − k_i ∫e_ψ − k_d r, e_ψ = wrap(ψ − ψ_d);
* depth/pitch PID: M_y = −k_p e_θ − k_i ∫e_θ − k_d q, e_θ = θ − θ_d;
* speed PI with drag feed-forward: T_x = −X_uu u|u| + k_p (u_d − u) + k_i ∫(u_d − u);
* "simple speed consensus": u_d = sat(v_D − k_c (D⁻¹Lγ)_i, v_min, v_max); k_c = 0
  disables coordination.

Gains (``layout.PID_DEFAULTS``, units SI: N·m/rad, N·m·s/rad, N/(m/s), ...):

=========  =======  ======================================================
gain       value    role
=========  =======  ======================================================
kp_psi     4000     heading proportional, N·m/rad
ki_psi     30       heading integral, N·m/(rad·s) (integrator clamped ±5)
kd_psi     8000     yaw-rate damping, N·m·s/rad
kp_theta   8000     pitch proportional, N·m/rad
ki_theta   60       pitch integral, N·m/(rad·s) (integrator clamped ±5)
kd_theta   4000     pitch-rate damping, N·m·s/rad
kp_u       1500     surge proportional, N/(m/s)
ki_u       100      surge integral, N/m (integrator clamped ±5)
lookahead  10       LOS look-ahead Δ, m
kc         1        speed-consensus gain, (m/s)/m
=========  =======  ======================================================

Tuning (by hand plus a small grid on paper_v0, completed model): the original
kp_psi = 1500, kd_psi = 3000, kp_theta = 3000 left UUV 1 weaving ±15 m around its path
at the 4.5 m/s speed clip for the whole run (the Munk moment grows with u², so the weak
heading loop could not hold it), which in turn held the other four at 1.5 m/s (spacing
error ≈ 20 m, never converging).  Raising the heading stiffness and damping
(kp_psi 4000, kd_psi 8000) and the pitch stiffness (kp_theta 8000) fixes it: on paper_v0
every UUV is within 0.5 m of its path from 69.0 s on, rms path distance after 150 s is
0.027 m (0.044 m with sensor noise), and the spacing error stays < 0.5 m from 51.7 s on.
There is no curvature feed-forward, so a small residual offset remains on curved paths.
"""

from __future__ import annotations

import math

from numba import njit

from uuv_marl import params as P_
from uuv_marl.control import layout as L
from uuv_marl.control.paper import advance_target, virtual_target_speed
from uuv_marl.dynamics import saturate
from uuv_marl.frame import target_errors, wrap
from uuv_marl.paths import path_eval, path_geometry


@njit(cache=True)
def pid_control(Pm, g, c, x, y, z, th, ps, u, v, w, q, r, coord_err, br, kd, cf, ns, dt, diag):
    """One step of the PID comparison autopilot; same signature as ``paper_control``."""
    tau_p = c[L.C_TAU]
    pe = path_eval(br, kd, cf, ns, tau_p)
    psi_f, th_f, c1, c2, sp = path_geometry(pe[3], pe[4], pe[5], pe[6], pe[7], pe[8])
    e = target_errors(x, y, z, th, ps, u, v, w, pe)
    x1, y1, z1, cpe, cte = e[0], e[1], e[2], e[5], e[7]
    vbar = math.sqrt(u * u + v * v + w * w)
    sdot = virtual_target_speed(vbar, cpe, cte, g[L.K5], x1)

    la = g[L.LOOKAHEAD]
    psi_d = psi_f + math.atan(-y1 / la)
    th_d = th_f + math.atan(z1 / la)
    e_psi = wrap(ps - psi_d)
    e_th = th - th_d
    Mz = -g[L.KP_PSI] * e_psi - g[L.KI_PSI] * c[L.C_IPSI] - g[L.KD_PSI] * r
    My = -g[L.KP_TH] * e_th - g[L.KI_TH] * c[L.C_ITH] - g[L.KD_TH] * q

    u_d = min(max(g[L.V_D] - g[L.KC_PID] * coord_err, g[L.V_MIN]), g[L.V_MAX])
    e_u = u_d - u
    Tx = -Pm[P_.X_UU] * u * abs(u) + g[L.KP_U] * e_u + g[L.KI_U] * c[L.C_IU]
    Tx = saturate(Tx, g[L.LIM_TX])
    My = saturate(My, g[L.LIM_MY])
    Mz = saturate(Mz, g[L.LIM_MZ])

    c[L.C_IPSI] = min(max(c[L.C_IPSI] + dt * e_psi, -5.0), 5.0)
    c[L.C_ITH] = min(max(c[L.C_ITH] + dt * e_th, -5.0), 5.0)
    c[L.C_IU] = min(max(c[L.C_IU] + dt * e_u, -5.0), 5.0)
    c[L.C_VDF] = u_d
    advance_target(c, diag, dt, tau_p, sdot, c1, c2, sp, e, 0.0, 0.0, u_d, 0.0, 0.0)
    return Tx, My, Mz
