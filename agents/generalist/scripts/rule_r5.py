"""Apply round 5's selection rule R5 (agents/generalist/README.md) to selection JSONs.

Usage (from the repository root):

    python agents/generalist/scripts/rule_r5.py E8 E9 E11 EP E12 E13

Each NAME reads ``agents/generalist/selection/NAME.mixed_v1.json`` and ``NAME.mixed_v2.json``
(``uuv-marl evaluate --selection D --json``).  R5: a candidate replaces the reference
(the first name, the shipped agent) only if (a) the mean of its two scores is <= -0.30,
(b) its larger worst draw is below the reference's and (c) its larger steady-state excess
is below the reference's; among those the lowest larger worst draw wins (ties: the lower
mean).  Prints a markdown table and the winner.
"""

from __future__ import annotations

import json
import os
import sys

SEL = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "selection")
MEAN_TARGET = -0.30


def scores(name: str) -> dict:
    out = {}
    for d in ("mixed_v1", "mixed_v2"):
        with open(os.path.join(SEL, f"{name}.{d}.json")) as f:
            out[d] = json.load(f)
    v = [out[d]["cost_vs_base"] for d in out]
    return {
        "name": name,
        "v1": out["mixed_v1"],
        "v2": out["mixed_v2"],
        "mean": sum(v) / 2,
        "worst": max(out[d]["worst_cost_vs_base"] for d in out),
        "ss": max(out[d]["max_ss_excess_m"] for d in out),
    }


def main(names: list[str]) -> str:
    rows = [scores(n) for n in names]
    ref = rows[0]
    ok = [r for r in rows[1:]
          if r["mean"] <= MEAN_TARGET and r["worst"] < ref["worst"] and r["ss"] < ref["ss"]]  # fmt: skip
    win = min(ok, key=lambda r: (r["worst"], r["mean"]))["name"] if ok else ref["name"]
    lines = [
        "| candidate | mixed_v1 (worst) | mixed_v2 (worst) | mean | larger worst | larger ss excess | R5 |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cell = "reference" if r is ref else ("eligible" if r in ok else "no")
        if r["name"] == win:
            cell = "**chosen**"
        lines.append(
            f"| {r['name']} | {r['v1']['cost_vs_base']:+.4f} ({r['v1']['worst_cost_vs_base']:+.3f})"
            f" | {r['v2']['cost_vs_base']:+.4f} ({r['v2']['worst_cost_vs_base']:+.3f})"
            f" | {r['mean']:+.4f} | {r['worst']:+.3f} | {1000 * r['ss']:.1f} mm | {cell} |"
        )
    lines.append(f"\nR5 winner: {win}")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
