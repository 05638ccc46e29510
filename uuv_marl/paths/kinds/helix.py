"""Path kind ``helix``: a helix about a vertical axis."""

from __future__ import annotations

import math

import numpy as np

from uuv_marl.errors import ScenarioError
from uuv_marl.paths.base import Path, _arc_coef
from uuv_marl.paths.layout import KIND_ARC
from uuv_marl.paths.registry import PathKind, register
from uuv_marl.paths.sampling import FamilySampler, uniform
from uuv_marl.validators import _REQUIRED, _bool, _num, _pos, _vec3


class HelixPath(Path):
    """Helix about a vertical axis; τ is the turning angle (rad), so |p′| = √(R² + (pitch/2π)²).

    ``pitch`` is the depth gained per turn (z down, may be negative or zero).
    """

    kind = "helix"

    def __init__(self, center, radius, pitch, turns, phase=0.0, clockwise=False):
        om = -1.0 if clockwise else 1.0
        c = _arc_coef(center, radius, om, phase, pitch / (2 * np.pi))
        c[0, 0] = center[0]
        spec = {"kind": self.kind, "center": [float(x) for x in center], "radius": float(radius),
                "pitch": float(pitch), "turns": float(turns), "phase": float(phase),
                "clockwise": bool(clockwise)}  # fmt: skip
        super().__init__([0.0, 2 * np.pi * turns], [KIND_ARC], c[None], spec)


def _draw(rng, fam, *, length, origin, psi, climb, climb_range):
    """Radius and pitch from ``fam``, enough turns for ``length``, a random sense and phase;
    the centre puts the start at ``origin``."""
    ox, oy, oz = (float(x) for x in origin)
    R = uniform(rng, fam["radius_m"])
    pitch = uniform(rng, fam["pitch_m"])
    turns = length / (2 * math.pi * math.hypot(R, pitch / (2 * math.pi)))
    clockwise = bool(rng.random() < 0.5)
    phase = float(rng.uniform(-math.pi, math.pi))
    return {
        "kind": "helix",
        "center": [ox - R * math.cos(phase), oy - R * math.sin(phase), oz],
        "radius": R,
        "pitch": pitch,
        "turns": float(turns),
        "phase": phase,
        "clockwise": clockwise,
    }


def _copies(spec, n, spacing, psi):
    """Interleaved helices: one axis, phases 2πi/n apart (``spacing`` is not used)."""
    om = -1.0 if spec["clockwise"] else 1.0
    return [dict(spec, phase=float(spec["phase"] + om * 2 * math.pi * i / n)) for i in range(n)]


def _check(fam, max_curvature):
    if fam["radius_m"][0] < 1.0 / max_curvature:
        raise ScenarioError(
            "radius_m",
            f"low end must be >= 1/max_curvature = {1.0 / max_curvature:g} m, "
            f"got {fam['radius_m'][0]:g}",
        )


KIND = register(
    PathKind(
        name="helix",
        cls=HelixPath,
        spec={
            "center": (_vec3, _REQUIRED),
            "radius": (_pos, _REQUIRED),
            "pitch": (_num, _REQUIRED),
            "turns": (_pos, _REQUIRED),
            "phase": (_num, 0.0),
            "clockwise": (_bool, False),
        },
        doc="circle of `radius` about `center` (+z = down), descending `pitch` m per turn",
        example={"center": [0.0, 0.0, 10.0], "radius": 40.0, "pitch": 5.0, "turns": 2.0},
        order=2,
        sampler=FamilySampler(
            ranges={"radius_m": (1.0, 1000.0), "pitch_m": (-100.0, 100.0)},
            draw=_draw,
            copies=_copies,
            check=_check,
        ),
    )
)
