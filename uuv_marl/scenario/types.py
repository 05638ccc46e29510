"""The frozen, hashable dataclasses of a scenario's tables (everything but
:class:`~uuv_marl.scenario.core.Scenario` itself, which lives with its (de)serialisation)."""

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

    path: PathSpec
    eta0: tuple[float, float, float, float, float]
    nu0: tuple[float, float, float, float, float]
    s0: float = 0.0
    path_scale: float = 1.0


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the corrected controller (paper §3-4, docs/controller.md). Defaults: paper §5."""

    k1: float = 1.0
    k2: float = 1.0
    k3: float = 2.0
    k4: float = 2.0
    k5: float = 1.0
    k6: float = 2.0
    k7: float = 2.0
    k8: float = 5.0
    eps1: float = 1.0
    eps2: float = 1.0
    rate_cap: float | None = 0.5
    tau_f: float = 0.1
    cross_terms: bool = False
    u_guard: float = 0.2
    coord_sign: float = -1.0
    coord_filter_tau: float = 0.2
    v_min: float | None = 1.5
    v_max: float | None = 4.5


@dataclass(frozen=True)
class Coordination:
    """Coordination law (40), corrected: v̄_d = sat(v_D − K D⁻¹ L γ). ``adjacency[i][j] = 1``
    means vehicle i receives γ_j (j is a neighbour of i)."""

    v_D: float
    K: tuple[float, ...]
    adjacency: tuple[tuple[float, ...], ...]

    @property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(j for j, a in enumerate(row) if a != 0.0) for row in self.adjacency)


@dataclass(frozen=True)
class Limits:
    enabled: bool = False
    T_x: float = 2000.0
    M_y: float = 5000.0
    M_z: float = 5000.0


@dataclass(frozen=True)
class Noise:
    enabled: bool = False
    pos: float = 0.1
    ang: float = 0.01
    lin: float = 0.05
    rate: float = 0.01


@dataclass(frozen=True)
class Current:
    enabled: bool = False
    speed: float = 0.0
    direction: float | None = None
    gm_sigma: float = 0.0
    gm_tau: float = 60.0


@dataclass(frozen=True)
class Mismatch:
    p: float = 0.0


@dataclass(frozen=True)
class Comm:
    dropout: float = 0.0
    delay: int = 0


@dataclass(frozen=True)
class InitPerturb:
    pos: float = 0.0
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
    cross_track: float = 1.0
    vertical: float = 1.0
    along_track: float = 0.1
    heading: float = 0.5
    pitch: float = 0.5
    coordination: float = 0.5
    energy: float = 1e-9


@dataclass(frozen=True)
class EpisodeSpec:
    max_path_distance: float = 50.0
    max_pitch_deg: float = 80.0
    #: divergence bounds: the episode fails ("divergence") when |u|, |v| or |w| exceeds
    #: max_speed (m/s) or |q| or |r| exceeds max_rate (rad/s).  The vehicle's top speed
    #: under full thrust is ~7 m/s, the bundled scenarios stay below 5 m/s and 1 rad/s.
    max_speed: float = 20.0
    max_rate: float = 10.0
    #: cost charged per remaining step when an episode terminates by failure, so that
    #: ending an episode early never pays off
    failure_penalty: float = 100.0
