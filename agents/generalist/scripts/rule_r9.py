"""Apply round 9's selection rule R9 (agents/generalist/README.md, "Round 9") to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r9.py E9s2 E9s2c1 E9s2c2

Each NAME reads ``agents/generalist/selection/NAME.{mixed_v1,mixed_v2,mixed_v1_turns,
mixed_v1_full}.json`` (``uuv-marl evaluate --selection D --json``).  R9: a candidate
replaces the reference (the first name, the shipped agent) only if (a) the mean of its
mixed_v1 and mixed_v2 scores is <= -0.30, (b) its largest worst draw over the four sets is
below the reference's and (c) its largest steady-state excess over the four sets is below
the reference's; among those the lowest largest worst draw wins (ties: the lower
mixed_v1/mixed_v2 mean).  Prints a markdown table and the winner.
"""

from __future__ import annotations

import sys

from rule_r8 import MEAN_TARGET, scores, table

SETS = ("mixed_v1", "mixed_v2", "mixed_v1_turns", "mixed_v1_full")


def choose(rows: list[dict]) -> tuple[str, list[dict]]:
    """(winner's name, eligible rows); rows[0] is the reference."""
    ref = rows[0]
    ok = [
        r
        for r in rows[1:]
        if r["mean"] <= MEAN_TARGET and r["worst"] < ref["worst"] and r["ss"] < ref["ss"]
    ]
    win = min(ok, key=lambda r: (r["worst"], r["mean"]))["name"] if ok else ref["name"]
    return win, ok


def main(names: list[str]) -> str:
    rows = [scores(n, sets=SETS) for n in names]
    win, ok = choose(rows)
    return table(rows, win, ok, "R9", SETS)


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
