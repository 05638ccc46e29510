"""Round 21: a settled bandwidth in the base law, on the tune draws (no candidate came of it).

Usage (from the repository root; ~6 min on 2 cores):

    git apply agents/generalist/experiments/round21_settled_bandwidth.patch
    python agents/generalist/scripts/settled_bandwidth.py --json /tmp/round21_grid.json
    git apply -R agents/generalist/experiments/round21_settled_bandwidth.patch

The patch adds, per axis, a weight w that is 1 where the 10 s filtered error e_f is small
next to the error's own fluctuation σ̂ (|e_f| <= c σ̂ and |e_f| <= b) and multiplies the
axis's LOS ε by 1 + (f_ε − 1) w and its inner-loop gain (k3 or k4) by 1 + (f_k − 1) w.
On the first ``--draws`` draws of mixed_v1's tune range (episode seeds 0, 1) this script
runs round 16's law (``agents/tuned/mixed_v1_zone4.json``) and the pre-registered grid
c x b x (f_ε, f_k) on it, each against the tuned law (``mixed_v1_guards.json``), and prints
the table and the verdict of the grid rule of agents/generalist/README.md, "Round 21".
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from noise_floor import EPISODES, _gains

RATIOS = (0.25, 0.5)
BANDS_M = (0.01, 0.03)
FACTORS = ((1.0, 0.8), (1.25, 0.8), (1.5, 1.0))
REF = "round 16 (mixed_v1_zone4)"
WORST_MAX = 0.005
EXCESS_SLACK_MM = 0.01


def variants() -> dict[str, dict]:
    z4 = {**_gains("mixed_v1_guards"), **_gains("mixed_v1_zone4")}
    out = {REF: z4}
    for c in RATIOS:
        for b in BANDS_M:
            for fe, fk in FACTORS:
                out[f"c = {c:g}, b = {1e3 * b:g} mm, f_ε = {fe:g}, f_k = {fk:g}"] = dict(
                    z4,
                    settled_ratio=c,
                    settled_band_m=b,
                    settled_eps_factor=fe,
                    settled_k_factor=fk,
                )
    return out


def run_draw(seed: int):
    """(seed, noise on and no current, {variant: (cost vs law − 1, excess y1, z1 in mm)})."""
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    sc = load_distribution("mixed_v1").sample(seed)
    d = sc.disturbances
    p = run_episodes(sc, EPISODES, None, gains=apply_gains(sc, _gains("mixed_v1_guards")))
    row = {}
    for name, g in variants().items():
        m = run_episodes(sc, EPISODES, None, gains=apply_gains(sc, g))
        row[name] = (
            m["mean_cost"] / p["mean_cost"] - 1.0,
            1e3 * (m["ss_abs_cross_track_m"] - p["ss_abs_cross_track_m"]),
            1e3 * (m["ss_abs_vertical_m"] - p["ss_abs_vertical_m"]),
        )
    return seed, bool(d.noise.enabled and not d.current.enabled), row


def table(rows) -> str:
    noisy = np.array([n for _, n, _ in rows])
    seeds = [s for s, _, _ in rows]

    def terms(name):
        c, ey, ez = (np.array([r[name][j] for _, _, r in rows]) for j in range(3))
        return c, ey, ez, np.maximum(ey, ez)

    c0, ey0, ez0, _ = terms(REF)
    lines = [
        "| variant | mean cost vs law | worst draw | largest excess y1 (draw) | largest excess z1 "
        f"(draw) | noisy draws without current ({int(noisy.sum())}): mean / largest excess "
        "| eligible |",
        "|---|---|---|---|---|---|---|",
    ]
    best = None
    for name in variants():
        c, ey, ez, e = terms(name)
        ok = (
            c.max() <= WORST_MAX
            and c.mean() <= c0.mean()
            and ey.max() <= ey0.max() + EXCESS_SLACK_MM
            and ez.max() <= ez0.max() + EXCESS_SLACK_MM
        )
        if name != REF and ok and (best is None or e[noisy].mean() < best[1]):
            best = (name, e[noisy].mean())
        lines.append(
            f"| {name} | {c.mean():+.4f} | {c.max():+.4f} | {ey.max():+.3f} mm "
            f"({seeds[int(ey.argmax())]}) | {ez.max():+.3f} mm ({seeds[int(ez.argmax())]}) "
            f"| {e[noisy].mean():+.3f} / {e[noisy].max():+.3f} mm "
            f"| {'reference' if name == REF else ('yes' if ok else 'no')} |"
        )
    lines.append("")
    lines.append(f"winner: {best[0]}" if best else "no variant eligible: no candidate")
    return "\n".join(lines)


def main(argv=None) -> str:
    from uuv_marl.distribution import SEED_RANGES
    from uuv_marl.rl.tune import GAIN_KEYS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=64)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", help="also write the per-draw rows here")
    a = ap.parse_args(argv)
    if "settled_ratio" not in GAIN_KEYS:
        raise SystemExit("apply agents/generalist/experiments/round21_settled_bandwidth.patch")
    lo = SEED_RANGES["tune"][0]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(run_draw, range(lo, lo + a.draws)))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f)
    return table(rows)


if __name__ == "__main__":
    print(main())
