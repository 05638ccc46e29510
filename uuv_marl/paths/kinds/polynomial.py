"""Path kind ``polynomial``: the paper's family, degree ≤ 4 per coordinate."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uuv_marl.errors import PathSpecError
from uuv_marl.paths.base import Path
from uuv_marl.paths.layout import KIND_POLY, MAX_DEG
from uuv_marl.paths.registry import PathKind, register
from uuv_marl.paths.sampling import FamilySampler, side_copies, uniform
from uuv_marl.validators import _REQUIRED, _coeffs, _pos, _vec3


class PolynomialPath(Path):
    """Paper family: p(τ) = Σ_k c_k τ^k + offset, degree ≤ 4, τ ∈ [0, τ_max] (paper §5)."""

    kind = "polynomial"

    def __init__(self, coeffs: Sequence[Sequence[float]], tau_max: float, offset=(0.0, 0.0, 0.0)):
        c = np.zeros((1, 3, 5))
        if len(coeffs) != 3:
            raise PathSpecError("path.coeffs", "must have 3 rows (x, y, z)")
        for d in range(3):
            row = np.asarray(coeffs[d], dtype=np.float64)
            if row.ndim != 1 or not 1 <= row.shape[0] <= MAX_DEG:
                raise PathSpecError("path.coeffs", f"row {d} must have 1..{MAX_DEG} coefficients")
            c[0, d, : row.shape[0]] = row
        c[0, :, 0] += np.asarray(offset, dtype=np.float64)
        spec = {"kind": self.kind, "coeffs": [list(map(float, r)) for r in coeffs],
                "tau_max": float(tau_max), "offset": [float(x) for x in offset]}  # fmt: skip
        super().__init__([0.0, float(tau_max)], [KIND_POLY], c, spec)


def _draw(rng, fam, *, length, origin, psi, climb, climb_range):
    """p(τ) = origin + τ t̂ + f(τ) n̂ + climb τ ẑ,  f = bend·L·(a2 u² + a3 u³ + a4 u⁴),
    u = τ/L, with bend from ``fam["bend"]`` and a2, a3, a4 uniform in [-1, 1]."""
    ox, oy, oz = (float(x) for x in origin)
    c, s = math.cos(psi), math.sin(psi)
    bend = uniform(rng, fam["bend"])
    a = rng.uniform(-1.0, 1.0, 3)
    L = float(length)
    f = [0.0, 0.0, bend * a[0] / L, bend * a[1] / L**2, bend * a[2] / L**3]
    return {
        "kind": "polynomial",
        "tau_max": L,
        "offset": [ox, oy, oz],
        "coeffs": [
            [0.0, c] + [-s * x for x in f[2:]],
            [0.0, s] + [c * x for x in f[2:]],
            [0.0, climb, 0.0, 0.0, 0.0],
        ],
    }


def _copies(spec, n, spacing, psi):
    return side_copies(spec, n, spacing, psi, "offset")


KIND = register(
    PathKind(
        name="polynomial",
        cls=PolynomialPath,
        spec={
            "coeffs": (_coeffs, _REQUIRED),
            "offset": (_vec3, (0.0, 0.0, 0.0)),
            "tau_max": (_pos, _REQUIRED),
        },
        doc="p(τ) = offset + Σ_k coeffs[axis][k] τ^k for τ in [0, tau_max] (paper §5)",
        example={"coeffs": [[0.0, 1.0], [0.0, 0.5, 1e-3], [0.0]], "tau_max": 100.0},
        order=0,
        sampler=FamilySampler(ranges={"bend": (0.0, 1.0)}, draw=_draw, copies=_copies),
    )
)
