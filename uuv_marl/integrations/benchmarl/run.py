"""A BenchMARL MAPPO/IPPO run on the residual action, compared with the analytic law.

:func:`run` trains one BenchMARL experiment on
:class:`~uuv_marl.integrations.benchmarl.task.FormationTask` (``mode="residual"``: the agent
adds a correction to the scenario's analytic law), then reports

- BenchMARL's own evaluation at the end (``evaluation_static``: every evaluation replays the
  same ``eval_episodes`` episodes, those of a test env seeded with ``seed``), as the mean
  episode reward per agent (the sum over an episode of a vehicle's reward, averaged over the
  vehicles and the episodes; BenchMARL's ``eval/uuv/reward/episode_reward_mean``);
- the analytic law alone (residual action zero) on the same env config and the same
  episodes, measured with the same loop.

The policy's output layer starts at zero (loc 0, so the deterministic action is exactly 0 and
the untrained agent *is* the analytic law, as in the RLlib backend), with the exploration std
``init_std`` before the tanh.  MAPPO's critic is centralised: it reads the env's global
``state()`` (all vehicles' observations and the time fraction, N·OBS_DIM + 1 values) and
outputs one value shared by the vehicles; IPPO's critic reads each vehicle's own observation.
"""

from __future__ import annotations

import inspect
import json
import math
import platform
import time
from importlib.metadata import version
from pathlib import Path

import torch
from benchmarl.algorithms import IppoConfig, MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.experiment.callback import Callback
from benchmarl.models import MlpConfig
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uuv_marl.integrations.benchmarl.task import FormationTask

__all__ = ["ALGORITHMS", "CRITIC_INPUT", "evaluate", "make_experiment", "run", "zero_residual"]

GROUP = "uuv"
ALGORITHMS = {"mappo": MappoConfig, "ippo": IppoConfig}
CRITIC_INPUT = {
    "mappo": "centralised: the global state() (all vehicles' observations + time fraction)",
    "ippo": "decentralised: each vehicle's own observation",
}


class _EvalRecorder(Callback):
    """Keeps the per-episode returns of every BenchMARL evaluation."""

    def __init__(self):
        super().__init__()
        self.evaluations: list[dict] = []

    def on_evaluation_end(self, rollouts: list[TensorDictBase]):
        self.evaluations.append(
            {
                "total_frames": int(self.experiment.total_frames),
                "episode_rewards": episode_rewards(rollouts),
                "episode_lengths": [int(_cut(r).batch_size[0]) for r in rollouts],
            }
        )


def _cut(rollout: TensorDictBase) -> TensorDictBase:
    """``rollout`` up to its first done, as BenchMARL's logger cuts it."""
    done = rollout.get(("next", "done")).reshape(rollout.batch_size[0], -1).any(-1)
    idx = done.nonzero(as_tuple=True)[0]
    return rollout[: int(idx[0]) + 1] if idx.numel() else rollout


def episode_rewards(rollouts: list[TensorDictBase]) -> list[float]:
    """Per episode: the episode's summed reward of each vehicle, averaged over vehicles."""
    return [float(_cut(r).get(("next", GROUP, "reward")).sum(0).mean()) for r in rollouts]


def _check_int(name: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ValueError(f"{name}: must be an integer >= {lo}, got {value!r}")
    return value


def _check_pos(name: str, value, hi: float | None = None) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value <= 0 or (hi is not None and value > hi):
        rng = f"in (0, {hi}]" if hi is not None else "> 0"
        raise ValueError(f"{name}: must be a finite number {rng}, got {value!r}")
    return float(value)


def make_experiment(
    algorithm: str,
    scenario: str,
    frames: int,
    seed: int,
    out: str | Path,
    *,
    frames_per_batch: int = 6000,
    n_envs: int = 2,
    minibatch_size: int = 400,
    minibatch_iters: int = 10,
    lr: float = 3e-4,
    init_std: float = math.exp(-1.0),
    eval_episodes: int = 4,
    max_cycles: int | None = None,
    callbacks: list[Callback] | None = None,
) -> Experiment:
    """A BenchMARL experiment (one shared policy, MLP 256×256) with its residual at zero.

    Errors name the argument and its allowed range; ``frames`` must be a multiple of
    ``frames_per_batch`` (BenchMARL collects whole batches), which must be a multiple of
    ``n_envs``.  BenchMARL evaluates after the first iteration and at the end.
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm: must be one of {sorted(ALGORITHMS)}, got {algorithm!r}")
    _check_int("frames_per_batch", frames_per_batch, 1)
    _check_int("n_envs", n_envs, 1)
    _check_int("frames", frames, frames_per_batch)
    _check_int("seed", seed, 0)
    _check_int("minibatch_size", minibatch_size, 1)
    _check_int("minibatch_iters", minibatch_iters, 1)
    _check_int("eval_episodes", eval_episodes, 1)
    _check_pos("lr", lr, 1.0)
    _check_pos("init_std", init_std, 10.0)
    if frames % frames_per_batch:
        raise ValueError(
            f"frames: must be a multiple of frames_per_batch={frames_per_batch}, got {frames}"
        )
    if frames_per_batch % n_envs:
        raise ValueError(
            f"frames_per_batch: must be a multiple of n_envs={n_envs}, got {frames_per_batch}"
        )
    if minibatch_size > frames_per_batch:
        raise ValueError(
            f"minibatch_size: must be in [1, frames_per_batch={frames_per_batch}], "
            f"got {minibatch_size}"
        )
    config = {"mode": "residual"}
    if max_cycles is not None:
        config["max_cycles"] = _check_int("max_cycles", max_cycles, 1)
    task = FormationTask(scenario, config)
    task.get_env_fun(1, True, seed, "cpu")  # unknown scenario / bad config: fail here, by name

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = frames
    cfg.on_policy_collected_frames_per_batch = frames_per_batch
    cfg.on_policy_n_envs_per_worker = n_envs
    cfg.on_policy_minibatch_size = minibatch_size
    cfg.on_policy_n_minibatch_iters = minibatch_iters
    cfg.lr = lr
    cfg.evaluation = True
    cfg.evaluation_interval = frames
    cfg.evaluation_episodes = eval_episodes
    cfg.evaluation_static = True
    cfg.evaluation_deterministic_actions = True
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = True
    cfg.save_folder = str(out)
    exp = Experiment(
        task=task,
        algorithm_config=ALGORITHMS[algorithm].get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=seed,
        config=cfg,
        callbacks=callbacks,
    )
    zero_residual(exp, init_std)
    return exp


def zero_residual(exp: Experiment, init_std: float) -> None:
    """Zero the policy's output layer; set the pre-tanh std to ``init_std`` (bias of the scale)."""
    mlp = None
    for m in exp.policy.modules():
        if hasattr(m, "params") and hasattr(m, "_empty_net"):  # torchrl MultiAgentMLP
            mlp = m
    extractor = next(m for m in exp.policy.modules() if hasattr(m, "scale_mapping"))
    mapping = extractor.scale_mapping
    if mlp is None or not hasattr(mapping, "min_val"):
        raise RuntimeError("zero_residual: expected BenchMARL's MLP policy with biased_softplus")
    last = max((k for k in mlp.params.keys() if k.isdigit()), key=int)
    weight, bias = mlp.params[last, "weight"], mlp.params[last, "bias"]
    n = bias.shape[-1] // 2  # NormalParamExtractor: first half loc, second half scale
    # biased_softplus: scale = softplus(x + b) + min_val  =>  x = inv_softplus(std - min) - b
    x = math.log(math.expm1(init_std - mapping.min_val)) - float(mapping.bias)
    with torch.no_grad():
        weight.zero_()
        bias.zero_()
        bias[..., n:] = x


@torch.no_grad()
def evaluate(task: FormationTask, seed: int, episodes: int, max_steps: int, policy=None):
    """Per-episode rewards (see :func:`episode_rewards`) on a fresh test env seeded ``seed``.

    ``policy=None``: the residual action 0, i.e. the analytic law alone.  The episodes are
    those of BenchMARL's static evaluation with the same seed.
    """
    env = task.get_env_fun(episodes, True, seed, "cpu")()
    n = len(task.group_map(env)[GROUP])
    if policy is None:

        def policy(td):
            return td.set((GROUP, "action"), torch.zeros(n, 3))

    env.set_seed(seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        rollouts = [
            env.rollout(max_steps, policy=policy, break_when_any_done=True) for _ in range(episodes)
        ]
    env.close()
    return episode_rewards(rollouts), [int(_cut(r).batch_size[0]) for r in rollouts]


def _mean(xs: list[float]) -> float:
    return float(sum(xs) / len(xs))


def run(algorithm: str, scenario: str, frames: int, seed: int, out: str | Path, **kw) -> dict:
    """Train, evaluate both, write ``out/result.json`` and return its content."""
    recorder = _EvalRecorder()
    exp = make_experiment(algorithm, scenario, frames, seed, out, callbacks=[recorder], **kw)
    t0 = time.perf_counter()
    exp.run()
    train_wall = time.perf_counter() - t0
    final = recorder.evaluations[-1]
    t1 = time.perf_counter()
    analytic, analytic_len = evaluate(exp.task, seed, len(final["episode_rewards"]), exp.max_steps)
    eval_wall = time.perf_counter() - t1
    policy_mean = _mean(final["episode_rewards"])
    analytic_mean = _mean(analytic)
    result = {
        "algorithm": algorithm,
        "critic_input": CRITIC_INPUT[algorithm],
        "scenario": scenario,
        "mode": "residual",
        "seed": seed,
        "frames": int(exp.total_frames),
        "iterations": int(exp.n_iters_performed),
        "train_wall_s": round(train_wall, 2),
        "analytic_eval_wall_s": round(eval_wall, 2),
        "frames_per_s": round(exp.total_frames / train_wall, 2),
        "eval_episodes": len(analytic),
        "eval_episode_lengths": final["episode_lengths"],
        "analytic_episode_lengths": analytic_len,
        "policy_mean_episode_reward_per_agent": policy_mean,
        "analytic_mean_episode_reward_per_agent": analytic_mean,
        "policy_minus_analytic": policy_mean - analytic_mean,
        "policy_episode_rewards": final["episode_rewards"],
        "analytic_episode_rewards": analytic,
        "evaluations": recorder.evaluations,
        "config": {"max_cycles": kw.get("max_cycles"), **_kw_defaults(kw)},
        "versions": {
            "benchmarl": version("benchmarl"),
            "torchrl": version("torchrl"),
            "torch": version("torch"),
            "python": platform.python_version(),
        },
    }
    path = Path(out) / "result.json"
    path.write_text(json.dumps(result, indent=2) + "\n")
    return result


def _kw_defaults(kw: dict) -> dict:
    params = inspect.signature(make_experiment).parameters
    names = [
        "frames_per_batch",
        "n_envs",
        "minibatch_size",
        "minibatch_iters",
        "lr",
        "init_std",
        "eval_episodes",
    ]
    return {k: kw.get(k, params[k].default) for k in names}
