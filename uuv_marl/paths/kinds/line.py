"""Path kind ``line``: a straight line."""

from __future__ import annotations

import math

import numpy as np

from uuv_marl.errors import PathSpecError
from uuv_marl.paths.base import Path
from uuv_marl.paths.layout import KIND_POLY
from uuv_marl.paths.registry import PathKind, register
from uuv_marl.paths.sampling import FamilySampler, side_copies
from uuv_marl.validators import _REQUIRED, _nonzero_vec3, _pos, _vec3


class LinePath(Path):
    """Straight line p(τ) = start + τ d̂, τ ∈ [0, length] (τ is arc length)."""

    kind = "line"

    def __init__(self, start, direction, length: float):
        d = np.asarray(direction, dtype=np.float64)
        n = np.linalg.norm(d)
        if not n > 0:
            raise PathSpecError("path.direction", "must be a nonzero vector")
        d = d / n
        c = np.zeros((1, 3, 5))
        c[0, :, 0] = start
        c[0, :, 1] = d
        spec = {"kind": self.kind, "start": [float(x) for x in start],
                "direction": [float(x) for x in direction], "length": float(length)}  # fmt: skip
        super().__init__([0.0, float(length)], [KIND_POLY], c, spec)


def _draw(rng, fam, *, length, origin, psi, climb, climb_range):
    """The line of the draw's heading and climb slope (no random numbers of its own)."""
    ox, oy, oz = (float(x) for x in origin)
    return {
        "kind": "line",
        "start": [ox, oy, oz],
        "direction": [math.cos(psi), math.sin(psi), climb],
        "length": float(length),
    }


def _copies(spec, n, spacing, psi):
    return side_copies(spec, n, spacing, psi, "start")


KIND = register(
    PathKind(
        name="line",
        cls=LinePath,
        spec={
            "start": (_vec3, _REQUIRED),
            "direction": (_nonzero_vec3, _REQUIRED),
            "length": (_pos, _REQUIRED),
        },
        doc="p(τ) = start + τ·direction/|direction| for τ in [0, length]",
        example={"start": [0.0, 0.0, 10.0], "direction": [1.0, 0.0, 0.0], "length": 200.0},
        order=1,
        sampler=FamilySampler(ranges={}, draw=_draw, copies=_copies),
    )
)
