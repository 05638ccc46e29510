"""``uuv-marl train --distribution NAME``: one gated residual policy for a scenario distribution.

Training runs on a :class:`~uuv_marl.rl.mixed_vec_env.MixedVecEnv` (slots of N = 2 … 8
vehicles, each slot's scenario replaced by a fresh draw from the ``train`` seed range when
its episode ends) wrapped in :class:`~uuv_marl.rl.gated.GatedResidualWrapper` (policy
input without t/T plus low-pass error features; applied residual g(e)·a with a gate that
vanishes quadratically at zero error), on top of the analytic law with ``base_gains``
(default ``agents/tuned/<distribution>.json``).  One policy is shared by all vehicles.

Model selection: every ``eval_freq`` steps the deterministic policy runs
``select_episodes`` episodes (episode seeds ``eval_seed0`` …) on each of
``select_scenarios`` scenarios drawn from the ``select`` seed range; the score is the mean
over scenarios of cost / base-law cost − 1 (``select/cost_vs_base``; the base law is the
residual's own analytic law, i.e. ``analytic_tuned``), and the best model is saved as
``best_model.zip`` (+ ``best_model_vecnormalize.pkl``).  ``config.json`` is written at the
start (so a run cut short still leaves a loadable agent) and rewritten at the end.

``select_also`` (a list of distribution names, default none) adds the first
``select_scenarios`` draws of each of those distributions' ``select`` ranges to the
selection set, so that a checkpoint is also judged on, e.g., the full-disturbance corner
(``["mixed_v1_full"]``); the score is then the mean over all of them.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any

import numpy as np

from uuv_marl.rl import agent_files as AF

__all__ = [
    "train_mixed",
    "MIXED_KEYS",
    "hyperparameter_keys",
    "check_hyperparams",
    "merge_overrides",
]

#: Hyperparameter keys of mixed training (not passed to SB3).
MIXED_KEYS = (
    "gate",
    "abs_error_weight",
    "coord_weight",
    "coord_credit",
    "base_cost_normalization",
    "slot_vehicles",
    "slot_repeats",
    "select_scenarios",
    "select_episodes",
    "select_also",
    "max_wall_s",
    "prioritized",
    "init_from",
)


#: PPO(...) parameters that the trainer sets itself (never from the hyperparameters)
_TRAINER_SET = ("self", "policy", "env", "seed", "device", "tensorboard_log", "_init_setup_model")


def hyperparameter_keys() -> tuple[str, ...]:
    """The top-level keys a mixed-training hyperparameter block may have: the project keys
    (:data:`uuv_marl.rl.train.PROJECT_KEYS`), :data:`MIXED_KEYS` and the keyword arguments
    of SB3's ``PPO`` (sorted)."""
    import inspect

    from stable_baselines3 import PPO

    from uuv_marl.rl.train import PROJECT_KEYS

    ppo = [k for k in inspect.signature(PPO.__init__).parameters if k not in _TRAINER_SET]
    return tuple(sorted({*PROJECT_KEYS, *MIXED_KEYS, *ppo}))


def merge_overrides(hp: dict, overrides: dict | None) -> dict:
    """``hp`` with ``overrides`` applied (a nested dict updates a nested block key by key)."""
    hp = dict(hp)
    for k, v in (overrides or {}).items():
        if isinstance(v, dict) and isinstance(hp.get(k), dict):
            hp[k] = {**hp[k], **v}
        else:
            hp[k] = v
    return hp


#: Numeric keys that must be whole numbers (1e6 is fine, 12.5 is not)
_INTEGER_KEYS = (
    "n_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs", "eval_freq", "eval_episodes",
    "eval_seed0", "checkpoint_freq", "critic_warmup_steps", "slot_repeats", "select_scenarios",
    "select_episodes", "sde_sample_freq", "stats_window_size", "verbose",
)  # fmt: skip


def _expected_kind(key: str, old: Any, v: Any) -> str | None:
    """None if ``v`` may replace ``old`` under ``key``, else the kind it must have."""
    from uuv_marl.rl.train import SCHEDULE_KEYS, _parse_schedule
    from uuv_marl.validators import _is_real

    if key in SCHEDULE_KEYS:  # what the trainer will parse (train._parse_schedule)
        try:
            parsed = _parse_schedule(v)
        except ValueError:
            parsed = None
        return None if _is_real(parsed) or callable(parsed) else "a number or lin_<number>"
    if key in _INTEGER_KEYS:
        return None if _is_real(v) and float(v).is_integer() else "an integer"
    if isinstance(old, bool):
        return None if isinstance(v, bool) else "true or false"
    if _is_real(old):
        return None if _is_real(v) else "a number"
    if isinstance(old, str):
        return None if isinstance(v, str) else "a string"
    if isinstance(old, (list, tuple)):
        return None if isinstance(v, (list, tuple)) else "a list"
    if isinstance(old, dict):  # normalize: VecNormalize kwargs or false
        return None if isinstance(v, dict) or (key == "normalize" and v is False) else "a table"
    return None  # no value to compare with (None, a PPO default that is not a plain value)


def check_override_types(base: dict, overrides: dict) -> None:
    """Each top-level ``--set`` value must be of the kind of the value it replaces: the
    hyperparameter block's, else SB3 ``PPO``'s default (a number stays a number — a whole
    one for counts such as ``n_steps`` —, true/false a bool, a string a string, a list a
    list; ``learning_rate`` and ``clip_range`` also take ``lin_<x>``, ``normalize`` also
    false); ``null`` is always allowed.  Raises :class:`~uuv_marl.errors.ConfigError` naming
    the key, the kind and the value it replaces."""
    import inspect

    from stable_baselines3 import PPO

    from uuv_marl.errors import ConfigError

    ppo = inspect.signature(PPO.__init__).parameters
    for k, v in overrides.items():
        if v is None:
            continue
        old = base[k] if k in base else getattr(ppo.get(k), "default", None)
        if old is inspect.Parameter.empty:
            old = None
        kind = _expected_kind(k, old, v)
        if kind is not None:
            raise ConfigError(f"--set {k}: expected {kind} (it replaces {old!r}), got {v!r}")


def check_hyperparams(
    hp: dict, overrides: dict | None = None, source: str = "", base: dict | None = None
):
    """Check a merged hyperparameter block of mixed training before anything is written:
    every key known (:func:`hyperparameter_keys`), the ``overrides`` of the right kind
    (:func:`check_override_types` against ``base``, the block before the overrides, if
    given), ``mode`` residual, the ``prioritized`` keys and the gate
    (:class:`~uuv_marl.rl.gated.GateConfig`).  Raises
    :class:`~uuv_marl.errors.ConfigError` naming the key (and where it came from:
    ``overrides``, i.e. ``--set``, or ``source``) and the allowed keys or range; returns the
    GateConfig."""
    from uuv_marl.errors import ConfigError
    from uuv_marl.rl.gated import GateConfig

    overrides = overrides or {}

    def origin(key: str) -> str:
        return "--set" if key in overrides else (source or "the hyperparameter block")

    allowed = hyperparameter_keys()
    unknown = [k for k in hp if k not in allowed]
    if unknown:
        k = unknown[0]
        raise ConfigError(
            f"unknown hyperparameter {k!r} (from {origin(k)}); allowed keys: {', '.join(allowed)}"
        )
    if base is not None:
        check_override_types(base, overrides)
    if hp.get("mode", "residual") != "residual":
        raise ConfigError(
            f"mode: only 'residual' is supported by train --distribution, got "
            f"{hp['mode']!r} (from {origin('mode')})"
        )
    plr = hp.get("prioritized")
    if plr and isinstance(plr, dict):
        from uuv_marl.rl.prioritized import PRIORITIZED_DEFAULTS

        bad = sorted(set(plr) - set(PRIORITIZED_DEFAULTS))
        if bad:
            raise ConfigError(
                f"prioritized: unknown keys {bad} (from {origin('prioritized')}); "
                f"allowed: {sorted(PRIORITIZED_DEFAULTS)}"
            )
    _check_select_also(hp.get("select_also"), origin("select_also"))
    try:
        return GateConfig.from_dict(dict(hp.get("gate") or {}))
    except ValueError as exc:
        raise ConfigError(f"{exc} (from {origin('gate')})") from exc


def _check_select_also(names, where: str) -> None:
    """``select_also`` is a list of bundled distribution names (module doc)."""
    from uuv_marl.distribution import list_distributions
    from uuv_marl.errors import ConfigError

    if names is None:
        return
    known = list_distributions()
    if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
        raise ConfigError(
            f"select_also: expected a list of distribution names (from {where}), got {names!r}"
        )
    for n in names:
        if n not in known:
            raise ConfigError(
                f"select_also: unknown distribution {n!r} (from {where}); "
                f"allowed: {', '.join(known)}"
            )


def resolve_base_gains(
    cli: str | None, hp_value: str | None, distribution: str | None
) -> str | None:
    """The base-gains file: ``--base-gains`` if given, else the hyperparameter block's
    ``base_gains`` (a path, or without ".json" the name of a bundled agents/tuned/<name>.json),
    else the distribution's bundled tuned gains (package data, never the cwd)."""
    if cli:
        return cli
    if hp_value:
        hp_value = str(hp_value)
        return hp_value if hp_value.endswith(".json") else str(AF.bundled_tuned_file(hp_value))
    if distribution is not None:
        return str(AF.bundled_tuned_file(distribution))
    return None


def _load_dist(name: str):
    from uuv_marl.distribution import SEED_RANGES, load_distribution

    return load_distribution(name), SEED_RANGES


def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    from uuv_marl.rl.model_selection import model_selection_callback

    class SelectCallback(model_selection_callback()):
        """Model selection on the selection scenarios (module doc); the schedule, history and
        best-model files are :mod:`uuv_marl.rl.model_selection`'s."""

        def __init__(self, sel, episode_seeds, eval_freq, out, gate_cfg, base_gains, alpha, cfg):
            super().__init__(eval_freq, out, 1)
            self.sel = sel
            self.seeds = list(episode_seeds)
            self.gate_cfg = gate_cfg
            self.base_gains = base_gains
            self.alpha = alpha
            self.cfg = cfg
            self.gains = []
            self.base: list[dict] = []
            self.analytic: list[dict] = []

        def _on_training_start(self) -> None:
            from uuv_marl.rl.selection import selection_baselines

            if not self.base:
                t0 = time.time()
                self.gains, self.base, self.analytic = selection_baselines(
                    self.sel, self.seeds, self.base_gains
                )
                b = np.mean([m["mean_cost"] for m in self.base])
                a = np.mean([m["mean_cost"] for m in self.analytic])
                print(
                    f"selection: {len(self.sel)} scenarios x {len(self.seeds)} episodes; "
                    f"base law mean cost {b:.4g}, paper-gain law {a:.4g} "
                    f"({time.time() - t0:.0f} s)",
                    file=sys.stderr,
                )
            super()._on_training_start()

        def evaluate(self) -> dict:
            from uuv_marl.rl.gated import GatedPolicy
            from uuv_marl.rl.selection import selection_score

            vn = self.model.get_vec_normalize_env()
            sc = selection_score(
                lambda: GatedPolicy(self.model, vn, self.gate_cfg),
                self.sel, self.seeds, self.gains, self.base, self.analytic, self.alpha,
            )  # fmt: skip
            vs_base, vs_ana = sc["cost_vs_base"], sc["cost_vs_analytic"]
            worst, fexc = sc["worst_cost_vs_base"], sc["max_failure_rate_excess"]
            ss_max, ss_exc = sc["max_ss_abs_m"], sc["max_ss_excess_m"]
            rec = {"timesteps": int(self.num_timesteps)}
            rec.update({k: v for k, v in sc.items() if k != "worst_select_seed"})
            self.history.append(rec)
            L = self.logger
            L.record("select/cost_vs_base", vs_base)
            L.record("select/cost_vs_analytic", vs_ana)
            L.record("select/worst_cost_vs_base", worst)
            L.record("select/max_failure_rate_excess", fexc)
            self.record_log_std()
            new_best = self.keep_if_best(vs_base)
            if new_best:
                self.cfg["eval"]["best_cost_vs_base"] = vs_base
                self.cfg["eval"]["best_timesteps"] = self.best_step
            self.cfg["eval"]["history"] = [
                {k: v for k, v in h.items() if k != "per_scenario"} for h in self.history
            ]
            _write_json(os.path.join(self.out, AF.CONFIG), self.cfg)
            _write_json(os.path.join(self.out, "evaluations.json"), {"history": self.history})
            print(
                f"[select {self.num_timesteps}] cost vs base {vs_base:+.3f} (worst {worst:+.3f}),"
                f" vs paper gains {vs_ana:+.3f}, failure excess {fexc:+.2f}, ss max {ss_max:.3f} m"
                f" (excess {ss_exc:+.3f}) "
                f"({rec['eval_wall_s']:.0f} s)" + ("  *best*" if new_best else ""),
                file=sys.stderr,
                flush=True,
            )
            return rec

    class WallClockStop(BaseCallback):
        """Stop training after ``max_wall_s`` seconds of wall time (0 = no limit)."""

        def __init__(self, max_wall_s: float):
            super().__init__(0)
            self.max_wall_s = float(max_wall_s)
            self.t0 = time.time()
            self.stopped = False

        def _on_training_start(self) -> None:
            self.t0 = time.time()

        def _on_step(self) -> bool:
            if self.max_wall_s > 0 and time.time() - self.t0 > self.max_wall_s:
                self.stopped = True
                return False
            return True

    return SelectCallback, WallClockStop


#: gate keys set on trained policies after training (not compared by ``init_from``)
_AFTER_TRAINING = ("hold_start", "hold_stop")


def _init_from(src: str, venv, gate_cfg, kwargs: dict, seed: int, tb: str):
    """Continue training from a trained run or ensemble member ``src`` (its best model and
    VecNormalize statistics): the learning rate and clip range are this run's, the network,
    optimiser state and normalizer statistics the source's.  The source's gate must be this
    run's gate (same policy inputs and output stage)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from uuv_marl.rl.train import SCHEDULE_KEYS

    files = {f: os.path.join(src, f) for f in (AF.BEST_MODEL, AF.BEST_VECNORMALIZE, AF.CONFIG)}
    missing = [f for f, p in files.items() if not os.path.exists(p)]
    if missing:
        raise FileNotFoundError(f"init_from: {src} has no {', '.join(missing)}")
    with open(files[AF.CONFIG]) as f:
        src_gate = dict(json.load(f).get("agent") or {})
    mine = gate_cfg.to_dict()
    # the hold is set on trained members after training (``uuv-marl ensemble --gate``)
    diff = sorted(k for k in set(src_gate) | set(mine)
                  if k not in _AFTER_TRAINING and src_gate.get(k) != mine.get(k))  # fmt: skip
    if diff:
        raise ValueError("init_from: the source's gate differs from this run's in " + ", ".join(
            f"{k} ({src_gate.get(k)!r} vs {mine.get(k)!r})" for k in diff) + "; give the same gate")  # fmt: skip
    env = VecNormalize.load(files[AF.BEST_VECNORMALIZE], venv)
    env.training = True
    custom = {k: kwargs[k] for k in SCHEDULE_KEYS if k in kwargs}
    if "learning_rate" in custom:
        custom["lr_schedule"] = custom["learning_rate"]
    model = PPO.load(files[AF.BEST_MODEL], env=env, device="cpu", custom_objects=custom,
                     tensorboard_log=tb)  # fmt: skip
    model.set_random_seed(seed)
    return model, env


def _write_json(path: str, data: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, path)


def train_mixed(
    distribution: str | None = None,
    scenarios: list | None = None,
    out: str = "agents/run",
    timesteps: int | None = None,
    seed: int = 0,
    hyperparams: str | None = None,
    base_gains: str | None = None,
    progress: bool = True,
    command: str | None = None,
    hp_overrides: dict | None = None,
) -> dict[str, Any]:
    """Train a gated residual agent on a distribution (or a scenario list); see module doc."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from uuv_marl.rl.gated import GatedResidualWrapper
    from uuv_marl.rl.mixed_vec_env import DistributionSource, MixedVecEnv, ScenarioListSource
    from uuv_marl.rl.policies import build_policy_kwargs, zero_init_residual
    from uuv_marl.rl.train import (
        PROJECT_KEYS,
        SCHEDULE_KEYS,
        _jsonable,
        _parse_schedule,
        _versions,
        _vn_kwargs,
        load_hyperparams,
    )
    from uuv_marl.rl.train import _callbacks as _base_callbacks
    from uuv_marl.scenario import load_scenario

    if (distribution is None) == (scenarios is None):
        raise ValueError("train_mixed: give exactly one of distribution or scenarios")
    dist = seed_ranges = None
    if distribution is not None:
        dist, seed_ranges = _load_dist(distribution)
        name = dist.name
        source = DistributionSource(dist, seed_ranges["train"])
    else:
        scs = [load_scenario(s) if isinstance(s, str) else s for s in scenarios]
        name = "list_" + "_".join(sc.name for sc in scs)
        source = ScenarioListSource(scs)
    hp_path = str(hyperparams or AF.hyperparams_file("ppo"))  # package data, never the cwd
    if not os.path.exists(hp_path):
        raise FileNotFoundError(f"hyperparameter file not found: {hp_path}")
    block = load_hyperparams(hp_path, distribution or "mixed_v0")
    hp = merge_overrides(block, hp_overrides)
    gate_cfg = check_hyperparams(hp, hp_overrides, hp_path, block)  # before anything is written
    if hp.get("select_also") and dist is None:
        from uuv_marl.errors import ConfigError

        raise ConfigError("select_also: needs train --distribution (not --scenarios)")
    hp_used = dict(hp)
    plr = hp.get("prioritized")
    if plr:
        if dist is None:
            raise ValueError("prioritized: needs --distribution (a scenario list has no seeds)")
        from uuv_marl.rl.prioritized import PrioritizedSource

        plr = dict(plr) if isinstance(plr, dict) else {}  # the source's defaults fill the rest
        source = PrioritizedSource(dist, seed_ranges["train"], **plr)
    n_timesteps = int(timesteps if timesteps is not None else hp.get("n_timesteps", 1_000_000))
    alpha = float(hp.get("alpha", 1.0))
    abs_w = float(hp.get("abs_error_weight", 0.0))
    slot_vehicles = list(hp.get("slot_vehicles", [2, 3, 4, 5, 6, 7, 8])) * int(
        hp.get("slot_repeats", 1)
    )
    base_gains = resolve_base_gains(base_gains, hp.get("base_gains"), dist.name if dist else None)
    gains_data = None
    if base_gains:
        if not os.path.exists(base_gains):
            raise FileNotFoundError(f"base gains file not found: {base_gains}")
        with open(base_gains) as f:
            gains_data = json.load(f)
    skip = set(PROJECT_KEYS) | set(MIXED_KEYS)
    kwargs = {k: v for k, v in hp.items() if k not in skip}
    for k in SCHEDULE_KEYS:
        if k in kwargs:
            kwargs[k] = _parse_schedule(kwargs[k])
    kwargs["policy_kwargs"] = build_policy_kwargs(kwargs.get("policy_kwargs"))
    os.makedirs(out, exist_ok=True)
    if gains_data is not None:
        _write_json(os.path.join(out, AF.BASE_GAINS), gains_data)
    torch.set_num_threads(int(os.environ.get("UUV_TORCH_THREADS", "1")))

    venv = MixedVecEnv(
        source,
        slot_vehicles=slot_vehicles,
        alpha=alpha,
        base_gains=gains_data,
        seed=seed,
        action_penalty=float(hp.get("action_penalty", 0.0)),
        abs_error_weight=abs_w,
        coord_weight=float(hp.get("coord_weight", 0.0)),
        coord_credit=float(hp.get("coord_credit", 0.0)),
        base_cost_normalization=bool(hp.get("base_cost_normalization", False)),
    )
    venv.seed(seed)
    env = VecMonitor(GatedResidualWrapper(venv, gate_cfg))
    normalize = hp.get("normalize", True)
    tb = os.path.join(out, "tb")
    init_from = hp.get("init_from")
    if init_from:
        model, env = _init_from(str(init_from), env, gate_cfg, kwargs, seed, tb)
    else:
        if normalize:
            env = VecNormalize(env, **_vn_kwargs(normalize, kwargs))
        model = PPO(hp.get("policy", "MlpPolicy"), env, seed=seed, device="cpu",
                    tensorboard_log=tb, **kwargs)  # fmt: skip
        if bool(hp.get("zero_init", True)):
            zero_init_residual(model)

    from uuv_marl.rl.selection import selection_set

    n_sel = int(hp.get("select_scenarios", 12))
    sel = selection_set(dist, scenarios and scs, n_sel, seed_ranges)
    if hp.get("select_also"):
        for extra in hp["select_also"]:
            sel += selection_set(_load_dist(extra)[0], None, n_sel, seed_ranges)
    ep_seeds = range(int(hp.get("eval_seed0", 10_000)),
                     int(hp.get("eval_seed0", 10_000)) + int(hp.get("select_episodes", 2)))  # fmt: skip
    cfg: dict[str, Any] = {
        "command": command,
        "distribution": distribution,
        "scenarios": None if distribution else [sc.name for sc in scs],
        "algo": "ppo",
        "mode": "residual",
        "alpha": alpha,
        "seed": seed,
        "agent": gate_cfg.to_dict(),
        "training_env": venv.describe(),
        "seed_ranges": {k: list(v) for k, v in seed_ranges.items()} if seed_ranges else None,
        "n_vehicles": "mixed: " + ",".join(map(str, slot_vehicles)),
        "sub_envs": venv.num_envs,
        "timesteps": 0,
        "wall_time_s": None,
        "hyperparams_file": hp_path,
        "hyperparams": _jsonable(hp_used),
        "versions": _versions(),
        "eval": {
            "selection_scenarios": [
                {"name": sc.name, "select_seed": s, "n_vehicles": sc.n_vehicles} for sc, s in sel
            ],
            "episode_seeds": list(ep_seeds),
            "score": "mean over selection scenarios of cost / base-law cost - 1",
            "best_cost_vs_base": None,
            "best_timesteps": None,
            "history": [],
        },
        "base_gains": AF.BASE_GAINS if gains_data is not None else None,
        "base_gains_file": base_gains,
        "base_gains_values": gains_data.get("gains") if gains_data else None,
        "shared_policy": "one policy shared by all vehicles (sum of N_k sub-environments)",
        "status": "running",
    }
    _write_json(os.path.join(out, AF.CONFIG), cfg)

    Select, WallClockStop = _callbacks()
    EpisodeTerms, _ = _base_callbacks()
    ev = Select(sel, ep_seeds, int(hp.get("eval_freq", 1_000_000)), out, gate_cfg, gains_data,
                alpha, cfg)  # fmt: skip
    n_sub = venv.num_envs
    cbs = [
        EpisodeTerms(),
        CheckpointCallback(
            save_freq=max(int(hp.get("checkpoint_freq", 2_000_000)) // n_sub, 1),
            save_path=os.path.join(out, "checkpoints"),
            name_prefix="rl_model",
            save_vecnormalize=True,
        ),
        ev,
    ]
    stop = WallClockStop(float(hp.get("max_wall_s", 0.0)))
    cbs.append(stop)
    t0 = time.time()
    model.learn(
        total_timesteps=n_timesteps,
        callback=CallbackList(cbs),
        progress_bar=progress,
        tb_log_name=f"ppo_{name}",
    )
    wall = time.time() - t0
    model.save(os.path.join(out, "model.zip"))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(os.path.join(out, AF.VECNORMALIZE))
    cfg.update(
        timesteps=int(model.num_timesteps),
        wall_time_s=wall,
        timesteps_per_s=model.num_timesteps / wall if wall > 0 else None,
        scenario_draws=venv.n_draws,
        stopped_by_wall_clock=stop.stopped,
        status="done",
    )
    if hasattr(source, "stats"):
        cfg["prioritized_stats"] = source.stats()
    cfg["versions"] = _versions()
    _write_json(os.path.join(out, AF.CONFIG), cfg)
    env.close()
    return cfg
