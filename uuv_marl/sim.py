"""Batched closed-loop simulator over ``(batch, n_vehicles)`` and the closed-loop runner.

:class:`BatchSim` owns the plant state, the reference controller's internal state and every
disturbance process (measurement noise, ocean current, plant-model mismatch, actuator
limits, communication dropout and delay).  All randomness is drawn from the
``numpy.random.Generator`` passed to :meth:`BatchSim.reset` / :meth:`BatchSim.step`, in a
fixed order, so the same seed gives bit-identical trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uuv_marl import kernel as K
from uuv_marl import params as P_
from uuv_marl.control import layout as L
from uuv_marl.graph import CommGraph
from uuv_marl.kernel import (  # noqa: F401  (FAILURES, F_* are re-exported)
    F_DISTANCE,
    F_DIVERGENCE,
    F_END,
    F_NONFINITE,
    F_OK,
    F_PITCH,
    FAILURES,
    NO_OUTPUTS,
    StepOutputs,
    failure_codes,
    pick,
)
from uuv_marl.paths import Path, PathBank
from uuv_marl.paths import build_paths as _build_paths
from uuv_marl.residual import MODES, TAU_MAX, check_alpha, check_tau_max
from uuv_marl.scenario import Scenario, load_scenario
from uuv_marl.validators import _int


def build_paths(scenario: Scenario) -> list[Path]:
    """The path of every vehicle of ``scenario`` (:func:`uuv_marl.paths.build_paths`)."""
    return _build_paths(scenario.vehicles)


class BatchSim:
    """B independent copies of a scenario, each with N vehicles.

    Arrays (all float64, C-contiguous, updated in place): ``eta``/``nu`` (B, N, 5),
    ``ctrl`` (B, N, NC) controller states, ``diag`` (B, N, ND) diagnostics of the last
    step, ``tau_ref``/``tau`` (B, N, 3) reference and applied control of the last step.
    ``Pplant`` holds the plant parameters: (B, N, n_params) when the scenario randomises
    them (``disturbances.mismatch.p > 0``), else (1, 1, n_params) shared by every vehicle
    (:func:`uuv_marl.dynamics.plant_params` picks the row; 224 fewer bytes per vehicle to
    stream each step).

    Checked at construction (ValueError naming the argument): ``batch_size`` an integer
    >= 1, ``controller`` a known law, ``alpha`` in [0, :data:`~uuv_marl.residual.ALPHA_MAX`],
    ``tau_max`` three finite numbers > 0, ``gains`` (if given) a numeric (N, NG) array
    without NaN that meets the LOS condition (:func:`uuv_marl.control.layout.check_gains`).
    """

    def __init__(
        self,
        scenario: Scenario | str,
        batch_size: int = 1,
        controller: str = "paper",
        alpha: float = 1.0,
        tau_max=TAU_MAX,
        gains: np.ndarray | None = None,
        pid_gains: dict | None = None,
    ):
        sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
        if controller not in L.CONTROLLERS:
            raise ValueError(
                f"controller: unknown {controller!r}; allowed: {sorted(L.CONTROLLERS)}"
            )
        self.scenario = sc
        self.B = B = _int(batch_size, "batch_size", ge=1)
        self.N = N = sc.n_vehicles
        self.dt = sc.dt
        self.controller = controller
        self.ctrl_kind = L.CONTROLLERS[controller]
        self._alpha = check_alpha(alpha)
        self.tau_max = check_tau_max(tau_max)
        if gains is not None:
            gains = L.check_gains(gains, N)
        self.paths = build_paths(sc)
        self.bank = PathBank(self.paths)
        self.graph = CommGraph(np.asarray(sc.coordination.adjacency))
        self.A = np.ascontiguousarray(self.graph.A)
        self.deg = np.ascontiguousarray(self.graph.degree)
        self.Pm = P_.get_params(sc.params).to_array()
        self.G = np.ascontiguousarray(L.pack_gains(sc, pid_gains) if gains is None else gains)
        d = sc.disturbances
        self.tau_lim = (
            np.array([d.limits.T_x, d.limits.M_y, d.limits.M_z])
            if d.limits.enabled
            else np.full(3, np.inf)
        )
        nz = d.noise
        self.use_noise = bool(nz.enabled)
        self.sigma = np.array([nz.pos] * 3 + [nz.ang] * 2 + [nz.lin] * 3 + [nz.rate] * 2)
        self.use_recv = d.comm.dropout > 0.0 or d.comm.delay > 0
        self.eta = np.zeros((B, N, 5))
        self.nu = np.zeros((B, N, 5))
        self.ctrl = np.zeros((B, N, L.NC))
        self.diag = np.zeros((B, N, L.ND))
        self._per_vehicle_params = d.mismatch.p > 0
        if self._per_vehicle_params:
            self.Pplant = np.zeros((B, N, P_.N_PARAMS))
        else:
            self.Pplant = np.ascontiguousarray(self.Pm, dtype=np.float64).reshape(1, 1, -1).copy()
        self.cur = np.zeros((B, 3))
        self.cur_mean = np.zeros((B, 3))
        self.gm = np.zeros((B, 2))
        self.recv = np.zeros((B, N, N))
        self.gamma_hist = np.zeros((d.comm.delay + 1, B, N))
        self.tau_ref = np.zeros((B, N, 3))
        self.tau = np.zeros((B, N, 3))
        self.ce = np.zeros((B, N))
        self._all = np.ones(B, dtype=np.bool_)
        self.noise = np.zeros((B, N, 10))
        self._zero_act = np.zeros((B, N, 3))
        self.ell = np.array([v.path_scale for v in sc.vehicles])
        self.t = np.zeros(B)
        self.steps = np.zeros(B, dtype=np.int64)
        self._eta0 = np.array([v.eta0 for v in sc.vehicles], dtype=np.float64)
        self._nu0 = np.array([v.nu0 for v in sc.vehicles], dtype=np.float64)
        self._tau0 = np.array(
            [p.tau_of_s(v.s0) for p, v in zip(self.paths, sc.vehicles, strict=True)], dtype=float
        )
        self._s0 = np.array([v.s0 for v in sc.vehicles], dtype=np.float64)
        #: Pitch-angle bound of the episode (rad), a failure above it.
        self.max_pitch = float(np.deg2rad(sc.episode.max_pitch_deg))
        self.max_dist = float(sc.episode.max_path_distance)
        self.max_speed = float(sc.episode.max_speed)
        self.max_rate = float(sc.episode.max_rate)
        # per-step process constants and preallocated random-number buffers
        cu = d.current
        self._use_gm = bool(cu.enabled and cu.gm_sigma > 0)
        self._gm_c1 = float(self.dt / cu.gm_tau) if self._use_gm else 0.0
        self._gm_c2 = (
            float(cu.gm_sigma * np.sqrt(2.0 * self.dt / cu.gm_tau)) if self._use_gm else 0.0
        )
        self._gm_z = np.zeros((B, 2))
        self._dropout = float(d.comm.dropout)
        self._drop = np.zeros((B, N, N) if self._dropout > 0 else (1, 1, 1))
        self._gam = np.zeros((B, N))  # the kernel's γ_j scratch
        # the fused step's grouped arguments (the arrays are updated in place), as plain
        # tuples: numba's dispatcher types those in C, NamedTuples in Python (~4 µs a step)
        self._S = K.plain(K.State(
            self.eta, self.nu, self.ctrl, self.diag, self.Pplant, self.cur, self.cur_mean,
            self.gm, self.recv, self.gamma_hist, self.ce, self._gam, self.tau_ref, self.tau,
        ))  # fmt: skip
        self._R = K.plain(K.Draws(self.noise, self._gm_z, self._drop))
        self._model = K.plain(K.Model(self.Pm, self.G, self.sigma, self.tau_max, self.tau_lim))
        b = self.bank
        self._bank = K.plain(K.Bank(b.breaks, b.kinds, b.coef, b.nseg))
        self._graph = K.plain(K.Graph(self.A, self.deg, self.ell))
        cfg = np.zeros(K.N_CFG)
        cfg[K.K_DT] = self.dt
        cfg[K.K_ALPHA] = self._alpha
        cfg[K.K_GM_C1] = self._gm_c1
        cfg[K.K_GM_C2] = self._gm_c2
        cfg[K.K_DROPOUT] = self._dropout
        self._cfg = cfg
        self._flags = np.zeros(K.N_FLAGS, dtype=np.int64)
        self._flags[K.I_RECV] = self.use_recv
        self._flags[K.I_NOISE] = self.use_noise
        self._flags[K.I_GM] = self._use_gm
        self._flags[K.I_CTRL] = self.ctrl_kind
        self._flag_sets: dict = {}
        # the outputs stage of the last call and its kernel arguments (see _call)
        self._bound: tuple = (self, None)

    @property
    def alpha(self) -> float:
        """Residual scale α of the composition rule (settable: the next step uses it)."""
        return self._alpha

    @alpha.setter
    def alpha(self, value: float) -> None:
        self._alpha = float(value)
        self._cfg[K.K_ALPHA] = self._alpha

    # ------------------------------------------------------------------ reset
    def reset(self, rng: np.random.Generator, envs=None, outputs: StepOutputs | None = None):
        """Reset all environments (or the boolean/int index ``envs``) drawing from ``rng``.

        ``outputs`` (optional, :class:`~uuv_marl.kernel.StepOutputs`): an outputs stage
        run in the same compiled call, observing only (the environment layer's
        observations of the reset environments)."""
        idx = np.arange(self.B) if envs is None else np.arange(self.B)[envs]
        k = idx.shape[0]
        if k == 0:
            return
        N = self.N
        d = self.scenario.disturbances
        eta = np.broadcast_to(self._eta0, (k, N, 5)).copy()
        if d.init.pos > 0:
            eta[:, :, :3] += rng.uniform(-d.init.pos, d.init.pos, (k, N, 3))
        if d.init.heading_deg > 0:
            h = np.deg2rad(d.init.heading_deg)
            eta[:, :, 4] += rng.uniform(-h, h, (k, N))
        nu = np.broadcast_to(self._nu0, (k, N, 5)).copy()
        if self._per_vehicle_params:
            Pp = np.broadcast_to(self.Pm, (k, N, P_.N_PARAMS)).copy()
            p = d.mismatch.p
            Pp[:, :, P_.HYDRO_INDICES] *= rng.uniform(1 - p, 1 + p, (k, N, P_.HYDRO_INDICES.size))
            self.Pplant[idx] = Pp
        cur = np.zeros((k, 3))
        if d.current.enabled:
            if d.current.direction is None:
                ang = rng.uniform(-np.pi, np.pi, k)
            else:
                ang = np.full(k, d.current.direction)
            cur[:, 0] = d.current.speed * np.cos(ang)
            cur[:, 1] = d.current.speed * np.sin(ang)
        C = np.zeros((k, N, L.NC))
        L.init_controller_state(C, self._tau0, self._s0, nu, self.scenario.coordination.v_D)
        self.eta[idx] = eta
        self.nu[idx] = nu
        self.cur_mean[idx] = cur
        self.cur[idx] = cur
        self.gm[idx] = 0.0
        self.ctrl[idx] = C
        self.diag[idx] = 0.0
        self.tau_ref[idx] = 0.0
        self.tau[idx] = 0.0
        gam = self._s0 / self.ell
        self.gamma_hist[:, idx, :] = gam
        self.recv[idx] = gam[None, None, :]
        self.t[idx] = 0.0
        self.steps[idx] = 0
        if self.use_noise:
            self.noise[idx] = rng.standard_normal((k, N, 10))
        active = np.zeros(self.B, dtype=np.bool_)
        active[idx] = True
        self._call(self._zero_act, False, 0, False, active, outputs)

    # ------------------------------------------------------------------ step
    @property
    def gamma(self) -> np.ndarray:
        """Coordination states γ_i = s_i / ℓ_i, (B, N)."""
        return self.ctrl[:, :, L.C_S] / self.ell

    def step(
        self,
        rng: np.random.Generator,
        action: np.ndarray | None = None,
        mode: str = "reference",
        outputs: StepOutputs | None = None,
    ):
        """Advance every environment by one control period ``dt``.

        The τ_ref computed at the current sample is composed with ``action`` (B, N, 3) in
        [−1, 1] according to ``mode`` ("reference", "residual" or "direct", see
        :mod:`uuv_marl.residual`) and applied over the step; then the new state is measured
        and the reference controller computes the next τ_ref.  Random draws, in order:
        current (Gauss-Markov), measurement noise, communication dropout.

        ``outputs`` (optional, :class:`~uuv_marl.kernel.StepOutputs`): an outputs stage
        run in the same compiled call after the step (the environment layer's rewards,
        terminations and observations); it also stores the clipped action back into
        ``action``, which must then be a C-contiguous float64 array.
        """
        if action is None:
            act, use_act = self._zero_act, False
        else:
            act, use_act = np.ascontiguousarray(action, dtype=np.float64), True
        if self._use_gm:
            rng.standard_normal(out=self._gm_z)
        if self.use_noise:
            rng.standard_normal(out=self.noise)
        if self.use_recv and self._dropout > 0:
            rng.random(out=self._drop)
        self._call(act, use_act, MODES[mode], True, self._all, outputs)

    def _call(self, act, use_act, mode, step: bool, active, outputs) -> None:
        """One fused kernel call: a step (phases 1-3) or a reset's re-measurement (phase 3
        only), then the outputs stage if any (scoring on steps, observing always).

        Per call only the action, the flag vector and the active mask vary: the twin and
        the outputs' argument groups are unpacked once per ``outputs`` object (the
        environment layer passes the same one until it allocates new buffers), the flag
        vectors once per kind of call."""
        key = (use_act, mode, step, outputs is not None)
        f = self._flag_sets.get(key)
        if f is None:  # one flag vector per kind of call, built once
            f = self._flags.copy()
            f[K.I_ACT] = use_act
            f[K.I_MODE] = mode
            f[K.I_PROC] = step
            f[K.I_APPLY] = step
            f[K.I_CONTROL] = True
            f[K.I_SCORE] = step and outputs is not None
            f[K.I_OBSERVE] = outputs is not None
            self._flag_sets[key] = f
        bound = self._bound
        if bound[0] is not outputs:
            o = NO_OUTPUTS if outputs is None else outputs
            bound = (outputs, pick(o.twins, self.B), o.arrays, o.ends[0], o.ends[1], o.config)
            self._bound = bound  # (holds ``outputs``: its identity stays unique)
        _, fn, arrays, end0, end1, config = bound
        fn(
            self._S, act, self._R, self._model, self._bank, self._graph, self._cfg, f, active,
            self.t, self.steps, arrays, end0, end1, config,
        )  # fmt: skip

    def failures(self) -> np.ndarray:
        """Failure code per (env, vehicle) for the current state; see ``FAILURES``."""
        code = np.zeros((self.B, self.N), dtype=np.int64)
        failure_codes(
            self.eta, self.nu, self.diag, self.ctrl, self.bank.tau_max, self.max_dist,
            self.max_pitch, self.max_speed, self.max_rate, code,
        )  # fmt: skip
        return code


@dataclass
class Trajectory:
    """A recorded closed-loop run of one environment (see ``uuv_marl.metrics``)."""

    scenario: Scenario
    paths: list
    controller: str
    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    control: np.ndarray
    tau_ref: np.ndarray
    path_tau: np.ndarray
    s: np.ndarray
    gamma: np.ndarray
    vbar_d: np.ndarray
    errors: np.ndarray
    los_arg: np.ndarray
    aborted: bool = False
    abort_reason: str | None = None
    abort_time: float | None = None
    extra: dict = field(default_factory=dict)


def run_closed_loop(
    scenario: Scenario | str,
    controller: str = "paper",
    seed: int = 0,
    progress: bool = False,
    t_end: float | None = None,
    policy=None,
    mode: str = "reference",
    sim: BatchSim | None = None,
) -> Trajectory:
    """Simulate one environment of ``scenario`` and record everything.

    ``policy`` (optional) maps the simulator to a residual/direct action (1, N, 3) each
    step, composed according to ``mode``.  Sample k holds the state at t_k and the control
    computed from it; the run aborts (``aborted=True``) on any failure cause.
    """
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    sim = sim or BatchSim(sc, 1, controller)
    rng = np.random.default_rng(seed)
    sim.reset(rng)
    n_steps = int(round((sc.duration if t_end is None else t_end) / sc.dt))
    N = sim.N
    T = n_steps + 1
    rec = {
        "eta": np.full((T, N, 5), np.nan),
        "nu": np.full((T, N, 5), np.nan),
        "control": np.zeros((T, N, 3)),
        "tau_ref": np.zeros((T, N, 3)),
        "path_tau": np.zeros((T, N)),
        "s": np.zeros((T, N)),
        "vbar_d": np.zeros((T, N)),
        "errors": np.zeros((T, N, 5)),
        "los_arg": np.zeros((T, N, 2)),
    }
    it = range(n_steps)
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc=f"{sc.name} [{controller}]", unit="step", mininterval=0.5)
    aborted, reason, t_abort, last = False, None, None, n_steps

    def record(k):
        rec["eta"][k] = sim.eta[0]
        rec["nu"][k] = sim.nu[0]
        rec["path_tau"][k] = sim.diag[0, :, L.D_TAU]
        rec["s"][k] = sim.diag[0, :, L.D_S]
        rec["tau_ref"][k] = sim.tau_ref[0]
        rec["vbar_d"][k] = sim.diag[0, :, L.D_VBARD]
        rec["errors"][k] = sim.diag[0, :, L.D_X1 : L.D_THE + 1]
        rec["los_arg"][k] = sim.diag[0, :, L.D_AY : L.D_AZ + 1]

    for k in it:
        record(k)
        action = None if policy is None else policy(sim)
        sim.step(rng, action, mode if policy is not None else "reference")
        rec["control"][k] = sim.tau[0]
        code = sim.failures()[0]
        if code.any():
            aborted = True
            worst = int(code.max())
            bad = ", ".join(str(i + 1) for i in np.nonzero(code == worst)[0])
            reason = f"{FAILURES[worst]} (vehicles {bad})"
            t_abort = float((k + 1) * sc.dt)
            last = k
            if worst != F_NONFINITE:  # keep the last, still finite state
                last = k + 1
                record(k + 1)
            break
    else:
        record(n_steps)
    Tn = last + 1
    if Tn >= 2:  # the control at the final sample is computed but never applied
        rec["control"][Tn - 1] = rec["control"][Tn - 2]
    out = {k: v[:Tn] for k, v in rec.items()}
    return Trajectory(
        scenario=sc,
        paths=sim.paths,
        controller=controller,
        t=np.arange(Tn) * sc.dt,
        gamma=out["s"] / sim.ell,
        aborted=aborted,
        abort_reason=reason,
        abort_time=t_abort,
        **out,
    )
