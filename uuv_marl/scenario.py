"""Typed scenario files: load, validate, override and write back.

A scenario is one TOML file (``envs/<name>.toml``, shipped in the wheel as
``uuv_marl/_scenarios``). Loading yields a frozen, hashable :class:`Scenario`.
Every validation problem raises :class:`ScenarioError`; its ``field`` attribute is the
dotted path of the offending entry (``controller.k1``, ``vehicles[2].path.radius``) and its
message names the field and the allowed range or type.

TOML layout::

    name = "paper_v0"
    version = 0
    description = "..."
    [sim]            dt, duration, params ("completed" | "paper-literal")
    [controller]     k1..k8, eps1, eps2, rate_cap, tau_f, cross_terms, u_guard,
                     coord_sign, coord_filter_tau, v_min, v_max
    [coordination]   v_D, K, adjacency (n x n of 0/1) or neighbours (lists of 0-based indices)
    [disturbances.limits|noise|current|mismatch|comm|init]
    [reward]         weights, all >= 0
    [episode]        max_path_distance, max_pitch_deg, failure_penalty
    [[vehicles]]     eta0 = [x, y, z, theta, psi], nu0 = [u, v, w, q, r], s0, path_scale,
                     path = { kind = "...", ... }

Missing optional tables and keys take their defaults. TOML has no null: in the fields that
may be ``None`` (``controller.rate_cap``, ``controller.v_min``, ``controller.v_max``,
``disturbances.current.direction``) the value ``false`` stands for ``None`` (off / drawn per
episode).

Conventions (DESIGN.md §1): NED, z down; angles in radians unless the key says ``_deg``.
Graph connectivity is checked in :mod:`uuv_marl.graph`, not here.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import os
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

__all__ = [
    "PATH_KINDS",
    "PARAM_SETS",
    "ScenarioError",
    "PathSpec",
    "VehicleSpec",
    "ControllerGains",
    "Coordination",
    "Limits",
    "Noise",
    "Current",
    "Mismatch",
    "Comm",
    "InitPerturb",
    "Disturbances",
    "RewardWeights",
    "EpisodeSpec",
    "Scenario",
    "load_scenario",
    "list_scenarios",
    "is_distribution_file",
    "scenario_from_dict",
    "scenario_to_dict",
    "dump_scenario",
    "toml_dumps",
]

PARAM_SETS = ("completed", "paper-literal")


class ScenarioError(ValueError):
    """Invalid scenario. ``field`` is the dotted path of the offending entry."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}" if field else message)


# --------------------------------------------------------------------------------------
# Dataclasses
# --------------------------------------------------------------------------------------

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
    """Gains of the corrected controller (paper §3-4, DESIGN.md §4). Defaults: paper §5."""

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
    #: cost charged per remaining step when an episode terminates by failure, so that
    #: ending an episode early never pays off
    failure_penalty: float = 100.0


@dataclass(frozen=True)
class Scenario:
    name: str
    version: int
    description: str
    dt: float
    duration: float
    params: str
    vehicles: tuple[VehicleSpec, ...]
    controller: ControllerGains
    coordination: Coordination
    disturbances: Disturbances = field(default_factory=Disturbances)
    reward: RewardWeights = field(default_factory=RewardWeights)
    episode: EpisodeSpec = field(default_factory=EpisodeSpec)

    @property
    def n_vehicles(self) -> int:
        return len(self.vehicles)

    @property
    def n_steps(self) -> int:
        """Number of plant steps in one episode, round(duration / dt)."""
        return int(round(self.duration / self.dt))

    def replace(self, **overrides: Any) -> Scenario:
        """Return a re-validated copy with dotted overrides applied.

        Keys are dotted TOML paths: ``"controller.k1"``, ``"disturbances.noise.enabled"``,
        ``"vehicles[2].path.radius"``, ``"sim.dt"`` (``"dt"``, ``"duration"`` and ``"params"``
        are accepted as aliases for the ``sim.`` keys). ``"__"`` may stand for ``"."`` so that
        plain keyword arguments work: ``sc.replace(controller__k1=0.5)``. Values may be plain
        Python values or the dataclasses of this module.
        """
        data = scenario_to_dict(self)
        for key, value in overrides.items():
            _set_dotted(data, key, _plain(value))
        return scenario_from_dict(data, default_name=self.name)


# --------------------------------------------------------------------------------------
# Primitive validators
# --------------------------------------------------------------------------------------


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    return repr(x)


def _describe(v: Any) -> str:
    return f"{type(v).__name__} {v!r}"


def _is_real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not _is_bool(v)


def _is_bool(v: Any) -> bool:
    return isinstance(v, bool) or type(v).__name__ == "bool_"


def _num(
    v: Any,
    fld: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    if not _is_real(v):
        raise ScenarioError(fld, f"expected a number, got {_describe(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(fld, f"must be finite, got {x}")
    lo = f"({_fmt(gt)}" if gt is not None else (f"[{_fmt(ge)}" if ge is not None else "(-inf")
    hi = f"{_fmt(lt)})" if lt is not None else (f"{_fmt(le)}]" if le is not None else "inf)")
    bad = (
        (gt is not None and not x > gt)
        or (ge is not None and not x >= ge)
        or (lt is not None and not x < lt)
        or (le is not None and not x <= le)
    )
    if bad:
        if lt is None and le is None and gt is not None:
            rng = f"must be > {_fmt(gt)}"
        elif lt is None and le is None and ge is not None:
            rng = f"must be >= {_fmt(ge)}"
        else:
            rng = f"must be in {lo}, {hi}"
        raise ScenarioError(fld, f"{rng}, got {_fmt(x)}")
    return x


def _opt_num(v: Any, fld: str, **kw: float) -> float | None:
    """Nullable number: ``None`` or ``false`` mean None."""
    if v is None or (_is_bool(v) and not v):
        return None
    if _is_bool(v):
        raise ScenarioError(fld, "expected a number or false (= none), got true")
    return _num(v, fld, **kw)


def _int(v: Any, fld: str, *, ge: int | None = None) -> int:
    if _is_bool(v) or not isinstance(v, numbers.Integral):
        raise ScenarioError(fld, f"expected an integer, got {_describe(v)}")
    i = int(v)
    if ge is not None and i < ge:
        raise ScenarioError(fld, f"must be an integer >= {ge}, got {i}")
    return i


def _bool(v: Any, fld: str) -> bool:
    if not _is_bool(v):
        raise ScenarioError(fld, f"expected true or false, got {_describe(v)}")
    return bool(v)


def _str(v: Any, fld: str, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise ScenarioError(fld, f"expected a string, got {_describe(v)}")
    if choices is not None and v not in choices:
        raise ScenarioError(fld, f"must be one of {', '.join(map(repr, choices))}, got {v!r}")
    return v


def _seq(v: Any, fld: str) -> list[Any]:
    if hasattr(v, "tolist") and not _is_real(v):
        v = v.tolist()
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Sequence):
        raise ScenarioError(fld, f"expected an array, got {_describe(v)}")
    return list(v)


def _vec(
    v: Any,
    fld: str,
    n: int | None = None,
    *,
    min_len: int | None = None,
    max_len: int | None = None,
    **kw: float,
) -> tuple[float, ...]:
    items = _seq(v, fld)
    if n is not None and len(items) != n:
        raise ScenarioError(fld, f"must have exactly {n} entries, got {len(items)}")
    if min_len is not None and len(items) < min_len:
        raise ScenarioError(fld, f"must have at least {min_len} entries, got {len(items)}")
    if max_len is not None and len(items) > max_len:
        raise ScenarioError(fld, f"must have at most {max_len} entries, got {len(items)}")
    return tuple(_num(x, f"{fld}[{i}]", **kw) for i, x in enumerate(items))


def _table(v: Any, fld: str) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise ScenarioError(fld, f"expected a table, got {_describe(v)}")
    return v


def _check_keys(d: Mapping[str, Any], allowed: Sequence[str], prefix: str) -> None:
    for key in d:
        if key not in allowed:
            raise ScenarioError(
                _join(prefix, str(key)),
                f"unknown key {key!r}; allowed keys: {', '.join(allowed)}",
            )


def _pos(v: Any, fld: str) -> float:
    return _num(v, fld, gt=0.0)


def _nonneg(v: Any, fld: str) -> float:
    return _num(v, fld, ge=0.0)


def _prob(v: Any, fld: str) -> float:
    return _num(v, fld, ge=0.0, lt=1.0)


def _vec3(v: Any, fld: str) -> tuple[float, ...]:
    return _vec(v, fld, 3)


def _nonzero_vec3(v: Any, fld: str) -> tuple[float, ...]:
    vec = _vec(v, fld, 3)
    if not any(vec):
        raise ScenarioError(fld, "must be a nonzero vector")
    return vec


def _coeffs(v: Any, fld: str) -> tuple[tuple[float, ...], ...]:
    rows = _seq(v, fld)
    if len(rows) != 3:
        raise ScenarioError(
            fld, f"must have exactly 3 coefficient lists (x, y, z), got {len(rows)}"
        )
    return tuple(_vec(r, f"{fld}[{i}]", min_len=1, max_len=5) for i, r in enumerate(rows))


def _waypoints(v: Any, fld: str) -> tuple[tuple[float, ...], ...]:
    pts = _seq(v, fld)
    if len(pts) < 4:
        raise ScenarioError(fld, f"must have at least 4 points, got {len(pts)}")
    return tuple(_vec(p, f"{fld}[{i}]", 3) for i, p in enumerate(pts))


_REQUIRED = object()
_Spec = dict[str, tuple[Callable[[Any, str], Any], Any]]


def _parse_simple(cls: type, raw: Any, fld: str, spec: _Spec) -> Any:
    d = {} if raw is None else _table(raw, fld)
    _check_keys(d, list(spec), fld)
    kwargs = {}
    for key, (parse, default) in spec.items():
        if key in d:
            kwargs[key] = parse(d[key], _join(fld, key))
        elif default is _REQUIRED:
            raise ScenarioError(_join(fld, key), "required key is missing")
        else:
            kwargs[key] = default
    return cls(**kwargs)


# --------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------

_PATH_SPECS: dict[str, _Spec] = {
    "polynomial": {
        "coeffs": (_coeffs, _REQUIRED),
        "offset": (_vec3, (0.0, 0.0, 0.0)),
        "tau_max": (_pos, _REQUIRED),
    },
    "line": {
        "start": (_vec3, _REQUIRED),
        "direction": (_nonzero_vec3, _REQUIRED),
        "length": (_pos, _REQUIRED),
    },
    "helix": {
        "center": (_vec3, _REQUIRED),
        "radius": (_pos, _REQUIRED),
        "pitch": (_num, _REQUIRED),
        "turns": (_pos, _REQUIRED),
        "phase": (_num, 0.0),
        "clockwise": (_bool, False),
    },
    "lawnmower": {
        "origin": (_vec3, _REQUIRED),
        "heading": (_num, 0.0),
        "leg_length": (_pos, _REQUIRED),
        "spacing": (_pos, _REQUIRED),
        "n_legs": (lambda v, f: _int(v, f, ge=1), _REQUIRED),
        "depth_step": (_num, 0.0),
    },
    "spline": {
        "waypoints": (_waypoints, _REQUIRED),
        "smoothing": (_nonneg, 0.0),
    },
}

_PATH_DOCS = {
    "polynomial": "p(τ) = offset + Σ_k coeffs[axis][k] τ^k for τ in [0, tau_max] (paper §5)",
    "line": "p(τ) = start + τ·direction/|direction| for τ in [0, length]",
    "helix": "circle of `radius` about `center` (+z = down), descending `pitch` m per turn",
    "lawnmower": "`n_legs` parallel legs of `leg_length`, `spacing` apart, from `origin`",
    "spline": "cubic spline (scipy) through `waypoints`; smoothing 0 = interpolating",
}

PATH_KINDS: dict[str, dict[str, Any]] = {
    kind: {
        "required": tuple(k for k, (_, d) in spec.items() if d is _REQUIRED),
        "optional": {k: d for k, (_, d) in spec.items() if d is not _REQUIRED},
        "description": _PATH_DOCS[kind],
    }
    for kind, spec in _PATH_SPECS.items()
}


def _parse_path(raw: Any, fld: str) -> PathSpec:
    d = _table(raw, fld)
    if "kind" not in d:
        raise ScenarioError(_join(fld, "kind"), f"required; one of {', '.join(PATH_KINDS)}")
    kind = _str(d["kind"], _join(fld, "kind"))
    if kind not in _PATH_SPECS:
        raise ScenarioError(
            _join(fld, "kind"), f"unknown path kind {kind!r}; known kinds: {', '.join(PATH_KINDS)}"
        )
    spec = _PATH_SPECS[kind]
    body = {k: v for k, v in d.items() if k != "kind"}
    _check_keys(body, ["kind", *spec], fld)
    params = {}
    for key, (parse, default) in spec.items():
        if key in body:
            params[key] = parse(body[key], _join(fld, key))
        elif default is _REQUIRED:
            raise ScenarioError(_join(fld, key), f"required for path kind {kind!r}; missing")
        else:
            params[key] = default
    return PathSpec(kind=kind, params=tuple(sorted(params.items())))


# --------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------


def _coord_sign(v: Any, fld: str) -> float:
    x = _num(v, fld)
    if x not in (-1.0, 1.0):
        raise ScenarioError(
            fld, f"must be -1 (corrected, stable) or +1 (paper's printed sign), got {_fmt(x)}"
        )
    return x


_CONTROLLER_SPEC: _Spec = {
    **{k: (_pos, getattr(ControllerGains, k)) for k in ("k1", "k2", "k3", "k4", "k5")},
    **{k: (_pos, getattr(ControllerGains, k)) for k in ("k6", "k7", "k8", "eps1", "eps2")},
    "rate_cap": (lambda v, f: _opt_num(v, f, gt=0.0), 0.5),
    "tau_f": (_pos, 0.1),
    "cross_terms": (_bool, False),
    "u_guard": (_pos, 0.2),
    "coord_sign": (_coord_sign, -1.0),
    "coord_filter_tau": (_nonneg, 0.2),
    "v_min": (lambda v, f: _opt_num(v, f, gt=0.0), 1.5),
    "v_max": (lambda v, f: _opt_num(v, f, gt=0.0), 4.5),
}


def _parse_controller(raw: Any) -> ControllerGains:
    c = _parse_simple(ControllerGains, raw, "controller", _CONTROLLER_SPEC)
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        kv, ev = getattr(c, k), getattr(c, e)
        if kv * kv > 4.0 * ev:
            raise ScenarioError(
                f"controller.{k}",
                f"{k}²={_fmt(kv * kv)} must be <= 4*{e}={_fmt(4.0 * ev)} "
                "(LOS angle condition, DESIGN.md §4)",
            )
    if c.v_min is not None and c.v_max is not None and not c.v_min < c.v_max:
        raise ScenarioError(
            "controller.v_min", f"must be < controller.v_max={_fmt(c.v_max)}, got {_fmt(c.v_min)}"
        )
    return c


def _parse_coordination(raw: Any, n: int) -> Coordination:
    fld = "coordination"
    if raw is None:
        raise ScenarioError(fld, "required table [coordination] is missing")
    d = _table(raw, fld)
    _check_keys(d, ["v_D", "K", "adjacency", "neighbours"], fld)
    if "v_D" not in d:
        raise ScenarioError("coordination.v_D", "required key is missing")
    v_D = _pos(d["v_D"], "coordination.v_D")
    if "K" not in d:
        raise ScenarioError("coordination.K", "required key is missing")
    K = _vec(d["K"], "coordination.K", gt=0.0)
    if len(K) != n:
        raise ScenarioError("coordination.K", f"must have n_vehicles={n} entries, got {len(K)}")
    if ("adjacency" in d) == ("neighbours" in d):
        raise ScenarioError(
            "coordination.adjacency", "give exactly one of 'adjacency' or 'neighbours'"
        )
    if "adjacency" in d:
        f = "coordination.adjacency"
        rows = _seq(d["adjacency"], f)
        if len(rows) != n:
            raise ScenarioError(f, f"must be {n}x{n} (n_vehicles), got {len(rows)} rows")
        adj = []
        for i, r in enumerate(rows):
            row = _vec(r, f"{f}[{i}]")
            if len(row) != n:
                raise ScenarioError(
                    f"{f}[{i}]", f"must have n_vehicles={n} entries, got {len(row)}"
                )
            for j, a in enumerate(row):
                if a not in (0.0, 1.0):
                    raise ScenarioError(f"{f}[{i}][{j}]", f"must be 0 or 1, got {_fmt(a)}")
            if row[i] != 0.0:
                raise ScenarioError(f"{f}[{i}][{i}]", "diagonal must be 0 (no self-loops)")
            adj.append(row)
    else:
        f = "coordination.neighbours"
        lists = _seq(d["neighbours"], f)
        if len(lists) != n:
            raise ScenarioError(f, f"must have n_vehicles={n} lists, got {len(lists)}")
        adj = [[0.0] * n for _ in range(n)]
        for i, lst in enumerate(lists):
            for k, j in enumerate(_seq(lst, f"{f}[{i}]")):
                jj = _int(j, f"{f}[{i}][{k}]", ge=0)
                if jj >= n:
                    raise ScenarioError(
                        f"{f}[{i}][{k}]", f"vehicle index must be in [0, {n - 1}], got {jj}"
                    )
                if jj == i:
                    raise ScenarioError(f"{f}[{i}][{k}]", "a vehicle cannot be its own neighbour")
                adj[i][jj] = 1.0
        adj = [tuple(r) for r in adj]
    return Coordination(v_D=v_D, K=K, adjacency=tuple(tuple(r) for r in adj))


_DISTURBANCE_SPECS: dict[str, tuple[type, _Spec]] = {
    "limits": (
        Limits,
        {
            "enabled": (_bool, False),
            "T_x": (_pos, 2000.0),
            "M_y": (_pos, 5000.0),
            "M_z": (_pos, 5000.0),
        },
    ),
    "noise": (
        Noise,
        {
            "enabled": (_bool, False),
            "pos": (_nonneg, 0.1),
            "ang": (_nonneg, 0.01),
            "lin": (_nonneg, 0.05),
            "rate": (_nonneg, 0.01),
        },
    ),
    "current": (
        Current,
        {
            "enabled": (_bool, False),
            "speed": (_nonneg, 0.0),
            "direction": (_opt_num, None),
            "gm_sigma": (_nonneg, 0.0),
            "gm_tau": (_pos, 60.0),
        },
    ),
    "mismatch": (Mismatch, {"p": (_prob, 0.0)}),
    "comm": (Comm, {"dropout": (_prob, 0.0), "delay": (lambda v, f: _int(v, f, ge=0), 0)}),
    "init": (
        InitPerturb,
        {"pos": (_nonneg, 0.0), "heading_deg": (lambda v, f: _num(v, f, ge=0.0, le=180.0), 0.0)},
    ),
}


def _parse_disturbances(raw: Any) -> Disturbances:
    fld = "disturbances"
    d = {} if raw is None else _table(raw, fld)
    _check_keys(d, list(_DISTURBANCE_SPECS), fld)
    parts = {
        key: _parse_simple(cls, d.get(key), _join(fld, key), spec)
        for key, (cls, spec) in _DISTURBANCE_SPECS.items()
    }
    return Disturbances(**parts)


_REWARD_SPEC: _Spec = {f.name: (_nonneg, f.default) for f in dataclasses.fields(RewardWeights)}
_EPISODE_SPEC: _Spec = {
    "max_path_distance": (_pos, 50.0),
    "max_pitch_deg": (lambda v, f: _num(v, f, gt=0.0, le=90.0), 80.0),
    "failure_penalty": (_nonneg, 100.0),
}
_SIM_SPEC: _Spec = {
    "dt": (_pos, _REQUIRED),
    "duration": (_pos, _REQUIRED),
    "params": (lambda v, f: _str(v, f, PARAM_SETS), "completed"),
}
_VEHICLE_KEYS = ["path", "eta0", "nu0", "s0", "path_scale"]
_TOP_KEYS = [
    "name",
    "version",
    "description",
    "sim",
    "controller",
    "coordination",
    "disturbances",
    "reward",
    "episode",
    "vehicles",
]


def _parse_vehicle(raw: Any, fld: str) -> VehicleSpec:
    d = _table(raw, fld)
    _check_keys(d, _VEHICLE_KEYS, fld)
    for key in ("path", "eta0", "nu0"):
        if key not in d:
            raise ScenarioError(_join(fld, key), "required key is missing")
    return VehicleSpec(
        path=_parse_path(d["path"], _join(fld, "path")),
        eta0=_vec(d["eta0"], _join(fld, "eta0"), 5),
        nu0=_vec(d["nu0"], _join(fld, "nu0"), 5),
        s0=_num(d.get("s0", 0.0), _join(fld, "s0")),
        path_scale=_pos(d.get("path_scale", 1.0), _join(fld, "path_scale")),
    )


def scenario_from_dict(data: Mapping[str, Any], *, default_name: str | None = None) -> Scenario:
    """Validate a TOML-shaped mapping and build a :class:`Scenario`."""
    d = _table(data, "")
    _check_keys(d, _TOP_KEYS, "")
    if "name" in d:
        name = _str(d["name"], "name")
    elif default_name is not None:
        name = default_name
    else:
        raise ScenarioError("name", "required key is missing")
    version = _int(d.get("version", 0), "version", ge=0)
    description = _str(d.get("description", ""), "description")
    if "sim" not in d:
        raise ScenarioError("sim", "required table [sim] (dt, duration) is missing")
    sim = _parse_simple(dict, d["sim"], "sim", _SIM_SPEC)

    if "vehicles" not in d:
        raise ScenarioError("vehicles", "at least 1 [[vehicles]] entry is required")
    vlist = _seq(d["vehicles"], "vehicles")
    if len(vlist) < 1:
        raise ScenarioError("vehicles", "at least 1 [[vehicles]] entry is required, got 0")
    vehicles = tuple(_parse_vehicle(v, f"vehicles[{i}]") for i, v in enumerate(vlist))

    return Scenario(
        name=name,
        version=version,
        description=description,
        dt=sim["dt"],
        duration=sim["duration"],
        params=sim["params"],
        vehicles=vehicles,
        controller=_parse_controller(d.get("controller")),
        coordination=_parse_coordination(d.get("coordination"), len(vehicles)),
        disturbances=_parse_disturbances(d.get("disturbances")),
        reward=_parse_simple(RewardWeights, d.get("reward"), "reward", _REWARD_SPEC),
        episode=_parse_simple(EpisodeSpec, d.get("episode"), "episode", _EPISODE_SPEC),
    )


# --------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------


def _scenario_dirs() -> list[Path]:
    here = Path(__file__).resolve().parent
    return [d for d in (here / "_scenarios", here.parent / "envs") if d.is_dir()]


#: Top-level table that marks a TOML file as a scenario *distribution*
#: (:mod:`uuv_marl.distribution`), not a scenario.
DISTRIBUTION_MARKER = "distribution"


def is_distribution_file(path: str | os.PathLike[str]) -> bool:
    """True if the TOML file at ``path`` has a top-level ``[distribution]`` table."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return False
    return isinstance(data.get(DISTRIBUTION_MARKER), Mapping)


def list_scenarios() -> list[str]:
    """Names of the bundled scenarios (``envs/*.toml``; distribution files are skipped)."""
    names: set[str] = set()
    for d in _scenario_dirs():
        names.update(p.stem for p in d.glob("*.toml") if not is_distribution_file(p))
    return sorted(names)


def _resolve(name_or_path: str | os.PathLike[str]) -> Path:
    s = os.fspath(name_or_path)
    p = Path(s)
    looks_like_path = (
        isinstance(name_or_path, os.PathLike)
        or s.endswith(".toml")
        or (os.sep in s or (os.altsep is not None and os.altsep in s))
    )
    if looks_like_path:
        if not p.is_file():
            raise FileNotFoundError(f"scenario file not found: {s}")
        return p
    for d in _scenario_dirs():
        cand = d / f"{s}.toml"
        if cand.is_file():
            return cand
    raise ScenarioError(
        "name", f"unknown scenario {s!r}; bundled scenarios: {', '.join(list_scenarios())}"
    )


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a bundled scenario by name (``"paper_v0"``) or a ``.toml`` file by path."""
    path = _resolve(name_or_path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("", f"{path}: invalid TOML: {exc}") from exc
    if isinstance(data.get(DISTRIBUTION_MARKER), Mapping):
        raise ScenarioError(
            DISTRIBUTION_MARKER,
            f"{path.name} is a scenario distribution, not a scenario; draw one with "
            f"uuv_marl.distribution.load_distribution({path.stem!r}).sample(seed) or "
            f"`uuv-marl generate --distribution {path.stem} --seed S --out FILE`",
        )
    return scenario_from_dict(data, default_name=path.stem)


def _plain(v: Any) -> Any:
    """Dataclasses/tuples/arrays -> TOML-shaped plain dicts and lists."""
    if isinstance(v, PathSpec):
        return {"kind": v.kind, **{k: _plain(x) for k, x in v.params}}
    if isinstance(v, Scenario):
        return scenario_to_dict(v)
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if hasattr(v, "tolist") and not isinstance(v, (str, bytes)):
        return _plain(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """TOML-shaped plain dict; ``scenario_from_dict(scenario_to_dict(sc)) == sc``."""
    return {
        "name": sc.name,
        "version": sc.version,
        "description": sc.description,
        "sim": {"dt": sc.dt, "duration": sc.duration, "params": sc.params},
        "controller": _plain(sc.controller),
        "coordination": _plain(sc.coordination),
        "disturbances": _plain(sc.disturbances),
        "reward": _plain(sc.reward),
        "episode": _plain(sc.episode),
        "vehicles": [_plain(v) for v in sc.vehicles],
    }


_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _parse_dotted(key: str) -> list[str | int]:
    key = key.replace("__", ".")
    tokens: list[str | int] = []
    for part in key.split("."):
        pos = 0
        if not part:
            raise ScenarioError(key, "malformed override key")
        while pos < len(part):
            m = _TOKEN.match(part, pos)
            if m is None:
                raise ScenarioError(key, "malformed override key")
            tokens.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
            pos = m.end()
    if tokens and tokens[0] in ("dt", "duration", "params"):
        tokens.insert(0, "sim")
    return tokens


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    tokens = _parse_dotted(key)
    node: Any = data
    for i, tok in enumerate(tokens):
        last = i == len(tokens) - 1
        where = key
        if isinstance(tok, int):
            if not isinstance(node, list) or not 0 <= tok < len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ScenarioError(where, f"index {tok} out of range (length {size})")
            if last:
                node[tok] = value
            else:
                node = node[tok]
            continue
        if not isinstance(node, dict):
            raise ScenarioError(where, f"cannot set key {tok!r} inside a non-table value")
        if last:
            node[tok] = value
            if node is data.get("coordination"):
                other = {"neighbours": "adjacency", "adjacency": "neighbours"}.get(tok)
                if other:
                    node.pop(other, None)
        else:
            nxt = node.get(tok)
            if nxt is None:
                nxt = [] if isinstance(tokens[i + 1], int) else {}
                node[tok] = nxt
            node = nxt


# ---- tiny TOML writer --------------------------------------------------------------


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if v is None:
        return "false"  # nullable fields: false = none
    if _is_bool(v):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        if not math.isfinite(x):
            return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if hasattr(v, "tolist"):
        return _toml_value(v.tolist())
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _write_table(lines: list[str], d: Mapping[str, Any], prefix: str) -> None:
    for k, v in d.items():
        if not isinstance(v, Mapping) and not _is_table_array(v):
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, Mapping):
            name = _join(prefix, _toml_key(k))
            has_scalars = any(
                not isinstance(x, Mapping) and not _is_table_array(x) for x in v.values()
            )
            if has_scalars or not v:  # a table holding only sub-tables needs no header
                lines.extend(["", f"[{name}]"])
            _write_table(lines, v, name)
    for k, v in d.items():
        if _is_table_array(v):
            name = _join(prefix, _toml_key(k))
            for item in v:
                lines.extend(["", f"[[{name}]]"])
                _write_table(lines, item, name)


def toml_dumps(data: Mapping[str, Any]) -> str:
    """Write plain tables / arrays / numbers / strings / bools as TOML text.
    ``None`` is written as ``false`` (the scenario files' spelling of "none")."""
    lines: list[str] = []
    _write_table(lines, data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def dump_scenario(sc: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write ``sc`` as a TOML scenario file; ``load_scenario(path) == sc``."""
    p = Path(path)
    p.write_text(toml_dumps(scenario_to_dict(sc)), encoding="utf-8")
    return p
