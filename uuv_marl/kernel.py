"""The fused, compiled batch step: disturbance processes → composition → RK4 → controller.

One call advances every (environment, vehicle) pair by one 20 Hz control period.  It is
the only place that glues the per-equation kernels together, and the phase sequence is
written once, in :func:`_env_impl`.  Per environment, in order (each switched by a flag):

1. processes (:func:`env_processes`): the disturbance processes driven by random numbers
   drawn beforehand in Python (Gauss-Markov ocean current, communication delay line and
   dropout);
2. apply (:func:`env_apply`): compose the action with τ_ref (:mod:`uuv_marl.residual`),
   one RK4 step;
3. control (:func:`uuv_marl.control.law.control_phase`): (D⁻¹Lγ)_i from the received γ,
   reference controller on the measured state → τ_ref for the next step; then (with
   phase 1) t += dt, steps += 1;
4. outputs: a stage bound when the step is compiled (:func:`compile_step`).  The
   simulator's own step (:data:`STEP`, :class:`uuv_marl.sim.BatchSim`) binds
   :func:`no_outputs`; the environment layer binds its rewards, failures, termination and
   observations (:func:`uuv_marl.envs.batch.env_outputs`) and hands them to
   :meth:`BatchSim.step <uuv_marl.sim.BatchSim.step>` as :class:`StepOutputs`, so the
   simulator never knows about environments.

Arguments are grouped (no function takes more than 20): the written arrays in
:class:`State`, this step's random numbers in :class:`Draws`, the read-only
:class:`Model`, :class:`Bank` (paths) and :class:`Graph` NamedTuples, a float
configuration vector (``K_*`` indices) and an int flag vector (``I_*``).  Every tuple is
unpacked into locals in :func:`_env_impl`, which runs outside any ``prange`` body: numba
loses writes through a tuple inside one, and reads through a tuple argument there are
several times slower.

Each compilation (:func:`compile_step`) compiles the body :func:`_env_impl` once and two
twins around it: a parallel one (``prange`` over environments) and a serial one (no
thread-pool launch: faster for a handful of environments).  Environments are independent,
so both give bit-identical results.  With ``NUMBA_DISABLE_JIT=1`` the very same code runs
as plain Python.
"""

from __future__ import annotations

import math
import types
from typing import NamedTuple

import numpy as np
from numba import njit, prange
from numba.core.compiler import CompilerBase, DefaultPassBuilder

from uuv_marl.control import layout as L
from uuv_marl.control.law import control_phase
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
def advance_clock(b, t, steps, dt):
    """t += dt, steps += 1 for environment ``b``."""
    t[b] += dt
    steps[b] += 1


# ---------------------------------------------------------------- kernel arguments
class State(NamedTuple):
    """The arrays the step writes (all C-contiguous, updated in place): η, ν (B, N, 5);
    C (B, N, NC); D (B, N, ND); Pplant (B, N, n_params) or (1, 1, n_params) shared; cur,
    cur_mean (B, 3); gm (B, 2) Gauss-Markov current state; recv (B, N, N) the γ_j last
    received by i; hist (delay+1, B, N) γ delay line; ce (B, N) (D⁻¹Lγ)_i; gam (B, N)
    γ_j scratch; τ_ref, τ_out (B, N, 3).  (The per-environment t and steps are
    arguments of their own: numba loses writes to a 1-D array taken from a tuple and
    indexed by the ``prange`` index.)"""

    eta: np.ndarray
    nu: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Pplant: np.ndarray
    cur: np.ndarray
    cur_mean: np.ndarray
    gm: np.ndarray
    recv: np.ndarray
    hist: np.ndarray
    ce: np.ndarray
    gam: np.ndarray
    tau_ref: np.ndarray
    tau_out: np.ndarray


class Draws(NamedTuple):
    """This step's random numbers (read-only in the kernel): noise (B, N, 10) standard
    normals of the measurement; gm_z (B, 2) normals of the current; drop (B, N, N) uniforms
    of the link dropout."""

    noise: np.ndarray
    gm_z: np.ndarray
    drop: np.ndarray


class Model(NamedTuple):
    """Read-only model: Pm (n_params,) the controller's nominal parameters; G (N, NG)
    packed gains; sigma (10,) measurement noise standard deviations; τ_max, τ_lim (3,)."""

    Pm: np.ndarray
    G: np.ndarray
    sigma: np.ndarray
    tau_max: np.ndarray
    tau_lim: np.ndarray


class Bank(NamedTuple):
    """Read-only path bank (:class:`~uuv_marl.paths.PathBank`), packed per vehicle."""

    breaks: np.ndarray
    kinds: np.ndarray
    coef: np.ndarray
    nseg: np.ndarray


class Graph(NamedTuple):
    """Read-only communication graph: A (N, N), in-degrees deg (N,), path scales ℓ (N,)."""

    A: np.ndarray
    deg: np.ndarray
    ell: np.ndarray


def plain(group: tuple) -> tuple:
    """``group`` (one of the NamedTuples above) as the plain tuple the kernel is called
    with: numba's dispatcher types a plain tuple of arrays in C, a NamedTuple in Python
    (about 4 µs more per call for the step's groups)."""
    return tuple(group)


#: Indices of the float configuration vector ``cfg``.
K_DT, K_ALPHA, K_GM_C1, K_GM_C2, K_DROPOUT = range(5)
N_CFG = 5
#: Indices of the int flag vector ``flags`` (0 / 1 unless noted).
I_RECV, I_NOISE, I_GM, I_ACT, I_MODE, I_CTRL = range(6)  # mode, ctrl: MODE_*, CTRL_* codes
I_PROC, I_APPLY, I_CONTROL, I_SCORE, I_OBSERVE = range(6, 11)  # the phases of this call
N_FLAGS = 11


@njit(cache=True, inline="always")
def no_outputs(b, view, model, bank, graph, gam, o0, o1, o2, o3, o4, o5, o6, e0, e1, config,
               score, observe):  # fmt: skip
    """The outputs stage of the simulator's own step: nothing."""
    return


#: The outputs stage :func:`_env_impl` calls; each compilation binds its own
#: (:func:`compile_step`).
OUTPUTS = no_outputs


def _env_impl(lo, hi, S, act, R, model, bank, graph, cfg, flags, active, t, steps, outputs,
              end0, end1, out_config):  # fmt: skip
    """Advance (or just re-measure) in place every ``active`` environment b in
    [``lo``, ``hi``): phases 1-3 of the module docstring (each switched by ``flags``),
    then t += dt, steps += 1 (with phase 1), then the outputs stage (``flags[I_SCORE]`` /
    ``flags[I_OBSERVE]``).

    ``S`` :class:`State`, ``act`` (B, N, 3) actions (the clipped ones are stored back when
    scoring), ``R`` :class:`Draws`, ``model`` :class:`Model`, ``bank`` :class:`Bank`,
    ``graph`` :class:`Graph`, ``cfg`` (N_CFG,) float, ``flags`` (N_FLAGS,) int64,
    ``active`` (B,) bool; the per-environment t (B,) float and steps (B,) int64.
    ``outputs``: the seven arrays (B, N, …) the outputs stage writes, ``end0``, ``end1``
    its two per-environment (B,) ones, ``out_config`` its read-only configuration (opaque
    here: the simulator passes :data:`NO_OUTPUTS`).

    It is compiled once per outputs stage (:func:`compile_step`), serially, as a function
    of its own that both twins call: the serial twin once over all environments, the
    parallel one once per environment inside its ``prange``.  The parallel compilation
    then only outlines a loop around one call (cold compile of the environment step's
    parallel twin 220 s → 6 s, measured 2026-12-24), and none of this runs inside a
    ``prange`` body, where numba loses writes through a tuple."""
    eta, nu, C, D, Pplant, cur, cur_mean, gm, recv, hist, ce, gam, tau_ref, tau_out = S
    noise, gm_z, drop = R
    Pm, G, sigma, tau_max, tau_lim = model
    br, kd, cf, ns = bank
    A, deg, ell = graph
    o0, o1, o2, o3, o4, o5, o6 = outputs
    dt = cfg[K_DT]
    alpha = cfg[K_ALPHA]
    gm_c1 = cfg[K_GM_C1]
    gm_c2 = cfg[K_GM_C2]
    dropout = cfg[K_DROPOUT]
    use_recv = flags[I_RECV] != 0
    use_noise = flags[I_NOISE] != 0
    use_gm = flags[I_GM] != 0
    use_act = flags[I_ACT] != 0
    mode = flags[I_MODE]
    ctrl_kind = flags[I_CTRL]
    do_proc = flags[I_PROC] != 0
    do_apply = flags[I_APPLY] != 0
    do_control = flags[I_CONTROL] != 0
    score = flags[I_SCORE] != 0
    observe = flags[I_OBSERVE] != 0
    for b in range(lo, hi):
        if not active[b]:
            continue
        if do_proc:
            env_processes(b, C, A, ell, recv, use_recv, cur, cur_mean, gm, gm_z, gm_c1, gm_c2,
                          use_gm, hist, drop, dropout)  # fmt: skip
        if do_apply:
            env_apply(b, eta, nu, Pplant, cur, act, use_act, mode, alpha, tau_max, tau_lim, dt,
                      tau_ref, tau_out, score)  # fmt: skip
        if do_control:
            control_phase(b, eta, nu, C, D, Pm, G, (br, kd, cf, ns), (A, deg), recv, use_recv,
                          gam, ce, (noise, sigma, use_noise, tau_out), ctrl_kind, dt, tau_ref)  # fmt: skip
        if do_proc:
            advance_clock(b, t, steps, dt)
        if score or observe:
            view = (eta, nu, C, D, ce, recv, act, tau_ref, tau_out, steps, noise, use_recv,
                    use_noise, dt)  # fmt: skip
            OUTPUTS(b, view, (Pm, G, sigma, tau_max, tau_lim), (br, kd, cf, ns), (A, deg, ell),
                    gam, o0, o1, o2, o3, o4, o5, o6, end0, end1, out_config, score,
                    observe)  # fmt: skip


#: The per-environment body the twins call; each compilation binds its own compiled copy
#: of :func:`_env_impl` (:func:`compile_step`).
ENV = _env_impl


def _step_parallel_impl(S, act, R, model, bank, graph, cfg, flags, active, t, steps, outputs,
                        end0, end1, out_config):  # fmt: skip
    """The parallel twin: :func:`_env_impl` (global ``ENV``) for one environment per
    ``prange`` iteration; arguments as there.  The tuples are only passed on, never indexed
    inside the loop."""
    for b in prange(active.shape[0]):
        # int64 bounds (the prange index is uint64), so ENV has one signature for both twins
        lo = np.int64(b)
        ENV(lo, lo + 1, S, act, R, model, bank, graph, cfg, flags, active, t, steps, outputs,
            end0, end1, out_config)  # fmt: skip


def _step_serial_impl(S, act, R, model, bank, graph, cfg, flags, active, t, steps, outputs,
                      end0, end1, out_config):  # fmt: skip
    """The serial twin: :func:`_env_impl` (global ``ENV``) once over all environments."""
    ENV(np.int64(0), np.int64(active.shape[0]), S, act, R, model, bank, graph, cfg, flags,
        active, t, steps, outputs, end0, end1, out_config)  # fmt: skip


def _named_copy(fn, name, env=None):
    """``fn`` under another ``__qualname__``, so its numba cache files are its own (the
    cache index is keyed by name and line, not by the ``parallel`` flag); ``env``: extra
    global names it sees (the outputs stage)."""
    glb = fn.__globals__ if not env else {**fn.__globals__, **env}
    f = types.FunctionType(fn.__code__, glb, name, fn.__defaults__, fn.__closure__)
    f.__qualname__ = name
    f.__doc__ = fn.__doc__
    f.__module__ = fn.__module__
    return f


class _NoAliasCompiler(CompilerBase):
    """Standard nopython pipeline with ``noalias`` array arguments.

    parallel=True already compiles the prange body this way (numba marks the outlined
    gufunc's arrays noalias when the body creates no aliases).  Measured gain for the serial
    twin in round 2 (B = 16, side by side): 1.02-1.04x; an earlier note of ~1.7x did not
    reproduce.  The kernel never receives overlapping arrays.
    """

    def define_pipelines(self):
        self.state.flags.noalias = True
        return [DefaultPassBuilder.define_nopython_pipeline(self.state)]


def compile_step(outputs, name: str, noalias: bool = True):
    """The (parallel, serial) twins of the fused step whose outputs stage is the compiled
    function ``outputs`` (same signature as :func:`no_outputs`, ``inline="always"``).
    ``name`` names the cache files: one name per outputs stage (and per ``noalias``).

    The body :func:`_env_impl` is compiled once, serially, with ``noalias`` array
    arguments (``noalias=False`` compiles it without, only to measure the flag's gain:
    ``uuv-marl bench``, ``serial_noalias_gain``); the twins are the loops around it.
    Everything is compiled with the numpy error model (no zero-division checks) and
    without reference counting (NRT off: the kernels allocate nothing, and the incref /
    decref pairs of every array view made the serial loop ~2x slower per environment; in
    the parallel one both threads also contend for the same atomic reference counts;
    measured at 4096 envs on 2 cores: ~10 % from the error model, ~10 % from NRT off)."""
    pipeline = {"pipeline_class": _NoAliasCompiler} if noalias else {}
    env = njit(cache=True, error_model="numpy", _nrt=False, **pipeline)(
        _named_copy(_env_impl, f"{name}_env", {"OUTPUTS": outputs})
    )
    glb = {"ENV": env}
    par = njit(cache=True, parallel=True, error_model="numpy", _nrt=False)(
        _named_copy(_step_parallel_impl, f"{name}_parallel", glb)
    )
    ser = njit(cache=True, error_model="numpy", _nrt=False, **pipeline)(
        _named_copy(_step_serial_impl, f"{name}_seq", glb)
    )
    return par, ser


#: The simulator's step: the fused step without outputs.
STEP = compile_step(no_outputs, "step")
step_parallel, step_serial = STEP


def pick(twins, batch_size: int):
    """The twin to use for ``batch_size`` environments."""
    return twins[1] if batch_size < PARALLEL_MIN_BATCH else twins[0]


def step_kernel(batch_size: int):
    """The twin of the simulator step kernel to use for ``batch_size`` environments."""
    return pick(STEP, batch_size)


class StepOutputs(NamedTuple):
    """An outputs stage for :meth:`uuv_marl.sim.BatchSim.step` / ``reset``: the twins of
    :func:`compile_step`, the seven (B, N, …) arrays it writes, its two (B,) ones and its
    read-only configuration."""

    twins: tuple
    arrays: tuple
    ends: tuple
    config: tuple


_d1 = np.zeros(1)
#: The outputs arguments of the simulator's own calls (never touched).
NO_OUTPUTS = StepOutputs(STEP, (_d1,) * 7, (_d1, _d1), (_d1,))
