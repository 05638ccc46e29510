"""Packed array layouts shared by the controller kernels and the batched simulator.

Gains are packed per vehicle into ``G[i, :]`` (float64), controller internal states into
``C[b, i, :]`` and per-step diagnostics into ``D[b, i, :]``.  ``inf`` disables a limit.
"""

from __future__ import annotations

import numpy as np

# ---- gains G (n_vehicles, NG)
K1, K2, K3, K4, K5, K6, K7, K8, EPS1, EPS2 = range(10)
RATE_CAP = 10  # cap on r1, q1 (rad/s)
TAU_F = 11  # dynamic-surface command filter time constant (s)
CROSS = 12  # 1.0 = include backstepping cross terms
U_GUARD = 13  # |u| guard in the speed law
COORD_SIGN = 14  # −1 corrected law (40); +1 the paper's printed sign
COORD_TAU = 15  # v̄_d filter time constant (s)
V_MIN = 16
V_MAX = 17
KC = 18  # K_i of the coordination law
V_D = 19  # nominal formation speed v_D
ELL = 20  # ℓ_i: γ_i = s_i / ℓ_i
LIM_TX, LIM_MY, LIM_MZ = 21, 22, 23  # actuator limits known to the controller
# PID comparison autopilot (uuv_marl.control.pid)
KP_PSI, KI_PSI, KD_PSI, KP_TH, KI_TH, KD_TH, KP_U, KI_U, LOOKAHEAD, KC_PID = range(24, 34)
# pitch-attitude guard (uuv_marl.control.guard): angle θ_g (rad, inf = off), ramp width
# Δθ (rad) and guard moment M_g (N·m)
PG_TH, PG_W, PG_M = 34, 35, 36
# surge guard (uuv_marl.control.guard): floor u_g (m/s, -inf = off), ramp width Δu (m/s)
# and guard thrust T_g (N)
SG_U, SG_W, SG_T = 37, 38, 39
# integral LOS (uuv_marl.control.paper.ilos_rate): integral gains σ_y, σ_z of the lateral
# and vertical LOS (0 = off, the paper's LOS)
ILOS_Y, ILOS_Z = 40, 41
# integrator zone of the integral LOS (uuv_marl.control.paper.ilos_zone): the integrators
# run at full rate for |error| <= b, fade out linearly to 0 at 2b (m; inf = no zone)
ILOS_BAND = 42
# settle gate of the integral LOS (uuv_marl.control.paper.ilos_zone on the error rate): full
# rate for |error rate| <= r, fading to 0 at 2r (m/s; inf = no gate)
ILOS_RATE_BAND = 43
# integrator input filter of the integral LOS (uuv_marl.control.paper.ilos_deadband): time
# constant T_f of the low-pass filtered errors y_f, z_f that the deadband reads (s; 0 = the
# raw errors), deadband d (m; 0 = none: the integrators run wherever the zones let them) and
# leak time constant T_l that empties the integrators inside the deadband (s; inf = no leak)
ILOS_TF, ILOS_DEAD, ILOS_LEAK = 44, 45, 46
# settle test of the integral LOS (uuv_marl.control.paper.ilos_zone on y_q − y_f): time
# constant T_s of a second, faster low-pass filter y_q, z_q of the errors (s; 0 = no test)
# and the band s (m): full rate for |y_q − y_f| <= s, fading to 0 at 2s
ILOS_TS, ILOS_SETTLE = 47, 48
# cycle-triggered look-ahead (uuv_marl.control.paper.cycle_weight): filter time constant T_s
# of the share s of time a rate command sat at the rate cap (s; 0 = off), the share s0 from
# which the LOS ε grow (full at 2 s0) and their factor f there
CYC_TS, CYC_S0, CYC_F = 49, 50, 51
# navigation observer (uuv_marl.control.observer): bandwidths ω_p of the position/attitude
# and ω_v of the velocity channels (rad/s; 0 = off), noise-gate threshold s (m; 0 = no gate:
# the estimate is always read) and its σ̂ filter time constant T_n (s), near-path band b
# of the filtered errors y_f, z_f (m; inf = no band)
OBS_WP, OBS_WV = 52, 53
OBS_SLO, OBS_TN = 54, 55
OBS_BAND = 56
NG = 57

# ---- controller state C (B, N, NC)
C_TAU, C_S, C_R1F, C_Q1F, C_VDF, C_IPSI, C_ITH, C_IU = range(8)
C_IY1, C_IZ1 = 8, 9  # integral-LOS states y_int, z_int (m) of the paper law
C_YF, C_ZF = 10, 11  # the integral LOS's low-pass filtered y1, z1 (m), read by its deadband
C_YQ, C_ZQ = 12, 13  # the same with the settle test's faster filter (m)
C_SAT = 14  # share of the last T_s seconds with a rate command at the cap (cycle look-ahead)
# navigation observer: estimate (x, y, z, θ, ψ, u, v, w, q, r), NED velocity bias (3),
# acceleration biases (u, v, w, q, r), attitude-rate biases (θ, ψ), on flag, the last two
# measured positions (6), the filtered noise statistic σ̂² and the sample count
C_OBS = 15
C_OBS_C = 25
C_OBS_B = 28
C_OBS_A = 33
C_OBS_ON = 35
C_OBS_M1 = 36
C_OBS_V = 42
C_OBS_K = 43
NC = 44

# ---- diagnostics D (B, N, ND)
D_X1, D_Y1, D_Z1, D_PSIE, D_THE, D_AY, D_AZ, D_VBARD, D_SDOT, D_R1, D_Q1 = range(11)
D_TAU, D_S = 11, 12  # virtual target τ_i and s_i used at this sample
D_CPSIE, D_SPSIE, D_CTHE, D_STHE = 13, 14, 15, 16  # cos/sin of ψ_e and θ_e (observations)
D_C1, D_C2, D_SP = 17, 18, 19  # path curvatures c1, c2 and |p′| at τ_i (observations)
ND = 20

CTRL_PAPER = 0
CTRL_PID = 1
CONTROLLERS = {"paper": CTRL_PAPER, "pid": CTRL_PID}

#: Default gains of the PID comparison autopilot (tuning notes in uuv_marl.control.pid).
PID_DEFAULTS = {
    "kp_psi": 4000.0,
    "ki_psi": 30.0,
    "kd_psi": 8000.0,
    "kp_theta": 8000.0,
    "ki_theta": 60.0,
    "kd_theta": 4000.0,
    "kp_u": 1500.0,
    "ki_u": 100.0,
    "lookahead": 10.0,
    "kc": 1.0,
}


def check_los_gains(G: np.ndarray) -> None:
    """Raise ValueError unless every row of the packed gains satisfies the LOS condition.

    The LOS angles (4)-(5) are δ = arcsin(∓k y/(y² + ε)); the argument's largest magnitude
    is k/(2√ε), so the arcsin is defined for every error only if k² ≤ 4ε (docs/controller.md).
    """
    G = np.asarray(G, dtype=np.float64)
    if G.ndim != 2 or G.shape[1] != NG:
        raise ValueError(f"gains: expected shape (n_vehicles, {NG}), got {G.shape}")
    for name, ename, ki, ei in (("k1", "eps1", K1, EPS1), ("k2", "eps2", K2, EPS2)):
        k = G[:, ki]
        e = G[:, ei]
        bad = ~(k * k <= 4.0 * e)  # NaN counts as bad
        if bad.any():
            i = int(np.nonzero(bad)[0][0])
            raise ValueError(
                f"controller.{name}: {name}²={k[i] * k[i]:g} must be <= 4*{ename}="
                f"{4.0 * e[i]:g} (LOS angle condition k² ≤ 4ε of eqs. (4)-(5), docs/controller.md; "
                f"vehicle {i})"
            )


def check_gains(gains, n_vehicles: int) -> np.ndarray:
    """Packed gains ``G`` as a float64 (n_vehicles, NG) array, checked, or ValueError naming ``gains``.

    A 1-d row of NG numbers is given to every vehicle. Checked: the shape, a numeric dtype,
    no NaN (inf is allowed: a disabled limit is packed as inf) and the LOS condition
    k² ≤ 4ε of :func:`check_los_gains`. Such arrays come from :func:`pack_gains` or
    :func:`uuv_marl.rl.tune.gains_from_json`.
    """
    G = np.asarray(gains)
    want = (n_vehicles, NG)
    if G.ndim == 1 and G.shape[0] == NG:
        G = np.broadcast_to(G, want)
    if G.shape != want or not np.issubdtype(G.dtype, np.number):
        raise ValueError(
            f"gains: expected a float array of shape {want} (one packed row per vehicle: "
            f"uuv_marl.control.layout.pack_gains, or uuv_marl.rl.tune.gains_from_json), "
            f"got {G.dtype} shape {G.shape}"
        )
    G = np.array(G, dtype=np.float64)
    if np.isnan(G).any():
        i, j = np.argwhere(np.isnan(G))[0]
        raise ValueError(f"gains: entry [{i}, {j}] is nan")
    check_los_gains(G)
    return G


def pack_gains(scenario, pid: dict | None = None) -> np.ndarray:
    """Pack a :class:`~uuv_marl.scenario.Scenario`'s gains into ``G`` (n_vehicles, NG).

    Raises ValueError naming ``controller.k1`` / ``controller.k2`` if the LOS condition
    k² ≤ 4ε is violated (guards gains built programmatically, bypassing the loader).
    """
    c = scenario.controller
    co = scenario.coordination
    lim = scenario.disturbances.limits
    n = scenario.n_vehicles
    pidg = dict(PID_DEFAULTS, **(pid or {}))
    G = np.zeros((n, NG))
    G[:, K1 : EPS2 + 1] = [c.k1, c.k2, c.k3, c.k4, c.k5, c.k6, c.k7, c.k8, c.eps1, c.eps2]
    G[:, RATE_CAP] = np.inf if c.rate_cap is None else c.rate_cap
    G[:, TAU_F] = c.tau_f
    G[:, CROSS] = 1.0 if c.cross_terms else 0.0
    G[:, U_GUARD] = c.u_guard
    G[:, COORD_SIGN] = c.coord_sign
    G[:, COORD_TAU] = c.coord_filter_tau
    G[:, V_MIN] = -np.inf if c.v_min is None else c.v_min
    G[:, V_MAX] = np.inf if c.v_max is None else c.v_max
    G[:, KC] = co.K
    G[:, V_D] = co.v_D
    G[:, ELL] = [v.path_scale for v in scenario.vehicles]
    if lim.enabled:
        G[:, LIM_TX : LIM_MZ + 1] = [lim.T_x, lim.M_y, lim.M_z]
    else:
        G[:, LIM_TX : LIM_MZ + 1] = np.inf
    G[:, KP_PSI : KC_PID + 1] = [
        pidg[k]
        for k in ("kp_psi", "ki_psi", "kd_psi", "kp_theta", "ki_theta", "kd_theta", "kp_u", "ki_u")
        + ("lookahead", "kc")
    ]
    G[:, PG_TH] = np.inf  # pitch guard off (uuv_marl.control.guard)
    G[:, PG_W] = 1.0
    G[:, PG_M] = 0.0
    G[:, SG_U] = -np.inf  # surge guard off (uuv_marl.control.guard)
    G[:, SG_W] = 1.0
    G[:, SG_T] = 0.0
    G[:, ILOS_Y] = 0.0  # integral LOS off (the paper's LOS (4)-(5))
    G[:, ILOS_Z] = 0.0
    G[:, ILOS_BAND] = np.inf  # no integrator zone
    G[:, ILOS_RATE_BAND] = np.inf  # no settle gate
    G[:, ILOS_TF] = 0.0  # the deadband reads the raw errors
    G[:, ILOS_DEAD] = 0.0  # no deadband
    G[:, ILOS_LEAK] = np.inf  # no leak
    G[:, ILOS_TS] = 0.0  # no settle test
    G[:, ILOS_SETTLE] = np.inf
    G[:, CYC_TS] = 0.0  # no cycle-triggered look-ahead
    G[:, CYC_S0] = 1.0
    G[:, CYC_F] = 1.0
    G[:, OBS_WP] = 0.0  # no navigation observer
    G[:, OBS_WV] = 0.0
    G[:, OBS_SLO] = 0.0
    G[:, OBS_TN] = 5.0
    G[:, OBS_BAND] = np.inf
    check_los_gains(G)
    return G


def init_controller_state(C: np.ndarray, path_tau, s, nu, v_D: float) -> None:
    """Initial controller state, in place: ``C`` (…, N, NC) is zeroed, the virtual targets
    start at path parameter ``path_tau`` and arc length ``s`` (N,), the r1 / q1 filters at
    the initial rates r(0), q(0) of ``nu`` (…, N, 5), the v̄_d filter at ``v_D`` and the
    integrators at zero.  Used by the simulator's reset and by
    :class:`~uuv_marl.control.policy.ReferenceController`."""
    C[...] = 0.0
    C[..., C_TAU] = path_tau
    C[..., C_S] = s
    C[..., C_R1F] = nu[..., 4]
    C[..., C_Q1F] = nu[..., 3]
    C[..., C_VDF] = v_D
