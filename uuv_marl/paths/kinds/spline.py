"""Path kind ``spline``: a C² cubic spline through or near waypoints."""

from __future__ import annotations

import math

import numpy as np

from uuv_marl.errors import PathSpecError
from uuv_marl.paths.base import Path
from uuv_marl.paths.layout import KIND_POLY
from uuv_marl.paths.registry import PathKind, register
from uuv_marl.paths.sampling import FamilySampler, side_copies, uniform
from uuv_marl.validators import _REQUIRED, _nonneg, _waypoints


class SplinePath(Path):
    """C² cubic spline through (``smoothing`` = 0) or near waypoints, chord-length τ.

    Interpolation uses :class:`scipy.interpolate.CubicSpline` (not-a-knot); smoothing
    uses :func:`scipy.interpolate.make_smoothing_spline` with ``lam = smoothing``.
    """

    kind = "spline"

    def __init__(self, waypoints, smoothing: float = 0.0):
        from scipy.interpolate import CubicSpline, PPoly, make_smoothing_spline

        W = np.asarray(waypoints, dtype=np.float64)
        if W.ndim != 2 or W.shape[1] != 3 or W.shape[0] < 4:
            raise PathSpecError("path.waypoints", "must be a list of at least 4 points [x, y, z]")
        chord = np.linalg.norm(np.diff(W, axis=0), axis=1)
        if np.any(chord <= 0):
            raise PathSpecError("path.waypoints", "consecutive waypoints must differ")
        t = np.concatenate([[0.0], np.cumsum(chord)])
        if smoothing > 0:
            pp = [
                PPoly.from_spline(make_smoothing_spline(t, W[:, d], lam=smoothing))
                for d in range(3)
            ]
        else:
            pp = [CubicSpline(t, W[:, d]) for d in range(3)]
        x = pp[0].x
        keep = np.nonzero(np.diff(x) > 0)[0]  # drop zero-length knot intervals
        breaks = np.concatenate([x[keep], [x[keep[-1] + 1]]])
        coefs = np.zeros((len(keep), 3, 5))
        for d in range(3):
            assert np.array_equal(pp[d].x, x)
            c = pp[d].c[:, keep]  # highest power first, local variable (τ − x_k)
            k = c.shape[0]
            for j in range(k):
                coefs[:, d, j] = c[k - 1 - j]
        spec = {"kind": self.kind, "waypoints": W.tolist(), "smoothing": float(smoothing)}
        super().__init__(breaks, [KIND_POLY] * len(keep), coefs, spec)


def _draw(rng, fam, *, length, origin, psi, climb, climb_range):
    """A random walk of waypoints from ``origin``: segment lengths from ``fam["segment_m"]``,
    heading changes uniform in ±``fam["turn_deg"]`` (not before the first segment) and a
    climb slope per segment from ``climb_range``; at least 4 waypoints and ``length`` plus
    one longest segment of waypoint chord."""
    ox, oy, oz = (float(x) for x in origin)
    turn = math.radians(uniform(rng, fam["turn_deg"]))
    pts = [np.array([ox, oy, oz])]
    h = psi
    total = 0.0
    while total < length + fam["segment_m"][1] or len(pts) < 4:
        seg = uniform(rng, fam["segment_m"])
        h += float(rng.uniform(-turn, turn)) if len(pts) > 1 else 0.0
        step = np.array([math.cos(h), math.sin(h), float(rng.uniform(*climb_range))]) * seg
        pts.append(pts[-1] + step)
        total += seg
    return {"kind": "spline", "waypoints": [p.tolist() for p in pts], "smoothing": 0.0}


def _copies(spec, n, spacing, psi):
    return side_copies(spec, n, spacing, psi, "waypoints")


KIND = register(
    PathKind(
        name="spline",
        cls=SplinePath,
        spec={
            "waypoints": (_waypoints, _REQUIRED),
            "smoothing": (_nonneg, 0.0),
        },
        doc="cubic spline (scipy) through `waypoints`; smoothing 0 = interpolating",
        example={
            "waypoints": [
                [0.0, 0.0, 10.0],
                [50.0, 10.0, 11.0],
                [100.0, 0.0, 12.0],
                [150.0, -10.0, 12.0],
            ]
        },
        order=4,
        sampler=FamilySampler(
            ranges={"segment_m": (5.0, 1000.0), "turn_deg": (0.0, 90.0)},
            draw=_draw,
            copies=_copies,
        ),
    )
)
