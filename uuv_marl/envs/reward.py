"""Per-vehicle reward: a negative weighted cost (compiled).

With the *true* plant state at the vehicle's virtual target:

    cost = w_ct y1² + w_v z1² + w_at x1² + w_h ψ_e² + w_p θ_e² + w_c ((D⁻¹Lγ)_i)²
           + w_e Σ_j (τ_j / τ_max,j)²

and ``reward = −cost``.  Like Gymnasium MuJoCo's ``_get_rew``, every weighted term is
returned separately (``TERM_NAMES``) so that it reaches ``info["reward_terms"]``.

Bounded by construction: every reward of every step satisfies
``|reward| <= REWARD_BOUND`` (1e7, far inside float32's 3.4e38), whatever the state, the
weights or the episode length:

* each error (x1, y1, z1, ψ_e, θ_e, (D⁻¹Lγ)_i and every τ_j / τ_max,j) is clipped to
  ±``ERR_CLIP`` *before* it is squared (a NaN error counts as ``ERR_CLIP``);
* each weighted term is capped at ``TERM_CAP``, so the seven terms cost at most
  ``N_TERMS · TERM_CAP`` = 7e6;
* the failure penalty (``episode.failure_penalty`` per remaining step, see
  :func:`failure_penalty`) is capped at ``PENALTY_CAP`` = 3e6.

``N_TERMS · TERM_CAP + PENALTY_CAP == REWARD_BOUND``.  In a healthy episode none of the
caps binds (errors of metres and radians, penalties of ~1e5).
``energy_J`` (mechanical work |T_x u| + |M_y q| + |M_z r| over the step) and the saturation
flag are reported for evaluation but not used in the reward.
"""

from __future__ import annotations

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

#: Every per-step, per-vehicle reward satisfies ``|reward| <= REWARD_BOUND``.
REWARD_BOUND = 1e7
#: Each error is clipped to ±ERR_CLIP (m, rad or dimensionless) before it is squared.
ERR_CLIP = 1e3
#: Each weighted cost term is capped at TERM_CAP.
TERM_CAP = 1e6
#: The failure penalty is capped at PENALTY_CAP.
PENALTY_CAP = REWARD_BOUND - N_TERMS * TERM_CAP
assert PENALTY_CAP > 0


@njit(cache=True, inline="always")
def _sq_clipped(x):
    """min(|x|, ERR_CLIP)² (ERR_CLIP² for NaN)."""
    if not abs(x) <= ERR_CLIP:
        return ERR_CLIP * ERR_CLIP
    return x * x


@njit(cache=True, inline="always")
def failure_penalty(penalty, remaining):
    """Cost charged to every vehicle when its environment terminates by failure with
    ``remaining`` steps left: ``penalty · (remaining + 1)``, capped at ``PENALTY_CAP``
    (so ending early never pays, and the reward stays within ``REWARD_BOUND``)."""
    if remaining < 0:
        remaining = 0
    p = penalty * (remaining + 1)
    if not p <= PENALTY_CAP:
        p = PENALTY_CAP
    return p


def weight_vector(weights) -> np.ndarray:
    """Weights from a :class:`~uuv_marl.scenario.RewardWeights` in ``TERM_NAMES`` order."""
    return np.array([float(getattr(weights, k)) for k in TERM_NAMES])


@njit(cache=True, inline="always")
def vehicle_reward(
    b, i, eta, nu, D, bank, tau, inv_tau_max, tau_lim, w, dt, cerr, reward, terms, extra,
    exact_diag,
):  # fmt: skip
    """Reward, weighted terms and extras of vehicle ``i`` of environment ``b`` (see module);
    ``cerr`` its coordination error (D⁻¹Lγ)_i from the exact γ
    (:func:`uuv_marl.coordination.coordination_error_i`), ``bank`` = (breaks, kinds, coef, nseg).

    ``exact_diag``: the controller's diagnostics ``D[b, i]`` were computed this step from
    the *true* state (no sensor noise), at the same virtual target and with the same
    functions (:func:`uuv_marl.frame.target_errors`), so its errors are bit-identical to
    recomputing them here and are reused.
    """
    e = eta[b, i]
    n = nu[b, i]
    if exact_diag:
        d = D[b, i]
        x1, y1, z1, psi_e, th_e = d[L.D_X1], d[L.D_Y1], d[L.D_Z1], d[L.D_PSIE], d[L.D_THE]
    else:
        br, kd, cf, ns = bank
        t = D[b, i, L.D_TAU]
        pe = path_eval(br[i], kd[i], cf[i], ns[i], t)
        r = target_errors(e[0], e[1], e[2], e[3], e[4], n[0], n[1], n[2], pe)
        x1, y1, z1, psi_e, th_e = r[0], r[1], r[2], r[3], r[4]
    eff = 0.0
    sat = 0.0
    for j in range(3):
        eff += _sq_clipped(tau[b, i, j] * inv_tau_max[j])
        if abs(tau[b, i, j]) >= tau_lim[j] * (1.0 - 1e-9):
            sat = 1.0
    vals = (
        _sq_clipped(y1), _sq_clipped(z1), _sq_clipped(x1), _sq_clipped(psi_e),
        _sq_clipped(th_e), _sq_clipped(cerr), eff,
    )  # fmt: skip
    total = 0.0
    for k in range(7):
        v = w[k] * vals[k]
        if not v <= TERM_CAP:  # also catches NaN (w = 0 times an infinite error)
            v = TERM_CAP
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
