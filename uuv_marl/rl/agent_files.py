"""Where the agent-related files are: bundled package data and agent directories.

Nothing here looks in the current working directory, so ``train``, ``evaluate``, ``tune``
and ``bench`` give the same results from any directory.

* **Bundled data** (:func:`bundled_dir`): ``agents/hyperparams/<algo>.yml`` and
  ``agents/tuned/<scenario>.json`` of the source tree, shipped in the wheel as
  ``uuv_marl/_agents/{hyperparams,tuned}`` (hatch ``force-include``), found relative to
  the package, like the bundled scenarios.
* **An agent directory** (written by ``uuv-marl train``) holds the file names below.  Its
  ``config.json`` records in ``tuned_gains`` (scenario → file name inside the directory,
  under ``tuned_gains/``) the tuned analytic gains it is compared with; ``train`` copies
  the bundled file of its scenario there.

Where an expected file is missing, :func:`tuned_gains_file` warns naming it.
"""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

__all__ = [
    "MODEL",
    "BEST_MODEL",
    "VECNORMALIZE",
    "BEST_VECNORMALIZE",
    "CONFIG",
    "EVALUATIONS",
    "BASE_GAINS",
    "TUNED_DIR",
    "bundled_dir",
    "hyperparams_file",
    "bundled_tuned_file",
    "tuned_gains_file",
    "record_tuned_gains",
    "model_zip",
]

# file names inside an agent directory
MODEL = "model.zip"  # final model
BEST_MODEL = "best_model.zip"  # best by held-out eval cost
VECNORMALIZE = "vecnormalize.pkl"
BEST_VECNORMALIZE = "best_model_vecnormalize.pkl"
CONFIG = "config.json"
EVALUATIONS = "evaluations.json"
BASE_GAINS = "base_gains.json"
TUNED_DIR = "tuned_gains"  # copies of the tuned gains the agent is compared with

_PKG = Path(__file__).resolve().parents[1]  # .../uuv_marl


def model_zip(d: str | os.PathLike) -> str:
    """The model an agent directory is loaded with: ``best_model.zip`` (the best by held-out
    eval cost) if present, else the final ``model.zip``; FileNotFoundError naming ``d``."""
    for name in (BEST_MODEL, MODEL):
        z = os.path.join(d, name)
        if os.path.exists(z):
            return z
    raise FileNotFoundError(f"no {BEST_MODEL} or {MODEL} in {d}")


def bundled_dir() -> Path:
    """The bundled agent data: ``uuv_marl/_agents`` in a wheel, ``agents/`` of a checkout."""
    for d in (_PKG / "_agents", _PKG.parent / "agents"):
        if (d / "hyperparams").is_dir():
            return d
    return _PKG / "_agents"


def hyperparams_file(algo: str) -> Path:
    """The bundled rl-zoo style hyperparameter file of ``algo`` (``ppo`` / ``sac``)."""
    p = bundled_dir() / "hyperparams" / f"{algo}.yml"
    if not p.is_file():
        raise FileNotFoundError(f"bundled hyperparameter file not found: {p}")
    return p


def bundled_tuned_file(scenario: str) -> Path:
    """Path of the bundled ``uuv-marl tune`` result for ``scenario`` (may not exist)."""
    return bundled_dir() / "tuned" / f"{scenario}.json"


def _agent_dir(agent: str | os.PathLike | None) -> Path | None:
    if agent is None:
        return None
    p = Path(agent)
    return p if p.is_dir() else p.parent


def tuned_gains_file(
    scenario: str, explicit: str | os.PathLike | None = None, agent=None
) -> Path | None:
    """The tuned-gains file to compare with on ``scenario``, or None (with a warning).

    Order: ``explicit`` (must exist); the one recorded in the agent directory's
    ``config.json`` (``tuned_gains[scenario]``); the bundled one.  A recorded or bundled
    file that is missing is named in a :class:`UserWarning`.
    """
    if explicit is not None:
        p = Path(explicit)
        if not p.is_file():
            raise FileNotFoundError(f"tuned gains file not found: {p}")
        return p
    d = _agent_dir(agent)
    if d is not None and (d / CONFIG).is_file():
        with open(d / CONFIG) as f:
            recorded = (json.load(f).get("tuned_gains") or {}).get(scenario)
        if recorded:
            p = d / recorded
            if p.is_file():
                return p
            warnings.warn(
                f"tuned gains file {p} recorded in {d / CONFIG} is missing; "
                "falling back to the bundled one",
                stacklevel=2,
            )
    p = bundled_tuned_file(scenario)
    if p.is_file():
        return p
    warnings.warn(
        f"no tuned gains for scenario {scenario!r}: {p} not found; analytic_tuned is skipped "
        "(create it with `uuv-marl tune`, or pass --tuned FILE)",
        stacklevel=2,
    )
    return None


def record_tuned_gains(out: str | os.PathLike, scenario: str) -> str | None:
    """Copy the bundled tuned gains of ``scenario`` into agent directory ``out``; returns
    the name to record in ``config.json`` (None, with a warning, if there is none)."""
    src = bundled_tuned_file(scenario)
    if not src.is_file():
        warnings.warn(f"no bundled tuned gains for {scenario!r} ({src} not found)", stacklevel=2)
        return None
    rel = f"{TUNED_DIR}/{scenario}.json"
    os.makedirs(Path(out) / TUNED_DIR, exist_ok=True)
    shutil.copyfile(src, Path(out) / rel)
    return rel


def load_vecnormalize(zpath: str | os.PathLike, d: str | os.PathLike):
    """The VecNormalize statistics saved with model ``zpath`` (``<model>_vecnormalize.pkl``,
    else ``vecnormalize.pkl`` in agent directory ``d``), in eval mode; None if there are none."""
    import pickle

    base = os.path.splitext(os.fspath(zpath))[0]
    for cand in (base + "_" + VECNORMALIZE, os.path.join(d, VECNORMALIZE)):
        if os.path.exists(cand):
            with open(cand, "rb") as f:
                vn = pickle.load(f)
            vn.training = False
            vn.norm_reward = False
            return vn
    return None
