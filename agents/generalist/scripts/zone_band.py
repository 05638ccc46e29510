"""Round 12: the integrator zone b of the integral LOS, chosen on tune draws of mixed_v1.

Usage (from the repository root; under a minute on 2 cores with ``--jobs 2``):

    python agents/generalist/scripts/zone_band.py [--draws 24] [--jobs 2]   # round 12
    python agents/generalist/scripts/zone_band.py --grid --draws 64         # round 13
    python agents/generalist/scripts/zone_band.py --gate-grid --draws 64    # round 14
    python agents/generalist/scripts/zone_band.py --z-grid --draws 64       # round 15
    python agents/generalist/scripts/zone_band.py --noise --draws 64        # after round 15
    python agents/generalist/scripts/zone_band.py --dead-grid --draws 64    # round 16
    python agents/generalist/scripts/zone_band.py --settle-grid --draws 64  # round 17
    python agents/generalist/scripts/zone_band.py --noise-dead --draws 64   # before round 17

The tuned law alone (``agents/tuned/mixed_v1_guards.json``) is run on the first ``--draws``
draws of mixed_v1's ``tune`` seed range (episode seeds 0, 1) without integral LOS, with
the integral gains of ``agents/tuned/mixed_v1_ilos.json`` and no zone, and with them and
the zones b = 0.5, 1 and 2 m.  Prints, per variant, the mean and worst cost against the
law without integral LOS, the largest steady-state excess over it (|y1| or |z1|, t >= 60 s)
and the largest steady-state error (agents/generalist/README.md, "Round 12").  With
``--grid`` (round 13) the variants are the integral gains scaled by m = 1, 2, 4 with the
zones b = 0.25, 0.5, 1 m, and the script applies round 13's choice: eligible are the
variants with worst draw <= +0.005 and mean no higher than round 12's (m = 1, b = 0.5);
the smallest largest steady-state excess wins (ties within 0.1 mm: the lower mean).
With ``--gate-grid`` (round 14) the variants are round 12's law (m = 1, b = 0.5 m) and
round 13's (m = 2, b = 0.25 m), each without and with the settle gate r = 0.005, 0.01,
0.02, 0.05 m/s (``ilos_rate_band_m_s``), and the same choice is applied.  With
``--z-grid`` (round 15): m = 1, 2, 4, 8 and b = 0.25, 0.5 m, each with the vertical
integrator on and off (ilos_z = 0), and the same choice.  With ``--noise`` (a diagnosis
after round 15, no choice): m = 1, 2, 4, 8 with b = 0.5 m and no vertical integrator, on
the draws with sensor noise only, the largest and mean cross-track steady-state excess
over the law without integral LOS, separately for draws without and with a current.
With ``--dead-grid`` (round 16): round 15's law (m = 8, b = 0.5 m, no z) alone and with
the deadband d on the errors filtered with T_f and the leak T_l (``ilos_deadband_m``,
``ilos_filter_s``, ``ilos_leak_s``) for T_f = 5, 10 s, d = 0.02, 0.03, 0.05 m,
T_l = 5, 20 s, round 12's law as the mean reference, and the same choice; the table adds
the largest cross-track excess over the draws with sensor noise.  With ``--settle-grid``
(round 17): round 16's law alone and with the settle test (``ilos_settle_filter_s`` T_s =
1, 2 s, ``ilos_settle_m`` s = 0.01, 0.02, 0.05 m), the same table and choice with ties
within 0.01 mm.  With ``--noise-dead`` (the diagnosis before round 17, no choice): on the
draws with sensor noise and no current, 6 episode seeds, round 16's law, faster leaks,
a wider band and two settle tests, the largest and mean excess over the law without
integral LOS per axis, and each draw's excess with its mismatch and dropout.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
BANDS = (0.5, 1.0, 2.0)
GRID_M = (1.0, 2.0, 4.0)
GRID_B = (0.25, 0.5, 1.0)
GATE_LAWS = ((1.0, 0.5), (2.0, 0.25))
GATE_R = (0.005, 0.01, 0.02, 0.05)
ROUND12 = "m = 1, b = 0.5 m"


Z_GRID_M = (1.0, 2.0, 4.0, 8.0)
Z_GRID_B = (0.25, 0.5)
ROUND15 = "m = 8, b = 0.5 m, no z"
DEAD_TF = (5.0, 10.0)
DEAD_D = (0.02, 0.03, 0.05)
DEAD_TL = (5.0, 20.0)
ROUND16 = "round 16 (T_f = 10 s, d = 0.03 m, T_l = 5 s)"
SETTLE_TS = (1.0, 2.0)
SETTLE_S = (0.01, 0.02, 0.05)


def variants(grid: bool | str = False) -> dict[str, dict]:
    il = json.loads((ROOT / "agents/tuned/mixed_v1_ilos.json").read_text())["gains"]
    ilos = {"ilos_y": il["ilos_y"], "ilos_z": il["ilos_z"]}
    out: dict[str, dict] = {"none": {}}
    if grid == "settle":
        out[ROUND12] = variants("z")["m = 1, b = 0.5 m"]
        z4 = json.loads((ROOT / "agents/tuned/mixed_v1_zone4.json").read_text())["gains"]
        r16 = {k: z4[k] for k in z4 if k.startswith("ilos_")}
        out[ROUND16] = r16
        for ts in SETTLE_TS:
            for sm in SETTLE_S:
                out[f"round 16, T_s = {ts:g} s, s = {sm:g} m"] = dict(
                    r16, ilos_settle_filter_s=ts, ilos_settle_m=sm
                )
        return out
    if grid == "dead":
        z = variants("z")
        out[ROUND12] = z["m = 1, b = 0.5 m"]
        out[ROUND15] = r15 = z[ROUND15]
        for tf in DEAD_TF:
            for d in DEAD_D:
                for tl in DEAD_TL:
                    out[f"round 15, T_f = {tf:g} s, d = {d:g} m, T_l = {tl:g} s"] = dict(
                        r15, ilos_filter_s=tf, ilos_deadband_m=d, ilos_leak_s=tl
                    )
        return out
    if grid == "z":
        for m in Z_GRID_M:
            for b in Z_GRID_B:
                g = dict({k: m * v for k, v in ilos.items()}, ilos_band_m=b)
                out[f"m = {m:g}, b = {b:g} m"] = g
                out[f"m = {m:g}, b = {b:g} m, no z"] = dict(g, ilos_z=0.0)
        return out
    if grid == "gate":
        for m, b in GATE_LAWS:
            g = dict({k: m * v for k, v in ilos.items()}, ilos_band_m=b)
            out[f"m = {m:g}, b = {b:g} m"] = g
            for r in GATE_R:
                out[f"m = {m:g}, b = {b:g} m, r = {r:g} m/s"] = dict(g, ilos_rate_band_m_s=r)
        return out
    if grid:
        for m in GRID_M:
            for b in GRID_B:
                g = {k: m * v for k, v in ilos.items()}
                out[f"m = {m:g}, b = {b:g} m"] = dict(g, ilos_band_m=b)
        return out
    out["no zone"] = ilos
    out.update({f"b = {b:g} m": dict(ilos, ilos_band_m=b) for b in BANDS})
    return out


def noise_variants() -> dict[str, dict]:
    """The law without integral LOS and the z-grid's b = 0.5 m variants without z."""
    return {k: v for k, v in variants("z").items()
            if k == "none" or k.endswith("b = 0.5 m, no z")}  # fmt: skip


def run_noise_draw(seed: int) -> tuple[bool, bool, dict[str, float]]:
    """(sensor noise on, current on, {variant: cross-track steady error})."""
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    base = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    sc = load_distribution("mixed_v1").sample(seed)
    dist = sc.disturbances
    if not dist.noise.enabled:
        return False, dist.current.enabled, {}
    row = {}
    for name, v in noise_variants().items():
        m = run_episodes(sc, [0, 1], None, gains=apply_gains(sc, {**base, **v}))
        row[name] = m["ss_abs_cross_track_m"]
    return True, dist.current.enabled, row


def noise_table(rows) -> str:
    lines = ["| integrator | no current: largest / mean excess | with a current: largest excess |",
             "|---|---|---|"]  # fmt: skip
    for name in list(noise_variants())[1:]:
        cells = []
        for cur in (False, True):
            ex = [r[name] - r["none"] for on, c, r in rows if on and c == cur]
            n = len(ex)
            cells.append(f"{1000 * max(ex):+.2f} mm / {1000 * np.mean(ex):+.2f} mm ({n} draws)"
                         if not cur else f"{1000 * max(ex):+.2f} mm ({n} draws)")  # fmt: skip
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


NOISE_DEAD = {
    "round 16": {},
    "T_l = 2 s": {"ilos_leak_s": 2.0},
    "T_l = 1 s": {"ilos_leak_s": 1.0},
    "d = 0.05 m, T_l = 2 s": {"ilos_deadband_m": 0.05, "ilos_leak_s": 2.0},
    "T_s = 1 s, s = 0.02 m": {"ilos_settle_filter_s": 1.0, "ilos_settle_m": 0.02},
    "T_s = 2 s, s = 0.01 m": {"ilos_settle_filter_s": 2.0, "ilos_settle_m": 0.01},
}


def run_noise_dead_draw(seed: int):
    """None unless the draw has sensor noise and no current; else (seed, mismatch p,
    dropout, {variant: (cross-track excess, vertical excess)}) over episode seeds 0-5."""
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    base = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    z4 = json.loads((ROOT / "agents/tuned/mixed_v1_zone4.json").read_text())["gains"]
    sc = load_distribution("mixed_v1").sample(seed)
    d = sc.disturbances
    if not d.noise.enabled or d.current.enabled:
        return None
    eps = list(range(6))
    p = run_episodes(sc, eps, None, gains=apply_gains(sc, base))
    row = {}
    for name, v in NOISE_DEAD.items():
        m = run_episodes(sc, eps, None, gains=apply_gains(sc, {**base, **z4, **v}))
        row[name] = (
            m["ss_abs_cross_track_m"] - p["ss_abs_cross_track_m"],
            m["ss_abs_vertical_m"] - p["ss_abs_vertical_m"],
        )
    return seed, d.mismatch.p, d.comm.dropout, row


def noise_dead_table(rows) -> str:
    rows = [r for r in rows if r]
    lines = ["| variant (on round 16's law) | cross-track: largest / mean excess | vertical: largest / mean |",
             "|---|---|---|"]  # fmt: skip
    for name in NOISE_DEAD:
        ey = [r[3][name][0] for r in rows]
        ez = [r[3][name][1] for r in rows]
        lines.append(f"| {name} | {1000 * max(ey):+.4f} / {1000 * np.mean(ey):+.4f} mm | "
                     f"{1000 * max(ez):+.4f} / {1000 * np.mean(ez):+.4f} mm |")  # fmt: skip
    lines.append(f"\n{len(rows)} draws; round 16's cross-track excess per draw:")
    for seed, mp, dr, row in rows:
        lines.append(f"- {seed}: mismatch {mp:.2f}, dropout {dr:.2f}: "
                     f"{1000 * row['round 16'][0]:+.4f} mm")  # fmt: skip
    return "\n".join(lines)


def run_draw(seed: int, grid: bool | str = False) -> dict[str, tuple[float, float, float]]:
    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import apply_gains

    base = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    sc = load_distribution("mixed_v1").sample(seed)
    row = {}
    for name, v in variants(grid).items():
        m = run_episodes(sc, [0, 1], None, gains=apply_gains(sc, {**base, **v}))
        row[name] = (m["mean_cost"], m["ss_abs_cross_track_m"], m["ss_abs_vertical_m"])
    row["noise"] = sc.disturbances.noise.enabled
    return row


def main(argv=None) -> str:
    from uuv_marl.distribution import SEED_RANGES

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=24)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--grid", action="store_true", help="round 13's grid and choice")
    ap.add_argument("--gate-grid", action="store_true", help="round 14's grid and choice")
    ap.add_argument("--z-grid", action="store_true", help="round 15's grid and choice")
    ap.add_argument("--noise", action="store_true", help="the noise diagnosis after round 15")
    ap.add_argument("--dead-grid", action="store_true", help="round 16's grid and choice")
    ap.add_argument("--settle-grid", action="store_true", help="round 17's grid and choice")
    ap.add_argument("--noise-dead", action="store_true", help="the diagnosis before round 17")
    a = ap.parse_args(argv)
    if a.noise_dead:
        lo0 = SEED_RANGES["tune"][0]
        with ProcessPoolExecutor(a.jobs) as ex:
            return noise_dead_table(list(ex.map(run_noise_dead_draw, range(lo0, lo0 + a.draws))))
    if a.noise:
        lo0 = SEED_RANGES["tune"][0]
        with ProcessPoolExecutor(a.jobs) as ex:
            return noise_table(list(ex.map(run_noise_draw, range(lo0, lo0 + a.draws))))
    grid: bool | str = (
        "settle"
        if a.settle_grid
        else "dead"
        if a.dead_grid
        else "z"
        if a.z_grid
        else ("gate" if a.gate_grid else a.grid)
    )
    lo = SEED_RANGES["tune"][0]
    seeds = range(lo, lo + a.draws)
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(run_draw, seeds, [grid] * len(seeds)))
    noisy = grid in ("dead", "settle")
    lines = ["| integrator zone | mean cost vs law | worst draw | largest ss excess | largest ss |"
             + (" noisy draws: largest cross-track excess |" if noisy else ""),
             "|---|---|---|---|---|" + ("---|" if noisy else "")]  # fmt: skip
    stats = {}
    prec = 3 if grid == "settle" else 1
    for name in list(variants(grid))[1:]:
        rel = [r[name][0] / r["none"][0] - 1.0 for r in rows]
        exc = [max(r[name][1] - r["none"][1], r[name][2] - r["none"][2]) for r in rows]
        ss = [max(r[name][1], r[name][2]) for r in rows]
        stats[name] = (float(np.mean(rel)), max(rel), max(exc))
        cell = ""
        if noisy:
            ny = [r[name][1] - r["none"][1] for r in rows if r["noise"]]
            cell = f" {1000 * max(ny):+.{prec + 1}f} mm ({len(ny)} draws) |"
        lines.append(f"| {name} | {np.mean(rel):+.4f} | {max(rel):+.4f} | "
                     f"{1000 * max(exc):+.{prec}f} mm | {max(ss):.3f} m |" + cell)  # fmt: skip
    if grid:
        ref_mean = stats[ROUND12][0]
        ok = {k: v for k, v in stats.items() if v[1] <= 0.005 and v[0] <= ref_mean}
        best = min(v[2] for v in ok.values())
        tie = 1e-5 if grid == "settle" else 1e-4
        tied = {k: v for k, v in ok.items() if v[2] <= best + tie}
        win = min(tied, key=lambda k: tied[k][0])
        rnd = {"gate": "round 14", "z": "round 15", "dead": "round 16", "settle": "round 17"}
        rnd = rnd.get(grid, "round 13")
        prev = {"dead": ROUND15, "settle": ROUND16}.get(grid)
        if prev and stats[win][2] >= stats[prev][2]:
            win = f"none (no variant below {prev}'s {1000 * stats[prev][2]:+.3f} mm)"
        lines.append(f"\neligible: {', '.join(ok)}\n{rnd}'s choice: {win}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
