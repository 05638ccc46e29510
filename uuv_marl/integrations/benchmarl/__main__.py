"""``python -m uuv_marl.integrations.benchmarl``: a MAPPO/IPPO run vs the analytic law."""

from __future__ import annotations

import argparse
import json
import math
import sys

import torch

from uuv_marl.cli_types import float_range, nonneg_int, positive_int
from uuv_marl.integrations.benchmarl.run import ALGORITHMS, CRITIC_INPUT, run

DESCRIPTION = """\
Train BenchMARL's MAPPO or IPPO on formation_v0 with the residual action (the agent adds a
correction to the scenario's analytic law; its output layer starts at zero, so the untrained
agent is the analytic law), then compare, on the same env config and the same evaluation
episodes (BenchMARL's static evaluation, a test env seeded with --seed):

  - BenchMARL's evaluation at the end: mean episode reward per agent (deterministic policy);
  - the analytic law alone (residual action 0).

Critic: mappo = {mappo}; ippo = {ippo}.  One policy is shared by all vehicles.

Writes DIR/result.json (frames, wall times, both mean episode rewards per agent and the
per-episode values) and BenchMARL's own csv logs / json under DIR.  Needs the benchmarl
extra in its own venv:
  pip install torch==2.13.0 'torchvision==0.28.*' && pip install -e '.[dev,benchmarl]'
""".format(**CRITIC_INPUT)

EXAMPLE = """\
example (the run reported in the docs):
  python -m uuv_marl.integrations.benchmarl --algorithm mappo --scenario paper_disturbed_v0 \\
      --frames 54000 --seed 0 --out runs/bm_mappo
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m uuv_marl.integrations.benchmarl",
        description=DESCRIPTION,
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--algorithm", required=True, choices=sorted(ALGORITHMS), help="mappo | ippo")
    p.add_argument("--scenario", default="paper_disturbed_v0", help="uuv_marl.list_scenarios()")
    p.add_argument(
        "--frames",
        type=positive_int,
        required=True,
        help="env steps to train (each steps all vehicles); a multiple of --frames-per-batch",
    )
    p.add_argument(
        "--seed", type=nonneg_int, default=0, help="experiment and evaluation seed (>= 0)"
    )
    p.add_argument("--out", required=True, help="output directory (result.json, BenchMARL logs)")
    p.add_argument(
        "--frames-per-batch", type=positive_int, default=6000, help="env steps per iteration (6000)"
    )
    p.add_argument(
        "--n-envs", type=positive_int, default=2, help="training envs (divides the batch; 2)"
    )
    p.add_argument("--minibatch-size", type=positive_int, default=400, help="PPO minibatch (400)")
    p.add_argument(
        "--minibatch-iters", type=positive_int, default=10, help="minibatches per batch (10)"
    )
    p.add_argument(
        "--lr",
        type=float_range(gt=0.0, le=1.0),
        default=3e-4,
        help="Adam learning rate, in (0, 1] (3e-4)",
    )
    p.add_argument(
        "--init-std",
        type=float_range(gt=0.0, le=10.0),
        default=round(math.exp(-1.0), 4),
        help="initial exploration std before the tanh, in (0, 10] (exp(-1) = 0.3679)",
    )
    p.add_argument("--eval-episodes", type=positive_int, default=4, help="evaluation episodes (4)")
    p.add_argument(
        "--max-cycles",
        type=positive_int,
        default=None,
        help="truncate every episode (train and eval) after this many steps (default: the "
        "scenario duration)",
    )
    p.add_argument(
        "--threads",
        type=positive_int,
        default=1,
        help="torch intra-op threads (1: the per-step policy call is tiny; 2 threads ran it "
        "5x slower on a loaded 2-core machine)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    dests = {a.dest for a in parser._actions}
    try:
        torch.set_num_threads(args.threads)
        result = run(
            args.algorithm,
            args.scenario,
            args.frames,
            args.seed,
            args.out,
            frames_per_batch=args.frames_per_batch,
            n_envs=args.n_envs,
            minibatch_size=args.minibatch_size,
            minibatch_iters=args.minibatch_iters,
            lr=args.lr,
            init_std=args.init_std,
            eval_episodes=args.eval_episodes,
            max_cycles=args.max_cycles,
        )
    except ValueError as e:  # bad input: named flag and range, no traceback
        name, _, rest = str(e).partition(":")
        if name in dests:  # one of our checks: name the flag
            print(f"error: --{name.replace('_', '-')}: {rest.strip()}", file=sys.stderr)
        else:
            print(f"error: {e}", file=sys.stderr)
        return 2
    keys = [
        "frames",
        "train_wall_s",
        "policy_mean_episode_reward_per_agent",
        "analytic_mean_episode_reward_per_agent",
    ]
    print(json.dumps({k: result[k] for k in keys}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
