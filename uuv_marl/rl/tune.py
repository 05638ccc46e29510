"""``uuv-marl tune``: search the analytic law's guidance and coordination gains.

Searched: ``k1, k2, eps1, eps2`` (LOS guidance, eqs. (4)-(5)), ``k3, k4`` (heading / pitch
kinematic gains) and a common scale of the coordination gains ``K`` (eq. (40)).  The LOS
condition k² ≤ 4ε (DESIGN.md §4) holds by construction: ε is drawn log-uniformly, then
k = u·2√ε with u ∈ [0.15, 1].

Search: random search with one halving round.  Every candidate (the paper gains are
candidate 0) runs ``--episodes`` E training episodes as one batch on seeds
``seed0 … seed0+E−1``; the best quarter is re-run on E further seeds and ranked by the mean
over all 2E.  Training seeds must stay disjoint from the ``evaluate`` seeds (1000…) and the
EvalCallback seeds (10 000…); the command refuses overlaps with 1000…1999 and 10 000….

Output JSON (named variant ``analytic_tuned``)::

    {"name": "analytic_tuned", "scenario": ..., "gains": {"k1": ..., ..., "K_scale": ...},
     "cost": ..., "paper_cost": ..., "improvement": ..., "seeds": [...], ...}
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np

__all__ = ["gains_from_json", "apply_gains", "sample_gains", "add_parser", "GAIN_NAMES"]

GAIN_NAMES = ("k1", "k2", "eps1", "eps2", "k3", "k4", "K_scale")
RESERVED = ((1000, 2000), (10_000, 20_000))


def paper_gains(scenario) -> dict[str, float]:
    c = scenario.controller
    return {
        "k1": c.k1,
        "k2": c.k2,
        "eps1": c.eps1,
        "eps2": c.eps2,
        "k3": c.k3,
        "k4": c.k4,
        "K_scale": 1.0,
    }


def apply_gains(scenario, g: dict[str, float]) -> np.ndarray:
    """Packed gains G of ``scenario`` with the searched gains ``g`` substituted."""
    from uuv_marl.control import layout as L

    G = L.pack_gains(scenario).copy()
    G[:, L.K1] = g["k1"]
    G[:, L.K2] = g["k2"]
    G[:, L.EPS1] = g["eps1"]
    G[:, L.EPS2] = g["eps2"]
    G[:, L.K3] = g["k3"]
    G[:, L.K4] = g["k4"]
    G[:, L.KC] *= g.get("K_scale", 1.0)
    L.check_los_gains(G)
    return G


def gains_from_json(scenario, data: dict) -> np.ndarray:
    """Packed gains from a ``tune`` JSON dict (``{"gains": {...}}``)."""
    g = dict(paper_gains(scenario), **data.get("gains", {}))
    return apply_gains(scenario, g)


def sample_gains(rng: np.random.Generator, base: dict[str, float]) -> dict[str, float]:
    """A random candidate around ``base`` satisfying k² ≤ 4ε."""

    def logu(lo, hi):
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    g: dict[str, float] = {}
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        eps = base[e] * logu(0.2, 25.0)
        g[e] = eps
        g[k] = float(rng.uniform(0.15, 1.0) * 2.0 * np.sqrt(eps))
    g["k3"] = base["k3"] * logu(0.3, 4.0)
    g["k4"] = base["k4"] * logu(0.3, 4.0)
    g["K_scale"] = logu(0.2, 3.0)
    return g


def tune(
    scenario,
    budget: int = 32,
    seed0: int = 0,
    episodes: int = 8,
    search_seed: int = 0,
    progress: bool = True,
) -> dict[str, Any]:
    """Random search + one halving round; returns the output dict (module doc)."""
    from tqdm.auto import tqdm

    from uuv_marl.rl.evaluate import run_episodes

    rng = np.random.default_rng(search_seed)
    base = paper_gains(scenario)
    cands = [base] + [sample_gains(rng, base) for _ in range(max(budget - 1, 0))]
    seeds1 = list(range(seed0, seed0 + episodes))
    seeds2 = list(range(seed0 + episodes, seed0 + 2 * episodes))
    t0 = time.time()
    res1 = []
    bar = tqdm(cands, desc="tune", disable=not progress)
    best = np.inf
    for g in bar:
        m = run_episodes(scenario, seeds1, None, gains=apply_gains(scenario, g))
        res1.append(m)
        best = min(best, m["mean_cost"])
        bar.set_postfix(best=f"{best:.4g}", paper=f"{res1[0]['mean_cost']:.4g}")
    order = np.argsort([m["mean_cost"] for m in res1])
    top = [int(i) for i in order[: max(2, len(cands) // 4)]]
    if 0 not in top:
        top.append(0)
    final = {}
    for i in tqdm(top, desc="tune: halving", disable=not progress):
        m2 = run_episodes(scenario, seeds2, None, gains=apply_gains(scenario, cands[i]))
        final[i] = 0.5 * (res1[i]["mean_cost"] + m2["mean_cost"]), res1[i], m2
    best_i = min(final, key=lambda i: final[i][0])
    cost, m1, m2 = final[best_i]
    paper_cost = final[0][0]
    return {
        "name": "analytic_tuned",
        "scenario": scenario.name,
        "gains": {k: float(cands[best_i][k]) for k in GAIN_NAMES},
        "paper_gains": {k: float(base[k]) for k in GAIN_NAMES},
        "cost": float(cost),
        "paper_cost": float(paper_cost),
        "improvement": float(1.0 - cost / paper_cost) if paper_cost else None,
        "failure_rate": 0.5 * (m1["failure_rate"] + m2["failure_rate"]),
        "paper_failure_rate": 0.5 * (final[0][1]["failure_rate"] + final[0][2]["failure_rate"]),
        "seeds": seeds1 + seeds2,
        "budget": len(cands),
        "episodes_per_candidate": episodes,
        "search": "random search (log-uniform around the paper gains, k = u*2*sqrt(eps)) "
        "+ one halving round on E more seeds",
        "search_seed": search_seed,
        "wall_time_s": time.time() - t0,
        "candidates": [
            {"gains": {k: float(c[k]) for k in GAIN_NAMES}, "cost": float(m["mean_cost"])}
            for c, m in zip(cands, res1, strict=True)
        ],
    }


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "tune",
        help="search the analytic law's guidance/coordination gains on training seeds",
        description=__doc__.split("\n\n")[0],
        epilog=(
            "example:\n  uuv-marl tune --scenario paper_disturbed_v0 --budget 40 --episodes 8 "
            "--out agents/tuned/paper_disturbed_v0.json\n"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", default="paper_disturbed_v0", metavar="NAME")
    p.add_argument("--budget", type=int, default=32, help="number of candidates")
    p.add_argument("--seed0", type=int, default=0, help="first training seed")
    p.add_argument("--episodes", type=int, default=8, help="episodes per candidate")
    p.add_argument("--search-seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=None, help="override duration, s")
    p.add_argument("--out", default=None, metavar="FILE")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(handler=_run)
    return p


def _run(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError
    from uuv_marl.scenario import load_scenario

    if args.budget < 1 or args.episodes < 1:
        raise CLIError("--budget and --episodes must be >= 1")
    lo, hi = args.seed0, args.seed0 + 2 * args.episodes
    for a, b in RESERVED:
        if lo < b and hi > a:
            raise CLIError(f"training seeds {lo}…{hi - 1} overlap the held-out seeds {a}…{b - 1}")
    sc = load_scenario(args.scenario)
    if args.duration is not None:
        sc = sc.replace(**{"sim.duration": float(args.duration)})
    res = tune(sc, args.budget, args.seed0, args.episodes, args.search_seed, not args.no_progress)
    from uuv_marl.rl.agent_files import bundled_tuned_file

    out = args.out or str(bundled_tuned_file(sc.name))  # where evaluate looks (never cwd)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with open(out, "w") as f:
        json.dump(res, f, indent=1)
    g = ", ".join(f"{k}={v:.3g}" for k, v in res["gains"].items())
    print(
        f"analytic_tuned: cost {res['cost']:.4g} vs paper gains {res['paper_cost']:.4g} "
        f"({100 * (res['improvement'] or 0):.1f}% lower), failures {res['failure_rate']:.2f} vs "
        f"{res['paper_failure_rate']:.2f}; {g}",
        file=sys.stderr,
    )
    print(f"wrote {out}")
    return 0
