"""Path kind ``lawnmower``: a survey pattern of straight legs and semicircular turns."""

from __future__ import annotations

import math

import numpy as np

from uuv_marl.errors import ScenarioError
from uuv_marl.paths.base import Path, _arc_coef
from uuv_marl.paths.layout import KIND_ARC, KIND_POLY
from uuv_marl.paths.registry import PathKind, register
from uuv_marl.paths.sampling import FamilySampler, side_copies, uniform
from uuv_marl.validators import _REQUIRED, _int, _num, _pos, _vec3


class LawnmowerPath(Path):
    """Survey pattern: ``n_legs`` straight legs joined by semicircular turns (radius spacing/2).

    Turns alternate starboard/port; τ is arc length.  ``depth_step`` is added per leg and
    ramped linearly through the turns.
    """

    kind = "lawnmower"

    def __init__(self, origin, leg_length, spacing, n_legs, heading=0.0, depth_step=0.0):
        R = spacing / 2.0
        breaks = [0.0]
        kinds, coefs = [], []
        p = np.asarray(origin, dtype=np.float64).copy()
        h = float(heading)
        arc_len = np.pi * R
        for leg in range(int(n_legs)):
            d = np.array([np.cos(h), np.sin(h), 0.0])
            c = np.zeros((3, 5))
            c[:, 0] = p
            c[:, 1] = d
            kinds.append(KIND_POLY)
            coefs.append(c)
            breaks.append(breaks[-1] + leg_length)
            p = p + leg_length * d
            if leg == n_legs - 1:
                break
            right = leg % 2 == 0
            n = np.array([-np.sin(h), np.cos(h), 0.0]) * (1.0 if right else -1.0)
            center = p + R * n
            om = (1.0 if right else -1.0) / R
            phase = np.arctan2(-n[1], -n[0])
            kinds.append(KIND_ARC)
            coefs.append(_arc_coef(center, R, om, phase, depth_step / arc_len))
            breaks.append(breaks[-1] + arc_len)
            p = center + R * n
            p[2] = center[2] + depth_step
            h = h + np.pi
        spec = {"kind": self.kind, "origin": [float(x) for x in origin],
                "leg_length": float(leg_length), "spacing": float(spacing),
                "n_legs": int(n_legs), "heading": float(heading),
                "depth_step": float(depth_step)}  # fmt: skip
        super().__init__(breaks, kinds, np.array(coefs), spec)


def _draw(rng, fam, *, length, origin, psi, climb, climb_range):
    """Leg length, spacing and depth step from ``fam``; enough legs for ``length``."""
    ox, oy, oz = (float(x) for x in origin)
    leg = uniform(rng, fam["leg_length_m"])
    sp = uniform(rng, fam["spacing_m"])
    n_legs = max(1, int(math.ceil(length / (leg + 0.5 * math.pi * sp))) + 1)
    return {
        "kind": "lawnmower",
        "origin": [ox, oy, oz],
        "heading": float(psi),
        "leg_length": leg,
        "spacing": sp,
        "n_legs": n_legs,
        "depth_step": uniform(rng, fam["depth_step_m"]),
    }


def _copies(spec, n, spacing, psi):
    """Side by side, at most 0.9 of the turn diameter across in all (at least 4 m apart)."""
    spacing = min(spacing, max(4.0, 0.9 * spec["spacing"] / max(n - 1, 1)))
    return side_copies(spec, n, spacing, psi, "origin")


def _check(fam, max_curvature):
    if fam["spacing_m"][0] < 2.0 / max_curvature:
        raise ScenarioError(
            "spacing_m",
            f"low end must be >= 2/max_curvature = {2.0 / max_curvature:g} m (turn radius "
            f"spacing/2), got {fam['spacing_m'][0]:g}",
        )


KIND = register(
    PathKind(
        name="lawnmower",
        cls=LawnmowerPath,
        spec={
            "origin": (_vec3, _REQUIRED),
            "heading": (_num, 0.0),
            "leg_length": (_pos, _REQUIRED),
            "spacing": (_pos, _REQUIRED),
            "n_legs": (lambda v, f: _int(v, f, ge=1), _REQUIRED),
            "depth_step": (_num, 0.0),
        },
        doc="`n_legs` parallel legs of `leg_length`, `spacing` apart, from `origin`",
        example={"origin": [0.0, 0.0, 10.0], "leg_length": 150.0, "spacing": 40.0, "n_legs": 3},
        order=3,
        sampler=FamilySampler(
            ranges={
                "leg_length_m": (10.0, 5000.0),
                "spacing_m": (2.0, 1000.0),
                "depth_step_m": (-50.0, 50.0),
            },
            draw=_draw,
            copies=_copies,
            check=_check,
        ),
    )
)
