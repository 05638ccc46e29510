"""The fused, compiled batch step: disturbance processes → composition → RK4 → controller.

One call advances every (environment, vehicle) pair by one 20 Hz control period.  It is
the only place that glues the per-equation kernels together.  Per environment, in order
(:func:`env_processes`, :func:`env_apply`, :func:`env_control`, each switched by a flag):

1. ``do_proc``: the disturbance processes driven by random numbers drawn beforehand in
   Python (Gauss-Markov ocean current, communication delay line and dropout);
2. ``do_apply``: compose the action with τ_ref (:mod:`uuv_marl.residual`), one RK4 step;
3. ``do_control``: (D⁻¹Lγ)_i from the received γ, reference controller on the measured
   state → τ_ref for the next step; then (``do_proc``) t += dt, steps += 1.

These are inlined into two compiled loops over environments: the
simulator's :func:`_step_impl` here, and the environment layer's step
(:mod:`uuv_marl.envs.batch`), which adds rewards, failures, termination and observations
in the same call.  Each loop is one Python function compiled twice
(:func:`compile_twins`): with ``parallel=True`` (``prange`` over environments) and
serially (no thread-pool launch: faster for a handful of environments).  Environments are
independent, so both give bit-identical results.  With ``NUMBA_DISABLE_JIT=1`` the very
same code runs as plain Python.
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, prange
from numba.core.compiler import CompilerBase, DefaultPassBuilder

from uuv_marl.control import layout as L
from uuv_marl.control.guard import pitch_guard
from uuv_marl.control.paper import paper_control
from uuv_marl.control.pid import pid_control
from uuv_marl.dynamics import plant_params, rk4_vehicle
from uuv_marl.residual import compose_component

#: Failure causes (index = code).  0 means no failure.
FAILURES = ("", "non_finite_state", "pitch_limit", "path_distance", "path_end", "divergence")
F_OK, F_NONFINITE, F_PITCH, F_DISTANCE, F_END, F_DIVERGENCE = range(6)

#: Below this batch size the serial twin of the step kernel is used (measured on 2 cores:
#: the reference-count-free serial loop beats the thread-pool launch up to ~64 envs, and
#: beats it at every size when the other core is busy, e.g. during PPO updates).
PARALLEL_MIN_BATCH = 64


@njit(cache=True, inline="always")
def failure_code(e, n, d, c, path_tau_max, max_dist, max_pitch, max_speed, max_rate):
    """Failure code of one vehicle (η ``e``, ν ``n``, diagnostics ``d``, controller state
    ``c``); the most severe cause wins: non-finite > divergence > pitch > distance > path
    end.  Divergence: a body velocity |u|, |v|, |w| above ``max_speed`` (m/s) or a rate
    |q|, |r| above ``max_rate`` (rad/s), far outside what the vehicle can physically reach
    (the integration has blown up, or is about to)."""
    for j in range(5):
        if not (math.isfinite(e[j]) and math.isfinite(n[j])):
            return F_NONFINITE
    if (
        abs(n[0]) > max_speed
        or abs(n[1]) > max_speed
        or abs(n[2]) > max_speed
        or abs(n[3]) > max_rate
        or abs(n[4]) > max_rate
    ):
        return F_DIVERGENCE
    if abs(e[3]) >= max_pitch:
        return F_PITCH
    dist = math.sqrt(d[L.D_X1] * d[L.D_X1] + d[L.D_Y1] * d[L.D_Y1] + d[L.D_Z1] * d[L.D_Z1])
    if dist > max_dist:
        return F_DISTANCE
    if c[L.C_TAU] > path_tau_max:
        return F_END
    return F_OK


@njit(cache=True)
def failure_codes(eta, nu, D, C, path_tau_max, max_dist, max_pitch, max_speed, max_rate, out):
    """Fill ``out`` (B, N) int64 with :func:`failure_code` of every vehicle."""
    for b in range(eta.shape[0]):
        for i in range(eta.shape[1]):
            out[b, i] = failure_code(
                eta[b, i], nu[b, i], D[b, i], C[b, i], path_tau_max[i], max_dist, max_pitch,
                max_speed, max_rate,
            )  # fmt: skip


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
        My = pitch_guard(My, mth, G[i])
    tr = tau_ref[b, i]
    tr[0] = Tx
    tr[1] = My
    tr[2] = Mz


@njit(cache=True, inline="always")
def env_processes(b, C, A, ell, recv, use_recv, cur, cur_mean, gm, gm_z, gm_c1, gm_c2, use_gm,
                  hist, drop, dropout):  # fmt: skip
    """Phase 1 for environment ``b``: Gauss-Markov current (gm ← gm + (−gm c1 + c2 z),
    cur = cur_mean + gm) and the γ delay line / dropout into ``recv``."""
    N = recv.shape[1]
    if use_gm:
        for k in range(2):
            g = gm[b, k]
            g = g + (-g * gm_c1 + gm_c2 * gm_z[b, k])
            gm[b, k] = g
            cur[b, k] = cur_mean[b, k] + g
    if use_recv:
        # γ broadcast now arrives len(hist) - 1 steps later, unless the link drops it
        nd = hist.shape[0] - 1
        for k in range(nd, 0, -1):
            for j in range(N):
                hist[k, b, j] = hist[k - 1, b, j]
        for j in range(N):
            hist[0, b, j] = C[b, j, L.C_S] / ell[j]
        for i in range(N):
            for j in range(N):
                if A[i, j] > 0 and (dropout <= 0.0 or drop[b, i, j] >= dropout):
                    recv[b, i, j] = hist[nd, b, j]


@njit(cache=True, inline="always")
def env_apply(b, eta, nu, Pplant, cur, act, use_act, mode, alpha, tau_max, tau_lim, dt, tau_ref,
              tau_out, write_act):  # fmt: skip
    """Phase 2 for environment ``b``: compose (action clipped to [−1, 1]) and one RK4 step.
    ``write_act``: also store the clipped action (0 if not ``use_act``) back into ``act``."""
    for i in range(eta.shape[1]):
        tr = tau_ref[b, i]
        to = tau_out[b, i]
        for j in range(3):
            a = act[b, i, j] if use_act else 0.0
            if a > 1.0:
                a = 1.0
            elif a < -1.0:
                a = -1.0
            if write_act:
                act[b, i, j] = a
            to[j] = compose_component(tr[j], a, mode, alpha, tau_max[j], tau_lim[j])
        rk4_vehicle(plant_params(Pplant, b, i), eta[b, i], nu[b, i], to, cur[b], tau_lim, dt)


@njit(cache=True, inline="always")
def env_control(b, eta, nu, C, D, Pm, G, br, kd, cf, ns, A, deg, recv, use_recv, ce, noise,
                use_noise, sigma, ctrl_kind, dt, tau_ref):  # fmt: skip
    """Phase 3 for environment ``b``: (D⁻¹Lγ)_i, then the reference controller → τ_ref."""
    N = eta.shape[1]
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


def _step_impl(
    eta, nu, C, D, Pplant, Pm, G, br, kd, cf, ns, A, deg, ell, recv, use_recv, ce, noise,
    use_noise, sigma, cur, cur_mean, gm, gm_z, gm_c1, gm_c2, use_gm, hist, drop, dropout, act,
    use_act, mode, alpha, tau_max, tau_lim, ctrl_kind, dt, tau_ref, tau_out, t, steps,
    do_proc, do_apply, do_control, active,
):  # fmt: skip
    """Advance (or just re-measure) every ``active`` environment in place: phases 1-3 of
    the module docstring, then (``do_proc``) t += dt, steps += 1.

    Shapes: η, ν (B, N, 5); C (B, N, NC); D (B, N, ND); Pplant (B, N, n_params) or
    (1, 1, n_params) shared;
    Pm (n_params,); G (N, NG); paths packed per vehicle (br, kd, cf, ns); A (N, N);
    deg, ell (N,); recv (B, N, N) the γ_j last received by i (used if ``use_recv``, else γ
    is exchanged ideally); ce (B, N) output (D⁻¹Lγ)_i; noise (B, N, 10) standard normals
    scaled by sigma (10,); cur, cur_mean (B, 3); gm, gm_z (B, 2) current Gauss-Markov
    state and its normals; hist (delay+1, B, N) γ delay line; drop (B, N, N) uniforms for
    the link dropout probability ``dropout``; act (B, N, 3) actions; τ_ref and τ_out
    (B, N, 3); t (B,) float, steps (B,) int64; ``active`` (B,) bool, environments left
    untouched where False.
    """
    for b in prange(eta.shape[0]):
        if not active[b]:
            continue
        if do_proc:
            env_processes(b, C, A, ell, recv, use_recv, cur, cur_mean, gm, gm_z, gm_c1, gm_c2,
                          use_gm, hist, drop, dropout)  # fmt: skip
        if do_apply:
            env_apply(b, eta, nu, Pplant, cur, act, use_act, mode, alpha, tau_max, tau_lim, dt,
                      tau_ref, tau_out, False)  # fmt: skip
        if do_control:
            env_control(b, eta, nu, C, D, Pm, G, br, kd, cf, ns, A, deg, recv, use_recv, ce,
                        noise, use_noise, sigma, ctrl_kind, dt, tau_ref)  # fmt: skip
        if do_proc:
            t[b] += dt
            steps[b] += 1


def _named_copy(fn, name):
    """``fn`` under another ``__qualname__``, so its numba cache files are its own (the
    cache index is keyed by name and line, not by the ``parallel`` flag)."""
    f = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    f.__qualname__ = name
    f.__doc__ = fn.__doc__
    f.__module__ = fn.__module__
    return f


class _NoAliasCompiler(CompilerBase):
    """Standard nopython pipeline with ``noalias`` array arguments.

    parallel=True already compiles the prange body this way (numba marks the outlined
    gufunc's arrays noalias when the body creates no aliases); without it the serial twin
    is ~1.7x slower per environment.  The kernel never receives overlapping arrays.
    """

    def define_pipelines(self):
        self.state.flags.noalias = True
        return [DefaultPassBuilder.define_nopython_pipeline(self.state)]


def compile_twins(fn, name: str):
    """(parallel, serial) compilations of the Python function ``fn`` (see module doc)."""
    # Both twins: numpy error model (no zero-division checks) and no reference counting
    # (NRT off: the kernels allocate nothing, and the incref / decref pairs of every array
    # view made the serial loop ~2x slower per environment; in the parallel one both
    # threads also contend for the same atomic reference counts).  Measured at 4096 envs
    # on 2 cores: ~10 % from the error model, ~10 % from NRT off.
    par = njit(cache=True, parallel=True, error_model="numpy", _nrt=False)(
        _named_copy(fn, f"{name}_parallel")
    )
    # The serial twin also gets noalias arrays (parallel=True gives its outlined body that).
    ser = njit(cache=True, error_model="numpy", pipeline_class=_NoAliasCompiler, _nrt=False)(
        _named_copy(fn, f"{name}_seq")
    )
    return par, ser


step_parallel, step_serial = compile_twins(_step_impl, "step")


def pick(twins, batch_size: int):
    """The twin to use for ``batch_size`` environments."""
    return twins[1] if batch_size < PARALLEL_MIN_BATCH else twins[0]


def step_kernel(batch_size: int):
    """The twin of the simulator step kernel to use for ``batch_size`` environments."""
    return pick((step_parallel, step_serial), batch_size)


_DUMMY: dict = {}


def _dummies():
    if not _DUMMY:
        _DUMMY.update(
            t=np.zeros(1),
            cur_mean=np.zeros((1, 3)),
            gm=np.zeros((1, 2)),
            gm_z=np.zeros((1, 2)),
            hist=np.zeros((1, 1, 1)),
            drop=np.zeros((1, 1, 1)),
            steps=np.zeros(1, dtype=np.int64),
        )
    return _DUMMY


def batch_step(
    eta, nu, C, D, Pplant, Pm, G, br, kd, cf, ns, A, deg, recv, use_recv, ce, noise, use_noise,
    sigma, cur, act, use_act, mode, alpha, tau_max, tau_lim, ctrl_kind, dt, tau_ref, tau_out,
    do_apply, do_control, active,
):  # fmt: skip
    """Apply and/or control phases only (no disturbance processes).

    Kept for callers of the original two-phase kernel; :class:`uuv_marl.sim.BatchSim`
    calls the step kernels directly.
    """
    d = _dummies()
    step_kernel(eta.shape[0])(
        eta, nu, C, D, Pplant, Pm, G, br, kd, cf, ns, A, deg, G[:, L.ELL].copy(), recv,
        use_recv, ce, noise, use_noise, sigma, cur, d["cur_mean"], d["gm"], d["gm_z"], 0.0, 0.0,
        False, d["hist"], d["drop"], 0.0, act, use_act, mode, alpha, tau_max, tau_lim,
        ctrl_kind, dt, tau_ref, tau_out, d["t"], d["steps"], False, do_apply, do_control, active,
    )  # fmt: skip
