"""The coordination error (D⁻¹Lγ)_i of eq. (37), written once (compiled).

``A[i, j] = 1`` when vehicle i receives γ_j (:class:`uuv_marl.graph.CommGraph`), d_i is
the in-degree of vehicle i.  Kept apart from :mod:`uuv_marl.graph` so that validating a
graph (loading a scenario) does not import numba.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["coordination_error_i", "relative_progress", "coordination_errors"]


@njit(cache=True, inline="always")
def coordination_error_i(i, gamma_i, gamma_seen, A, deg):
    """(D⁻¹Lγ)_i = γ_i − (1/d_i) Σ_j a_ij γ_j, row i of eq. (37); 0 without neighbours.

    ``gamma_seen[j]`` is the γ_j vehicle i uses (the one it received, or the exact one);
    only entries with ``A[i, j] ≠ 0`` are read.  The one implementation of the rule: the
    step kernel, the reward, :class:`~uuv_marl.control.policy.ReferenceController` and
    :meth:`uuv_marl.graph.CommGraph.coordination_error` all call it."""
    acc = 0.0
    for j in range(A.shape[1]):
        if A[i, j] != 0.0:
            acc += A[i, j] * gamma_seen[j]
    return gamma_i - acc / deg[i] if deg[i] > 0.0 else 0.0


@njit(cache=True, inline="always")
def relative_progress(i, gamma_i, gamma_seen, A):
    """(min_j, max_j) of γ_i − γ_j over the neighbours j of i (``gamma_seen`` as in
    :func:`coordination_error_i`); (0, 0) without neighbours."""
    lo = math.inf
    hi = -math.inf
    for j in range(A.shape[1]):
        if A[i, j] != 0.0:
            dg = gamma_i - gamma_seen[j]
            lo = min(lo, dg)
            hi = max(hi, dg)
    if lo > hi:
        lo = 0.0
        hi = 0.0
    return lo, hi


@njit(cache=True)
def coordination_errors(gamma, A, deg, out):  # pragma: no cover - compiled
    """``out[k, i]`` = (D⁻¹Lγ)_i of the exact γ ``gamma[k]`` (rows of (K, N))."""
    for k in range(gamma.shape[0]):
        for i in range(gamma.shape[1]):
            out[k, i] = coordination_error_i(i, gamma[k, i], gamma[k], A, deg)
