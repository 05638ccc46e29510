"""What a scenario distribution (:mod:`uuv_marl.distribution`) needs from a path kind: its
*family*, the random paths of that kind, as one :class:`FamilySampler` in the kind's
:class:`~uuv_marl.paths.registry.PathKind`.

A distribution file lists the families to draw (``[paths] kinds = [...]``) and, per family,
a table of ``[low, high]`` intervals (``[paths.helix] radius_m = [25.0, 60.0]``); the
sampler declares which keys that table has and their allowed bounds, draws one path spec
from the intervals and lays out one copy per vehicle.  Every random number comes from the
generator passed in (the draw's own), in a fixed order, so a draw is a function of the seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["FamilySampler", "uniform", "side_copies"]

Interval = tuple[float, float]
Spec = dict[str, Any]


@dataclass(frozen=True)
class FamilySampler:
    """The random paths of one kind.

    ``ranges``: the keys of the family's distribution table, each with the bounds its
    ``[low, high]`` interval must lie in (``{"radius_m": (1.0, 1000.0), ...}``; may be empty).

    ``draw(rng, fam, *, length, origin, psi, climb, climb_range) -> spec``: one path spec (a
    ``path`` table with its ``kind``) at least ``length`` m long, starting at ``origin``
    (x, y, z) with heading ``psi`` (rad); ``fam`` holds the file's intervals (key of
    ``ranges`` -> ``(low, high)``), ``climb`` the draw's climb slope (dz per metre) and
    ``climb_range`` the file's ``[paths] climb`` interval.

    ``copies(spec, n, spacing, psi) -> [spec, ...]``: the ``n`` vehicles' paths from the base
    spec, about ``spacing`` m apart across the heading ``psi``.

    ``check(fam, max_curvature)``: optional; raises
    :class:`~uuv_marl.errors.ScenarioError` whose ``field`` is a key of ``ranges`` when the
    intervals cannot meet ``[paths] max_curvature`` (1/m).
    """

    ranges: Mapping[str, Interval]
    draw: Callable[..., Spec]
    copies: Callable[[Spec, int, float, float], list[Spec]]
    check: Callable[[Mapping[str, Interval], float], None] | None = None


def uniform(rng: np.random.Generator, r: Interval) -> float:
    """One draw from the interval ``r`` (its low end, without a draw, if it is a point)."""
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def _shifted(value: Any, d: np.ndarray) -> list:
    if value and isinstance(value[0], Sequence):  # a list of points
        return [_shifted(p, d) for p in value]
    return [float(a + b) for a, b in zip(value, d, strict=True)]


def side_copies(spec: Spec, n: int, spacing: float, psi: float, key: str) -> list[Spec]:
    """``n`` copies of ``spec`` translated sideways (across the heading ``psi``), ``spacing``
    m apart and centred on the original; ``key`` is the spec's position entry (a point, or a
    list of points such as spline waypoints) that the translation moves."""
    side = np.array([-math.sin(psi), math.cos(psi), 0.0])
    out = []
    for i in range(n):
        d = (i - 0.5 * (n - 1)) * spacing * side
        out.append({**spec, key: _shifted(spec[key], d)})
    return out
