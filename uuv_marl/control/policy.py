"""Policy-object API of the reference controllers, for driving your own plant.

:class:`ReferenceController` wraps the very same compiled per-vehicle kernels the batched
simulator uses (:func:`uuv_marl.control.paper.paper_control`, the corrected paper law, and
:func:`uuv_marl.control.pid.pid_control`, the PID comparison autopilot) behind a plain
observation → τ interface::

    ctrl = ReferenceController(load_scenario("paper_v0"))
    ctrl.reset()
    for k in range(n):
        tau = ctrl.act(eta_meas, nu_meas)           # (N, 3) = [T_x, M_y, M_z]
        eta, nu = my_plant_step(eta, nu, tau, dt)   # e.g. uuv_marl.dynamics.rk4_batch

No equation is re-implemented here: one call of :meth:`ReferenceController.act` runs the
kernels once per vehicle and advances their own states (virtual target τ_i, s_i, the r1/q1
command filters, the v̄_d filter, PID integrators) by one control period ``scenario.dt``
with forward Euler, exactly as one step of :class:`uuv_marl.sim.BatchSim` does.  Driving
:func:`uuv_marl.dynamics.rk4_batch` with these τ reproduces
:func:`uuv_marl.sim.run_closed_loop` bit for bit (``tests/test_controller.py``).

Coordination (40) uses (D⁻¹Lγ)_i built from the γ_j each vehicle last *received*
(``gamma_received``); by default the exchange is ideal (every vehicle receives the current
γ of its neighbours).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uuv_marl import params as P_
from uuv_marl.control import layout as L
from uuv_marl.control.law import control_phase
from uuv_marl.graph import CommGraph
from uuv_marl.paths import PathBank, build_paths

__all__ = ["ReferenceController", "DIAGNOSTICS"]

#: Names of the per-vehicle diagnostics of the last :meth:`ReferenceController.act`.
DIAGNOSTICS = {
    "x1": L.D_X1,  # along-track error w.r.t. the virtual target (path frame), m
    "y1": L.D_Y1,  # cross-track error, m
    "z1": L.D_Z1,  # vertical error, m
    "psi_e": L.D_PSIE,  # ψ_e = wrap(ψ + β − ψ_F), rad
    "theta_e": L.D_THE,  # θ_e = χ − θ_F, rad
    "los_arg_y": L.D_AY,  # arcsin argument A_y of (4)
    "los_arg_z": L.D_AZ,  # arcsin argument A_z of (5)
    "vbar_d": L.D_VBARD,  # filtered desired speed v̄_d of (40), m/s
    "sdot": L.D_SDOT,  # virtual-target speed ṡ of (8), m/s
    "r1": L.D_R1,  # kinematic yaw-rate command (6) after the rate cap, rad/s
    "q1": L.D_Q1,  # kinematic pitch-rate command (7) after the rate cap, rad/s
}


@njit(cache=True)
def _act(eta, nu, C, D, Pm, G, bank, graph, recv, gam, ce, sensor, kind, dt, tau):
    """The environment's control phase (:func:`~uuv_marl.control.law.control_phase`) on
    one environment: arrays shaped (1, N, …), γ from ``recv`` (1, N, N)."""
    control_phase(0, eta, nu, C, D, Pm, G, bank, graph, recv, True, gam, ce, sensor, kind, dt,
                  tau)  # fmt: skip


#: Component names of a measured η and ν row (for error messages).
ETA_NAMES = ("x", "y", "z", "theta", "psi")
NU_NAMES = ("u", "v", "w", "q", "r")


def _listing(items, limit: int = 6) -> str:
    shown = ", ".join(map(str, items[:limit]))
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


def _as_float_array(x, fld: str, shape: str) -> np.ndarray:
    try:
        return np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{fld}: expected a float array of shape {shape}, got {exc}") from None


def _measurement(x, fld: str, names, N: int) -> np.ndarray:
    """``x`` as a C-contiguous float64 (N, 5) array of finite numbers; ValueError naming
    ``fld`` and the shape, or the non-finite entries (vehicle, component) otherwise."""
    a = _as_float_array(x, fld, f"({N}, 5)")
    if a.shape != (N, 5):
        raise ValueError(
            f"{fld}: expected shape ({N}, 5) (one row [{', '.join(names)}] per vehicle), got "
            f"{a.shape}"
        )
    if not np.isfinite(a).all():
        bad = [f"vehicle {i} {names[j]}={a[i, j]}" for i, j in np.argwhere(~np.isfinite(a))]
        raise ValueError(f"{fld}: measurements must be finite; not finite: {_listing(bad)}")
    return a


class ReferenceController:
    """The scenario's reference controller as a stateful policy: measured (η, ν) → τ.

    Arguments
    ---------
    scenario : Scenario or str
        Scenario (or bundled name); supplies the paths, gains, graph, v_D, ℓ_i, dt,
        the nominal model parameters the controller uses and the initial ν / s_i.
    kind : "paper" | "pid"
        The corrected paper law (default) or the PID comparison autopilot.
    gains : array (N, NG) or dict, optional
        Packed gains (see :mod:`uuv_marl.control.layout`), or a dict of PID gains
        overriding ``layout.PID_DEFAULTS``.  Default: ``pack_gains(scenario)``.  Packed
        gains are checked for the LOS condition k² ≤ 4ε (ValueError naming
        ``controller.k1`` / ``controller.k2``).

    Actuator limits are those the scenario tells the controller about
    (``disturbances.limits``); the returned τ is already clipped to them.
    """

    def __init__(self, scenario, kind: str = "paper", gains=None):
        from uuv_marl.scenario import load_scenario

        sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
        if kind not in L.CONTROLLERS:
            raise ValueError(f"kind: unknown {kind!r}; allowed: {sorted(L.CONTROLLERS)}")
        self.scenario = sc
        self.kind = kind
        self._kind = L.CONTROLLERS[kind]
        self.N = N = sc.n_vehicles
        self.dt = float(sc.dt)
        if gains is None or isinstance(gains, dict):
            G = L.pack_gains(sc, gains)
        else:
            G = L.check_gains(gains, N)
        self.G = np.ascontiguousarray(G)
        self.paths = build_paths(sc.vehicles)
        self.bank = PathBank(self.paths)
        graph = CommGraph(np.asarray(sc.coordination.adjacency))
        self.A = np.ascontiguousarray(graph.A, dtype=np.float64)
        self.deg = np.ascontiguousarray(graph.degree, dtype=np.float64)
        self.Pm = P_.get_params(sc.params).to_array()
        self.ell = self.G[:, L.ELL].copy()
        # one environment of the simulator's layout: (1, N, …)
        self._C3 = np.zeros((1, N, L.NC))
        self._D3 = np.zeros((1, N, L.ND))
        self._ce3 = np.zeros((1, N))
        self._tau3 = np.zeros((1, N, 3))
        self._gam = np.zeros((1, N))
        self._C, self._D, self._ce, self._tau = (
            self._C3[0],
            self._D3[0],
            self._ce3[0],
            self._tau3[0],
        )
        self._sensor = (np.zeros((1, N, 10)), np.zeros(10), False, self._tau3)
        b = self.bank
        self._bank = (b.breaks, b.kinds, b.coef, b.nseg)
        self._graph = (self.A, self.deg)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, s0=None) -> None:
        """Reset the controller's own states.

        Virtual targets start at arc length ``s0`` (scalar or (N,); default: the
        scenario's ``vehicles[i].s0``); the r1/q1 filters at the scenario's initial r(0),
        q(0); the v̄_d filter at v_D; integrators at zero.
        """
        sc = self.scenario
        if s0 is None:
            s = np.array([v.s0 for v in sc.vehicles], dtype=np.float64)
        else:
            s = _as_float_array(s0, "s0", f"() or ({self.N},)")
            if s.shape not in ((), (1,), (self.N,)):
                raise ValueError(f"s0: expected a scalar or shape ({self.N},), got {s.shape}")
            if not np.isfinite(s).all():
                raise ValueError(f"s0: arc lengths must be finite, got {s.tolist()}")
            s = np.broadcast_to(s, (self.N,)).copy()
        nu0 = np.array([v.nu0 for v in sc.vehicles], dtype=np.float64)
        path_tau = [p.tau_of_s(si) for p, si in zip(self.paths, s, strict=True)]
        L.init_controller_state(self._C, path_tau, s, nu0, sc.coordination.v_D)
        self._D[...] = 0.0
        self._tau[...] = 0.0

    def act(self, eta_meas, nu_meas, gamma_received=None) -> np.ndarray:
        """One control period: τ (N, 3) = [T_x, M_y, M_z] from the measured state.

        ``eta_meas``, ``nu_meas``: (N, 5) measured η = [x, y, z, θ, ψ] and
        ν = [u, v, w, q, r].  ``gamma_received`` (N, N), optional: entry [i, j] is the γ_j
        vehicle i last received (only entries with A[i, j] ≠ 0 are read); default: ideal
        exchange of the current :attr:`gamma`.  Advances the controller's states by dt.

        A wrong shape, or a NaN/inf measurement (or read ``gamma_received`` entry), raises
        ValueError naming the argument and the entries; the states are then not advanced.
        """
        N = self.N
        eta = _measurement(eta_meas, "eta_meas", ETA_NAMES, N)
        nu = _measurement(nu_meas, "nu_meas", NU_NAMES, N)
        if gamma_received is None:
            recv = np.ascontiguousarray(np.broadcast_to(self.gamma[None, :], (N, N)))
        else:
            recv = _as_float_array(gamma_received, "gamma_received", f"({N}, {N})")
            if recv.shape != (N, N):
                raise ValueError(f"gamma_received: expected shape ({N}, {N}), got {recv.shape}")
            read = self.A != 0.0  # (only these entries are read: others may hold anything)
            if not np.isfinite(recv[read]).all():
                bad = [(int(i), int(j)) for i, j in np.argwhere(read & ~np.isfinite(recv))]
                raise ValueError(
                    "gamma_received: entries [i, j] (the γ_j vehicle i last received) must be "
                    f"finite where A[i, j] != 0; not finite at {_listing(bad)}"
                )
        _act(
            eta[None], nu[None], self._C3, self._D3, self.Pm, self.G, self._bank, self._graph,
            recv[None], self._gam, self._ce3, self._sensor, self._kind, self.dt, self._tau3,
        )  # fmt: skip
        return self._tau.copy()

    __call__ = act

    # ------------------------------------------------------------------ views
    @property
    def gamma(self) -> np.ndarray:
        """Coordination states γ_i = s_i / ℓ_i, (N,)."""
        return self._C[:, L.C_S] / self.ell

    @property
    def s(self) -> np.ndarray:
        """Virtual-target arc lengths s_i, (N,)."""
        return self._C[:, L.C_S].copy()

    @property
    def path_tau(self) -> np.ndarray:
        """Virtual-target path parameters τ_i, (N,)."""
        return self._C[:, L.C_TAU].copy()

    @property
    def coordination_error(self) -> np.ndarray:
        """(D⁻¹Lγ)_i used by the last :meth:`act`, (N,)."""
        return self._ce.copy()

    @property
    def state(self) -> np.ndarray:
        """Copy of the packed controller state (N, NC), see :mod:`~uuv_marl.control.layout`."""
        return self._C.copy()

    @property
    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-vehicle diagnostics of the last :meth:`act` (see :data:`DIAGNOSTICS`)."""
        return {k: self._D[:, j].copy() for k, j in DIAGNOSTICS.items()}

    def __repr__(self) -> str:
        return f"ReferenceController({self.scenario.name!r}, kind={self.kind!r}, N={self.N})"
