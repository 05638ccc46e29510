"""Opt-in safety terms on the reference law: the pitch-attitude guard and the surge guard.

Not in the paper.  The corrected law has no limit on the pitch it commands: with a large
vertical error, a large heading error (a vehicle turning round) and tight actuator limits,
the LOS pitch loop can drive the body pitch θ to the episode's pitch limit (80°) within
2-3 s, and the episode fails.  Practical depth autopilots limit the commanded pitch; this
guard does the equivalent on the moment:

    M_y ← M_y − sign(θ) · min(1, (|θ| − θ_g) / Δθ) · M_g     for |θ| > θ_g,

with θ the *measured* pitch, θ_g the guard angle, Δθ the ramp width and M_g the guard
moment (``G[i, PG_TH]``, ``G[i, PG_W]``, ``G[i, PG_M]``; packed by
:func:`uuv_marl.control.layout.pack_gains` with θ_g = ∞, i.e. off, so every scenario and
every golden result is unchanged).  Below θ_g the law is untouched: the guard does not move
the law's equilibrium or change its behaviour near the path.  ``uuv-marl tune`` can switch
it on (``pitch_guard_deg`` in a tune JSON, see :func:`uuv_marl.rl.tune.apply_gains`).

Surge guard.  The speed law (26) controls the *total* speed v̄ through the surge u, and
divides by u (guarded at ``u_guard``): when sway and heave are large, reaching v̄_d asks
for u → 0 and below, where the law's sign flips and it keeps braking, and moving
backwards the LOS yaw loop is unstable (traced in ``agents/generalist/README.md``).  The
guard keeps the surge thrust from braking below a floor:

    T_x ← max(T_x, min(1, (u_g − u) / Δu) · T_g)     for u < u_g,

with u the *measured* surge, u_g the floor, Δu the ramp width and T_g the guard thrust
(``G[i, SG_U]``, ``G[i, SG_W]``, ``G[i, SG_T]``; off by default, u_g = −∞).  Above the
floor the law is untouched.  Switched on by ``surge_guard_mps`` in a tune JSON.
"""

from __future__ import annotations

import math

from numba import njit

from uuv_marl.control import layout as L

__all__ = ["pitch_guard", "surge_guard"]


@njit(cache=True, inline="always")
def pitch_guard(My, theta, g):
    """The guarded pitch moment for the law's ``My`` at measured pitch ``theta`` (rad),
    with the guard settings of the vehicle's packed gains row ``g`` (module doc)."""
    th0 = g[L.PG_TH]
    a = abs(theta)
    if not a > th0:  # also for θ_g = ∞ (off)
        return My
    ex = (a - th0) / g[L.PG_W]
    if ex > 1.0:
        ex = 1.0
    return My - math.copysign(ex * g[L.PG_M], theta)


@njit(cache=True, inline="always")
def surge_guard(Tx, u, g):
    """The guarded surge thrust for the law's ``Tx`` at measured surge ``u`` (m/s), with
    the guard settings of the vehicle's packed gains row ``g`` (module doc)."""
    u0 = g[L.SG_U]
    if not u < u0:  # also for u_g = -inf (off)
        return Tx
    ex = (u0 - u) / g[L.SG_W]
    if ex > 1.0:
        ex = 1.0
    floor = ex * g[L.SG_T]
    return Tx if Tx > floor else floor
