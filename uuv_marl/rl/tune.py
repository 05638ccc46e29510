"""``uuv-marl tune``: search the analytic law's guidance and coordination gains with Optuna.

Searched: ``k1, k2, eps1, eps2`` (LOS guidance, eqs. (4)-(5)), ``k3, k4`` (heading / pitch
kinematic gains) and a common scale of the coordination gains ``K`` (eq. (40)).  The LOS
condition k² ≤ 4ε (docs/controller.md) holds by construction: ε = ε_paper·f with f log-uniform
in [0.2, 25], then k = u·2√ε with u ∈ [0.15, 1]; k3, k4 are scaled by [0.3, 4], K by
[0.2, 3] (log-uniform).

Search: Optuna's TPE sampler with a median pruner.  A trial's cost is evaluated on a fixed
list of *units*, and the running mean is reported after each unit so the pruner can stop a
bad trial early:

- ``--scenario S``: ``--batches`` M batches of ``--episodes`` E episodes on seeds
  ``seed0 … seed0+M·E−1``;
- ``--distribution D``: ``--scenarios`` K draws ``D.sample(s)`` with scenario seeds from the
  ``tune`` range (``uuv_marl.distribution.SEED_RANGES``), E episodes each on seeds
  ``seed0 … seed0+E−1`` (1 episode for deterministic draws).

The objective is the mean over units of (cost with the trial's gains) / (cost with the
paper gains), so that every scenario counts alike; the paper gains are trial 0 (objective
1 by definition).  The study lives in ``--storage`` (an SQLite file next to the output by
default), so running the same command again resumes it and adds ``--budget`` more trials.
A fixed ``--search-seed`` makes a fresh search deterministic (the sampler is seeded with
``search_seed + number of finished trials``, so a resumed search is deterministic too).
Episode seeds must stay disjoint from the ``evaluate`` seeds (1000…1999) and the
EvalCallback seeds (10 000…19 999); the command refuses overlaps.

Output JSON (named variant ``analytic_tuned``, read by :func:`gains_from_json`)::

    {"name": "analytic_tuned", "scenario": ..., "gains": {"k1": ..., ..., "K_scale": ...},
     "cost": ..., "paper_cost": ..., "improvement": ..., "seeds": [...], ...}

``cost`` / ``paper_cost`` are the mean over units of the mean episode cost.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

import numpy as np

from uuv_marl.cli_types import float_range, nonneg_float, nonneg_int, positive_float, positive_int

__all__ = [
    "gains_from_json",
    "apply_gains",
    "sample_gains",
    "gains_from_params",
    "paper_gains",
    "tune",
    "make_units",
    "add_parser",
    "GAIN_NAMES",
]

GAIN_NAMES = ("k1", "k2", "eps1", "eps2", "k3", "k4", "K_scale")
RESERVED = ((1000, 2000), (10_000, 20_000))


class StudyMismatchError(ValueError):
    """The stored study was run on other units (scenarios / seeds)."""


# search space (factors relative to the paper gains)
EPS_RANGE = (0.2, 25.0)
FRAC_RANGE = (0.15, 1.0)
KIN_RANGE = (0.3, 4.0)
KSCALE_RANGE = (0.2, 3.0)
#: integral-LOS gains σ_y, σ_z (``--ilos``; log-uniform)
ILOS_RANGE = (0.02, 4.0)
ILOS_NAMES = ("ilos_y", "ilos_z")


def paper_gains(scenario) -> dict[str, float]:
    c = scenario.controller
    return {
        "k1": c.k1,
        "k2": c.k2,
        "eps1": c.eps1,
        "eps2": c.eps2,
        "k3": c.k3,
        "k4": c.k4,
        "K_scale": 1.0,
    }


#: default ramp width of the pitch-attitude guard (uuv_marl.control.guard), degrees
GUARD_WIDTH_DEG = 15.0
#: default ramp width of the surge guard (uuv_marl.control.guard), m/s
SURGE_GUARD_WIDTH_MPS = 0.5
#: largest accepted integral-LOS gain σ (uuv_marl.control.paper.ilos_rate)
ILOS_MAX = 10.0
#: largest accepted integrator zone b of the integral LOS, m (uuv_marl.control.paper.ilos_zone)
ILOS_BAND_MAX = 100.0
#: largest accepted filter time constant of the integral LOS's deadband input, s
ILOS_FILTER_MAX = 1000.0


#: every key :func:`apply_gains` reads; any other key is refused (a typo would otherwise be
#: ignored and the law run without it)
GAIN_KEYS = GAIN_NAMES + (
    "pitch_guard_deg", "pitch_guard_width_deg", "pitch_guard_moment",
    "surge_guard_mps", "surge_guard_width_mps", "surge_guard_thrust",
    "ilos_y", "ilos_z", "ilos_band_m", "ilos_rate_band_m_s", "ilos_filter_s",
    "ilos_deadband_m", "ilos_leak_s", "ilos_settle_m", "ilos_settle_filter_s",
    "los_speed_ref_mps", "los_speed_power",
    "cycle_filter_s", "cycle_share", "cycle_eps_factor",
    "obs_pos_rad_s", "obs_vel_rad_s", "obs_noise_m", "obs_noise_filter_s", "obs_band_m",
)  # fmt: skip


#: the navigation observer's keys besides its switch obs_pos_rad_s
OBS_KEYS = {"obs_vel_rad_s", "obs_noise_m", "obs_noise_filter_s", "obs_band_m"}


def apply_gains(scenario, g: dict[str, float]) -> np.ndarray:
    """Packed gains G of ``scenario`` with the searched gains ``g`` substituted.

    With ``g["pitch_guard_deg"]`` the pitch guard is switched on at that angle (ramp
    ``pitch_guard_width_deg``, default 15°; moment ``pitch_guard_moment``, default the
    residual scale τ_max of M_y).  With ``g["surge_guard_mps"]`` the surge guard is on
    at that floor (ramp ``surge_guard_width_mps``, default 0.5 m/s; thrust
    ``surge_guard_thrust``, default τ_max of T_x).  ``g["ilos_y"]`` / ``g["ilos_z"]`` switch
    on the integral LOS of the lateral / vertical loop with that integral gain σ, and
    ``g["ilos_band_m"]`` limits its integrators to the zone |error| < 2b
    (:func:`uuv_marl.control.paper.ilos_zone`; default: no zone) and
    ``g["ilos_rate_band_m_s"]`` to |error rate| < 2r (the settle gate; default: none).
    ``g["ilos_deadband_m"]`` (d) stops them where the errors low-pass filtered with
    ``g["ilos_filter_s"]`` (T_f, s; default 0: the raw errors) are below d and lets them
    leak there with time constant ``g["ilos_leak_s"]`` (s; default: no leak)
    (:func:`uuv_marl.control.paper.ilos_deadband`).  ``g["ilos_settle_m"]`` (s) with
    ``g["ilos_settle_filter_s"]`` (T_s) is the settle test: the integrators run only where
    the error filtered with T_s differs from the T_f-filtered one by less than 2s
    (:func:`uuv_marl.control.paper.ilos_zone`; default: no test).  ``g["cycle_filter_s"]``
    (T_s) switches on the cycle-triggered look-ahead: both ε grow by the factor
    ``g["cycle_eps_factor"]`` (f, default 1.5) where the share of the last T_s seconds with
    a rate command at its cap exceeds ``g["cycle_share"]`` (s0, default 0.3; full at 2 s0)
    (:func:`uuv_marl.control.paper.cycle_weight`).  ``g["los_speed_ref_mps"]`` and
    ``g["los_speed_power"]`` scale both ε with the nominal speed (:func:`los_speed_factor`).
    ``g["obs_pos_rad_s"]`` (ω_p) switches on the navigation observer
    (:mod:`uuv_marl.control.observer`): ``obs_vel_rad_s`` (ω_v, default ω_p),
    ``obs_noise_m`` (the noise gate's threshold, default 0: no gate),
    ``obs_noise_filter_s`` (default 5 s) and ``obs_band_m`` (the near-path gate on the
    integral LOS's filtered errors, so it needs ``ilos_filter_s`` > 0; default none); any of these without ``obs_pos_rad_s`` raises ValueError.  Any key not in
    :data:`GAIN_KEYS` raises ValueError naming it."""
    unknown = sorted(set(g) - set(GAIN_KEYS))
    if unknown:
        raise ValueError(f"gains: unknown key {unknown[0]!r} (allowed: {', '.join(GAIN_KEYS)})")
    from uuv_marl.control import layout as L
    from uuv_marl.residual import TAU_MAX
    from uuv_marl.validators import _num

    G = L.pack_gains(scenario).copy()
    if g.get("pitch_guard_deg") is not None:
        th = _num(g["pitch_guard_deg"], "pitch_guard_deg", gt=0.0, lt=90.0)
        w = _num(g.get("pitch_guard_width_deg", GUARD_WIDTH_DEG), "pitch_guard_width_deg", gt=0.0)
        m = _num(g.get("pitch_guard_moment", TAU_MAX[1]), "pitch_guard_moment", ge=0.0)
        G[:, L.PG_TH] = math.radians(th)
        G[:, L.PG_W] = math.radians(w)
        G[:, L.PG_M] = m
    if g.get("surge_guard_mps") is not None:
        u0 = _num(g["surge_guard_mps"], "surge_guard_mps", ge=0.0, le=10.0)
        w = _num(
            g.get("surge_guard_width_mps", SURGE_GUARD_WIDTH_MPS), "surge_guard_width_mps", gt=0.0
        )
        t = _num(g.get("surge_guard_thrust", TAU_MAX[0]), "surge_guard_thrust", ge=0.0)
        G[:, L.SG_U] = u0
        G[:, L.SG_W] = w
        G[:, L.SG_T] = t
    for key, col in (("ilos_y", L.ILOS_Y), ("ilos_z", L.ILOS_Z)):
        if g.get(key) is not None:
            G[:, col] = _num(g[key], key, ge=0.0, le=ILOS_MAX)
    if g.get("ilos_band_m") is not None:
        G[:, L.ILOS_BAND] = _num(g["ilos_band_m"], "ilos_band_m", gt=0.0, le=ILOS_BAND_MAX)
    if g.get("ilos_rate_band_m_s") is not None:
        G[:, L.ILOS_RATE_BAND] = _num(
            g["ilos_rate_band_m_s"], "ilos_rate_band_m_s", gt=0.0, le=ILOS_BAND_MAX
        )
    if g.get("ilos_filter_s") is not None:
        G[:, L.ILOS_TF] = _num(g["ilos_filter_s"], "ilos_filter_s", ge=0.0, le=ILOS_FILTER_MAX)
    if g.get("ilos_deadband_m") is not None:
        G[:, L.ILOS_DEAD] = _num(g["ilos_deadband_m"], "ilos_deadband_m", ge=0.0, le=ILOS_BAND_MAX)
    if g.get("ilos_leak_s") is not None:
        G[:, L.ILOS_LEAK] = _num(g["ilos_leak_s"], "ilos_leak_s", gt=0.0)
    if g.get("ilos_settle_m") is not None:
        G[:, L.ILOS_SETTLE] = _num(g["ilos_settle_m"], "ilos_settle_m", gt=0.0, le=ILOS_BAND_MAX)
        G[:, L.ILOS_TS] = _num(
            g.get("ilos_settle_filter_s"), "ilos_settle_filter_s", gt=0.0, le=ILOS_FILTER_MAX
        )
    elif g.get("ilos_settle_filter_s") is not None:
        raise ValueError("ilos_settle_filter_s: needs ilos_settle_m (the settle test's band)")
    G[:, L.K1] = g["k1"]
    G[:, L.K2] = g["k2"]
    G[:, L.EPS1] = g["eps1"]
    G[:, L.EPS2] = g["eps2"]
    if g.get("cycle_filter_s") is not None:
        G[:, L.CYC_TS] = _num(g["cycle_filter_s"], "cycle_filter_s", gt=0.0, le=ILOS_FILTER_MAX)
        G[:, L.CYC_S0] = _num(g.get("cycle_share", 0.3), "cycle_share", gt=0.0, lt=0.5)
        G[:, L.CYC_F] = _num(g.get("cycle_eps_factor", 1.5), "cycle_eps_factor", ge=1.0, le=10.0)
    if g.get("obs_pos_rad_s") is not None:
        G[:, L.OBS_WP] = _num(g["obs_pos_rad_s"], "obs_pos_rad_s", gt=0.0, le=10.0)
        G[:, L.OBS_WV] = _num(
            g.get("obs_vel_rad_s", g["obs_pos_rad_s"]), "obs_vel_rad_s", gt=0.0, le=10.0
        )
        G[:, L.OBS_SLO] = _num(g.get("obs_noise_m", 0.0), "obs_noise_m", ge=0.0, le=1.0)
        G[:, L.OBS_TN] = _num(
            g.get("obs_noise_filter_s", 5.0), "obs_noise_filter_s", gt=0.0, le=ILOS_FILTER_MAX
        )
        if g.get("obs_band_m") is not None:
            if not G[:, L.ILOS_TF].min() > 0.0:  # the gate reads the filter's states
                raise ValueError(
                    "obs_band_m: needs ilos_filter_s > 0 (the near-path gate reads the "
                    "integral LOS's filtered errors)"
                )
            G[:, L.OBS_BAND] = _num(g["obs_band_m"], "obs_band_m", gt=0.0, le=ILOS_BAND_MAX)
    elif g.keys() & OBS_KEYS:
        key = sorted(g.keys() & OBS_KEYS)[0]
        raise ValueError(f"{key}: needs obs_pos_rad_s (the navigation observer's bandwidth)")
    if g.get("los_speed_ref_mps") is not None:
        G[:, [L.EPS1, L.EPS2]] *= los_speed_factor(
            G[:, L.V_D], g["los_speed_ref_mps"], g.get("los_speed_power", 1.0)
        )[:, None]
    elif g.get("los_speed_power") is not None:
        raise ValueError("los_speed_power: needs los_speed_ref_mps (the reference speed)")
    G[:, L.K3] = g["k3"]
    G[:, L.K4] = g["k4"]
    G[:, L.KC] *= g.get("K_scale", 1.0)
    L.check_los_gains(G)
    return G


def los_speed_factor(v_d, v_ref, power=1.0) -> np.ndarray:
    """Factor max(1, v_D / v_ref)^p on the LOS ε1, ε2 of the speed-scheduled look-ahead
    (docs/controller.md, "Speed-scheduled look-ahead"): above the reference speed the LOS
    slope k/ε falls with the formation's nominal speed v_D, so the look-ahead distance grows
    with it (p = 1: a constant look-ahead time).  ε only grows, so k² ≤ 4ε still holds.
    ``v_ref`` in m/s (> 0), ``power`` p in [0.5, 4]."""
    from uuv_marl.validators import _num

    v_ref = _num(v_ref, "los_speed_ref_mps", gt=0.0, le=100.0)
    power = _num(power, "los_speed_power", ge=0.5, le=4.0)
    return np.maximum(1.0, np.asarray(v_d, dtype=np.float64) / v_ref) ** power


def gains_from_json(scenario, data: dict) -> np.ndarray:
    """Packed gains from a ``tune`` JSON dict (``{"gains": {...}}``)."""
    g = dict(paper_gains(scenario), **data.get("gains", {}))
    return apply_gains(scenario, g)


def sample_gains(rng: np.random.Generator, base: dict[str, float]) -> dict[str, float]:
    """A random candidate around ``base`` satisfying k² ≤ 4ε (same space as the search)."""

    def logu(lo, hi):
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    p: dict[str, float] = {}
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        p[f"{e}_factor"] = logu(*EPS_RANGE)
        p[f"{k}_frac"] = float(rng.uniform(*FRAC_RANGE))
    p["k3_factor"] = logu(*KIN_RANGE)
    p["k4_factor"] = logu(*KIN_RANGE)
    p["K_scale"] = logu(*KSCALE_RANGE)
    return gains_from_params(p, base)


def gains_from_params(p: dict[str, float], base: dict[str, float]) -> dict[str, float]:
    """Search parameters (factors, fractions) → gains: ε = ε₀·f, k = u·2√ε, k3/k4 scaled."""
    g: dict[str, float] = {}
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        eps = base[e] * p[f"{e}_factor"]
        g[e] = float(eps)
        g[k] = float(p[f"{k}_frac"] * 2.0 * math.sqrt(eps))
    g["k3"] = float(base["k3"] * p["k3_factor"])
    g["k4"] = float(base["k4"] * p["k4_factor"])
    g["K_scale"] = float(p["K_scale"])
    for k in ILOS_NAMES:
        if k in p:
            g[k] = float(p[k])
    return g


def _params_of(g: dict[str, float], base: dict[str, float]) -> dict[str, float]:
    """Inverse of :func:`gains_from_params` (used to enqueue the paper gains)."""
    p: dict[str, float] = {}
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        p[f"{e}_factor"] = g[e] / base[e]
        p[f"{k}_frac"] = g[k] / (2.0 * math.sqrt(g[e]))
    p["k3_factor"] = g["k3"] / base["k3"]
    p["k4_factor"] = g["k4"] / base["k4"]
    p["K_scale"] = g["K_scale"]
    for k in ILOS_NAMES:
        if k in g:
            p[k] = min(max(float(g[k]), ILOS_RANGE[0]), ILOS_RANGE[1])
    return p


def _suggest(trial, base: dict[str, float], search_ilos: bool = False) -> dict[str, float]:
    p = {}
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        p[f"{e}_factor"] = trial.suggest_float(f"{e}_factor", *EPS_RANGE, log=True)
        p[f"{k}_frac"] = trial.suggest_float(f"{k}_frac", *FRAC_RANGE)
    p["k3_factor"] = trial.suggest_float("k3_factor", *KIN_RANGE, log=True)
    p["k4_factor"] = trial.suggest_float("k4_factor", *KIN_RANGE, log=True)
    p["K_scale"] = trial.suggest_float("K_scale", *KSCALE_RANGE, log=True)
    if search_ilos:
        for k in ILOS_NAMES:
            p[k] = trial.suggest_float(k, *ILOS_RANGE, log=True)
    return gains_from_params(p, base)


def make_units(
    scenario=None,
    distribution=None,
    *,
    episodes: int = 4,
    batches: int = 4,
    n_scenarios: int = 32,
    seed0: int = 0,
    scenario_seed0: int | None = None,
    duration: float | None = None,
) -> list[tuple[Any, list[int]]]:
    """The (scenario, episode seeds) units of a search (module doc)."""
    from uuv_marl.distribution import check_seeds, is_deterministic, seed_range

    if (scenario is None) == (distribution is None):
        raise ValueError("give exactly one of scenario or distribution")
    if scenario is not None:
        sc = scenario
        if duration is not None:
            sc = sc.replace(**{"sim.duration": float(duration)})
        return [
            (sc, list(range(seed0 + b * episodes, seed0 + (b + 1) * episodes)))
            for b in range(batches)
        ]
    s0 = seed_range("tune").start if scenario_seed0 is None else int(scenario_seed0)
    sseeds = check_seeds(range(s0, s0 + n_scenarios), "tune")
    units = []
    for s in sseeds:
        sc = distribution.sample(s)
        if duration is not None:
            sc = sc.replace(**{"sim.duration": float(duration)})
        n_ep = 1 if is_deterministic(sc) else episodes
        units.append((sc, list(range(seed0, seed0 + n_ep))))
    return units


def _run_unit(sc, seeds, g: dict[str, float]) -> dict[str, Any]:
    from uuv_marl.rl.episodes import run_episodes

    return run_episodes(sc, seeds, None, gains=apply_gains(sc, g))


def tune(
    units: list[tuple[Any, list[int]]],
    budget: int = 32,
    *,
    storage: str | None = None,
    study_name: str = "tune",
    search_seed: int = 0,
    timeout: float | None = None,
    progress: bool = True,
    label: str | None = None,
    failure_weight: float = 0.0,
    fixed: dict[str, float] | None = None,
    search_ilos: bool = False,
    enqueue: list[dict[str, float]] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the Optuna search over ``units``; return the output dict (module doc).

    ``budget`` trials are added to the study (the paper gains are enqueued as the first
    trial of a new study).  ``storage`` is an Optuna storage URL (``sqlite:///file.db``) or
    None for an in-memory study.  ``failure_weight`` w adds w·max(0, f − f_paper) to a
    unit's cost ratio, with f the trial's and f_paper the paper gains' failure rate on that
    unit (0 = the plain mean cost ratio), so that gains which fail where the paper gains do
    not are refused even when their survivors are cheap.  ``fixed`` (e.g.
    ``{"pitch_guard_deg": 45}``) is added to every trial's gains, not searched; the paper-gain
    reference costs are computed without it.  ``search_ilos`` adds the integral-LOS gains
    ``ilos_y``, ``ilos_z`` (log-uniform in ``ILOS_RANGE``) to the search.  ``enqueue``: gains
    dicts (e.g. an earlier tune's result) run as the first trials after the paper gains of a
    new study, so a search can start from a known good point."""
    if not (np.isfinite(failure_weight) and failure_weight >= 0.0):
        raise ValueError(f"failure_weight must be a finite number >= 0, got {failure_weight!r}")
    import optuna
    from tqdm.auto import tqdm

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if not units:
        raise ValueError("tune: no units")
    base = paper_gains(units[0][0])
    t0 = time.time()
    paper = [_run_unit(sc, seeds, base) for sc, seeds in units]
    paper_costs = np.array([m["mean_cost"] for m in paper])

    existing = None
    if storage is not None:
        try:
            existing = optuna.load_study(study_name=study_name, storage=storage)
        except KeyError:
            existing = None
    n_done = 0 if existing is None else len(existing.trials)
    sampler = optuna.samplers.TPESampler(seed=int(search_seed) + n_done, n_startup_trials=8)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=max(1, len(units) // 4))
    study = optuna.create_study(
        study_name=study_name,
        storage=storage,
        sampler=sampler,
        pruner=pruner,
        direction="minimize",
        load_if_exists=True,
    )
    if n_done == 0:
        study.set_user_attr("units", [[sc.name, seeds] for sc, seeds in units])
        study.set_user_attr("failure_weight", float(failure_weight))
        study.set_user_attr("fixed", fixed)
        study.set_user_attr("search_ilos", bool(search_ilos))
        start = dict(base, **({k: ILOS_RANGE[0] for k in ILOS_NAMES} if search_ilos else {}))
        study.enqueue_trial(_params_of(start, base))
        for g0 in enqueue or []:
            g0 = dict(g0)
            if search_ilos:
                for k in ILOS_NAMES:
                    g0.setdefault(k, ILOS_RANGE[0])
            else:
                for k in ILOS_NAMES:
                    g0.pop(k, None)
            study.enqueue_trial(_params_of(g0, base))
    elif study.user_attrs.get("units") != [[sc.name, seeds] for sc, seeds in units]:
        raise StudyMismatchError(
            f"storage {storage}: study {study_name!r} was run on other scenarios/seeds; "
            "use another --storage or --study-name"
        )
    elif study.user_attrs.get("fixed", {}) != fixed:
        raise StudyMismatchError(
            f"storage {storage}: study {study_name!r} was run with fixed gains "
            f"{study.user_attrs.get('fixed', {})}, not {fixed}; use another --storage or --study-name"
        )
    elif bool(study.user_attrs.get("search_ilos", False)) != bool(search_ilos):
        raise StudyMismatchError(
            f"storage {storage}: study {study_name!r} was run "
            f"{'with' if study.user_attrs.get('search_ilos') else 'without'} --ilos; "
            "use another --storage or --study-name"
        )
    elif float(study.user_attrs.get("failure_weight", 0.0)) != float(failure_weight):
        raise StudyMismatchError(
            f"storage {storage}: study {study_name!r} was run with failure weight "
            f"{study.user_attrs.get('failure_weight', 0.0):g}, not {failure_weight:g}; "
            "use another --storage or --study-name"
        )

    bar = tqdm(total=budget, desc="tune", disable=not progress)

    fixed = dict(fixed or {})

    def objective(trial) -> float:
        g = dict(_suggest(trial, base, search_ilos), **fixed)
        ratios, costs, fails = [], [], []
        for j, (sc, seeds) in enumerate(units):
            m = _run_unit(sc, seeds, g)
            costs.append(m["mean_cost"])
            fails.append(m["failure_rate"])
            r = m["mean_cost"] / paper_costs[j] if paper_costs[j] > 0 else 1.0
            excess = max(0.0, m["failure_rate"] - paper[j]["failure_rate"])
            ratios.append(r + failure_weight * excess)
            trial.report(float(np.mean(ratios)), j)
            if trial.should_prune():
                raise optuna.TrialPruned()
        trial.set_user_attr("costs", costs)
        trial.set_user_attr("failure_rates", fails)
        return float(np.mean(ratios))

    def cb(study, trial) -> None:
        bar.update(1)
        try:
            bar.set_postfix(best=f"{study.best_value:.4g}", state=trial.state.name.lower())
        except ValueError:
            pass

    study.optimize(objective, n_trials=budget, timeout=timeout, callbacks=[cb])
    bar.close()

    best = study.best_trial
    g = gains_from_params(best.params, base)
    costs = np.array(best.user_attrs["costs"])
    states = [t.state.name for t in study.trials]
    return {
        "name": "analytic_tuned",
        "scenario": label or units[0][0].name,
        "gains": {
            **{k: float(g[k]) for k in GAIN_NAMES + ILOS_NAMES if k in g},
            **{k: float(v) for k, v in fixed.items()},
        },
        "paper_gains": {k: float(base[k]) for k in GAIN_NAMES},
        "cost": float(costs.mean()),
        "paper_cost": float(paper_costs.mean()),
        "improvement": float(1.0 - costs.mean() / paper_costs.mean())
        if paper_costs.mean()
        else None,
        "cost_ratio": float(best.value),
        "objective": "mean over units of cost(gains) / cost(paper gains)"
        + (
            f" + {failure_weight:g} * max(0, failure rate - paper failure rate)"
            if failure_weight
            else ""
        ),
        "failure_weight": float(failure_weight),
        "failure_rate": float(np.mean(best.user_attrs["failure_rates"])),
        "paper_failure_rate": float(np.mean([m["failure_rate"] for m in paper])),
        "seeds": sorted({s for _, seeds in units for s in seeds}),
        "units": [{"scenario": sc.name, "seeds": seeds} for sc, seeds in units],
        "unit_costs": costs.tolist(),
        "unit_paper_costs": paper_costs.tolist(),
        "budget": len(study.trials),
        "trials_this_run": budget,
        "n_pruned": states.count("PRUNED"),
        "n_complete": states.count("COMPLETE"),
        "search": "optuna TPESampler(n_startup_trials=8) + MedianPruner(n_startup_trials=5, "
        "n_warmup_steps=units//4), running mean cost ratio reported after each unit; "
        "paper gains enqueued as trial 0"
        + (f", then {len(enqueue)} given start point(s)" if enqueue else "")
        + (f"; integral-LOS gains searched in {ILOS_RANGE}" if search_ilos else ""),
        "search_seed": search_seed,
        "study_name": study_name,
        "storage": storage,
        "optuna_version": optuna.__version__,
        "wall_time_s": time.time() - t0,
        "candidates": [
            {
                "number": t.number,
                "state": t.state.name.lower(),
                "value": t.value,
                "units_run": len(t.intermediate_values),
                "gains": {
                    **{k: float(v) for k, v in gains_from_params(t.params, base).items()},
                    **fixed,
                },
            }
            for t in study.trials
            if t.params
        ],
    }


#: defaults of the mode-specific options (None in the parser, so that a flag given in the
#: other mode is refused rather than ignored)
DEFAULT_BATCHES = 4
DEFAULT_SCENARIOS = 32
#: where ``tune`` writes by default: relative to the working directory, never the bundled
#: agents/tuned/ files (``evaluate`` compares with those)
DEFAULT_OUT_DIR = "tuned"

_DESCRIPTION = """\
Search the analytic law's guidance and coordination gains (k1, k2, eps1, eps2, k3, k4 and a
scale of the coordination gains K) with Optuna on training seeds: TPE sampler + median
pruner, objective the mean over units of cost(gains) / cost(paper gains).  Units: with
--scenario, --batches batches of --episodes episodes; with --distribution, --scenarios draws
from the tune seed range, --episodes episodes each.  The study is stored (SQLite, --storage)
and the same command resumes it with --budget more trials.

The result is a tune JSON, written to --out (default tuned/<name>.json in the working
directory); compare with it by passing it to evaluate: uuv-marl evaluate --tuned FILE ...
(evaluate's default analytic_tuned stays the bundled agents/tuned/<scenario>.json)."""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "tune",
        help="search the analytic law's guidance/coordination gains on training seeds (Optuna)",
        description=_DESCRIPTION,
        epilog=(
            "examples:\n"
            "  uuv-marl tune --scenario paper_disturbed_v0 --budget 40 --episodes 4\n"
            "      # writes tuned/paper_disturbed_v0.json (+ tuned/paper_disturbed_v0.optuna.db)\n"
            "  uuv-marl evaluate --agent agents/my_ppo --scenario paper_disturbed_v0 \\\n"
            "      --tuned tuned/paper_disturbed_v0.json     # compare with the result\n"
            "  uuv-marl tune --distribution mixed_v0 --budget 60 --scenarios 32 --episodes 4 "
            "--out my_mixed_v0.json\n"
            "  (run the same command again to resume the study and add --budget trials)\n"
            "  uuv-marl tune --distribution mixed_v1 --budget 80 --scenarios 48 --episodes 3 "
            "--failure-weight 2 \\\n"
            "      --out agents/tuned/mixed_v1.json --overwrite-bundled   # maintainers: "
            "regenerate a shipped file\n"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--scenario", default=None, metavar="NAME",
                     help="tune on one scenario (default: paper_disturbed_v0)")  # fmt: skip
    src.add_argument("--distribution", default=None, metavar="NAME",
                     help="tune on draws of a scenario distribution (tune seed range)")  # fmt: skip
    p.add_argument("--budget", type=positive_int, default=32, metavar="N",
                   help="trials to add to the study (default: %(default)s)")  # fmt: skip
    p.add_argument("--episodes", type=positive_int, default=4, metavar="E",
                   help="episodes per batch / per draw (default: %(default)s)")  # fmt: skip
    p.add_argument("--batches", type=positive_int, default=None, metavar="M",
                   help=f"--scenario only: batches of --episodes (pruning points) (default: "
                   f"{DEFAULT_BATCHES})")  # fmt: skip
    p.add_argument("--scenarios", type=positive_int, default=None, metavar="K",
                   help=f"--distribution only: number of draws (default: {DEFAULT_SCENARIOS})")  # fmt: skip
    p.add_argument("--scenario-seed0", type=nonneg_int, default=None, metavar="S",
                   help="--distribution only: first draw seed (default: the start of the tune "
                   "range)")  # fmt: skip
    p.add_argument("--seed0", type=nonneg_int, default=0, metavar="S",
                   help="first episode seed, an integer >= 0 outside the held-out 1000-1999 and "
                   "10000-19999 (default: %(default)s)")  # fmt: skip
    p.add_argument("--search-seed", type=nonneg_int, default=0, metavar="S",
                   help="sampler seed, an integer >= 0 (default: %(default)s)")  # fmt: skip
    p.add_argument("--storage", default=None, metavar="URL|FILE",
                   help="Optuna storage: sqlite:///f.db (or another SQLAlchemy database URL), "
                   "a path to a .db file, or 'none' for in-memory (default: <out without "
                   ".json>.optuna.db)")  # fmt: skip
    p.add_argument("--study-name", default=None,
                   help="default: the scenario/distribution name")  # fmt: skip
    p.add_argument("--failure-weight", type=nonneg_float, default=0.0, metavar="W",
                   help="add W x (failure rate - paper gains' failure rate, if > 0) to each "
                   "unit's cost ratio (default 0: the plain mean cost ratio)")  # fmt: skip
    p.add_argument("--pitch-guard", type=float_range(gt=0.0, lt=90.0), default=None, metavar="DEG",
                   help="switch the pitch-attitude guard on at DEG degrees of pitch in every "
                   "trial (uuv_marl.control.guard; not searched; default off)")  # fmt: skip
    p.add_argument("--surge-guard", type=float_range(ge=0.0, le=10.0), default=None,
                   metavar="MPS", help="switch the surge guard on at MPS m/s of surge in every "
                   "trial (uuv_marl.control.guard; not searched; default off)")  # fmt: skip
    p.add_argument("--ilos", action="store_true",
                   help="also search the integral-LOS gains ilos_y, ilos_z "
                   f"(log-uniform in {ILOS_RANGE}; docs/controller.md, Integral LOS)")  # fmt: skip
    p.add_argument("--enqueue", default=None, metavar="FILE",
                   help="a tune JSON whose gains are tried first (after the paper gains) in a "
                   "new study")  # fmt: skip
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S",
                   help="stop adding trials after S s (default: none)")  # fmt: skip
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="override the scenario duration, s (default: the scenario's)")  # fmt: skip
    p.add_argument("--out", default=None, metavar="FILE",
                   help=f"output JSON (default: {DEFAULT_OUT_DIR}/<name>.json in the working "
                   "directory); pass it to evaluate with --tuned FILE. A file in the bundled "
                   "agents/tuned/ directory is refused without --overwrite-bundled")  # fmt: skip
    p.add_argument("--overwrite-bundled", action="store_true",
                   help="allow --out in the bundled agents/tuned/ directory, whose files "
                   "evaluate, train and the suites compare with (maintainers regenerating a "
                   "shipped file)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run)
    return p


#: how --storage may be given (for the error message)
_STORAGE_FORMS = (
    "sqlite:///FILE.db (or another SQLAlchemy database URL, e.g. "
    "postgresql://user@host/db), a path to a .db file, or 'none' (in memory)"
)


def _storage_url(arg: str | None, out: str) -> str | None:
    """The Optuna storage URL of ``--storage`` (module doc); CLIError naming --storage and
    the accepted forms for a URL SQLAlchemy cannot open or an SQLite file in a missing
    directory (the default, next to ``out``, is created with it)."""
    from uuv_marl.errors import CLIError

    if arg is not None and arg.lower() == "none":
        return None
    default = arg is None
    if arg is None:
        arg = os.path.splitext(out)[0] + ".optuna.db"
    url = arg if "://" in arg else "sqlite:///" + arg  # a relative path stays relative to cwd
    if default:
        return url
    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
        parsed.get_dialect()
    except ImportError:  # pragma: no cover - optuna brings SQLAlchemy
        return url
    except Exception as exc:  # ArgumentError (not a URL), NoSuchModuleError (no such dialect)
        raise CLIError(
            f"--storage {arg!r}: not a database URL ({type(exc).__name__}: "
            f"{str(exc).strip().splitlines()[0]}); accepted: {_STORAGE_FORMS}"
        ) from None
    if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
        d = os.path.dirname(os.path.abspath(parsed.database))
        if not os.path.isdir(d):
            raise CLIError(
                f"--storage {arg!r}: directory {d} does not exist; accepted: {_STORAGE_FORMS}"
            )
    return url


def _bundled_tuned_dir() -> str:
    from uuv_marl.rl.agent_files import bundled_tuned_file

    return os.path.realpath(bundled_tuned_file("x").parent)


def _is_bundled(path: str) -> bool:
    """True if ``path`` lies in the bundled agents/tuned/ directory (symlinks resolved)."""
    d, p = _bundled_tuned_dir(), os.path.realpath(path)
    return os.path.commonpath([d, p]) == d


def _out_path(args: argparse.Namespace, label: str) -> str:
    """``--out``, else tuned/<label>.json in the working directory; a file in the bundled
    agents/tuned/ directory only with --overwrite-bundled."""
    from uuv_marl.errors import CLIError

    out = args.out or os.path.join(DEFAULT_OUT_DIR, f"{label}.json")
    if _is_bundled(out) and not args.overwrite_bundled:
        raise CLIError(
            f"--out {out}: lies in the bundled tuned-gains directory {_bundled_tuned_dir()}, "
            "whose files evaluate, train and the suites compare with; write elsewhere (default "
            f"{DEFAULT_OUT_DIR}/<name>.json) or add --overwrite-bundled to replace it"
        )
    return out


def _check_mode(args: argparse.Namespace) -> None:
    """Refuse the options of the other mode (they would be ignored)."""
    from uuv_marl.errors import CLIError

    if args.distribution is None:
        given = [f for f, v in (("--scenarios", args.scenarios),
                                ("--scenario-seed0", args.scenario_seed0)) if v is not None]  # fmt: skip
        if given:
            raise CLIError(
                f"{', '.join(given)}: only with --distribution (with --scenario, give "
                "--batches and --episodes)"
            )
    elif args.batches is not None:
        raise CLIError(
            "--batches: only with --scenario (with --distribution, give --scenarios and --episodes)"
        )


def _fixed(args: argparse.Namespace) -> dict[str, float] | None:
    """The not-searched guard settings of ``--pitch-guard`` / ``--surge-guard``."""
    fixed = {}
    if args.pitch_guard is not None:
        fixed["pitch_guard_deg"] = args.pitch_guard
    if getattr(args, "surge_guard", None) is not None:
        fixed["surge_guard_mps"] = args.surge_guard
    return fixed or None


def _enqueue(path: str | None) -> list[dict[str, float]] | None:
    """``--enqueue FILE``: the searched gains of a tune JSON (guards are ``fixed``)."""
    if path is None:
        return None
    from uuv_marl.errors import CLIError

    try:
        with open(path) as f:
            g = json.load(f)["gains"]
    except (OSError, ValueError, KeyError) as exc:
        raise CLIError(f"--enqueue {path}: not a readable tune JSON with 'gains' ({exc})") from exc
    missing = [k for k in GAIN_NAMES if k not in g]
    if missing:
        raise CLIError(f"--enqueue {path}: gains lack {', '.join(missing)}")
    return [{k: float(g[k]) for k in GAIN_NAMES + ILOS_NAMES if k in g}]


def _run(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError
    from uuv_marl.scenario import load_scenario

    _check_mode(args)
    batches = DEFAULT_BATCHES if args.batches is None else args.batches
    n_scenarios = DEFAULT_SCENARIOS if args.scenarios is None else args.scenarios
    n_ep = args.episodes * (batches if args.distribution is None else 1)
    lo, hi = args.seed0, args.seed0 + n_ep
    for a, b in RESERVED:
        if lo < b and hi > a:
            raise CLIError(f"training seeds {lo}…{hi - 1} overlap the held-out seeds {a}…{b - 1}")
    if args.distribution is not None:
        from uuv_marl.distribution import load_distribution

        dist = load_distribution(args.distribution)
        label = dist.name
        try:
            units = make_units(
                distribution=dist,
                episodes=args.episodes,
                n_scenarios=n_scenarios,
                seed0=args.seed0,
                scenario_seed0=args.scenario_seed0,
                duration=args.duration,
            )
        except ValueError as exc:
            raise CLIError(f"--scenario-seed0: {exc}") from exc
    else:
        sc = load_scenario(args.scenario or "paper_disturbed_v0")
        label = sc.name
        units = make_units(
            scenario=sc,
            episodes=args.episodes,
            batches=batches,
            seed0=args.seed0,
            duration=args.duration,
        )
    out = _out_path(args, label)
    storage = _storage_url(args.storage, out)
    enqueue = _enqueue(args.enqueue)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    try:
        res = tune(
            units,
            args.budget,
            storage=storage,
            study_name=args.study_name or label,
            search_seed=args.search_seed,
            timeout=args.timeout,
            progress=not args.no_progress,
            label=label,
            failure_weight=args.failure_weight,
            fixed=_fixed(args),
            search_ilos=args.ilos,
            enqueue=enqueue,
        )
    except StudyMismatchError as exc:
        raise CLIError(str(exc)) from exc
    if args.distribution is not None:
        res["distribution"] = label
    with open(out, "w") as f:
        json.dump(res, f, indent=1)
    g = ", ".join(f"{k}={v:.3g}" for k, v in res["gains"].items())
    print(
        f"analytic_tuned: cost {res['cost']:.4g} vs paper gains {res['paper_cost']:.4g} "
        f"({100 * (res['improvement'] or 0):.1f}% lower; mean ratio {res['cost_ratio']:.3f}), "
        f"failures {res['failure_rate']:.2f} vs {res['paper_failure_rate']:.2f}; "
        f"{res['budget']} trials ({res['n_pruned']} pruned); {g}",
        file=sys.stderr,
    )
    print(f"wrote {out}")
    if not _is_bundled(out):
        print(f"(compare with it: uuv-marl evaluate ... --tuned {out})", file=sys.stderr)
    return 0
