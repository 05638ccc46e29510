"""Round 12: the integrator zone b of the integral LOS, chosen on tune draws of mixed_v1.

Usage (from the repository root; ~2 min on 2 cores with ``--jobs 2``):

    python agents/generalist/scripts/zone_band.py [--draws 24] [--jobs 2]

The tuned law alone (``agents/tuned/mixed_v1_guards.json``) is run on the first ``--draws``
draws of mixed_v1's ``tune`` seed range (episode seeds 0, 1) without integral LOS, with
the integral gains of ``agents/tuned/mixed_v1_ilos.json`` and no zone, and with them and
the zones b = 0.5, 1 and 2 m.  Prints, per variant, the mean and worst cost against the
law without integral LOS, the largest steady-state excess over it (|y1| or |z1|, t >= 60 s)
and the largest steady-state error (agents/generalist/README.md, "Round 12").
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
BANDS = (0.5, 1.0, 2.0)


def variants() -> dict[str, dict]:
    il = json.loads((ROOT / "agents/tuned/mixed_v1_ilos.json").read_text())["gains"]
    ilos = {"ilos_y": il["ilos_y"], "ilos_z": il["ilos_z"]}
    out = {"none": {}, "no zone": ilos}
    out.update({f"b = {b:g} m": dict(ilos, ilos_band_m=b) for b in BANDS})
    return out


def run_draw(seed: int) -> dict[str, tuple[float, float, float]]:
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    base = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    sc = load_distribution("mixed_v1").sample(seed)
    row = {}
    for name, v in variants().items():
        m = run_episodes(sc, [0, 1], None, gains=apply_gains(sc, {**base, **v}))
        row[name] = (m["mean_cost"], m["ss_abs_cross_track_m"], m["ss_abs_vertical_m"])
    return row


def main(argv=None) -> str:
    from uuv_marl.distribution import SEED_RANGES

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=24)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    lo = SEED_RANGES["tune"][0]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(run_draw, range(lo, lo + a.draws)))
    lines = ["| integrator zone | mean cost vs law | worst draw | largest ss excess | largest ss |",
             "|---|---|---|---|---|"]  # fmt: skip
    for name in list(variants())[1:]:
        rel = [r[name][0] / r["none"][0] - 1.0 for r in rows]
        exc = [max(r[name][1] - r["none"][1], r[name][2] - r["none"][2]) for r in rows]
        ss = [max(r[name][1], r[name][2]) for r in rows]
        lines.append(f"| {name} | {np.mean(rel):+.4f} | {max(rel):+.4f} | "
                     f"{1000 * max(exc):+.1f} mm | {max(ss):.3f} m |")  # fmt: skip
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
