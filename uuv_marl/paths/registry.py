"""Path kinds by name and :func:`make_path`."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from uuv_marl.errors import PathSpecError
from uuv_marl.paths.base import Path
from uuv_marl.paths.kinds.helix import HelixPath
from uuv_marl.paths.kinds.lawnmower import LawnmowerPath
from uuv_marl.paths.kinds.line import LinePath
from uuv_marl.paths.kinds.polynomial import PolynomialPath
from uuv_marl.paths.kinds.spline import SplinePath


def _vec3(spec, key, field):
    try:
        v = np.asarray(spec[key], dtype=np.float64)
    except KeyError:
        raise PathSpecError(f"{field}.{key}", "missing required key") from None
    except (TypeError, ValueError):
        raise PathSpecError(f"{field}.{key}", "must be a list of 3 numbers") from None
    if v.shape != (3,):
        raise PathSpecError(f"{field}.{key}", f"must have 3 entries, got shape {v.shape}")
    return v


def _pos(spec, key, field, default=None, allow_zero=False):
    if key not in spec:
        if default is None:
            raise PathSpecError(f"{field}.{key}", "missing required key")
        return float(default)
    val = spec[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise PathSpecError(f"{field}.{key}", f"must be a number, got {type(val).__name__}")
    if not (val > 0 or (allow_zero and val == 0)) or not math.isfinite(val):
        raise PathSpecError(
            f"{field}.{key}", f"must be {'>= 0' if allow_zero else '> 0'}, got {val}"
        )
    return float(val)


PATH_CLASSES = {
    "polynomial": PolynomialPath,
    "line": LinePath,
    "helix": HelixPath,
    "lawnmower": LawnmowerPath,
    "spline": SplinePath,
}


def make_path(spec: Mapping, field: str = "path") -> Path:
    """Build a path from a spec mapping with a ``kind`` key (see ``PATH_CLASSES``)."""
    spec = dict(spec)
    kind = spec.pop("kind", None)
    if kind not in PATH_CLASSES:
        raise PathSpecError(
            f"{field}.kind", f"unknown path kind {kind!r}; allowed: {sorted(PATH_CLASSES)}"
        )
    try:
        if kind == "polynomial":
            return PolynomialPath(
                spec["coeffs"], _pos(spec, "tau_max", field), spec.get("offset", (0, 0, 0))
            )
        if kind == "line":
            return LinePath(
                _vec3(spec, "start", field),
                _vec3(spec, "direction", field),
                _pos(spec, "length", field),
            )
        if kind == "helix":
            return HelixPath(
                _vec3(spec, "center", field), _pos(spec, "radius", field), float(spec.get("pitch", 0.0)),
                _pos(spec, "turns", field), float(spec.get("phase", 0.0)), bool(spec.get("clockwise", False)),
            )  # fmt: skip
        if kind == "lawnmower":
            return LawnmowerPath(
                _vec3(spec, "origin", field), _pos(spec, "leg_length", field), _pos(spec, "spacing", field),
                int(_pos(spec, "n_legs", field)), float(spec.get("heading", 0.0)),
                float(spec.get("depth_step", 0.0)),
            )  # fmt: skip
        return SplinePath(
            spec["waypoints"], _pos(spec, "smoothing", field, default=0.0, allow_zero=True)
        )
    except KeyError as e:
        raise PathSpecError(f"{field}.{e.args[0]}", "missing required key") from None
    except PathSpecError as e:
        if e.field.startswith("path.") and field != "path":
            raise PathSpecError(field + e.field[4:], e.detail) from None
        raise
