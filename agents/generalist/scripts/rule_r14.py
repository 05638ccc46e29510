"""Apply round 14's selection rule R14 (agents/generalist/README.md, "Round 14") to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r14.py E16z E16zr

Each NAME reads ``agents/generalist/selection/NAME.{mixed_v1,mixed_v2,mixed_v1_turns,
mixed_v1_full}.json`` (``uuv-marl evaluate --selection D --json``).  R14: a candidate
replaces the reference (the first name) only if (a) the mean of its mixed_v1 and mixed_v2
scores is <= -0.30, (b) its largest worst draw over the four sets is at most the
reference's + 0.001, (c) its largest steady-state excess over the quiet draws (those where
the base law's own steady error is below 5 mm on both axes) is below the reference's and
(d) its largest steady-state excess over all draws is at most the reference's + 1 mm;
among those the lowest (c) wins.  Prints a markdown table and the winner.
"""

from __future__ import annotations

import json
import os
import sys

from rule_r8 import MEAN_TARGET

SETS = ("mixed_v1", "mixed_v2", "mixed_v1_turns", "mixed_v1_full")
QUIET_M = 0.005
WORST_SLACK = 0.001
SS_SLACK_M = 0.001
SEL = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "selection")


def scores(name: str) -> dict:
    recs = {}
    for d in SETS:
        with open(os.path.join(SEL, f"{name}.{d}.json")) as f:
            recs[d] = json.load(f)
    per = [p for r in recs.values() for p in r["per_scenario"]]

    def excess(p):
        return max(
            p["ss_abs_y1_m"] - p["base_ss_abs_y1_m"], p["ss_abs_z1_m"] - p["base_ss_abs_z1_m"]
        )

    quiet = [p for p in per if max(p["base_ss_abs_y1_m"], p["base_ss_abs_z1_m"]) < QUIET_M]
    return {
        "name": name,
        "sets": {d: (r["cost_vs_base"], r["worst_cost_vs_base"]) for d, r in recs.items()},
        "mean": (recs["mixed_v1"]["cost_vs_base"] + recs["mixed_v2"]["cost_vs_base"]) / 2,
        "worst": max(r["worst_cost_vs_base"] for r in recs.values()),
        "quiet": max(excess(p) for p in quiet),
        "n_quiet": len(quiet),
        "ss": max(excess(p) for p in per),
    }


def choose(rows: list[dict]) -> tuple[str, list[dict]]:
    """(winner's name, eligible rows); rows[0] is the reference."""
    ref = rows[0]
    ok = [
        r
        for r in rows[1:]
        if r["mean"] <= MEAN_TARGET
        and r["worst"] <= ref["worst"] + WORST_SLACK
        and r["quiet"] < ref["quiet"]
        and r["ss"] <= ref["ss"] + SS_SLACK_M
    ]
    win = min(ok, key=lambda r: r["quiet"])["name"] if ok else ref["name"]
    return win, ok


def main(names: list[str]) -> str:
    rows = [scores(n) for n in names]
    win, ok = choose(rows)
    head = " | ".join(f"{d} (worst)" for d in SETS)
    lines = [f"| candidate | {head} | v1/v2 mean | largest worst | quiet-draw ss excess | "
             "largest ss excess | R14 |", "|---" * (len(SETS) + 6) + "|"]  # fmt: skip
    for r in rows:
        cells = " | ".join(f"{m:+.4f} ({w:+.3f})" for m, w in r["sets"].values())
        verdict = "reference" if r is rows[0] else ("yes" if r in ok else "no")
        lines.append(f"| {r['name']} | {cells} | {r['mean']:+.4f} | {r['worst']:+.5f} | "
                     f"{1000 * r['quiet']:+.1f} mm ({r['n_quiet']} draws) | "
                     f"{1000 * r['ss']:.1f} mm | {verdict} |")  # fmt: skip
    lines.append(f"\nR14 winner: {win}")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
