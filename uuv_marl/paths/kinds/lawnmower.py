"""Path kind ``lawnmower``: a survey pattern of straight legs and semicircular turns."""

from __future__ import annotations

import numpy as np

from uuv_marl.paths.base import Path, _arc_coef
from uuv_marl.paths.layout import KIND_ARC, KIND_POLY
from uuv_marl.paths.registry import PathKind, register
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
    )
)
