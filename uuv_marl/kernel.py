"""The fused, compiled batch step: composition → RK4 → measurement → controller.

One call advances every (environment, vehicle) pair by one 20 Hz control period.  It is
the only place that glues the per-equation kernels together, and it is what the batched
simulator, the PettingZoo env, the Gymnasium envs and the SB3 VecEnv all call.
"""

from __future__ import annotations

from numba import njit, prange

from uuv_marl.control import layout as L
from uuv_marl.control.paper import paper_control
from uuv_marl.control.pid import pid_control
from uuv_marl.dynamics import rk4_vehicle
from uuv_marl.residual import compose_component


@njit(cache=True, inline="always")
def _vehicle_control(b, i, eta, nu, C, D, Pm, G, br, kd, cf, ns, ce, noise, sigma, ctrl_kind, dt,
                     tau_ref, use_noise):  # fmt: skip
    """Reference controller on vehicle i's *measured* state; writes τ_ref and diagnostics."""
    e = eta[b, i]
    n = nu[b, i]
    if use_noise:
        nz = noise[b, i]
        mx = e[0] + sigma[0] * nz[0]
        my = e[1] + sigma[1] * nz[1]
        mz = e[2] + sigma[2] * nz[2]
        mth = e[3] + sigma[3] * nz[3]
        mps = e[4] + sigma[4] * nz[4]
        mu = n[0] + sigma[5] * nz[5]
        mv = n[1] + sigma[6] * nz[6]
        mw = n[2] + sigma[7] * nz[7]
        mq = n[3] + sigma[8] * nz[8]
        mr = n[4] + sigma[9] * nz[9]
    else:
        mx, my, mz, mth, mps = e[0], e[1], e[2], e[3], e[4]
        mu, mv, mw, mq, mr = n[0], n[1], n[2], n[3], n[4]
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
    tr = tau_ref[b, i]
    tr[0] = Tx
    tr[1] = My
    tr[2] = Mz


@njit(cache=True, parallel=True)
def batch_step(
    eta, nu, C, D, Pplant, Pm, G, br, kd, cf, ns, A, deg, recv, use_recv, ce, noise, use_noise,
    sigma, cur, act, use_act, mode, alpha, tau_max, tau_lim, ctrl_kind, dt, tau_ref, tau_out,
    do_apply, do_control, active,
):  # fmt: skip
    """Advance all environments in place, in two phases per environment.

    Apply phase (``do_apply``): compose the action with the τ_ref computed at the current
    sample (:mod:`uuv_marl.residual`) into ``tau_out`` and advance the plant one RK4 step.
    Control phase (``do_control``): build (D⁻¹Lγ)_i from the received γ and run the
    reference controller on the (new) measured state, giving τ_ref for the next step.

    Shapes: η, ν (B, N, 5); C (B, N, NC); D (B, N, ND); Pplant (B, N, n_params);
    Pm (n_params,); G (N, NG); paths packed per vehicle; A (N, N); deg (N,);
    recv (B, N, N) the γ_j last received by i (used if ``use_recv``, else γ is exchanged
    ideally); ce (B, N) output (D⁻¹Lγ)_i; noise (B, N, 10) standard normals scaled by
    sigma (10,); cur (B, 3); act (B, N, 3); τ_ref and τ_out (B, N, 3); ``active`` (B,)
    bool, environments left untouched where False.
    """
    B = eta.shape[0]
    N = eta.shape[1]
    for b in prange(B):
        if not active[b]:
            continue
        if do_apply:
            for i in range(N):
                tr = tau_ref[b, i]
                to = tau_out[b, i]
                for j in range(3):
                    a = act[b, i, j] if use_act else 0.0
                    to[j] = compose_component(tr[j], a, mode, alpha, tau_max[j], tau_lim[j])
                rk4_vehicle(Pplant[b, i], eta[b, i], nu[b, i], to, cur[b], tau_lim, dt)
        if do_control:
            for i in range(N):
                gi = C[b, i, L.C_S] / G[i, L.ELL]
                acc = 0.0
                for j in range(N):
                    if A[i, j] != 0.0:
                        if use_recv:
                            acc += A[i, j] * recv[b, i, j]
                        else:
                            acc += A[i, j] * C[b, j, L.C_S] / G[j, L.ELL]
                ce[b, i] = gi - acc / deg[i] if deg[i] > 0.0 else 0.0
            for i in range(N):
                _vehicle_control(
                    b, i, eta, nu, C, D, Pm, G, br, kd, cf, ns, ce, noise, sigma, ctrl_kind, dt,
                    tau_ref, use_noise,
                )  # fmt: skip
