"""How much a selection or suite score moves when the agent's action is scaled by 1 + ε
(agents/generalist/README.md, "Round 20").

Usage (from the repository root), any ``uuv-marl evaluate`` arguments after ``--``:

    python agents/generalist/scripts/sensitivity.py --eps 1e-4 -- --agent agents/generalist \\
        --selection mixed_v1_full --tuned agents/tuned/mixed_v1_guards.json --json OUT.json

The residual agent's unclipped mean action ā (before gate, envelope and holds) is
multiplied by 1 + ε, a change far below what any distilled student or retraining can
match (round 20's students differ from the ensemble by ~1 % in weighted squared error).
Comparing the report with the unscaled one shows which draws' scores are set by the
closed loop's sensitivity to such a change rather than by the policy.  ~2.5 min per
selection set on 2 cores (six networks).
"""

from __future__ import annotations

import argparse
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


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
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
