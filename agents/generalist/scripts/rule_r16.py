"""Apply round 16's selection rule R16 (agents/generalist/README.md, "Round 16") to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r16.py E16z3 E16z4

Each NAME reads ``agents/generalist/selection/NAME.{mixed_v1,mixed_v2,mixed_v1_turns,
mixed_v1_full}.json`` (``uuv-marl evaluate --selection D --json``).  R16: a candidate
replaces the reference (the first name) only if (a) the mean of its mixed_v1 and mixed_v2
scores is <= -0.30, (b) its largest worst draw over the four sets is at most the
reference's + 0.001, (c) its largest steady-state excess over the noisy draws without a
current (sensor noise on, current off; read from each draw's scenario) is below the
reference's, (d) its largest excess over
the quiet draws (R14's term) is at most the reference's + 0.5 mm and (e) its largest excess
over all draws is at most the reference's + 1 mm; among those the lowest (c) wins.  Prints
a markdown table and the winner.
"""

from __future__ import annotations

import sys
from functools import cache

from rule_r8 import MEAN_TARGET, table
from rule_r14 import QUIET_COL, SETS, _excess
from rule_r14 import scores as r14_scores

WORST_SLACK = 0.001
QUIET_SLACK_M = 0.0005
SS_SLACK_M = 0.001


@cache
def _noisy(distribution: str, seed: int) -> bool:
    """Sensor noise on and no current on the selection draw ``seed``."""
    from uuv_marl.distribution import load_distribution

    d = load_distribution(distribution).sample(seed).disturbances
    return bool(d.noise.enabled and not d.current.enabled)


#: the table column of term (c): (header, row -> cell)
NOISY_COL = (
    "noisy-draw (no current) ss excess",
    lambda r: f"{1000 * r['noisy']:+.2f} mm ({r['n_noisy']} draws)",
)


def scores(name: str) -> dict:
    """R14's scores plus the noisy-draw term (c) (noise on, current off)."""
    row = r14_scores(name)
    noisy = [
        p
        for d in SETS
        for p in row["sets"][d]["per_scenario"]
        if _noisy(row["sets"][d]["distribution"], p["select_seed"])
    ]
    row.update(noisy=max(map(_excess, noisy)), n_noisy=len(noisy))
    return row


def choose(rows: list[dict]) -> tuple[str, list[dict]]:
    """(winner's name, eligible rows); rows[0] is the reference."""
    ref = rows[0]
    ok = [
        r
        for r in rows[1:]
        if r["mean"] <= MEAN_TARGET
        and r["worst"] <= ref["worst"] + WORST_SLACK
        and r["noisy"] < ref["noisy"]
        and r["quiet"] <= ref["quiet"] + QUIET_SLACK_M
        and r["ss"] <= ref["ss"] + SS_SLACK_M
    ]
    win = min(ok, key=lambda r: r["noisy"])["name"] if ok else ref["name"]
    return win, ok


def report(names: list[str], choose_fn=None, label: str = "R16") -> str:
    """The rule's table for ``names`` (the first is the reference) with ``choose_fn``
    (default R16's :func:`choose`; round 22's R22 passes its own)."""
    rows = [scores(n) for n in names]
    win, ok = (choose_fn or choose)(rows)
    return table(rows, win, ok, label, SETS, extra=(NOISY_COL, QUIET_COL), worst_fmt="+.5f")


def main(names: list[str]) -> str:
    return report(names)


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
