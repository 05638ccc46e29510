"""Apply round 22's selection rule R22 (agents/generalist/README.md, "Round 22") to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r22.py E16z4 E16z6

Each NAME reads ``agents/generalist/selection/NAME.{mixed_v1,mixed_v2,mixed_v1_turns,
mixed_v1_full}.json`` (``uuv-marl evaluate --selection D --json``).  R22 is R16 with two
changes: a candidate replaces the reference (the first name) only if (a) the mean of its
mixed_v1 and mixed_v2 scores is at most the reference's (instead of <= -0.30), (b) its
largest worst draw over the four sets is at most the reference's + 0.001, (c) its largest
steady-state excess over the noisy draws without a current is at most the reference's
(instead of below it), (d) its largest excess over the quiet draws is at most the
reference's + 0.5 mm and (e) its largest excess over all draws is at most the reference's
+ 1 mm; among those the lowest (c) wins.  Prints a markdown table and the winner.
"""

from __future__ import annotations

import sys

from rule_r16 import QUIET_SLACK_M, SS_SLACK_M, WORST_SLACK, report


def choose(rows: list[dict]) -> tuple[str, list[dict]]:
    """(winner's name, eligible rows); rows[0] is the reference."""
    ref = rows[0]
    ok = [
        r
        for r in rows[1:]
        if r["mean"] <= ref["mean"]
        and r["worst"] <= ref["worst"] + WORST_SLACK
        and r["noisy"] <= ref["noisy"]
        and r["quiet"] <= ref["quiet"] + QUIET_SLACK_M
        and r["ss"] <= ref["ss"] + SS_SLACK_M
    ]
    win = min(ok, key=lambda r: r["noisy"])["name"] if ok else ref["name"]
    return win, ok


def main(names: list[str]) -> str:
    return report(names, choose, "R22")


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
