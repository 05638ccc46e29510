"""``uuv-marl train --distribution D --optimize``: Optuna search over the generalist's PPO
hyperparameters.

Each trial trains a gated residual agent with :func:`uuv_marl.rl.train_mixed.train_mixed`
for ``trial_timesteps`` steps (into ``OUT/trial_<k>``) with the distribution's hyperparameter
block updated by the trial's values, and scores it by its **best model-selection score**
(mean over the selection draws of cost / base-law cost − 1, the same score that picks the
shipped checkpoint; selection runs twice per trial, at half and at the end).  The selection
draws come from the distribution's ``select`` seed range, so the search never sees the
held-out suite.  Lower is better.

The first trial of a new study is the distribution's own hyperparameters
(:func:`default_params`, enqueued), so every study reports how far its best trial is from
the configuration it would replace (``default`` and ``best_vs_default`` in the output; if
the defaults lie outside the space, a warning says so and ``default_skipped`` holds why).

Search space (:data:`SPACE`): learning rate (linear decay from the drawn value, rl-zoo's
``lin_<x>``), epochs, γ, GAE λ, clip range, the initial log-std of the Gaussian head and the
training-only |y1| + |z1| penalty weight.  Sampler: TPE (seeded, ``n_startup_trials`` =
min(4, trials)); no pruner (a trial's score exists only at its selection points).  The study
lives in an SQLite file (``OUT/optimize.optuna.db`` by default), so running the same command
again resumes it and adds ``trials`` more; a stored study made for another distribution or
trial length is refused.

Output: ``OUT/optimize.json`` (every trial's parameters, score and wall time, the best
trial) and ``OUT/best_hyperparams.yml``: a ``default`` block (the searched file's resolved
settings for the distribution) and a block named after the distribution with the best
trial's values, usable as it is with ``--hyperparams``.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from typing import Any

__all__ = ["SPACE", "default_params", "optimize", "trial_overrides"]

#: name → (kind, low, high) or ("categorical", choices)
SPACE: dict[str, tuple] = {
    "learning_rate": ("log", 5e-5, 1e-3),
    "n_epochs": ("int", 3, 10),
    "gamma": ("categorical", (0.98, 0.99, 0.995)),
    "gae_lambda": ("float", 0.9, 0.98),
    "clip_range": ("float", 0.1, 0.3),
    "log_std_init": ("float", -2.0, -0.5),
    "abs_error_weight": ("float", 0.0, 1.0),
}


def _suggest(trial) -> dict[str, Any]:
    p: dict[str, Any] = {}
    for name, spec in SPACE.items():
        kind = spec[0]
        if kind == "log":
            p[name] = trial.suggest_float(name, spec[1], spec[2], log=True)
        elif kind == "float":
            p[name] = trial.suggest_float(name, spec[1], spec[2])
        elif kind == "int":
            p[name] = trial.suggest_int(name, spec[1], spec[2])
        else:
            p[name] = trial.suggest_categorical(name, list(spec[1]))
    return p


def default_params(hp: dict[str, Any]) -> dict[str, Any]:
    """The searched parameters of a resolved hyperparameter block ``hp`` (what
    :func:`trial_overrides` would turn back into ``hp``'s values).  Raises ValueError naming
    the parameter if a value lies outside :data:`SPACE`, which Optuna could not enqueue."""
    import inspect

    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    from uuv_marl.rl.train import _parse_schedule

    sb3 = {k: v.default for k, v in inspect.signature(PPO.__init__).parameters.items()}
    log_std0 = inspect.signature(ActorCriticPolicy.__init__).parameters["log_std_init"].default
    lr = _parse_schedule(hp.get("learning_rate", sb3["learning_rate"]))
    lr = getattr(lr, "initial", lr)  # a lin_<x> schedule starts at x
    p = {
        "learning_rate": float(lr),
        "n_epochs": int(hp.get("n_epochs", sb3["n_epochs"])),
        "gamma": float(hp.get("gamma", sb3["gamma"])),
        "gae_lambda": float(hp.get("gae_lambda", sb3["gae_lambda"])),
        "clip_range": float(hp.get("clip_range", sb3["clip_range"])),
        "log_std_init": float((hp.get("policy_kwargs") or {}).get("log_std_init", log_std0)),
        "abs_error_weight": float(hp.get("abs_error_weight", 0.0)),
    }
    for name, spec in SPACE.items():
        v = p[name]
        ok = v in spec[1] if spec[0] == "categorical" else spec[1] <= v <= spec[2]
        if not ok:
            rng = list(spec[1]) if spec[0] == "categorical" else f"[{spec[1]}, {spec[2]}]"
            raise ValueError(f"default hyperparameters: {name}={v} lies outside the space {rng}")
    return p


def trial_overrides(params: dict[str, Any], trial_timesteps: int) -> dict[str, Any]:
    """Hyperparameter overrides (``train_mixed(hp_overrides=...)``) of one trial."""
    half = max(int(trial_timesteps) // 2, 1)
    return {
        "learning_rate": f"lin_{float(params['learning_rate']):.6g}",
        "n_epochs": int(params["n_epochs"]),
        "gamma": float(params["gamma"]),
        "gae_lambda": float(params["gae_lambda"]),
        "clip_range": float(params["clip_range"]),
        "policy_kwargs": {"log_std_init": float(params["log_std_init"])},
        "abs_error_weight": float(params["abs_error_weight"]),
        "eval_freq": half,
        "checkpoint_freq": 10 * int(trial_timesteps),  # no checkpoints inside a trial
        "max_wall_s": 0,
    }


def optimize(
    distribution: str,
    out: str,
    trials: int = 8,
    trial_timesteps: int = 1_000_000,
    *,
    seed: int = 0,
    search_seed: int = 0,
    storage: str | None = None,
    hyperparams: str | None = None,
    base_gains: str | None = None,
    extra_overrides: dict | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the search; returns the ``optimize.json`` dict (module doc)."""
    import optuna
    import yaml
    from tqdm.auto import tqdm

    from uuv_marl.rl.train_mixed import train_mixed

    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if trial_timesteps < 1:
        raise ValueError(f"trial_timesteps must be >= 1, got {trial_timesteps}")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    os.makedirs(out, exist_ok=True)
    storage = storage or "sqlite:///" + os.path.join(os.path.abspath(out), "optimize.optuna.db")
    name = f"optimize_{distribution}"
    try:
        n_done = len(optuna.load_study(study_name=name, storage=storage).trials)
    except KeyError:
        n_done = 0
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        sampler=optuna.samplers.TPESampler(
            seed=int(search_seed) + n_done, n_startup_trials=min(4, trials)
        ),
        direction="minimize",
        load_if_exists=True,
    )
    from uuv_marl.rl import agent_files as AF
    from uuv_marl.rl.train import load_hyperparams

    resolved = load_hyperparams(str(hyperparams or AF.hyperparams_file("ppo")), distribution)
    key = {"distribution": distribution, "trial_timesteps": int(trial_timesteps), "seed": seed}
    if n_done == 0:
        for k, v in key.items():
            study.set_user_attr(k, v)
        try:
            study.enqueue_trial(default_params(resolved), user_attrs={"default": True})
        except ValueError as e:  # reported, not hidden: the study runs without it
            warnings.warn(f"optimize: the default trial is not enqueued: {e}", stacklevel=2)
            study.set_user_attr("default_skipped", str(e))
    elif {k: study.user_attrs.get(k) for k in key} != key:
        raise ValueError(
            f"storage {storage}: study {name!r} was run with "
            f"{ {k: study.user_attrs.get(k) for k in key} }, not {key}; use another --out"
        )
    bar = tqdm(total=trials, desc="optimize", disable=not progress)

    def objective(trial) -> float:
        params = _suggest(trial)
        ov = dict(trial_overrides(params, trial_timesteps), **(extra_overrides or {}))
        t0 = time.time()
        cfg = train_mixed(
            distribution=distribution,
            out=os.path.join(out, f"trial_{trial.number}"),
            timesteps=int(trial_timesteps),
            seed=seed,
            hyperparams=hyperparams,
            base_gains=base_gains,
            progress=False,
            command=f"optimize trial {trial.number}",
            hp_overrides=ov,
        )
        score = cfg["eval"]["best_cost_vs_base"]
        trial.set_user_attr("wall_s", time.time() - t0)
        trial.set_user_attr("timesteps", int(cfg["timesteps"]))
        if score is None:
            raise optuna.TrialPruned("no selection score")
        return float(score)

    def cb(study, trial) -> None:
        bar.update(1)
        try:
            bar.set_postfix(best=f"{study.best_value:+.3f}")
        except ValueError:
            pass

    t0 = time.time()
    study.optimize(objective, n_trials=trials, callbacks=[cb])
    bar.close()
    done = [t for t in study.trials if t.value is not None]
    if not done:
        raise RuntimeError("optimize: no trial produced a selection score")
    best = study.best_trial
    dflt = next((t for t in study.trials if t.user_attrs.get("default")), None)
    block = dict(trial_overrides(best.params, trial_timesteps))
    for k in ("eval_freq", "checkpoint_freq", "max_wall_s"):
        block.pop(k)
    res = {
        "distribution": distribution,
        "trial_timesteps": int(trial_timesteps),
        "seed": seed,
        "search_seed": search_seed,
        "storage": storage,
        "score": "best model-selection score of the trial: mean over the selection draws "
        "of cost / base-law cost - 1 (lower is better)",
        "space": {
            k: list(v) if not isinstance(v[1], tuple) else [v[0], list(v[1])]
            for k, v in SPACE.items()
        },  # fmt: skip
        "trials": [
            {
                "number": t.number,
                "state": t.state.name.lower(),
                "score": t.value,
                "params": t.params,
                "wall_s": t.user_attrs.get("wall_s"),
                "timesteps": t.user_attrs.get("timesteps"),
            }
            for t in study.trials
        ],
        "best": {"number": best.number, "score": best.value, "params": best.params},
        "default": None
        if dflt is None
        else {"number": dflt.number, "score": dflt.value, "params": dflt.params},
        "best_vs_default": None if dflt is None or dflt.value is None else best.value - dflt.value,
        "default_skipped": study.user_attrs.get("default_skipped"),
        "best_hyperparams": block,
        "wall_time_s_this_run": time.time() - t0,
        "optuna_version": optuna.__version__,
    }
    with open(os.path.join(out, "optimize.json"), "w") as f:
        json.dump(res, f, indent=1)
    with open(os.path.join(out, "best_hyperparams.yml"), "w") as f:
        f.write(
            f"# uuv-marl train --distribution {distribution} --optimize: best of "
            f"{len(study.trials)} trials x {trial_timesteps} steps "
            f"(selection score {best.value:+.4f}).\n# default: the searched file's resolved "
            f"{distribution} settings; {distribution}: the best trial's values.\n"
            f"# Use: uuv-marl train --distribution {distribution} --hyperparams THIS_FILE ...\n"
        )
        yaml.safe_dump({"default": resolved, distribution: block}, f, sort_keys=True)
    return res
