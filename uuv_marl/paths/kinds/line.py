"""Path kind ``line``: a straight line."""

from __future__ import annotations

import numpy as np

from uuv_marl.errors import PathSpecError
from uuv_marl.paths.base import Path
from uuv_marl.paths.layout import KIND_POLY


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
