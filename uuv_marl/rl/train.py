"""``uuv-marl train``: train a residual (or direct) agent with SB3 PPO or SAC.

One policy is shared by all vehicles: the batched env exposes B environments × N vehicles
as B·N SB3 sub-environments (:class:`~uuv_marl.rl.vec_env.UUVVecEnv`).  Observations and
rewards are normalised with ``VecNormalize``; the statistics are saved beside every model
(``vecnormalize.pkl``, ``best_model_vecnormalize.pkl``, checkpoint ``*_vecnormalize_*``).

Hyperparameters come from ``--hyperparams FILE`` or the bundled
``agents/hyperparams/<algo>.yml`` (package data, :mod:`uuv_marl.rl.agent_files`; never
the working directory), in the rl-zoo style: a
``default:`` block updated by the block named after the scenario.  Project keys (not
passed to SB3): ``n_timesteps``, ``n_envs``, ``policy``, ``alpha``, ``mode``,
``normalize`` (bool or VecNormalize kwargs), ``critic_warmup_steps``, ``eval_freq``,
``eval_episodes``, ``eval_seed0``, ``checkpoint_freq``, ``base_gains``, ``action_penalty``
(training-only reward shaping −w·Σa², see :class:`~uuv_marl.rl.vec_env.UUVVecEnv`).  ``learning_rate`` and
``clip_range`` accept rl-zoo ``lin_<x>`` strings (linear decay from x to 0).

Model selection: every ``eval_freq`` steps the deterministic policy runs one batched
episode per held-out seed (``eval_seed0`` …, default 10 000 …, disjoint from the training
stream, the ``tune`` seeds 0… and the ``evaluate`` seeds 1000…); ``eval/mean_cost`` is
logged beside ``eval/analytic_cost`` (the paper-gain law on the same seeds, computed once)
and the best model by eval cost is kept as ``best_model.zip``.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from typing import Any

import numpy as np

from uuv_marl.rl import agent_files as AF

__all__ = ["load_hyperparams", "linear_schedule", "train"]

PROJECT_KEYS = (
    "n_timesteps",
    "n_envs",
    "policy",
    "alpha",
    "mode",
    "normalize",
    "critic_warmup_steps",
    "eval_freq",
    "eval_episodes",
    "eval_seed0",
    "checkpoint_freq",
    "zero_init",
    "base_gains",
    "action_penalty",
)


def linear_schedule(initial: float):
    """rl-zoo ``lin_<x>``: value decays linearly from ``initial`` to 0 over training."""
    initial = float(initial)

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    schedule.initial = initial  # type: ignore[attr-defined]
    return schedule


#: The PPO arguments that also take an rl-zoo ``lin_<x>`` schedule string
SCHEDULE_KEYS = ("learning_rate", "clip_range")


def _parse_schedule(v):
    if isinstance(v, str) and v.startswith("lin_"):
        return linear_schedule(float(v[4:]))
    if isinstance(v, str):
        return float(v)
    return v


def load_hyperparams(path: str, scenario: str) -> dict[str, Any]:
    """``default:`` block updated by the ``scenario`` block of an rl-zoo style YAML file."""
    import yaml

    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of scenario blocks")
    hp = dict(data.get("default") or {})
    block = data.get(scenario) or {}
    for k, v in block.items():
        if isinstance(v, dict) and isinstance(hp.get(k), dict):
            hp[k] = {**hp[k], **v}
        else:
            hp[k] = v
    return hp


def _vecnormalize_for(ckpt: str) -> str | None:
    """The VecNormalize file saved beside a model zip by this module or CheckpointCallback."""
    d, base = os.path.split(os.path.splitext(ckpt)[0])
    cands = [os.path.join(d, base + "_" + AF.VECNORMALIZE)]
    if base.endswith("_steps") and "_" in base:
        prefix, _, rest = base.rpartition("_")  # rl_model_1000_steps -> rl_model_1000, steps
        prefix, _, steps = prefix.rpartition("_")
        cands.append(os.path.join(d, f"{prefix}_vecnormalize_{steps}_steps.pkl"))
    cands.append(os.path.join(d, AF.VECNORMALIZE))
    for c in cands:
        if os.path.exists(c):
            return c
    return None


def _versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "torch_threads": str(torch.get_num_threads()),
        "cpu_count": str(os.cpu_count()),
    }


def _jsonable(v):
    if callable(v):
        return f"lin_{v.initial}" if hasattr(v, "initial") else repr(v)
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, type):
        return v.__name__
    return v


# ---------------------------------------------------------------------------------------
# callbacks
# ---------------------------------------------------------------------------------------
def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    from uuv_marl.rl.model_selection import model_selection_callback

    class EpisodeTermsCallback(BaseCallback):
        """Log the mean per-vehicle episode cost terms (``rollout/cost_<term>``)."""

        def __init__(self):
            super().__init__()
            self._acc: dict[str, list[float]] = {}

        def _on_step(self) -> bool:
            dones = self.locals.get("dones")
            if dones is None or not np.any(dones):
                return True
            infos = self.locals["infos"]
            n_fail = 0
            n = 0
            for k in np.flatnonzero(dones):
                info = infos[k]
                terms = info.get("episode_cost_terms")
                if terms is None:
                    continue
                n += 1
                n_fail += bool(info.get("failure"))
                for name, v in terms.items():
                    self._acc.setdefault(name, []).append(v)
            if n:
                self._acc.setdefault("_fail", []).append(n_fail / n)
            return True

        def _on_rollout_end(self) -> None:
            for name, vals in self._acc.items():
                key = "rollout/vehicle_failure_frac" if name == "_fail" else f"rollout/cost_{name}"
                self.logger.record(key, float(np.mean(vals)))
            self._acc = {}

    class CostEvalCallback(model_selection_callback()):
        """Held-out evaluation by episode cost; keeps the best model (lowest mean cost).

        Runs :func:`uuv_marl.rl.evaluate.run_episodes` (one batched episode per held-out
        seed) with the training VecNormalize statistics in eval mode; the schedule, history
        and best-model files are :mod:`uuv_marl.rl.model_selection`'s.
        """

        def __init__(self, scenario, seeds, eval_freq, out, mode, alpha, gains=None, verbose=1):
            super().__init__(eval_freq, out, verbose)
            self.gains = gains
            self.base = None
            self.scenario = scenario
            self.seeds = list(seeds)
            self.mode = mode
            self.alpha = alpha
            self.analytic = None

        def _on_training_start(self) -> None:
            from uuv_marl.rl.evaluate import run_episodes

            if self.analytic is None:
                self.analytic = run_episodes(self.scenario, self.seeds, None)
                if self.gains is not None:
                    self.base = run_episodes(self.scenario, self.seeds, None, gains=self.gains)
                if self.verbose:
                    print(
                        f"eval seeds {self.seeds[0]}…{self.seeds[-1]}: analytic cost "
                        f"{self.analytic['mean_cost']:.4g} (failure rate "
                        f"{self.analytic['failure_rate']:.2f})",
                        file=sys.stderr,
                    )
            super()._on_training_start()

        def evaluate(self) -> dict:
            from uuv_marl.rl.evaluate import run_episodes

            model = self.model
            vn = model.get_vec_normalize_env()

            def policy(obs):
                o = vn.normalize_obs(obs) if vn is not None else obs
                return model.predict(o, deterministic=True)[0]

            m = run_episodes(
                self.scenario,
                self.seeds,
                policy,
                mode=self.mode,
                alpha=self.alpha,
                gains=self.gains,
            )
            a = self.analytic
            rec = {
                "timesteps": int(self.num_timesteps),
                "mean_cost": m["mean_cost"],
                "failure_rate": m["failure_rate"],
                "rms_cross_track_m": m["rms_cross_track_m"],
                "rms_vertical_m": m["rms_vertical_m"],
                "analytic_cost": a["mean_cost"],
            }
            self.history.append(rec)
            L = self.logger
            L.record("eval/mean_cost", m["mean_cost"])
            L.record("eval/analytic_cost", a["mean_cost"])
            L.record("eval/cost_ratio_vs_analytic", m["mean_cost"] / a["mean_cost"])
            L.record("eval/failure_rate", m["failure_rate"])
            L.record("eval/rms_cross_track_m", m["rms_cross_track_m"])
            L.record("eval/rms_vertical_m", m["rms_vertical_m"])
            L.record("eval/analytic_failure_rate", a["failure_rate"])
            if self.base is not None:
                rec["base_law_cost"] = self.base["mean_cost"]
                L.record("eval/base_law_cost", self.base["mean_cost"])
            self.record_log_std()
            new_best = self.keep_if_best(m["mean_cost"])
            with open(os.path.join(self.out, AF.EVALUATIONS), "w") as f:
                json.dump({"analytic": _summary(a), "history": self.history}, f, indent=1)
            if self.verbose:
                print(
                    f"[eval {self.num_timesteps}] cost {m['mean_cost']:.4g} "
                    f"(analytic {a['mean_cost']:.4g}, ratio {m['mean_cost'] / a['mean_cost']:.3f})"
                    f" failures {m['failure_rate']:.2f}" + ("  *best*" if new_best else ""),
                    file=sys.stderr,
                )
            return m

    return EpisodeTermsCallback, CostEvalCallback


def _summary(m: dict) -> dict:
    from uuv_marl.rl.evaluate import METRIC_KEYS

    return {k: m[k] for k in METRIC_KEYS}


# ---------------------------------------------------------------------------------------
# training
# ---------------------------------------------------------------------------------------
def train(
    scenario: str = "paper_disturbed_v0",
    algo: str = "ppo",
    out: str = "agents/run",
    timesteps: int | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    resume: str | None = None,
    alpha: float | None = None,
    hyperparams: str | None = None,
    mode: str | None = None,
    base_gains: str | None = None,
    overrides: dict | None = None,
    progress: bool = True,
    command: str | None = None,
    verbose: int = 0,
) -> dict[str, Any]:
    """Train and save an agent in ``out``; returns the ``config.json`` dict."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from uuv_marl.rl.policies import CriticWarmupCallback, build_policy_kwargs, zero_init_residual
    from uuv_marl.rl.vec_env import UUVVecEnv
    from uuv_marl.scenario import load_scenario

    algos = {"ppo": PPO, "sac": SAC}
    if algo not in algos:
        raise ValueError(f"algo: unknown {algo!r}; allowed: {sorted(algos)}")
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    hp_path = str(hyperparams or AF.hyperparams_file(algo))
    if not os.path.exists(hp_path):
        raise FileNotFoundError(f"hyperparameter file not found: {hp_path}")
    hp = load_hyperparams(hp_path, sc.name)
    hp_used = dict(hp)
    n_timesteps = int(timesteps if timesteps is not None else hp.get("n_timesteps", 1_000_000))
    B = int(n_envs if n_envs is not None else hp.get("n_envs", 16))
    alpha = float(alpha if alpha is not None else hp.get("alpha", 1.0))
    mode = mode or hp.get("mode", "residual")
    normalize = hp.get("normalize", True)
    warmup = int(hp.get("critic_warmup_steps", 0))
    eval_freq = int(hp.get("eval_freq", 250_000))
    eval_episodes = int(hp.get("eval_episodes", 8))
    eval_seed0 = int(hp.get("eval_seed0", 10_000))
    ckpt_freq = int(hp.get("checkpoint_freq", 500_000))
    zero_init = bool(hp.get("zero_init", True))
    policy_name = hp.get("policy", "MlpPolicy")
    base_gains = base_gains or hp.get("base_gains")
    gains = None
    gains_data = None
    if base_gains:
        from uuv_marl.rl.tune import gains_from_json

        if not os.path.exists(base_gains):
            raise FileNotFoundError(f"base gains file not found: {base_gains}")
        with open(base_gains) as f:
            gains_data = json.load(f)
        gains = gains_from_json(sc, gains_data)
    kwargs = {k: v for k, v in hp.items() if k not in PROJECT_KEYS}
    for k in SCHEDULE_KEYS:
        if k in kwargs:
            kwargs[k] = _parse_schedule(kwargs[k])
    kwargs["policy_kwargs"] = build_policy_kwargs(kwargs.get("policy_kwargs"))
    hp_used.update(
        n_timesteps=n_timesteps, n_envs=B, alpha=alpha, mode=mode, critic_warmup_steps=warmup
    )
    if base_gains:
        hp_used["base_gains"] = base_gains
    os.makedirs(out, exist_ok=True)
    if gains_data is not None:
        with open(os.path.join(out, AF.BASE_GAINS), "w") as f:
            json.dump(gains_data, f, indent=1)
    from uuv_marl.rl import torch_threads

    torch.set_num_threads(torch_threads(max(1, min(2, os.cpu_count() or 1))))

    action_penalty = float(hp.get("action_penalty", 0.0))
    hp_used["action_penalty"] = action_penalty
    venv = UUVVecEnv(
        sc,
        n_envs=B,
        mode=mode,
        alpha=alpha,
        gains=gains,
        seed=seed,
        overrides=overrides,
        action_penalty=action_penalty,
    )
    venv.seed(seed)
    env = VecMonitor(venv)
    Algo = algos[algo]
    tb = os.path.join(out, "tb")
    if resume:
        if not os.path.exists(resume):
            raise FileNotFoundError(f"--resume: checkpoint not found: {resume}")
        vn_path = _vecnormalize_for(resume)
        if normalize and vn_path:
            env = VecNormalize.load(vn_path, env)
            env.training = True
        elif normalize:
            env = VecNormalize(env, **_vn_kwargs(normalize, kwargs))
        model = Algo.load(resume, env=env, device="cpu", tensorboard_log=tb)
        reset_num = False
    else:
        if normalize:
            env = VecNormalize(env, **_vn_kwargs(normalize, kwargs))
        model = Algo(policy_name, env, seed=seed, device="cpu", tensorboard_log=tb, **kwargs)
        if zero_init:
            zero_init_residual(model)
        reset_num = True

    EpisodeTerms, CostEval = _callbacks()
    n_sub = venv.num_envs
    eval_seeds = range(eval_seed0, eval_seed0 + eval_episodes)
    ev = CostEval(sc, eval_seeds, eval_freq, out, mode, alpha, gains=gains, verbose=1)
    cbs = [
        EpisodeTerms(),
        CheckpointCallback(
            save_freq=max(ckpt_freq // n_sub, 1),
            save_path=os.path.join(out, "checkpoints"),
            name_prefix="rl_model",
            save_vecnormalize=True,
        ),
        ev,
    ]
    if warmup > 0 and not resume:
        cbs.append(CriticWarmupCallback(warmup, verbose=1))
    t0 = time.time()
    steps0 = model.num_timesteps
    model.learn(
        total_timesteps=n_timesteps,
        callback=CallbackList(cbs),
        progress_bar=progress,
        reset_num_timesteps=reset_num,
        tb_log_name=f"{algo}_{sc.name}",
    )
    wall = time.time() - t0
    model.save(os.path.join(out, AF.MODEL))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(os.path.join(out, AF.VECNORMALIZE))
    steps = model.num_timesteps - steps0
    cfg = {
        "command": command,
        "scenario": sc.name,
        "algo": algo,
        "mode": mode,
        "alpha": alpha,
        "seed": seed,
        "n_envs": B,
        "n_vehicles": venv.N,
        "sub_envs": n_sub,
        "timesteps": int(model.num_timesteps),
        "timesteps_this_run": int(steps),
        "resumed_from": resume,
        "wall_time_s": wall,
        "timesteps_per_s": steps / wall if wall > 0 else None,
        "hyperparams_file": hp_path,
        "hyperparams": _jsonable(hp_used),
        "versions": _versions(),
        "eval": {
            "seeds": list(eval_seeds),
            "analytic_cost": ev.analytic["mean_cost"] if ev.analytic else None,
            "base_law_cost": ev.base["mean_cost"] if ev.base else None,
            "best_cost": float(ev.best_score),
            "best_timesteps": ev.best_step,
            "history": ev.history,
        },
        "base_gains": AF.BASE_GAINS if gains_data is not None else None,
        "base_gains_values": gains_data.get("gains") if gains_data else None,
        "shared_policy": "one policy shared by all vehicles (B*N sub-environments)",
    }
    cfg["tuned_gains"] = {sc.name: AF.record_tuned_gains(out, sc.name)}
    with open(os.path.join(out, AF.CONFIG), "w") as f:
        json.dump(cfg, f, indent=1)
    env.close()
    return cfg


def _vn_kwargs(normalize, algo_kwargs) -> dict:
    kw = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
    if isinstance(normalize, dict):
        kw.update(normalize)
    kw.setdefault("gamma", float(algo_kwargs.get("gamma", 0.99)))
    return kw
