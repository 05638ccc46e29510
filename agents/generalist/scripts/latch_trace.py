"""Round 22: which vehicles of one draw cycle vertically or laterally, with the base law alone or an agent.

Usage (from the repository root; a few seconds per call):

    python agents/generalist/scripts/latch_trace.py mixed_v1_turns:200022
    python agents/generalist/scripts/latch_trace.py mixed_v1_turns:200022 --agent /path/to/agent
    python agents/generalist/scripts/latch_trace.py mixed_v1_turns:200022 --set eps1=x1.5 --set eps2=x1.5
    python agents/generalist/scripts/latch_trace.py mixed_v1_turns:200022 --rate-cap 1.0
    python agents/generalist/scripts/latch_trace.py --scan mixed_v1_turns --draws 64 \
        --set los_speed_ref_mps=3.0

``--scan DISTRIBUTION`` counts, on the first ``--draws`` draws of its tune range (episode
seeds 0, 1), the vehicles with more than 1 m of error in the window under the law and
under the law with the ``--set`` changes (about 15 s per 64 draws on 2 cores).

SCENARIO as in ``steady_diagnosis.py`` (``DISTRIBUTION:SEED``: episode seeds 10000, 10001).
The law is round 16's (``agents/tuned/mixed_v1_zone4.json``, the generalist's base law
until round 22c, which cycles) unless ``--gains`` names another gains JSON (round 22c's
is ``mixed_v1_zone6b.json``); ``--set KEY=VALUE`` or ``KEY=xF`` (a factor) changes one gain;
``--rate-cap`` the scenario's rate cap on r1, q1.  Printed per vehicle (episode, index):
the largest |z1| and |y1| for t >= 60 s, the largest pitch rate |q| there, and whether the
agent's holds let its residual through at every step of that window.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
from steady_diagnosis import _scenario

WINDOW_S = 60.0


def _gains(path: str, sets: list[str]) -> dict:
    g = json.loads(open(path).read())
    gains = dict(g["gains"])
    for s in sets:
        k, v = s.split("=", 1)
        gains[k] = gains[k] * float(v[1:]) if v.startswith("x") else float(v)
    return {"gains": gains}


def trace(sc, seeds, gains: dict, agent: str | None = None) -> list[dict]:
    """Per vehicle: largest |z1|, |y1|, |q| in the window and the share of it with the
    residual let through (None without an agent)."""
    from uuv_marl.envs.observation import IX, SCALE
    from uuv_marl.rl import gated as G
    from uuv_marl.rl.episodes import seeded_batch
    from uuv_marl.rl.tune import gains_from_json

    pol = None
    if agent:
        from uuv_marl.rl.evaluate import load_agent

        pol, _ = load_agent(agent)
    B = len(seeds)
    env, rng = seeded_batch(sc, seeds, pol, gains=gains_from_json(sc, gains))
    N, T = env.N, env.n_steps
    z = np.zeros(B * N)
    y = np.zeros(B * N)
    q = np.zeros(B * N)
    on = np.zeros(B * N)
    n = 0
    for t in range(T):
        obs = env.obs.reshape(B * N, -1)
        act = None
        if pol is not None:
            o32 = obs.astype(np.float32)
            act = np.asarray(pol(o32), dtype=np.float64)
            h = G.hold_factor(o32, pol.cfg) * pol.state.settle
        if (t + 1) * sc.dt >= WINDOW_S:
            z = np.maximum(z, np.abs(obs[:, IX.z1] / SCALE.z1))
            y = np.maximum(y, np.abs(obs[:, IX.y1] / SCALE.y1))
            q = np.maximum(q, np.abs(obs[:, IX.q] / SCALE.q))
            if pol is not None:
                on += h > 0
            n += 1
        env.step(rng, None if act is None else act.reshape(B, N, 3))
    return [
        {
            "episode": int(seeds[i // N]),
            "vehicle": i % N,
            "max_abs_z1_m": float(z[i]),
            "max_abs_y1_m": float(y[i]),
            "max_abs_q": float(q[i]),
            "residual_on_share": float(on[i] / n) if pol is not None else None,
        }
        for i in range(B * N)
    ]


def _n_large(rows) -> int:
    return sum(max(r["max_abs_z1_m"], r["max_abs_y1_m"]) > 1.0 for r in rows)


def _scan_draw(seed: int, dist: str, laws: tuple[dict, dict]) -> tuple[int, int, int, int]:
    from uuv_marl.distribution import load_distribution

    sc = load_distribution(dist).sample(seed)
    a, b = (trace(sc, [0, 1], g) for g in laws)
    return seed, _n_large(a), _n_large(b), len(a)


def scan(dist: str, draws: int, gains: str, sets: list[str], jobs: int = 2) -> str:
    from concurrent.futures import ProcessPoolExecutor
    from functools import partial

    from uuv_marl.distribution import SEED_RANGES

    laws = (_gains(gains, []), _gains(gains, sets))
    lo = SEED_RANGES["tune"][0]
    with ProcessPoolExecutor(jobs) as ex:
        rows = list(ex.map(partial(_scan_draw, dist=dist, laws=laws), range(lo, lo + draws)))
    lines = [f"{dist}, tune draws {lo}-{lo + draws - 1}: vehicles with an error above 1 m "
             f"for t >= {WINDOW_S:g} s (law / law with {' '.join(sets) or 'no change'})"]  # fmt: skip
    lines += [f"  draw {s}: {a} / {b} of {n}" for s, a, b, n in rows if a or b]
    lines.append(
        f"total: {sum(r[1] for r in rows)} / {sum(r[2] for r in rows)} of {sum(r[3] for r in rows)}"
    )
    return "\n".join(lines)


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", help="scenario name, or DISTRIBUTION:SEED")
    ap.add_argument("--scan", metavar="DISTRIBUTION", help="count over tune draws instead")
    ap.add_argument("--draws", type=int, default=64, help="--scan: number of tune draws")
    ap.add_argument("--agent", help="an agent directory (default: the base law alone)")
    ap.add_argument("--gains", default="agents/tuned/mixed_v1_zone4.json", help="the law")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE or KEY=xFACTOR")
    ap.add_argument("--rate-cap", type=float, help="the scenario's rate cap on r1, q1 (rad/s)")
    a = ap.parse_args(argv)
    if a.scan:
        return scan(a.scan, a.draws, a.gains, a.set)
    if not a.scenario:
        ap.error("give a SCENARIO or --scan DISTRIBUTION")
    sc, seeds = _scenario(a.scenario)
    if a.rate_cap is not None:
        sc = sc.replace(**{"controller.rate_cap": a.rate_cap})
    rows = trace(sc, seeds, _gains(a.gains, a.set), a.agent)
    lines = [
        f"{sc.name}: v_D {sc.coordination.v_D:.2f} m/s, rate cap {sc.controller.rate_cap}; "
        f"t >= {WINDOW_S:g} s",
        "| episode | vehicle | max abs z1 (m) | max abs y1 (m) | max abs q (rad/s) | residual on |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        share = "–" if r["residual_on_share"] is None else f"{100 * r['residual_on_share']:.0f} %"
        lines.append(
            f"| {r['episode']} | {r['vehicle']} | {r['max_abs_z1_m']:.2f} | {r['max_abs_y1_m']:.2f} "
            f"| {r['max_abs_q']:.2f} | {share} |"
        )
    cyc = sum(max(r["max_abs_z1_m"], r["max_abs_y1_m"]) > 1.0 for r in rows)
    lines.append(f"\nvehicles with an error above 1 m in the window: {cyc} of {len(rows)}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(print(main()))
