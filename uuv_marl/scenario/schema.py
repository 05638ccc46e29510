"""The table specs of a scenario file: per key its validator and default (``_REQUIRED``
marks a required key), the path kinds, and the allowed keys of each level.  The docs
extension (``docs/_ext/uuv_docs.py``) generates the scenario-file reference from these."""

from __future__ import annotations

import dataclasses
from typing import Any

from uuv_marl.errors import ScenarioError
from uuv_marl.paths.registry import path_kinds
from uuv_marl.scenario.types import (
    Comm,
    ControllerGains,
    Current,
    InitPerturb,
    Limits,
    Mismatch,
    Noise,
    RewardWeights,
)
from uuv_marl.validators import (
    _REQUIRED,
    _bool,
    _fmt,
    _int,
    _nonneg,
    _num,
    _opt_num,
    _pos,
    _prob,
    _Spec,
    _str,
)

PARAM_SETS = ("completed", "paper-literal")

# --------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------

# One entry per kind registered in uuv_marl.paths.registry (each kind's module in
# uuv_marl/paths/kinds/ holds its spec, class and docs line).
_PATH_SPECS: dict[str, _Spec] = {name: dict(k.spec) for name, k in path_kinds().items()}

PATH_KINDS: dict[str, dict[str, Any]] = {
    name: {"required": k.required, "optional": k.optional, "description": k.doc}
    for name, k in path_kinds().items()
}

#: The meaning (with units) of every key of every path kind, the "meaning" column of the
#: scenario-file reference (docs/_ext/uuv_docs.py; a ``key_docs`` mapping on a kind's
#: :class:`~uuv_marl.paths.registry.PathKind`, if it ever gets one, takes precedence).
#: tests/test_scenario_limits.py fails for a registered kind's key without one.  Traced to
#: the classes of uuv_marl/paths/kinds/ and to uuv_marl.paths.kernels.path_eval.
_PATH_KEY_DOCS: dict[str, dict[str, str]] = {
    "polynomial": {
        "coeffs": "three lists, for x, y and z (NED): coeffs[axis][k] is the coefficient of "
        "τ^k, in m per unit of τ^k, 1 to 5 per axis (degree <= 4); τ is the path parameter, "
        "not the arc length",
        "offset": "[x, y, z] added to p(τ), m (translated copies of one path)",
        "tau_max": "end of the path parameter: the path is τ in [0, tau_max] (τ is "
        "dimensionless; the arc length follows from |p′(τ)|)",
    },
    "line": {
        "start": "[x, y, z] of the start point (τ = 0), m, NED (z down)",
        "direction": "[dx, dy, dz] of the line, NED (+z = descending), any nonzero length "
        "(normalised)",
        "length": "length of the line, m (τ is the arc length, in [0, length])",
    },
    "helix": {
        "center": "[x, y, z] of the vertical axis at the start depth, m, NED (z down)",
        "radius": "radius about the axis, m",
        "pitch": "depth change per turn, m: positive descends (z down), negative ascends, "
        "0 = a level circle",
        "turns": "number of turns (τ is the turning angle, in [0, 2π·turns] rad)",
        "phase": "angle of the start point about the axis, rad, from north (+x) towards east (+y)",
        "clockwise": "false: the angle grows along the path (north towards east), i.e. the "
        "heading increases, starboard turns, clockwise seen from above on a north-up chart; "
        "true: the opposite (port turns)",
    },
    "lawnmower": {
        "origin": "[x, y, z] of the start of the first leg, m, NED (z down)",
        "heading": "direction of the first leg, rad, from north (+x) towards east (+y); the "
        "legs alternate between heading and heading + π",
        "leg_length": "length of each straight leg, m",
        "spacing": "distance between neighbouring legs, m; the turns are semicircles of "
        "radius spacing/2, the first to starboard, then alternating",
        "n_legs": "number of straight legs, an integer >= 1",
        "depth_step": "depth change from one leg to the next, m (positive = deeper), made "
        "linearly along the turn between them; the legs themselves are level",
    },
    "spline": {
        "waypoints": "at least 4 points [x, y, z], m, NED (z down), consecutive ones "
        "distinct; τ is the chord length along them, m",
        "smoothing": "smoothing weight lam of scipy's make_smoothing_spline, m³ (waypoints "
        "in m, chord-length τ); 0 = a cubic spline through the waypoints, larger = smoother "
        "and farther from them",
    },
}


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

_REWARD_SPEC: _Spec = {f.name: (_nonneg, f.default) for f in dataclasses.fields(RewardWeights)}
_EPISODE_SPEC: _Spec = {
    "max_path_distance": (_pos, 50.0),
    "max_pitch_deg": (lambda v, f: _num(v, f, gt=0.0, le=90.0), 80.0),
    "max_speed": (_pos, 20.0),
    "max_rate": (_pos, 10.0),
    "failure_penalty": (_nonneg, 100.0),
}
_SIM_SPEC: _Spec = {
    "dt": (_pos, _REQUIRED),
    "duration": (_pos, _REQUIRED),
    "params": (lambda v, f: _str(v, f, PARAM_SETS), "completed"),
}
_VEHICLE_KEYS = ["path", "eta0", "nu0", "s0", "path_scale"]
_COORDINATION_KEYS = ["v_D", "K", "adjacency", "neighbours"]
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
