"""The reference-control phase of one environment (compiled), written once.

:func:`control_phase` is what the simulator's step kernel (:mod:`uuv_marl.kernel`) runs
after the RK4 step, and what :class:`~uuv_marl.control.policy.ReferenceController` runs
on the state you pass it: the exact γ of every vehicle, the coordination error
(D⁻¹Lγ)_i of eq. (37) from the γ each vehicle uses (:func:`uuv_marl.coordination.coordination_error_i`),
then the reference law on each vehicle's *measured* state (:func:`measure`) → τ_ref.
"""

from __future__ import annotations

from numba import njit

from uuv_marl.control import layout as L
from uuv_marl.control.guard import pitch_guard, surge_guard
from uuv_marl.control.observer import nav_observer
from uuv_marl.control.paper import paper_control
from uuv_marl.control.pid import pid_control
from uuv_marl.coordination import coordination_error_i

__all__ = ["measure", "gamma_states", "vehicle_control", "control_phase"]


@njit(cache=True, inline="always")
def measure(e, n, nz, sigma, use_noise):
    """The measured state (x, y, z, θ, ψ, u, v, w, q, r): the true η ``e`` and ν ``n``,
    plus ``sigma[k] * nz[k]`` (``nz`` standard normals) when ``use_noise``.  The one
    measurement-noise model: the controller and the observation both call it."""
    if use_noise:
        return (
            e[0] + sigma[0] * nz[0], e[1] + sigma[1] * nz[1], e[2] + sigma[2] * nz[2],
            e[3] + sigma[3] * nz[3], e[4] + sigma[4] * nz[4], n[0] + sigma[5] * nz[5],
            n[1] + sigma[6] * nz[6], n[2] + sigma[7] * nz[7], n[3] + sigma[8] * nz[8],
            n[4] + sigma[9] * nz[9],
        )  # fmt: skip
    return e[0], e[1], e[2], e[3], e[4], n[0], n[1], n[2], n[3], n[4]


@njit(cache=True, inline="always")
def gamma_states(C, G, out):
    """``out[j]`` = γ_j = s_j / ℓ_j of every vehicle (``C`` (N, NC) one environment)."""
    for j in range(C.shape[0]):
        out[j] = C[j, L.C_S] / G[j, L.ELL]


@njit(cache=True, inline="always")
def vehicle_control(b, i, eta, nu, C, D, Pm, G, bank, ce, sensor, ctrl_kind, dt, tau_ref):
    """Reference controller on vehicle i's measured state (``sensor`` = (noise, sigma,
    use_noise, applied τ), ``bank`` = the path bank's (breaks, kinds, coef, nseg)); advances
    ``C[b, i]``, writes ``D[b, i]`` and ``tau_ref[b, i]``.  The pitch and surge guards
    (:mod:`uuv_marl.control.guard`) act on the paper law only."""
    br, kd, cf, ns = bank
    noise, sigma, use_noise, tau_app = sensor
    mx, my, mz, mth, mps, mu, mv, mw, mq, mr = measure(
        eta[b, i], nu[b, i], noise[b, i], sigma, use_noise
    )
    if G[i, L.OBS_WP] > 0.0:
        mx, my, mz, mth, mps, mu, mv, mw, mq, mr = nav_observer(
            Pm, G[i], C[b, i], tau_app[b, i], dt, mx, my, mz, mth, mps, mu, mv, mw, mq, mr
        )
    if ctrl_kind == L.CTRL_PID:
        Tx, My, Mz = pid_control(
            Pm, G[i], C[b, i], mx, my, mz, mth, mps, mu, mv, mw, mq, mr, ce[b, i],
            br[i], kd[i], cf[i], ns[i], dt, D[b, i],
        )  # fmt: skip
    else:
        Tx, My, Mz = paper_control(
            Pm, G[i], C[b, i], mx, my, mz, mth, mps, mu, mv, mw, mq, mr, ce[b, i],
            br[i], kd[i], cf[i], ns[i], dt, D[b, i],
        )  # fmt: skip
        My = pitch_guard(My, mth, G[i])
        Tx = surge_guard(Tx, mu, G[i])
    tr = tau_ref[b, i]
    tr[0] = Tx
    tr[1] = My
    tr[2] = Mz


@njit(cache=True, inline="always")
def control_phase(b, eta, nu, C, D, Pm, G, bank, graph, recv, use_recv, gam, ce, sensor,
                  ctrl_kind, dt, tau_ref):  # fmt: skip
    """The control phase of environment ``b``: γ_j into ``gam[b]``, (D⁻¹Lγ)_i into
    ``ce[b, i]`` from the γ_j vehicle i received (``recv[b, i]`` if ``use_recv``, else the
    exact ``gam[b]``), then :func:`vehicle_control` of every vehicle → ``tau_ref[b]``.
    ``graph`` = (A, deg)."""
    A, deg = graph
    N = eta.shape[1]
    g = gam[b]
    gamma_states(C[b], G, g)
    for i in range(N):
        seen = recv[b, i] if use_recv else g
        ce[b, i] = coordination_error_i(i, g[i], seen, A, deg)
    for i in range(N):
        vehicle_control(b, i, eta, nu, C, D, Pm, G, bank, ce, sensor, ctrl_kind, dt, tau_ref)
