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
