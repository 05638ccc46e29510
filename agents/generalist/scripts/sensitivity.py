"""How much a selection or suite score moves when the agent's action is scaled by 1 + ε
(agents/generalist/README.md, "Round 20").

Usage (from the repository root), any ``uuv-marl evaluate`` arguments after ``--``; or
``--table NAME ...`` to print the selection terms of ``selection/NAME.*.json`` side by side:

    python agents/generalist/scripts/sensitivity.py --eps=1e-4 -- --agent agents/generalist \\
        --selection mixed_v1_full --tuned agents/tuned/mixed_v1_guards.json --json OUT.json
    python agents/generalist/scripts/sensitivity.py --table E16z4 \\
        sensitivity/E16z4_eps1e-4 sensitivity/E16z4_eps-1e-4 D20

The residual agent's unclipped mean action ā (before gate, envelope and holds) is
multiplied by 1 + ε, a change far below what any distilled student or retraining can
match (round 20's students differ from the ensemble by ~1 % in weighted squared error).
Write a negative ε as ``--eps=-1e-4`` (argparse reads ``--eps -1e-4`` as two options).
Comparing the report with the unscaled one shows which draws' scores are set by the
closed loop's sensitivity to such a change rather than by the policy.  ~2.5 min per
selection set on 2 cores (six networks).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np


def scaled(load_agent, eps: float):
    """``load_agent`` whose gated policies' action is multiplied by ``1 + eps``."""

    def load(path):
        fn, info = load_agent(path)
        act = fn._action
        fn._action = lambda feat: act(feat) * (1.0 + eps)
        info = {**info, "action_scale": 1.0 + eps}
        return fn, info

    return load


def table(names: list[str]) -> str:
    """Markdown table of the R19D terms (rule_r16.scores) of selection reports ``names``,
    and per set the largest |Δ score| of any draw against the first name."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from rule_r8 import table
    from rule_r14 import SETS
    from rule_r16 import NOISY_COL, scores

    rows = [scores(n) for n in names]
    out = [table(rows, None, [], None, SETS, extra=(NOISY_COL,), worst_fmt="+.5f"), ""]
    for r in rows[1:]:
        d_max = []
        for d in SETS:
            a, b = rows[0]["sets"][d]["per_scenario"], r["sets"][d]["per_scenario"]
            dd = [abs(y["mean_cost"] / y["base_cost"] - x["mean_cost"] / x["base_cost"])
                  for x, y in zip(a, b, strict=True)]  # fmt: skip
            d_max.append(f"{d} {max(dd):.4f}")
        out.append(
            f"{r['name']}: largest per-draw |Δ score| vs {rows[0]['name']}: " + ", ".join(d_max)
        )
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--table"]:
        if len(argv) < 2:
            print(__doc__, file=sys.stderr)
            return 2
        print(table(argv[1:]))
        return 0
    if "--" not in argv:
        print(__doc__, file=sys.stderr)
        return 2
    k = argv.index("--")
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--eps", type=float, required=True, help="relative scale change ε of the action")
    a = p.parse_args(argv[:k])
    if not (np.isfinite(a.eps) and abs(a.eps) < 1):
        p.error(f"--eps must be a finite number in (-1, 1), got {a.eps}")
    from uuv_marl.cli import main as cli
    from uuv_marl.rl import evaluate as E

    E.load_agent = scaled(E.load_agent, a.eps)
    return cli(["evaluate", *argv[k + 1 :]])


if __name__ == "__main__":
    sys.exit(main())
