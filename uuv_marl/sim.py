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
from uuv_marl.kernel import batch_step
from uuv_marl.paths import Path, PathBank, make_path
from uuv_marl.residual import MODES, TAU_MAX
from uuv_marl.scenario import Scenario, load_scenario

#: Failure causes (index = code).  0 means no failure.
FAILURES = ("", "non_finite_state", "pitch_limit", "path_distance", "path_end")
F_OK, F_NONFINITE, F_PITCH, F_DISTANCE, F_END = range(5)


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
        self.Pplant = np.zeros((B, N, P_.N_PARAMS))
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

    # ------------------------------------------------------------------ reset
    def reset(self, rng: np.random.Generator, envs=None) -> None:
        """Reset all environments (or the boolean/int index ``envs``) drawing from ``rng``."""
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
        Pp = np.broadcast_to(self.Pm, (k, N, P_.N_PARAMS)).copy()
        if d.mismatch.p > 0:
            p = d.mismatch.p
            Pp[:, :, P_.HYDRO_INDICES] *= rng.uniform(1 - p, 1 + p, (k, N, P_.HYDRO_INDICES.size))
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
        self.Pplant[idx] = Pp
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
        self._kernel(None, "reference", False, True, active)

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
        d = self.scenario.disturbances
        if d.current.enabled and d.current.gm_sigma > 0:
            tau_c = d.current.gm_tau
            self.gm += -self.gm * (self.dt / tau_c) + d.current.gm_sigma * np.sqrt(
                2.0 * self.dt / tau_c
            ) * rng.standard_normal(self.gm.shape)
            self.cur[:, :2] = self.cur_mean[:, :2] + self.gm
        if self.use_noise:
            self.noise[...] = rng.standard_normal(self.noise.shape)
        if self.use_recv:
            # γ broadcast now arrives comm.delay steps later, unless the link drops it
            self.gamma_hist = np.roll(self.gamma_hist, 1, axis=0)
            self.gamma_hist[0] = self.gamma
            delivered = self.gamma_hist[-1]
            ok = np.broadcast_to(self.A > 0, self.recv.shape)
            if d.comm.dropout > 0:
                ok = ok & (rng.random(self.recv.shape) >= d.comm.dropout)
            np.copyto(self.recv, np.broadcast_to(delivered[:, None, :], self.recv.shape), where=ok)
        self._kernel(action, mode, True, True, self._all)
        self.t += self.dt
        self.steps += 1

    def _kernel(self, action, mode, do_apply, do_control, active):
        use_act = action is not None
        act = self._zero_act if action is None else action
        batch_step(
            self.eta, self.nu, self.ctrl, self.diag, self.Pplant, self.Pm, self.G,
            self.bank.breaks, self.bank.kinds, self.bank.coef, self.bank.nseg, self.A, self.deg,
            self.recv, self.use_recv, self.ce, self.noise, self.use_noise, self.sigma, self.cur,
            act, use_act, MODES[mode], self.alpha, self.tau_max, self.tau_lim, self.ctrl_kind,
            self.dt, self.tau_ref, self.tau, do_apply, do_control, active,
        )  # fmt: skip

    def failures(self) -> np.ndarray:
        """Failure code per (env, vehicle) for the current state; see ``FAILURES``."""
        code = np.zeros((self.B, self.N), dtype=np.int64)
        dist = np.sqrt(
            self.diag[:, :, L.D_X1] ** 2
            + self.diag[:, :, L.D_Y1] ** 2
            + self.diag[:, :, L.D_Z1] ** 2
        )
        code[self.ctrl[:, :, L.C_TAU] > self.bank.tau_max] = F_END
        code[dist > self.scenario.episode.max_path_distance] = F_DISTANCE
        code[np.abs(self.eta[:, :, 3]) >= self.max_pitch] = F_PITCH
        bad = ~(np.isfinite(self.eta).all(-1) & np.isfinite(self.nu).all(-1))
        code[bad] = F_NONFINITE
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
