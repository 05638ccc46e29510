"""Round 18: the steady-state floor of the base law under sensor noise (a diagnosis, no choice).

Usage (from the repository root, in a checkout of the commit that
agents/generalist/experiments/BASES.json names for the patch; each under ~3 min on 2 cores):

    python agents/generalist/scripts/noise_floor.py --channels          # which noise drives it
    python agents/generalist/scripts/noise_floor.py --grid              # gain-only variants
    git apply agents/generalist/experiments/round18_los_observer.patch  # then, e.g.:
    python agents/generalist/scripts/noise_floor.py --grid --kernel     # + the patch's variants
    git apply -R agents/generalist/experiments/round18_los_observer.patch

``--channels``: on one tune draw (default 100016: sensor noise at 0.97 of
paper_disturbed_v0's, no current, no mismatch), the steady-state errors |y1|, |z1|
(t >= 60 s, episode seeds 0, 1) of the tuned law (``agents/tuned/mixed_v1_guards.json``),
round 16's law (``mixed_v1_zone4.json``) and the latter with a gain scaled down, with each
measurement-noise channel (position, attitude, linear velocity, rates) alone.

``--grid``: on the first ``--draws`` draws of mixed_v1's tune range (episode seeds 0, 1),
round 16's law and variants of it, each against the tuned law: mean and worst cost, the
largest steady-state excess per axis, the number of draws with an excess above 0.001 mm
on either axis, and the mean excess on the draws with sensor noise.  The variants are a
vertical integrator with the deadband (``ilos_z``, ``ilos_deadband_m``) and an *oracle*
that lowers the gains with the draw's known position-noise sigma σ_p (factor
1/(1 + σ_p/n0) on k3, k4 or on k1 … k4; the law cannot know σ_p, so this only bounds what
a noise-adaptive bandwidth could give).  ``--kernel`` runs, instead, round 16's law and the variants of whichever
``experiments/round18_*.patch`` is applied: a low-pass filter on the LOS input
(``los_filter_s``), an observer of the LOS input driven by the model's error rate
(``los_observer_s``), or a low-pass filter on what the integrators integrate
(``ilos_integrand_filter_s``).  agents/generalist/README.md, "Round 18", has the tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
EPISODES = [0, 1]
KERNEL_KEYS = {
    "los_filter_s": (0.25, 0.5, 1.0),
    "los_observer_s": (0.25, 0.5, 1.0, 2.0),
    "ilos_integrand_filter_s": (0.5, 1.0, 2.0),
}
ORACLE_N0 = (0.05, 0.1, 0.2)
CHANNELS = {
    "all channels": {},
    "position only": {"ang": 0.0, "lin": 0.0, "rate": 0.0},
    "attitude only": {"pos": 0.0, "lin": 0.0, "rate": 0.0},
    "linear velocity only": {"pos": 0.0, "ang": 0.0, "rate": 0.0},
    "all but position": {"pos": 0.0},
}


def _gains(name: str) -> dict:
    return json.loads((ROOT / f"agents/tuned/{name}.json").read_text())["gains"]


def variants(kernel: bool) -> dict[str, object]:
    """{label: extra gains over round 16's law, or a callable (scenario) -> extra gains}."""
    from uuv_marl.rl.tune import GAIN_KEYS

    base = _gains("mixed_v1_guards")
    out: dict[str, object] = {"round 16 (mixed_v1_zone4)": {}}
    if kernel:
        found = [k for k in KERNEL_KEYS if k in GAIN_KEYS]
        if not found:
            raise SystemExit("--kernel: apply one of agents/generalist/experiments/*.patch first")
        for k in found:
            for v in KERNEL_KEYS[k]:
                out[f"+ {k} = {v:g}"] = {k: v}
        return out
    for sz in (0.238, 1.9):
        for d in (0.03, 0.01, 0.005):
            out[f"+ vertical integrator σ_z = {sz:g}, d = {d:g} m"] = {
                "ilos_z": sz,
                "ilos_deadband_m": d,
            }
    for keys in (("k3", "k4"), ("k1", "k2", "k3", "k4")):
        for n0 in ORACLE_N0:

            def oracle(sc, keys=keys, n0=n0):
                n = sc.disturbances.noise
                f = 1.0 / (1.0 + (n.pos if n.enabled else 0.0) / n0)
                return {k: base[k] * f for k in keys}

            out[f"oracle: {', '.join(keys)} × 1/(1 + σ_p/{n0:g} m)"] = oracle
    return out


def run_draw(seed: int, kernel: bool):
    """(seed, sensor noise on, {variant: (cost vs law − 1, excess y1, excess z1)})."""
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    base = _gains("mixed_v1_guards")
    z4 = _gains("mixed_v1_zone4")
    sc = load_distribution("mixed_v1").sample(seed)
    p = run_episodes(sc, EPISODES, None, gains=apply_gains(sc, base))
    row = {}
    for name, v in variants(kernel).items():
        extra = v(sc) if callable(v) else v
        m = run_episodes(sc, EPISODES, None, gains=apply_gains(sc, {**base, **z4, **extra}))
        row[name] = (
            m["mean_cost"] / p["mean_cost"] - 1.0,
            m["ss_abs_cross_track_m"] - p["ss_abs_cross_track_m"],
            m["ss_abs_vertical_m"] - p["ss_abs_vertical_m"],
        )
    return seed, sc.disturbances.noise.enabled, row


def grid_table(rows, kernel: bool) -> str:
    lines = [
        "| variant | mean cost vs law | worst draw | largest excess y1 (draw) | largest excess z1 (draw) "
        "| draws > 0 | noisy draws: mean excess y1 / z1 |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in variants(kernel):
        seeds = [s for s, _, _ in rows]
        c = np.array([r[name][0] for _, _, r in rows])
        ey = np.array([r[name][1] for _, _, r in rows])
        ez = np.array([r[name][2] for _, _, r in rows])
        noisy = np.array([n for _, n, _ in rows])
        pos = int(np.sum(np.maximum(ey, ez) > 1e-6))
        lines.append(
            f"| {name} | {c.mean():+.4f} | {c.max():+.4f} "
            f"| {1e3 * ey.max():+.3f} mm ({seeds[int(ey.argmax())]}) "
            f"| {1e3 * ez.max():+.3f} mm ({seeds[int(ez.argmax())]}) | {pos} of {len(rows)} "
            f"| {1e3 * ey[noisy].mean():+.2f} / {1e3 * ez[noisy].mean():+.2f} mm |"
        )
    return "\n".join(lines)


def channels_table(seed: int) -> str:
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    base = _gains("mixed_v1_guards")
    z4 = {**base, **_gains("mixed_v1_zone4")}
    laws = {
        "tuned law": base,
        "round 16": z4,
        "round 16, k3, k4 halved": dict(z4, k3=base["k3"] / 2, k4=base["k4"] / 2),
    }
    sc = load_distribution("mixed_v1").sample(seed)
    n = sc.disturbances.noise
    lines = [
        f"draw {seed}: noise σ pos {n.pos:.3f} m, ang {n.ang:.4f} rad, lin {n.lin:.3f} m/s, "
        f"rate {n.rate:.4f} rad/s; current {sc.disturbances.current.enabled}, mismatch "
        f"p {sc.disturbances.mismatch.p:.2f}\n",
        "| noise | " + " | ".join(f"{k}: ss y1 / z1" for k in laws) + " |",
        "|---|" + "---|" * len(laws),
    ]
    for label, kw in CHANNELS.items():
        d = dataclasses.replace(sc.disturbances, noise=dataclasses.replace(n, **kw))
        s2 = dataclasses.replace(sc, disturbances=d)
        cells = []
        for g in laws.values():
            m = run_episodes(s2, EPISODES, None, gains=apply_gains(s2, g))
            cells.append(
                f"{1e3 * m['ss_abs_cross_track_m']:.2f} / {1e3 * m['ss_abs_vertical_m']:.2f} mm"
            )
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> str:
    from uuv_marl.distribution import SEED_RANGES

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--channels", action="store_true", help="noise channels on one draw")
    ap.add_argument("--seed", type=int, default=100016, help="the --channels draw")
    ap.add_argument("--grid", action="store_true", help="the variants on the tune draws")
    ap.add_argument("--kernel", action="store_true", help="add the applied patch's variants")
    ap.add_argument("--draws", type=int, default=64)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    if a.channels:
        return channels_table(a.seed)
    if not a.grid:
        ap.error("give --channels or --grid")
    variants(a.kernel)  # fail early without the patch
    lo = SEED_RANGES["tune"][0]
    seeds = range(lo, lo + a.draws)
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(run_draw, seeds, [a.kernel] * len(seeds)))
    return grid_table(rows, a.kernel)


if __name__ == "__main__":
    print(main())
