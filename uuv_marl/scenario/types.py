"""The frozen, hashable dataclasses of a scenario's tables (everything but
:class:`~uuv_marl.scenario.core.Scenario` itself, which lives with its (de)serialisation).

The ``#:`` comment above a field is its "meaning" in the generated scenario-file reference
(docs/scenarios.md, ``docs/_ext/uuv_docs.py``): what the key does, in which unit, traced to
the code that reads it.  ``tests/test_scenario_limits.py`` fails for a key without one.
Conventions (docs/model.md): NED (x north, y east, z down), angles in rad unless the key
says ``_deg``, SI units."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

ParamValue = Any  # float | int | str | bool | tuple


@dataclass(frozen=True)
class PathSpec:
    """A path description: ``kind`` plus sorted ``(key, value)`` pairs (defaults filled in)."""

    kind: str
    params: tuple[tuple[str, ParamValue], ...] = ()

    def as_dict(self) -> dict[str, ParamValue]:
        return dict(self.params)

    def __getitem__(self, key: str) -> ParamValue:
        return self.as_dict()[key]


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle: its path and initial state. ``eta0`` = (x, y, z, theta, psi) NED,
    ``nu0`` = (u, v, w, q, r). ``path_scale`` is ℓ_i in γ_i = s_i / ℓ_i."""

    #: the vehicle's path: an inline table ``{ kind = "...", ... }`` with one of the path
    #: kinds below and that kind's keys
    path: PathSpec
    #: initial pose [x, y, z, θ, ψ]: position in m (NED: x north, y east, z down, so z is
    #: the depth), pitch θ and yaw ψ in rad (ψ from north towards east); |θ| must stay
    #: below episode.max_pitch_deg (disturbances.init perturbs x, y, z and ψ, never θ)
    eta0: tuple[float, float, float, float, float]
    #: initial body velocity relative to the water [u, v, w, q, r]: surge, sway, heave in
    #: m/s, pitch and yaw rate in rad/s
    nu0: tuple[float, float, float, float, float]
    #: initial arc length of the vehicle's virtual target along its path, m (0 = the path's
    #: start; the target starts at path parameter τ(s0))
    s0: float = 0.0
    #: ℓ_i in the coordination state γ_i = s_i / ℓ_i (s_i the target's arc length in m);
    #: the vehicles agree when their γ agree, so 1 (the paper's translated copies) keeps
    #: equal arc lengths and unequal ℓ_i keep equal fractions of paths of unequal length
    path_scale: float = 1.0


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the corrected controller (paper §3-4, docs/controller.md). Defaults: paper §5."""

    #: LOS yaw gain of (4), δψ = arcsin(−k1·y1 / (y1² + eps1)), in m; k1² ≤ 4·eps1
    #: keeps the arcsin argument in [−1, 1]
    k1: float = 1.0
    #: LOS pitch gain of (5), δθ = arcsin(k2·z1 / (z1² + eps2)), in m; k2² ≤ 4·eps2
    k2: float = 1.0
    #: heading gain of the kinematic yaw law (6), on ψ_e − δψ, in 1/s
    k3: float = 2.0
    #: pitch gain of the kinematic pitch law (7), on θ_e − δθ, in 1/s
    k4: float = 2.0
    #: virtual-target gain of (8), ṡ = v̄ cos ψ_e cos θ_e + k5·x1 (x1 the along-track
    #: error, m), in 1/s
    k5: float = 1.0
    #: yaw-rate gain of the dynamic layer, M_z = m_r(ṙ1f − k6 (r − r1f)) + d_r, in 1/s
    k6: float = 2.0
    #: pitch-rate gain of the dynamic layer, M_y = m_q(q̇1f − k7 (q − q1f)) + d_q, in 1/s
    k7: float = 2.0
    #: speed gain of the speed law (26), v̄̇_des = v̄̇_d − k8 (v̄ − v̄_d), in 1/s
    k8: float = 5.0
    #: LOS yaw look-ahead ε1 of (4), in m² (√eps1 is the look-ahead distance, m)
    eps1: float = 1.0
    #: LOS pitch look-ahead ε2 of (5), in m²
    eps2: float = 1.0
    #: cap on the kinematic rate commands, |r1|, |q1| ≤ rate_cap before the command
    #: filters, in rad/s; false = no cap
    rate_cap: float | None = 0.5
    #: time constant of the first-order command filters on r1 and q1 (dynamic surface),
    #: in s; the filters are advanced by forward Euler once per step, so sim.dt ≤ tau_f
    tau_f: float = 0.1
    #: true adds the backstepping cross terms −m_r(ψ_e − δψ)/cos θ and −m_q(θ_e − δθ) to
    #: M_z and M_y (off in the paper scenarios)
    cross_terms: bool = False
    #: floor on |u| in the speed law's division by u, in m/s (the sign of u is kept)
    u_guard: float = 0.2
    #: sign of the coordination term of (40): −1 the corrected, stable law; +1 the paper's
    #: printed sign, which drives the vehicles apart
    coord_sign: float = -1.0
    #: time constant of the first-order filter on the coordination speed v̄_d (started at
    #: v_D; its derivative is the v̄̇_d of the speed law), in s; advanced by forward Euler,
    #: so sim.dt ≤ coord_filter_tau
    coord_filter_tau: float = 0.2
    #: lower clip of the coordination speed v̄_d of (40), in m/s; false = none
    v_min: float | None = 1.5
    #: upper clip of the coordination speed v̄_d of (40), in m/s; false = none
    v_max: float | None = 4.5


@dataclass(frozen=True)
class Coordination:
    """Coordination law (40), corrected: v̄_d = sat(v_D − K D⁻¹ L γ). ``adjacency[i][j] = 1``
    means vehicle i receives γ_j (j is a neighbour of i)."""

    #: desired common speed v_D of (40), m/s (the speed command when the γ agree)
    v_D: float
    #: coordination gain K_i of (40), one per vehicle: m/s of speed command per unit of the
    #: coordination error (D⁻¹Lγ)_i, i.e. 1/s when path_scale = 1 (γ in m)
    K: tuple[float, ...]
    #: communication graph, n × n of 0/1 with a zero diagonal: adjacency[i][j] = 1 means
    #: vehicle i receives γ_j; must be strongly connected
    adjacency: tuple[tuple[float, ...], ...]

    @property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """the same graph as adjacency, as one list per vehicle of the 0-based indices j
        whose γ_j vehicle i receives (give exactly one of adjacency and neighbours)"""
        return tuple(tuple(j for j, a in enumerate(row) if a != 0.0) for row in self.adjacency)


@dataclass(frozen=True)
class Limits:
    """Actuator limits: symmetric saturation of the applied control τ = [T_x, M_y, M_z]
    inside the plant step (after the residual or direct action is composed); the reference
    law saturates its own commands to the same limits."""

    #: true clips |T_x|, |M_y|, |M_z| to the limits below; false = no limits
    enabled: bool = False
    #: surge-thrust limit |T_x|, N
    T_x: float = 2000.0
    #: pitch-moment limit |M_y|, N·m
    M_y: float = 5000.0
    #: yaw-moment limit |M_z|, N·m
    M_z: float = 5000.0


@dataclass(frozen=True)
class Noise:
    """Sensor noise: white Gaussian noise, drawn afresh every step, independently per
    vehicle and component, added to the measured state that the reference law and the
    observation see; the plant, the reward and the failure checks of the pitch and speed
    limits use the true state."""

    #: true adds the noise; false = exact measurements (the σ below are then unused)
    enabled: bool = False
    #: standard deviation on the measured position x, y, z, m
    pos: float = 0.1
    #: standard deviation on the measured pitch θ and yaw ψ, rad
    ang: float = 0.01
    #: standard deviation on the measured surge, sway and heave speeds u, v, w, m/s
    lin: float = 0.05
    #: standard deviation on the measured pitch and yaw rates q, r, rad/s
    rate: float = 0.01


@dataclass(frozen=True)
class Current:
    """Ocean current: a horizontal, spatially uniform current (one per environment, the
    same for all its vehicles) added to the position rates of the kinematics (1); the body
    velocities ν are relative to the water.  Its NED velocity is
    speed·(cos direction, sin direction, 0) plus a Gauss-Markov deviation on each
    horizontal axis."""

    #: true switches the current on; false = still water
    enabled: bool = False
    #: mean current speed, m/s (constant over an episode)
    speed: float = 0.0
    #: direction the water flows towards, rad, measured from north (+x) towards east (+y):
    #: 0 = a current setting north, π/2 = setting east; false = drawn uniformly in [−π, π)
    #: at every episode reset
    direction: float | None = None
    #: standard deviation of the Gauss-Markov deviation of each horizontal current
    #: component, m/s (its stationary value for dt ≪ gm_tau; the deviation starts at 0
    #: each episode); 0 = a constant current
    gm_sigma: float = 0.0
    #: correlation time of the first-order Gauss-Markov deviation, s: per step
    #: g ← g − g·dt/gm_tau + gm_sigma·√(2·dt/gm_tau)·N(0, 1)
    gm_tau: float = 60.0


@dataclass(frozen=True)
class Mismatch:
    """Plant-model mismatch: the simulated plant's hydrodynamic coefficients differ from
    the nominal ones that the reference law uses."""

    #: relative spread, dimensionless in [0, 1): each of the plant's 21 hydrodynamic
    #: coefficients (added masses and damping; uuv_marl.params.HYDRO_INDICES) is multiplied
    #: by an independent factor uniform in [1 − p, 1 + p], per vehicle and episode; mass,
    #: inertias, geometry, weight and buoyancy are not scaled; 0 = no mismatch
    p: float = 0.0


@dataclass(frozen=True)
class Comm:
    """Communication faults of the coordination messages: each vehicle uses the γ_j it
    last received from each neighbour j."""

    #: probability in [0, 1) that a message is lost, independently per step and directed
    #: link (i receives γ_j); the receiver keeps the γ_j it last received
    dropout: float = 0.0
    #: transport delay of every message, in control steps (an integer; delay·sim.dt
    #: seconds): vehicle i receives the γ_j broadcast delay steps earlier
    delay: int = 0


@dataclass(frozen=True)
class InitPerturb:
    """Random start perturbation, drawn at every episode reset on top of each vehicle's
    eta0 (θ, ν0 and s0 are not perturbed)."""

    #: half-width of a uniform perturbation of the start position, m: each of x, y, z is
    #: shifted by an independent U(−pos, pos); 0 = none
    pos: float = 0.0
    #: half-width of a uniform perturbation of the start yaw ψ, degrees: ψ0 is shifted by
    #: U(−heading_deg, heading_deg); 0 = none
    heading_deg: float = 0.0


@dataclass(frozen=True)
class Disturbances:
    limits: Limits = field(default_factory=Limits)
    noise: Noise = field(default_factory=Noise)
    current: Current = field(default_factory=Current)
    mismatch: Mismatch = field(default_factory=Mismatch)
    comm: Comm = field(default_factory=Comm)
    init: InitPerturb = field(default_factory=InitPerturb)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-step, per-vehicle cost (reward = −cost, uuv_marl.envs.reward):
    each weight multiplies the square of its error, measured from the true state at the
    vehicle's virtual target; the cost is summed per step, not multiplied by dt."""

    #: weight on the cross-track error y1², per m²
    cross_track: float = 1.0
    #: weight on the vertical error z1², per m²
    vertical: float = 1.0
    #: weight on the along-track error x1², per m²
    along_track: float = 0.1
    #: weight on the heading error ψ_e², per rad²
    heading: float = 0.5
    #: weight on the pitch error θ_e², per rad²
    pitch: float = 0.5
    #: weight on the coordination error ((D⁻¹Lγ)_i)², per unit of γ² (per m² when
    #: path_scale = 1)
    coordination: float = 0.5
    #: weight on the control effort Σ_j (τ_j / τ_max,j)², dimensionless (τ_max the
    #: environment's action scale, by default 2000 N, 5000 N·m, 5000 N·m)
    energy: float = 1e-9


@dataclass(frozen=True)
class EpisodeSpec:
    """Failure bounds of an episode: the first vehicle that crosses one ends its
    environment's episode (terminated) with the failure penalty."""

    #: the episode fails ("path_distance") when a vehicle's distance to its virtual
    #: target, √(x1² + y1² + z1²) from the controller's errors (of the measured state when
    #: sensor noise is on), exceeds it, m
    max_path_distance: float = 50.0
    #: the episode fails ("pitch_limit") when a vehicle's true |θ| reaches it, degrees;
    #: every vehicle's initial |θ| (eta0) must be below it
    max_pitch_deg: float = 80.0
    #: divergence bound on the body speeds, m/s: the episode fails ("divergence") when
    #: |u|, |v| or |w| exceeds it.  The vehicle's top speed under full thrust is ~7 m/s,
    #: the bundled scenarios stay below 5 m/s
    max_speed: float = 20.0
    #: divergence bound on the body rates, rad/s: the episode fails ("divergence") when
    #: |q| or |r| exceeds it; the bundled scenarios stay below 1 rad/s
    max_rate: float = 10.0
    #: cost charged per remaining step when an episode terminates by failure (penalty ·
    #: (remaining steps + 1), capped at 3e6, off every vehicle's reward), so that ending
    #: an episode early never pays off
    failure_penalty: float = 100.0
