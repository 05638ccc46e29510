"""Per-vehicle observation assembly (compiled), shared by every environment API.

Each vehicle sees only local and neighbour information, as the paper assumes: its own
*measured* state (with sensor noise when enabled), its path-frame errors at its virtual
target, the path ahead, the coordination error built from the γ it has received, the
reference controller's τ_ref and its own previous action.

=====  ==========================  =====================================  =========
index  name                        definition                             scale
=====  ==========================  =====================================  =========
0-2    x1, y1, z1                  path-frame position error (m)          ÷ 10
3-4    sin ψ_e, cos ψ_e            heading error                          —
5-6    sin θ_e, cos θ_e            flight-path (pitch) error              —
7      u − v_D                     surge minus formation speed (m/s)      ÷ 1
8-9    v, w                        sway, heave (m/s)                      ÷ 0.5
10-11  q, r                        pitch, yaw rate (rad/s)                ÷ 0.2
12     v̄ − v̄_d                     speed error (m/s)                      ÷ 1
13-18  c1, c2 at +0, +10, +30 m    look-ahead curvature preview (1/m)     × 20
19     (D⁻¹Lγ)_i                   coordination error (m)                 ÷ 10
20-21  min, max_j (γ_i − γ_j)      progress relative to neighbours (m)    ÷ 10
22-24  τ_ref                       reference control                      ÷ τ_max
25-27  a_prev                      previous action                        —
28     t / T                       episode time fraction                  —
=====  ==========================  =====================================  =========

Every entry is clipped to [−10, 10]; non-finite values are replaced by 0, so observations
are never NaN even when the plant blows up (the episode then terminates).
"""

from __future__ import annotations

import math

from numba import njit

from uuv_marl.control import layout as L
from uuv_marl.paths import path_curvature, path_eval

OBS_DIM = 29
OBS_CLIP = 10.0
PREVIEW_M = (0.0, 10.0, 30.0)
OBS_NAMES = (
    ["x1", "y1", "z1", "sin_psi_e", "cos_psi_e", "sin_theta_e", "cos_theta_e"]
    + ["u_minus_vD", "v", "w", "q", "r", "speed_error"]
    + [f"{c}_ahead_{int(d)}m" for d in PREVIEW_M for c in ("c1", "c2")]
    + ["coord_error", "rel_progress_min", "rel_progress_max"]
    + ["tau_ref_Tx", "tau_ref_My", "tau_ref_Mz", "prev_a_Tx", "prev_a_My", "prev_a_Mz", "time"]
)
assert len(OBS_NAMES) == OBS_DIM


@njit(cache=True, inline="always")
def _put(o, k, x):
    """o[k] = x clipped to ±OBS_CLIP, non-finite → 0 (one well-predicted test per entry;
    min/max plus isfinite cost ~20 ns per vehicle-step)."""
    if not (-OBS_CLIP <= x <= OBS_CLIP):  # also catches NaN
        if not math.isfinite(x):
            x = 0.0
        elif x > 0.0:
            x = OBS_CLIP
        else:
            x = -OBS_CLIP
    o[k] = x


@njit(cache=True, inline="always")
def vehicle_observation(
    b, i, eta, nu, noise, sigma, use_noise, D, C, G, ce, recv, use_recv, A, br, kd, cf, ns,
    tau_ref, inv_tau_max, prev_act, tfrac_b, out,
):  # fmt: skip
    """Fill ``out[b, i]`` (OBS_DIM,) for vehicle ``i`` of environment ``b``; see module table."""
    N = eta.shape[1]
    o = out[b, i]
    d = D[b, i]
    n = nu[b, i]
    if use_noise:
        mu = n[0] + sigma[5] * noise[b, i, 5]
        mv = n[1] + sigma[6] * noise[b, i, 6]
        mw = n[2] + sigma[7] * noise[b, i, 7]
        mq = n[3] + sigma[8] * noise[b, i, 8]
        mr = n[4] + sigma[9] * noise[b, i, 9]
    else:
        mu, mv, mw, mq, mr = n[0], n[1], n[2], n[3], n[4]
    _put(o, 0, d[L.D_X1] * 0.1)
    _put(o, 1, d[L.D_Y1] * 0.1)
    _put(o, 2, d[L.D_Z1] * 0.1)
    _put(o, 3, d[L.D_SPSIE])
    _put(o, 4, d[L.D_CPSIE])
    _put(o, 5, d[L.D_STHE])
    _put(o, 6, d[L.D_CTHE])
    _put(o, 7, mu - G[i, L.V_D])
    _put(o, 8, mv / 0.5)
    _put(o, 9, mw / 0.5)
    _put(o, 10, mq * 5.0)
    _put(o, 11, mr * 5.0)
    _put(o, 12, math.sqrt(mu * mu + mv * mv + mw * mw) - d[L.D_VBARD])
    tau0 = d[L.D_TAU]
    sp = max(d[L.D_SP], 1e-9)
    for m in range(3):
        ahead = 0.0 if m == 0 else (10.0 if m == 1 else 30.0)
        if m == 0:  # at the target: the controller's path geometry of this sample
            c1, c2 = d[L.D_C1], d[L.D_C2]
        else:
            pa = path_eval(br[i], kd[i], cf[i], ns[i], tau0 + ahead / sp)
            ga = path_curvature(pa[3], pa[4], pa[5], pa[6], pa[7], pa[8])
            c1, c2 = ga[0], ga[1]
        _put(o, 13 + 2 * m, 20.0 * c1)
        _put(o, 14 + 2 * m, 20.0 * c2)
    _put(o, 19, ce[b, i] * 0.1)
    gi = C[b, i, L.C_S] / G[i, L.ELL]
    lo = math.inf
    hi = -math.inf
    for j in range(N):
        if A[i, j] != 0.0:
            gj = recv[b, i, j] if use_recv else C[b, j, L.C_S] / G[j, L.ELL]
            dg = gi - gj
            lo = min(lo, dg)
            hi = max(hi, dg)
    if lo > hi:
        lo = 0.0
        hi = 0.0
    _put(o, 20, lo * 0.1)
    _put(o, 21, hi * 0.1)
    for j in range(3):
        _put(o, 22 + j, tau_ref[b, i, j] * inv_tau_max[j])
        _put(o, 25 + j, prev_act[b, i, j])
    _put(o, 28, tfrac_b)
