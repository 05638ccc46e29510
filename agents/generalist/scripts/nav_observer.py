"""Rounds 26 and 26b: a navigation observer with a noise gate in the base law, on the tune draws.

Usage (from the repository root; ~1 min on 2 cores once compiled, the first run compiles
for a few minutes):

    python agents/generalist/scripts/nav_observer.py --json /tmp/round26_grid.json
    python agents/generalist/scripts/nav_observer.py --near-path --json /tmp/round26b_grid.json

Rounds 26 and 26b ran with the observer as an experiment patch; it has since landed as
:mod:`uuv_marl.control.observer` (off unless ``obs_pos_rad_s`` is set): the law reads a model-based estimate of
its state (bandwidths ω_p of position and attitude, ω_v of the velocities, gains keys
``obs_pos_rad_s``, ``obs_vel_rad_s``) blended with the raw measurement by a noise gate
(threshold s, ``obs_noise_m``, σ̂ filtered with ``obs_noise_filter_s`` = 10 s) and, with
``--near-path`` (round 26b), a near-path gate of band b (``obs_band_m``).  On the first
``--draws`` draws of mixed_v1's tune range (episode seeds 0, 1) it runs round 22c's law
(``agents/tuned/mixed_v1_zone6b.json``) and the pre-registered grid on it, each against
the tuned law (``mixed_v1_guards.json``), and prints the table and the verdict of the grid
rule of agents/generalist/README.md, "Round 26".
"""

from __future__ import annotations

import sys

from law_grid import cli
from noise_floor import _gains

BANDWIDTHS = ((0.3, 0.3), (0.5, 0.5), (0.5, 1.0))
NOISE_M = (0.01, 0.02)
BANDWIDTHS_B = ((0.5, 0.5), (0.5, 1.0))
BANDS_M = (0.05, 0.1, 0.3)
REF = "round 22c (mixed_v1_zone6b)"


def _ref() -> dict:
    return {**_gains("mixed_v1_guards"), **_gains("mixed_v1_zone6b")}


def _obs(z: dict, wp: float, wv: float, s: float, **extra) -> dict:
    return dict(z, obs_pos_rad_s=wp, obs_vel_rad_s=wv, obs_noise_m=s, obs_noise_filter_s=10.0,
                **extra)  # fmt: skip


def variants() -> dict[str, dict]:
    """Round 26's grid: (ω_p, ω_v) x s."""
    z = _ref()
    out = {REF: z}
    for wp, wv in BANDWIDTHS:
        for s in NOISE_M:
            out[f"ω_p = {wp:g}, ω_v = {wv:g} rad/s, s = {1e3 * s:g} mm"] = _obs(z, wp, wv, s)
    return out


def variants_b() -> dict[str, dict]:
    """Round 26b's grid: (ω_p, ω_v) x b at s = 20 mm."""
    z = _ref()
    out = {REF: z}
    for wp, wv in BANDWIDTHS_B:
        for b in BANDS_M:
            out[f"ω_p = {wp:g}, ω_v = {wv:g} rad/s, b = {b:g} m"] = _obs(
                z, wp, wv, 0.02, obs_band_m=b
            )
    return out


def main(argv=None) -> str:
    argv = list(sys.argv[1:] if argv is None else argv)
    near = "--near-path" in argv
    if near:
        argv.remove("--near-path")
    doc = __doc__ + "\n\n--near-path: round 26b's grid (the near-path gate)."
    return cli(doc, variants_b if near else variants, REF, "noisy", argv)


if __name__ == "__main__":
    print(main())
