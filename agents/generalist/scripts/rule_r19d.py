"""Apply round 19b's rule R19D (agents/generalist/README.md, "Round 19b") to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r19d.py E16z4 D19

Each NAME reads ``agents/generalist/selection/NAME.{mixed_v1,mixed_v2,mixed_v1_turns,
mixed_v1_full}.json`` (``uuv-marl evaluate --selection D --json``).  R19D: the candidate
(the second name; a distilled single policy) is kept as a second agent only if (a) the
mean of its mixed_v1 and mixed_v2 scores is <= -0.30, (b) its largest worst draw over the
four sets is at most the reference's + 0.01, (c) its largest steady-state excess over all
draws is at most the reference's + 1 mm and (d) its largest excess over the noisy draws
without a current is at most the reference's + 0.5 mm.  Prints a markdown table and the
verdict.
"""

from __future__ import annotations

import sys

from rule_r8 import MEAN_TARGET, table
from rule_r14 import QUIET_COL, SETS
from rule_r16 import NOISY_COL, scores

WORST_SLACK = 0.01
SS_SLACK_M = 0.001
NOISY_SLACK_M = 0.0005


def passes(ref: dict, r: dict) -> bool:
    return (
        r["mean"] <= MEAN_TARGET
        and r["worst"] <= ref["worst"] + WORST_SLACK
        and r["ss"] <= ref["ss"] + SS_SLACK_M
        and r["noisy"] <= ref["noisy"] + NOISY_SLACK_M
    )


def main(names: list[str]) -> str:
    if len(names) != 2:
        raise SystemExit("rule_r19d.py: give the reference and one candidate")
    rows = [scores(n) for n in names]
    ok = [rows[1]] if passes(rows[0], rows[1]) else []
    win = rows[1]["name"] if ok else rows[0]["name"]
    out = table(rows, win, ok, "R19D", SETS, extra=(NOISY_COL, QUIET_COL), worst_fmt="+.5f")
    verdict = "kept as a second agent" if ok else "not kept"
    return out + f"\n{rows[1]['name']}: {verdict}"


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
