"""Add one entry to agents/generalist/seeds.json from the runs' and ensembles' own files.

Usage (from the repository root):

    python agents/generalist/scripts/seeds_entry.py KEY "NOTE" \
        --run GROUP:RUN_DIR [--run ...] --ensemble NAME:SELECTION_PREFIX [--ensemble ...] \
        [--suite NAME:SUITE_JSON ...]

Every number comes from a file a command wrote: a run's ``config.json`` (command, steps,
wall time, throughput, draws) and ``evaluations.json`` (its best selection score), and an
ensemble's ``uuv-marl evaluate --selection`` JSONs ``PREFIX.mixed_v1.json`` and
``PREFIX.mixed_v2.json`` (the selection rule's two scores and their mean; also
``PREFIX.mixed_v1_turns.json`` and ``PREFIX.mixed_v1_full.json`` where they exist), and an agent's
``uuv-marl evaluate --suite`` JSON (its ``summary``; with two or more ``--suite``, the
entry's ``suite_mean_std`` holds every summary key's mean and sample std, ddof 1, over
them).  Nothing is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

from uuv_marl.rl import agent_files as AF

#: the selection sets every entry has; ``rule_mean`` is their mean score
RULE_SETS = ("mixed_v1", "mixed_v2")
#: selection sets recorded when their JSON exists (rounds 8-11); not in the rule mean
EXTRA_SETS = ("mixed_v1_turns", "mixed_v1_full")

SEEDS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "seeds.json")


def run_entry(group: str, d: str) -> dict:
    with open(os.path.join(d, AF.CONFIG)) as f:
        c = json.load(f)
    with open(os.path.join(d, AF.EVALUATIONS)) as f:
        h = json.load(f)["history"]
    best = min(h, key=lambda e: e["cost_vs_base"])
    return {
        "seed": c["seed"],
        "group": group,
        "command": c["command"],
        "timesteps": c["timesteps"],
        "wall_time_s": c["wall_time_s"],
        "timesteps_per_s": c.get("timesteps_per_s"),
        "scenario_draws": c.get("scenario_draws"),
        "best_selection_cost_vs_base": best["cost_vs_base"],
        "best_timesteps": best["timesteps"],
        "selection_history": [
            [e["timesteps"], e["cost_vs_base"], e["worst_cost_vs_base"]] for e in h
        ],
    }


def ensemble_entry(name: str, prefix: str) -> dict:
    out: dict = {"name": name}
    extra = tuple(d for d in EXTRA_SETS if os.path.exists(f"{prefix}.{d}.json"))
    for dist in RULE_SETS + extra:
        with open(f"{prefix}.{dist}.json") as f:
            s = json.load(f)
        out[dist] = {"cost_vs_base": s["cost_vs_base"], "worst_cost_vs_base": s["worst_cost_vs_base"],
                     "max_ss_excess_m": s["max_ss_excess_m"], "file": os.path.basename(f.name)}  # fmt: skip
    out["rule_mean"] = sum(out[d]["cost_vs_base"] for d in RULE_SETS) / len(RULE_SETS)
    return out


def suite_entries(specs: list[str]) -> tuple[dict, dict]:
    suites = {}
    for spec in specs:
        name, path = spec.split(":", 1)
        with open(path) as f:
            suites[name] = {"file": path, "summary": json.load(f)["summary"]}
    mean_std = {}
    if len(suites) >= 2:
        keys = [
            k for k, v in next(iter(suites.values()))["summary"].items() if isinstance(v, float)
        ]
        for k in keys:
            v = [s["summary"][k] for s in suites.values()]
            mean_std[k] = {
                "mean": statistics.mean(v),
                "std_ddof1": statistics.stdev(v),
                "n": len(v),
            }
    return suites, mean_std


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("key")
    ap.add_argument("note")
    ap.add_argument("--run", action="append", default=[], metavar="GROUP:DIR")
    ap.add_argument("--ensemble", action="append", default=[], metavar="NAME:PREFIX")
    ap.add_argument("--suite", action="append", default=[], metavar="NAME:SUITE_JSON")
    a = ap.parse_args()
    with open(SEEDS) as f:
        seeds = json.load(f)
    seeds[a.key] = {
        "note": a.note,
        "runs": [run_entry(*r.split(":", 1)) for r in a.run],
        "ensembles": [ensemble_entry(*e.split(":", 1)) for e in a.ensemble],
    }
    if a.suite:
        seeds[a.key]["suites"], mean_std = suite_entries(a.suite)
        if mean_std:
            seeds[a.key]["suite_mean_std"] = mean_std
    with open(SEEDS, "w") as f:
        json.dump(seeds, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
