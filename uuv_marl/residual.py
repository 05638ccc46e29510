"""The single composition function for applied controls (docs/residual.md).

``τ = clip(τ_ref + α · a ⊙ τ_max, −τ_lim, τ_lim)`` in residual mode,
``τ = clip(a ⊙ τ_max, −τ_lim, τ_lim)`` in direct mode, and ``τ = clip(τ_ref)`` in
reference mode.  Actions are first clipped to [−1, 1].  The same kernel runs inside the
batched simulator, so training, evaluation and the CLI all apply actions identically.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uuv_marl.dynamics import saturate
from uuv_marl.validators import _arg_num, _arg_vec

MODE_REFERENCE = 0
MODE_RESIDUAL = 1
MODE_DIRECT = 2
MODES = {"reference": MODE_REFERENCE, "residual": MODE_RESIDUAL, "direct": MODE_DIRECT}

#: Default action scale τ_max = [T_x, M_y, M_z]: the realistic actuator limits of docs/model.md, Parameters.
TAU_MAX = np.array([2000.0, 5000.0, 5000.0])
#: Largest residual scale α the environments accept (a sanity bound, not a tuned value).
#: At α = 1 the residual spans ±τ_max, the realistic actuator limits; at α = 2 it reaches
#: any point of that box from any τ_ref inside it.  A residual spanning more than ten times
#: τ_max is far beyond anything the composition needs: most likely a typo (α = 1e9).
ALPHA_MAX = 10.0


def check_alpha(alpha, fld: str = "alpha") -> float:
    """``alpha`` as a float, or :class:`~uuv_marl.errors.ScenarioError` (a ValueError)
    naming ``fld`` and the allowed range [0, :data:`ALPHA_MAX`]."""
    return _arg_num(alpha, fld, "the residual scale α", ge=0.0, le=ALPHA_MAX)


def check_tau_max(tau_max, fld: str = "tau_max") -> np.ndarray:
    """``tau_max`` as a (3,) float64 array of finite numbers > 0 (T_x in N, M_y and M_z in
    N·m), or :class:`~uuv_marl.errors.ScenarioError` (a ValueError) naming ``fld``."""
    what = "the action scale τ_max = (T_x [N], M_y [N·m], M_z [N·m])"
    return np.array(_arg_vec(tau_max, fld, 3, what, gt=0.0), dtype=np.float64)


@njit(cache=True, inline="always")
def compose_component(tau_ref, a, mode, alpha, tau_max, tau_lim):
    """One control component of the composition rule (see module docstring)."""
    if a > 1.0:
        a = 1.0
    elif a < -1.0:
        a = -1.0
    if mode == MODE_RESIDUAL:
        t = tau_ref + alpha * a * tau_max
    elif mode == MODE_DIRECT:
        t = a * tau_max
    else:
        t = tau_ref
    return saturate(t, tau_lim)


def residual_scale(mode: str, alpha: float, tau_max) -> np.ndarray:
    """Per-component factor s with ``residual = s ⊙ a`` for the clipped action ``a``: the
    part of the composition rule the action adds (α τ_max residual, τ_max direct, 0
    reference)."""
    if mode not in MODES:
        raise ValueError(f"mode: unknown {mode!r}; allowed: {sorted(MODES)}")
    tm = np.asarray(tau_max, dtype=np.float64)
    if mode == "residual":
        return float(alpha) * tm
    if mode == "direct":
        return tm.copy()
    return np.zeros(3)


@njit(cache=True)
def _compose_many(tau_ref, act, mode, alpha, tau_max, tau_lim, out):
    for k in range(tau_ref.shape[0]):
        for j in range(3):
            out[k, j] = compose_component(
                tau_ref[k, j], act[k, j], mode, alpha, tau_max[j], tau_lim[j]
            )


def compose(
    tau_ref, action, mode="residual", alpha=1.0, tau_max=TAU_MAX, tau_lim=None
) -> np.ndarray:
    """Vectorised composition for arrays shaped (…, 3); see the module docstring."""
    tau_ref = np.asarray(tau_ref, dtype=np.float64)
    shape = np.broadcast_shapes(tau_ref.shape, np.shape(action))
    tr = np.ascontiguousarray(np.broadcast_to(tau_ref, shape).reshape(-1, 3))
    ac = np.ascontiguousarray(np.broadcast_to(np.asarray(action, np.float64), shape).reshape(-1, 3))
    lim = np.full(3, np.inf) if tau_lim is None else np.asarray(tau_lim, dtype=np.float64)
    out = np.empty_like(tr)
    _compose_many(tr, ac, MODES[mode], float(alpha), np.asarray(tau_max, np.float64), lim, out)
    return out.reshape(shape)
