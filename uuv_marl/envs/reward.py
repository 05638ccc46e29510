"""Per-vehicle reward: a negative weighted cost (compiled).

With the *true* plant state at the vehicle's virtual target:

    cost = w_ct y1² + w_v z1² + w_at x1² + w_h ψ_e² + w_p θ_e² + w_c ((D⁻¹Lγ)_i)²
           + w_e Σ_j (τ_j / τ_max,j)²

and ``reward = −cost``.  Like Gymnasium MuJoCo's ``_get_rew``, every weighted term is
returned separately (``TERM_NAMES``) so that it reaches ``info["reward_terms"]``.
``energy_J`` (mechanical work |T_x u| + |M_y q| + |M_z r| over the step) and the saturation
flag are reported for evaluation but not used in the reward.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uuv_marl.control import layout as L
from uuv_marl.frame import target_errors
from uuv_marl.paths import path_eval

TERM_NAMES = (
    "cross_track",
    "vertical",
    "along_track",
    "heading",
    "pitch",
    "coordination",
    "energy",
)
N_TERMS = len(TERM_NAMES)
EXTRA_NAMES = ("energy_J", "saturated", "true_x1", "true_y1", "true_z1")


def weight_vector(weights) -> np.ndarray:
    """Weights from a :class:`~uuv_marl.scenario.RewardWeights` in ``TERM_NAMES`` order."""
    return np.array([float(getattr(weights, k)) for k in TERM_NAMES])


@njit(cache=True, inline="always")
def vehicle_reward(
    b, i, eta, nu, D, C, G, A, deg, br, kd, cf, ns, tau, inv_tau_max, tau_lim, w, dt, reward,
    terms, extra, exact_diag,
):  # fmt: skip
    """Reward, weighted terms and extras of vehicle ``i`` of environment ``b`` (see module).

    ``exact_diag``: the controller's diagnostics ``D[b, i]`` were computed this step from
    the *true* state (no sensor noise), at the same virtual target and with the same
    functions (:func:`uuv_marl.frame.target_errors`), so its errors are bit-identical to
    recomputing them here and are reused.
    """
    N = eta.shape[1]
    e = eta[b, i]
    n = nu[b, i]
    if exact_diag:
        d = D[b, i]
        x1, y1, z1, psi_e, th_e = d[L.D_X1], d[L.D_Y1], d[L.D_Z1], d[L.D_PSIE], d[L.D_THE]
    else:
        t = D[b, i, L.D_TAU]
        pe = path_eval(br[i], kd[i], cf[i], ns[i], t)
        r = target_errors(e[0], e[1], e[2], e[3], e[4], n[0], n[1], n[2], pe)
        x1, y1, z1, psi_e, th_e = r[0], r[1], r[2], r[3], r[4]
    gi = C[b, i, L.C_S] / G[i, L.ELL]
    acc = 0.0
    for j in range(N):
        if A[i, j] != 0.0:
            acc += C[b, j, L.C_S] / G[j, L.ELL]
    cerr = gi - acc / deg[i] if deg[i] > 0.0 else 0.0
    eff = 0.0
    sat = 0.0
    for j in range(3):
        r = tau[b, i, j] * inv_tau_max[j]
        eff += r * r
        if abs(tau[b, i, j]) >= tau_lim[j] * (1.0 - 1e-9):
            sat = 1.0
    vals = (y1 * y1, z1 * z1, x1 * x1, psi_e * psi_e, th_e * th_e, cerr * cerr, eff)
    total = 0.0
    for k in range(7):
        v = w[k] * vals[k]
        if not math.isfinite(v):
            v = 1e6
        terms[b, i, k] = -v
        total += v
    reward[b, i] = -total
    extra[b, i, 0] = dt * (
        abs(tau[b, i, 0] * n[0]) + abs(tau[b, i, 1] * n[3]) + abs(tau[b, i, 2] * n[4])
    )
    extra[b, i, 1] = sat
    extra[b, i, 2] = x1
    extra[b, i, 3] = y1
    extra[b, i, 4] = z1
