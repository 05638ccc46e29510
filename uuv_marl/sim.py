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
    failure_codes,
    step_kernel,
)
from uuv_marl.paths import Path, PathBank, make_path
from uuv_marl.residual import MODES, TAU_MAX
from uuv_marl.scenario import Scenario, load_scenario


def build_paths(scenario: Scenario) -> list[Path]:
    return [
        make_path({"kind": v.path.kind, **v.path.as_dict()}, field=f"vehicles[{i}].path")
        for i, v in enumerate(scenario.vehicles)
    ]


class BatchSim:
    """B independent copies of a scenario, each with N vehicles.

    Arrays (all float64, C-contiguous, updated in place): ``eta``/``nu`` (B, N, 5),
    ``ctrl`` (B, N, NC) controller states, ``diag`` (B, N, ND) diagnostics of the last
    step, ``tau_ref``/``tau`` (B, N, 3) reference and applied control of the last step.
    ``Pplant`` holds the plant parameters: (B, N, n_params) when the scenario randomises
    them (``disturbances.mismatch.p > 0``), else (1, 1, n_params) shared by every vehicle
    (:func:`uuv_marl.dynamics.plant_params` picks the row; 224 fewer bytes per vehicle to
    stream each step).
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
        if int(batch_size) < 1:
            raise ValueError(f"batch_size: must be >= 1, got {batch_size}")
        self.scenario = sc
        self.B = B = int(batch_size)
        self.N = N = sc.n_vehicles
        self.dt = sc.dt
        self.controller = controller
        self.ctrl_kind = L.CONTROLLERS[controller]
        self.alpha = float(alpha)
        self.tau_max = np.asarray(tau_max, dtype=np.float64).copy()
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
        self.max_pitch = np.deg2rad(sc.episode.max_pitch_deg)
        # per-step process constants and preallocated random-number buffers
        self.max_dist = float(sc.episode.max_path_distance)
        self._max_pitch = float(self.max_pitch)
        self.max_speed = float(sc.episode.max_speed)
        self.max_rate = float(sc.episode.max_rate)
        cu = d.current
        self._use_gm = bool(cu.enabled and cu.gm_sigma > 0)
        self._gm_c1 = float(self.dt / cu.gm_tau) if self._use_gm else 0.0
        self._gm_c2 = (
            float(cu.gm_sigma * np.sqrt(2.0 * self.dt / cu.gm_tau)) if self._use_gm else 0.0
        )
        self._gm_z = np.zeros((B, 2))
        self._dropout = float(d.comm.dropout)
        self._drop = np.zeros((B, N, N) if self._dropout > 0 else (1, 1, 1))
        self._kern = step_kernel(B)
        self._env_kern = None
        self._envargs = ()

    def _attach_env(self, kernel, envargs: tuple) -> None:
        """Route env steps/resets through ``kernel``: the environment layer's fused step
        (:mod:`uuv_marl.envs.batch`), called with the simulator's arguments followed by
        ``(env_on, obs_on, *envargs)``."""
        self._env_kern = kernel
        self._envargs = envargs

    # ------------------------------------------------------------------ reset
    def reset(self, rng: np.random.Generator, envs=None) -> None:
        """Reset all environments (or the boolean/int index ``envs``) drawing from ``rng``."""
        self._reset(rng, envs, False)

    def _reset(self, rng, envs, observe: bool) -> None:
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
        C[:, :, L.C_TAU] = self._tau0
        C[:, :, L.C_S] = self._s0
        C[:, :, L.C_R1F] = nu[:, :, 4]
        C[:, :, L.C_Q1F] = nu[:, :, 3]
        C[:, :, L.C_VDF] = self.scenario.coordination.v_D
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
        self._call(self._zero_act, False, 0, False, False, True, active, False, observe)

    # ------------------------------------------------------------------ step
    @property
    def gamma(self) -> np.ndarray:
        """Coordination states γ_i = s_i / ℓ_i, (B, N)."""
        return self.ctrl[:, :, L.C_S] / self.ell

    def step(
        self, rng: np.random.Generator, action: np.ndarray | None = None, mode: str = "reference"
    ):
        """Advance every environment by one control period ``dt``.

        The τ_ref computed at the current sample is composed with ``action`` (B, N, 3) in
        [−1, 1] according to ``mode`` ("reference", "residual" or "direct", see
        :mod:`uuv_marl.residual`) and applied over the step; then the new state is measured
        and the reference controller computes the next τ_ref.  Random draws, in order:
        current (Gauss-Markov), measurement noise, communication dropout.
        """
        if action is None:
            self._advance(rng, self._zero_act, False, MODES[mode], False)
        else:
            act = np.ascontiguousarray(action, dtype=np.float64)
            self._advance(rng, act, True, MODES[mode], False)

    def _advance(self, rng, act, use_act: bool, mode: int, env_on: bool) -> None:
        """Draw this step's random numbers (in the documented order), then one kernel call."""
        if self._use_gm:
            rng.standard_normal(out=self._gm_z)
        if self.use_noise:
            rng.standard_normal(out=self.noise)
        if self.use_recv and self._dropout > 0:
            rng.random(out=self._drop)
        self._call(act, use_act, mode, True, True, True, self._all, env_on, env_on)

    def _call(self, act, use_act, mode, do_proc, do_apply, do_control, active, env_on, obs_on):
        args = (
            self.eta, self.nu, self.ctrl, self.diag, self.Pplant, self.Pm, self.G,
            self.bank.breaks, self.bank.kinds, self.bank.coef, self.bank.nseg, self.A, self.deg,
            self.ell, self.recv, self.use_recv, self.ce, self.noise, self.use_noise, self.sigma,
            self.cur, self.cur_mean, self.gm, self._gm_z, self._gm_c1, self._gm_c2, self._use_gm,
            self.gamma_hist, self._drop, self._dropout, act, use_act, mode, self.alpha,
            self.tau_max, self.tau_lim, self.ctrl_kind, self.dt, self.tau_ref, self.tau, self.t,
            self.steps, do_proc, do_apply, do_control, active,
        )  # fmt: skip
        if env_on or obs_on:
            self._env_kern(*args, env_on, obs_on, *self._envargs)
        else:
            self._kern(*args)

    def failures(self) -> np.ndarray:
        """Failure code per (env, vehicle) for the current state; see ``FAILURES``."""
        code = np.zeros((self.B, self.N), dtype=np.int64)
        failure_codes(
            self.eta, self.nu, self.diag, self.ctrl, self.bank.tau_max, self.max_dist,
            self._max_pitch, self.max_speed, self.max_rate, code,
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
