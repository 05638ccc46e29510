"""``uuv-marl train``: the command line of the trainers.

``--scenario`` trains an SB3 residual agent on one scenario (:func:`uuv_marl.rl.train.train`),
``--distribution`` / ``--scenarios`` the gated generalist (:mod:`uuv_marl.rl.train_mixed`),
and ``--backend rllib`` runs Ray RLlib (:mod:`uuv_marl.rl.rllib`).  Kept apart from the
trainers so that they import each other in one direction only.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from typing import Any

from uuv_marl.cli_types import nonneg_int, parse_sets, positive_float, positive_int
from uuv_marl.rl import agent_files as AF
from uuv_marl.rl.train import load_hyperparams, train

__all__ = ["add_parser"]


# ---------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------
_EPILOG = """\
outputs (in --out): model.zip + vecnormalize.pkl (final), best_model.zip +
best_model_vecnormalize.pkl (best by held-out eval cost), checkpoints/, tb/ (TensorBoard),
evaluations.json, config.json.

examples:
  uuv-marl train --scenario paper_disturbed_v0 --algo ppo --timesteps 5000000 \\
      --out agents/paper_disturbed_ppo --n-envs 16 --seed 0
  uuv-marl train --scenario paper_disturbed_v0 --algo ppo --timesteps 2000000 \\
      --out agents/more --resume agents/paper_disturbed_ppo/checkpoints/rl_model_1000000_steps.zip
  tensorboard --logdir agents/paper_disturbed_ppo/tb
  uuv-marl train --backend rllib --scenario paper_disturbed_v0 --timesteps 1000000 \\
      --out agents/rllib_ppo --address auto --num-env-runners 64   # on a Ray cluster
  (--backend rllib writes RLlib checkpoints in OUT/checkpoint and OUT/best_checkpoint and
  OUT/config.json; `uuv-marl evaluate --agent OUT` loads them)
  uuv-marl train --distribution mixed_v1 --out agents/generalist --seed 0   # generalist
  uuv-marl train --scenarios helix3_v0,line8_v0 --out /tmp/x --timesteps 200000 \\
      --set gate.e0_m=1.0 --set slot_vehicles='[3, 8]'
  uuv-marl train --distribution mixed_v1 --optimize --trials 8 --timesteps 1000000 \\
      --out runs/opt   # hyperparameter search; resumes with the same --out
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "train",
        help="train a residual RL agent (SB3 PPO/SAC, one policy shared by all vehicles)",
        description=__doc__.split("\n\n")[0],
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", default="paper_disturbed_v0", metavar="NAME")
    p.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    p.add_argument("--timesteps", type=positive_int, default=None, help="total agent steps")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument(
        "--n-envs",
        type=positive_int,
        default=None,
        help="batched environments B (with --distribution: slot_repeats, copies of the slot_vehicles list)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", metavar="CKPT", default=None, help="model zip to continue")
    p.add_argument("--alpha", type=float, default=None, help="residual scale α")
    p.add_argument("--mode", choices=("residual", "direct"), default=None)
    p.add_argument("--hyperparams", metavar="FILE", default=None)
    p.add_argument(
        "--base-gains",
        metavar="FILE",
        default=None,
        help="residual on top of the analytic law with these gains (a `tune` JSON); "
        "copied into OUT/base_gains.json",
    )
    p.add_argument(
        "--duration", type=positive_float, default=None, help="override scenario duration, s"
    )
    p.add_argument("--eval-freq", type=nonneg_int, default=None, help="override eval_freq")
    p.add_argument(
        "--eval-episodes", type=positive_int, default=None, help="override eval_episodes"
    )
    p.add_argument(
        "--distribution",
        metavar="NAME",
        default=None,
        help="train one gated residual policy on a scenario distribution (e.g. mixed_v0; "
        "draws from its train seed range, model selection on its select range); see "
        "uuv_marl/rl/train_mixed.py",
    )
    p.add_argument(
        "--scenarios",
        metavar="A,B,...",
        default=None,
        help="like --distribution but over a fixed list of scenarios (small experiments; "
        "selection on the same scenarios with episode seeds eval_seed0...)",
    )
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override a hyperparameter (YAML value; dotted keys for nested ones, e.g. "
        "gate.e0_m=1.0); repeatable. With --distribution: the keys of the hyperparameter "
        "block; with --backend rllib: lr, lr_final (default 0: linear decay), "
        "reward_norm (default true: SB3's reward normaliser), reward_clip (default 100), "
        "obs_norm, ... (uuv_marl.rl.rllib.DEFAULTS)",
    )
    p.add_argument("--no-progress", action="store_true")
    o = p.add_argument_group(
        "hyperparameter search (--distribution D --optimize)",
        "Optuna TPE over the PPO hyperparameters of the gated generalist; each trial "
        "trains --timesteps steps (default 1000000) into OUT/trial_<k> and is scored on the "
        "selection draws; see uuv_marl.rl.optimize",
    )
    o.add_argument("--optimize", action="store_true",
                   help="search hyperparameters instead of training one agent")  # fmt: skip
    o.add_argument("--trials", type=positive_int, default=8,
                   help="trials to add to the study (default 8; the same --out resumes)")  # fmt: skip
    g = p.add_argument_group(
        "RLlib backend (--backend rllib; needs pip install 'uuv-marl[rllib]')",
        "PPO on Ray RLlib's new API stack; see uuv_marl.rl.rllib",
    )
    g.add_argument("--backend", choices=("sb3", "rllib"), default="sb3", help="default sb3")
    g.add_argument("--address", metavar="ADDR", default=None,
                   help="join this Ray cluster ('auto' or host:port); default: a local Ray "
                   "on 127.0.0.1, shut down at the end")  # fmt: skip
    g.add_argument("--num-env-runners", type=nonneg_int, default=0, metavar="K",
                   help="remote env runners (0: sample in the driver)")  # fmt: skip
    g.add_argument("--per-agent-policies", action="store_true",
                   help="one policy per vehicle (RLlib multi-agent over the PettingZoo env) "
                   "instead of one shared policy over the batched vector env")  # fmt: skip
    p.set_defaults(handler=_run)
    return p


def _run(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError

    if args.backend == "rllib":
        if args.distribution or args.scenarios:
            raise CLIError(
                "--distribution/--scenarios train the SB3 gated residual; the RLlib backend "
                "takes one --scenario (a distribution on RLlib is not implemented yet)"
            )
        from uuv_marl.rl.rllib import run_cli

        return run_cli(args)
    if args.optimize:
        return _run_optimize(args)
    if args.distribution or args.scenarios:
        return _run_mixed(args)
    if args.set:
        raise CLIError(
            "--set is for --distribution/--scenarios, --optimize and --backend rllib; the "
            "single-scenario SB3 trainer takes its hyperparameters from --hyperparams FILE"
        )
    scenario = args.scenario
    if args.duration is not None:
        from uuv_marl.scenario import load_scenario

        scenario = load_scenario(args.scenario).replace(**{"sim.duration": float(args.duration)})
    hp_file = args.hyperparams
    if args.eval_freq is not None or args.eval_episodes is not None:
        hp_file = _hp_with(args, scenario)
    cmd = "uuv-marl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    cfg = train(
        scenario=scenario,
        algo=args.algo,
        out=args.out,
        timesteps=args.timesteps,
        n_envs=args.n_envs,
        seed=args.seed,
        resume=args.resume,
        alpha=args.alpha,
        hyperparams=hp_file,
        mode=args.mode,
        base_gains=args.base_gains,
        progress=not args.no_progress,
        command=cmd,
    )
    print(
        f"trained {cfg['timesteps_this_run']} steps in {cfg['wall_time_s']:.0f} s "
        f"({cfg['timesteps_per_s']:.0f} steps/s); best eval cost {cfg['eval']['best_cost']:.4g} "
        f"vs analytic {cfg['eval']['analytic_cost']:.4g}; wrote {args.out}"
    )
    return 0


def _run_mixed(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError
    from uuv_marl.rl.train_mixed import train_mixed

    if args.distribution and args.scenarios:
        raise CLIError("give either --distribution or --scenarios, not both")
    for flag in ("resume", "alpha", "mode", "duration", "eval_freq", "eval_episodes"):
        if getattr(args, flag) is not None:
            raise CLIError(f"--{flag.replace('_', '-')} is not supported with --distribution")
    if args.algo != "ppo":
        raise CLIError("--distribution: only --algo ppo is supported")
    sets = parse_sets(args.set)
    if args.n_envs is not None:
        sets["slot_repeats"] = args.n_envs
    cmd = "uuv-marl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    cfg = train_mixed(
        distribution=args.distribution,
        scenarios=args.scenarios.split(",") if args.scenarios else None,
        out=args.out,
        timesteps=args.timesteps,
        seed=args.seed,
        hyperparams=args.hyperparams,
        base_gains=args.base_gains,
        progress=not args.no_progress,
        command=cmd,
        hp_overrides=sets,
    )
    ev = cfg["eval"]
    print(
        f"trained {cfg['timesteps']} steps in {cfg['wall_time_s']:.0f} s "
        f"({cfg['timesteps_per_s']:.0f} steps/s); best selection cost vs base law "
        f"{ev['best_cost_vs_base']:+.3f} at {ev['best_timesteps']} steps; wrote {args.out}"
    )
    return 0


def _run_optimize(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError
    from uuv_marl.rl.optimize import optimize

    if not args.distribution:
        raise CLIError("--optimize needs --distribution NAME")
    sets = parse_sets(args.set)
    if args.n_envs is not None:
        sets["slot_repeats"] = args.n_envs
    try:
        res = optimize(
            args.distribution,
            args.out,
            trials=args.trials,
            trial_timesteps=args.timesteps or 1_000_000,
            seed=args.seed,
            hyperparams=args.hyperparams,
            base_gains=args.base_gains,
            extra_overrides=sets,
            progress=not args.no_progress,
        )
    except ValueError as exc:
        raise CLIError(str(exc)) from exc
    b = res["best"]
    print(
        f"optimize: {len(res['trials'])} trials; best #{b['number']} selection score "
        f"{b['score']:+.4f} with {b['params']}; wrote {args.out}/optimize.json and "
        f"{args.out}/best_hyperparams.yml"
    )
    return 0


def _hp_with(args, scenario) -> str:
    """A temporary hyperparameter file with the CLI eval overrides applied."""
    import tempfile

    import yaml

    name = scenario if isinstance(scenario, str) else scenario.name
    src = args.hyperparams or AF.hyperparams_file(args.algo)
    hp = load_hyperparams(src, name)
    if args.eval_freq is not None:
        hp["eval_freq"] = args.eval_freq
    if args.eval_episodes is not None:
        hp["eval_episodes"] = args.eval_episodes
    fd, path = tempfile.mkstemp(suffix=".yml")
    with os.fdopen(fd, "w") as f:
        yaml.safe_dump({"default": hp}, f)
    return path
