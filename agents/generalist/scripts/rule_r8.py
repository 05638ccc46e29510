"""Apply round 8's selection rule R8 (agents/generalist/README.md, "Round 8") to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r8.py E9s2 E9s3 E9s4

Each NAME reads ``agents/generalist/selection/NAME.{mixed_v1,mixed_v2,mixed_v1_turns}.json``
(``uuv-marl evaluate --selection D --json``).  R8: a candidate replaces the reference (the
first name, the shipped agent) only if (a) the mean of its mixed_v1 and mixed_v2 scores is
<= -0.30, (b) its mixed_v1_turns score is at most the reference's, (c) its largest worst
draw over the three sets is at most the reference's and (d) its largest steady-state excess
over the three sets is below the reference's; among those the lowest largest steady-state
excess wins (ties: the lower mixed_v1_turns score).  Prints a markdown table and the winner.
"""

from __future__ import annotations

import json
import os
import sys

SEL = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "selection")
SETS = ("mixed_v1", "mixed_v2", "mixed_v1_turns")
MEAN_TARGET = -0.30


def scores(name: str, sel: str = SEL, sets: tuple[str, ...] = SETS) -> dict:
    out = {}
    for d in sets:
        with open(os.path.join(sel, f"{name}.{d}.json")) as f:
            out[d] = json.load(f)
    return {
        "name": name,
        "sets": out,
        "mean": (out["mixed_v1"]["cost_vs_base"] + out["mixed_v2"]["cost_vs_base"]) / 2,
        "turns": out["mixed_v1_turns"]["cost_vs_base"],
        "worst": max(out[d]["worst_cost_vs_base"] for d in sets),
        "ss": max(out[d]["max_ss_excess_m"] for d in sets),
    }


def choose(rows: list[dict]) -> tuple[str, list[dict]]:
    """(winner's name, eligible rows); rows[0] is the reference."""
    ref = rows[0]
    ok = [
        r
        for r in rows[1:]
        if r["mean"] <= MEAN_TARGET
        and r["turns"] <= ref["turns"]
        and r["worst"] <= ref["worst"]
        and r["ss"] < ref["ss"]
    ]
    win = min(ok, key=lambda r: (r["ss"], r["turns"]))["name"] if ok else ref["name"]
    return win, ok


def table(
    rows: list[dict], win: str, ok: list[dict], rule: str, sets=SETS, extra=(), worst_fmt="+.3f"
) -> str:
    """The markdown table of ``rows`` (rows[0] the reference) and the winner line.
    ``extra``: (header, row -> cell) columns before the steady-state column (round 14).
    ``rule`` None: the terms only, without the verdict column and the winner line."""
    head = " | ".join(f"{d} (worst)" for d in sets)
    xhead = "".join(f" {h} |" for h, _ in extra)
    verdict = rule is not None
    lines = [
        f"| candidate | {head} | v1/v2 mean | largest worst |{xhead} largest ss excess |"
        + (f" {rule} |" if verdict else ""),
        "|---|" + "---|" * (len(sets) + 3 + verdict + len(extra)),
    ]
    for r in rows:
        cell = "reference" if r is rows[0] else ("eligible" if r in ok else "no")
        if r["name"] == win:
            cell = "**chosen**"
        cells = " | ".join(
            f"{r['sets'][d]['cost_vs_base']:+.4f} ({r['sets'][d]['worst_cost_vs_base']:+.3f})"
            for d in sets
        )
        xcells = "".join(f" {fn(r)} |" for _, fn in extra)
        lines.append(
            f"| {r['name']} | {cells} | {r['mean']:+.4f} | {r['worst']:{worst_fmt}} |{xcells}"
            f" {1000 * r['ss']:.1f} mm |" + (f" {cell} |" if verdict else "")
        )
    if verdict:
        lines.append(f"\n{rule} winner: {win}")
    return "\n".join(lines)


def main(names: list[str]) -> str:
    rows = [scores(n) for n in names]
    win, ok = choose(rows)
    return table(rows, win, ok, "R8")


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
