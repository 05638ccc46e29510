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

import sys

from rule_r8 import MEAN_TARGET, table
from rule_r8 import scores as set_scores

SETS = ("mixed_v1", "mixed_v2", "mixed_v1_turns", "mixed_v1_full")
QUIET_M = 0.005
WORST_SLACK = 0.001
SS_SLACK_M = 0.001


def _excess(p: dict) -> float:
    """A selection draw's larger steady-state excess over the base law (|y1| or |z1|)."""
    return max(p["ss_abs_y1_m"] - p["base_ss_abs_y1_m"], p["ss_abs_z1_m"] - p["base_ss_abs_z1_m"])


def scores(name: str) -> dict:
    """R8's scores over the four sets plus the quiet-draw term (c)."""
    row = set_scores(name, sets=SETS)
    per = [p for d in SETS for p in row["sets"][d]["per_scenario"]]
    quiet = [p for p in per if max(p["base_ss_abs_y1_m"], p["base_ss_abs_z1_m"]) < QUIET_M]
    row.update(quiet=max(map(_excess, quiet)), n_quiet=len(quiet))
    return row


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


#: the table's extra column for term (c) (also used by rule_r16.py)
QUIET_COL = (
    "quiet-draw ss excess",
    lambda r: f"{1000 * r['quiet']:+.1f} mm ({r['n_quiet']} draws)",
)


def main(names: list[str]) -> str:
    rows = [scores(n) for n in names]
    win, ok = choose(rows)
    return table(rows, win, ok, "R14", SETS, extra=(QUIET_COL,), worst_fmt="+.5f")


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
