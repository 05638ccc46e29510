"""Shared by the law-only grids of rounds 21 and 22 (``settled_bandwidth.py``,
``speed_lookahead.py``): each variant of the base law against the tuned law on tune draws,
and the grid rule of agents/generalist/README.md (rounds 21, 22): eligible are the variants
with worst draw <= +0.005, mean no higher than the reference's and largest excess on either
axis no higher than the reference's + 0.01 mm; the lowest value of the round's objective
wins."""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from functools import partial

import numpy as np
from noise_floor import EPISODES, _gains

WORST_MAX = 0.005
EXCESS_SLACK_MM = 0.01


def zone4() -> dict:
    """Round 16's law (the shipped base law) as one gains dict."""
    return {**_gains("mixed_v1_guards"), **_gains("mixed_v1_zone4")}


def run_draw(seed: int, variants: dict[str, dict]):
    """(seed, sensor noise on and no current, {variant: (cost vs law − 1, excess y1, z1 mm)})."""
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    sc = load_distribution("mixed_v1").sample(seed)
    d = sc.disturbances
    p = run_episodes(sc, EPISODES, None, gains=apply_gains(sc, _gains("mixed_v1_guards")))
    row = {}
    for name, g in variants.items():
        m = run_episodes(sc, EPISODES, None, gains=apply_gains(sc, g))
        row[name] = (
            m["mean_cost"] / p["mean_cost"] - 1.0,
            1e3 * (m["ss_abs_cross_track_m"] - p["ss_abs_cross_track_m"]),
            1e3 * (m["ss_abs_vertical_m"] - p["ss_abs_vertical_m"]),
        )
    return seed, bool(d.noise.enabled and not d.current.enabled), row


def run_grid(variants: dict[str, dict], draws: int, jobs: int, json_out: str | None = None):
    from uuv_marl.distribution import SEED_RANGES

    lo = SEED_RANGES["tune"][0]
    with ProcessPoolExecutor(jobs) as ex:
        rows = list(ex.map(partial(run_draw, variants=variants), range(lo, lo + draws)))
    if json_out:
        with open(json_out, "w") as f:
            json.dump(rows, f)
    return rows


def table(rows, names: list[str], ref: str, objective: str) -> str:
    """Markdown table and verdict; ``objective`` "noisy" (round 21: the mean excess, larger
    axis, over the noisy draws without a current) or "mean" (round 22: the mean cost)."""
    noisy = np.array([n for _, n, _ in rows])
    seeds = [s for s, _, _ in rows]

    def terms(name):
        c, ey, ez = (np.array([r[name][j] for _, _, r in rows]) for j in range(3))
        return c, ey, ez, np.maximum(ey, ez)

    c0, ey0, ez0, _ = terms(ref)
    lines = [
        "| variant | mean cost vs law | worst draw | largest excess y1 (draw) | largest excess z1 "
        f"(draw) | noisy draws without current ({int(noisy.sum())}): mean / largest excess "
        "| eligible |",
        "|---|---|---|---|---|---|---|",
    ]
    best = None
    for name in names:
        c, ey, ez, e = terms(name)
        ok = (
            c.max() <= WORST_MAX
            and c.mean() <= c0.mean()
            and ey.max() <= ey0.max() + EXCESS_SLACK_MM
            and ez.max() <= ez0.max() + EXCESS_SLACK_MM
        )
        score = e[noisy].mean() if objective == "noisy" else c.mean()
        if name != ref and ok and (best is None or score < best[1]):
            best = (name, score)
        lines.append(
            f"| {name} | {c.mean():+.4f} | {c.max():+.4f} | {ey.max():+.3f} mm "
            f"({seeds[int(ey.argmax())]}) | {ez.max():+.3f} mm ({seeds[int(ez.argmax())]}) "
            f"| {e[noisy].mean():+.3f} / {e[noisy].max():+.3f} mm "
            f"| {'reference' if name == ref else ('yes' if ok else 'no')} |"
        )
    lines.append("")
    lines.append(f"winner: {best[0]}" if best else "no variant eligible: no candidate")
    return "\n".join(lines)


def cli(doc: str, variants, ref: str, objective: str, argv=None, patch: str | None = None) -> str:
    """The grid scripts' command line (``--draws``, ``--jobs``, ``--json``).  With ``patch``
    it refuses to run unless the gain keys of that experiment patch exist."""
    from uuv_marl.rl.tune import GAIN_KEYS

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=64)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", help="also write the per-draw rows here")
    a = ap.parse_args(argv)
    v = variants()
    if patch is not None and set().union(*v.values()) - set(GAIN_KEYS):
        raise SystemExit(f"apply agents/generalist/experiments/{patch}")
    return table(run_grid(v, a.draws, a.jobs, a.json), list(v), ref, objective)
