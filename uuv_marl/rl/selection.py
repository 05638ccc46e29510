"""Model selection on a distribution's ``select`` draws: the score training keeps its best
model by, and ``uuv-marl evaluate --selection D``, which scores any agent the same way.

The selection set is the first ``n`` draws of the distribution's ``select`` seed range
(``uuv_marl.distribution.SEED_RANGES``), each run for the same episode seeds.  Per draw the
residual's mean cost is compared with its own base law (the analytic law with the agent's
base gains, i.e. ``analytic_tuned``); the score is the mean over draws of cost / base cost
− 1 (lower is better), reported with the worst draw, the largest failure-rate excess over
the base law and the largest steady-state excess (|y1|, |z1| over t ≥ 60 s).  These draws
never overlap the training, tuning or held-out ranges, so an agent chosen by this score was
not chosen on a suite.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["selection_set", "selection_baselines", "selection_score", "score_agent", "format_score"]

#: the defaults of ``train --distribution`` (hyperparameters select_scenarios,
#: select_episodes and eval_seed0 of the mixed blocks)
DEFAULT_DRAWS = 40
DEFAULT_EPISODE_SEEDS = (10_000, 10_001)


def selection_set(distribution, scenarios, n_select: int, seed_ranges) -> list[tuple[Any, Any]]:
    """[(scenario, select seed or None)]: the first ``n_select`` draws of ``distribution``'s
    ``select`` range, or (without a distribution) the given ``scenarios``."""
    if distribution is not None:
        lo, hi = seed_ranges["select"]
        n = min(int(n_select), hi - lo + 1)
        return [(distribution.sample(lo + j), lo + j) for j in range(n)]
    return [(sc, None) for sc in scenarios]


def selection_baselines(
    sel,
    episode_seeds: Sequence[int],
    base_gains: dict | None,
    on_draw: Callable[[], Any] | None = None,
):
    """(gains, base, analytic) per selection draw: the base gains for the draw (None =
    the scenario's own), and the ``run_episodes`` reports of the base law and of the
    paper-gain law.  ``on_draw()`` is called after each draw (a progress bar)."""
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import gains_from_json

    gains, base, analytic = [], [], []
    for sc, _ in sel:
        g = None if base_gains is None else gains_from_json(sc, base_gains)
        gains.append(g)
        base.append(run_episodes(sc, list(episode_seeds), None, gains=g))
        analytic.append(run_episodes(sc, list(episode_seeds), None))
        if on_draw is not None:
            on_draw()
    return gains, base, analytic


def _nan(x) -> float:
    """None (no surviving episode) -> nan."""
    return float("nan") if x is None else float(x)


def selection_score(
    policy_for: Callable[[], Any],
    sel,
    episode_seeds: Sequence[int],
    gains,
    base,
    analytic,
    alpha: float = 1.0,
    on_draw: Callable[[], Any] | None = None,
) -> dict:
    """Score a residual policy on the selection draws (module doc).  ``policy_for()``
    returns the policy for one draw (a fresh or reset stateful policy).  Returns the
    record training logs: ``cost_vs_base`` (the score), ``cost_vs_analytic``,
    ``worst_cost_vs_base``, ``max_failure_rate_excess``, ``max_ss_abs_m``,
    ``max_ss_excess_m``, ``eval_wall_s`` and ``per_scenario``.  ``on_draw()`` is called after
    each draw (a progress bar)."""
    from uuv_marl.rl.episodes import run_episodes

    t0 = time.time()
    per = []
    for (sc, sseed), g, b, a in zip(sel, gains, base, analytic, strict=True):
        m = run_episodes(sc, list(episode_seeds), policy_for(), alpha=alpha, gains=g)
        per.append(
            {
                "scenario": sc.name,
                "select_seed": sseed,
                "mean_cost": m["mean_cost"],
                "base_cost": b["mean_cost"],
                "analytic_cost": a["mean_cost"],
                "failure_rate": m["failure_rate"],
                "base_failure_rate": b["failure_rate"],
                "ss_abs_y1_m": _nan(m["ss_abs_cross_track_m"]),
                "ss_abs_z1_m": _nan(m["ss_abs_vertical_m"]),
                "base_ss_abs_y1_m": _nan(b["ss_abs_cross_track_m"]),
                "base_ss_abs_z1_m": _nan(b["ss_abs_vertical_m"]),
            }
        )
        if on_draw is not None:
            on_draw()
    rel = [p["mean_cost"] / p["base_cost"] - 1.0 for p in per]
    ss = [[p["ss_abs_y1_m"], p["ss_abs_z1_m"]] for p in per]
    ss_exc = [
        [p["ss_abs_y1_m"] - p["base_ss_abs_y1_m"], p["ss_abs_z1_m"] - p["base_ss_abs_z1_m"]]
        for p in per
    ]
    return {
        "cost_vs_base": float(np.mean(rel)),
        "cost_vs_analytic": float(
            np.mean([p["mean_cost"] / p["analytic_cost"] - 1.0 for p in per])
        ),
        "worst_cost_vs_base": float(max(rel)),
        "worst_select_seed": per[int(np.argmax(rel))]["select_seed"],
        "max_failure_rate_excess": float(
            max(p["failure_rate"] - p["base_failure_rate"] for p in per)
        ),
        "max_ss_abs_m": float(np.nanmax(ss)),
        "max_ss_excess_m": float(np.nanmax(ss_exc)),
        "eval_wall_s": time.time() - t0,
        "per_scenario": per,
    }


def score_agent(
    agent: tuple[Any, dict],
    distribution: str,
    n_draws: int = DEFAULT_DRAWS,
    episode_seeds: Sequence[int] = DEFAULT_EPISODE_SEEDS,
    reference: dict | None = None,
    progress: bool = False,
) -> dict:
    """Score ``agent`` = ``uuv_marl.rl.evaluate.load_agent(DIR)`` (a gated residual agent or
    an ensemble, with its own base gains) on the first ``n_draws`` selection draws of
    ``distribution``, as training does; the record of :func:`selection_score` plus what was
    scored.  ``reference``: the gains (a ``tune`` JSON dict) of the law the score compares
    with (``base_cost`` etc.; default: the agent's own base gains), so that agents on
    different base laws can be scored against one law; the agent always runs on its own.
    ``progress``: a progress bar per phase (the base laws, then the agent), one step per
    draw, on stderr."""
    from uuv_marl.distribution import SEED_RANGES, load_distribution
    from uuv_marl.rl.tune import gains_from_json

    pol, info = agent
    if not info.get("base_gains"):
        raise ValueError("the selection score needs an agent with base gains "
                         "(uuv-marl train --distribution / ensemble)")  # fmt: skip
    dist = load_distribution(distribution)
    sel = selection_set(dist, None, n_draws, SEED_RANGES)
    from tqdm.auto import tqdm

    def bar(what: str):
        return tqdm(total=len(sel), desc=f"selection {dist.name}: {what}", unit="draw",
                    disable=not progress)  # fmt: skip

    with bar("base laws") as b:
        gains, base, analytic = selection_baselines(
            sel, episode_seeds, info["base_gains"] if reference is None else reference, b.update
        )
    if reference is not None:
        gains = [gains_from_json(sc, info["base_gains"]) for sc, _ in sel]
    with bar("agent") as b:
        rec = selection_score(
            lambda: pol, sel, episode_seeds, gains, base, analytic, info["alpha"], b.update
        )
    lo = SEED_RANGES["select"][0]
    rec.update(
        distribution=dist.name,
        select_seeds=[lo, lo + len(sel) - 1],
        episode_seeds=list(episode_seeds),
    )
    if reference is not None:
        rec["reference_gains"] = reference.get("gains")
    return rec


def format_score(rec: dict) -> str:
    """One line: the score and its companions."""
    return (
        f"selection score (cost vs base law, mean over {len(rec['per_scenario'])} draws) "
        f"{rec['cost_vs_base']:+.4f}; worst {rec['worst_cost_vs_base']:+.4f}"
        + (f" (select seed {rec['worst_select_seed']})" if rec.get("worst_select_seed") else "")
        + f"; vs paper gains {rec['cost_vs_analytic']:+.4f}; failure excess "
        f"{rec['max_failure_rate_excess']:+.2f}; ss max {rec['max_ss_abs_m']:.4f} m "
        f"(excess {rec['max_ss_excess_m']:+.4f} m)"
    )
