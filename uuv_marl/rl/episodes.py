"""Episode runner shared by ``evaluate`` and ``tune``: one batch of seeded episodes, metrics.

Episodes run as one batch (B = number of seeds).  Episode ``k`` is *seeded* by
``seeds[k]``: its initial state perturbation, model mismatch and current direction are
drawn from ``np.random.default_rng(seeds[k])``; the per-step noise (sensor noise,
Gauss-Markov current, comm dropout) of the whole batch comes from
``np.random.default_rng([*seeds, STEP_SALT])``.  Every policy therefore sees identical
episodes (the draws per step do not depend on the actions).

Metrics per policy (means over episodes; each episode averages over its N vehicles):

- ``mean_cost`` / ``std_cost``: episode cost = negative per-vehicle return, including the
  failure penalty (``episode.failure_penalty`` per remaining step);
- ``rms_cross_track_m`` / ``rms_vertical_m``: RMS of the *true* path-frame errors y1, z1
  (``BatchEnv.extra``) over the steps the episode lasted;
- ``rms_spacing_m``: RMS over time of max_ij |γ_i − γ_j|;
- ``energy_J``: mechanical control work per vehicle and episode;
- ``saturation_frac``: fraction of (vehicle, step) samples with an actuator within 0.1 % of
  its limit;
- ``failure_rate``: fraction of episodes that terminated by a failure;
- ``ss_abs_cross_track_m`` / ``ss_abs_vertical_m``: steady-state error, the mean of the
  *true* |y1|, |z1| over t >= ``SS_T0`` = 60 s (over vehicles and those steps), averaged over
  the episodes that survived to the end (None if none did or the episode is shorter).

Policies: ``policy(obs (B·N, 29) float32) -> actions (B·N, 3)``.  If the policy object has a
``reset`` attribute, ``policy.reset(B·N)`` is called once before the first step, so stateful
policies (integral features) start each batch of episodes fresh.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "run_episodes",
    "seeded_batch",
    "analytic_cost",
    "METRIC_KEYS",
    "SS_KEYS",
    "SS_T0",
    "STEP_SALT",
    "PolicyFn",
]

STEP_SALT = 0x5EED
SAT_TOL = 1e-3
METRIC_KEYS = (
    "mean_cost",
    "std_cost",
    "rms_cross_track_m",
    "rms_vertical_m",
    "rms_spacing_m",
    "energy_J",
    "saturation_frac",
    "failure_rate",
)
#: steady-state keys (None when no episode survives past SS_T0, so not in METRIC_KEYS)
SS_KEYS = ("ss_abs_cross_track_m", "ss_abs_vertical_m")
#: start of the steady-state window, s (the scenarios last >= 90 s)
SS_T0 = 60.0

PolicyFn = Callable[[np.ndarray], np.ndarray]


def seeded_batch(
    scenario,
    seeds: Sequence[int],
    policy: PolicyFn | None = None,
    *,
    mode: str = "residual",
    alpha: float = 1.0,
    gains: np.ndarray | None = None,
    overrides: dict | None = None,
):
    """The seeded batch every episode runner starts from; returns ``(env, step_rng)``.

    A ``BatchEnv`` of B = ``len(seeds)`` episodes (``mode``, or ``"reference"`` when
    ``policy`` is None), episode ``k`` reset from ``np.random.default_rng(seeds[k])``,
    ``policy.reset(B·N)`` called if the policy has it, and the per-step generator
    ``np.random.default_rng([*seeds, STEP_SALT])`` to pass to ``env.step``.  Scripts that
    record other per-step quantities than :func:`run_episodes` build on this, so their
    episodes are the suite's, draw for draw.
    """
    from uuv_marl.envs.batch import BatchEnv

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: need at least one episode seed, got none")
    env = BatchEnv(
        scenario,
        batch_size=len(seeds),
        mode=mode if policy is not None else "reference",
        alpha=alpha,
        gains=gains,
        **(overrides or {}),
    )
    if policy is not None and hasattr(policy, "reset"):
        policy.reset(len(seeds) * env.N)
    for b, s in enumerate(seeds):
        env.reset(np.random.default_rng(s), envs=[b])
    return env, np.random.default_rng([*seeds, STEP_SALT])


def run_episodes(
    scenario,
    seeds: Sequence[int],
    policy: PolicyFn | None = None,
    mode: str = "residual",
    alpha: float = 1.0,
    gains: np.ndarray | None = None,
    overrides: dict | None = None,
    traces: bool = False,
) -> dict[str, Any]:
    """Run one episode per seed, as one batch; return the metrics dict (module doc).

    ``policy(obs (B·N, 29) float32) -> actions (B·N, 3)``; None = zero residual (the
    analytic law, with ``gains`` if given).  ``policy.reset(B·N)`` is called first if the
    policy has a ``reset`` attribute.  With ``traces`` the result also holds
    ``trace_t``, ``trace_cross_track`` and ``trace_vertical`` (mean |y1|, |z1| over live
    episodes and vehicles at each step) and ``trace_gamma`` (the mean path parameter γ
    over the same: how far along its path the formation is).
    """
    seeds = [int(s) for s in seeds]
    env, step_rng = seeded_batch(scenario, seeds, policy, mode=mode, alpha=alpha, gains=gains,
                                 overrides=overrides)  # fmt: skip
    B, N, T = len(seeds), env.N, env.n_steps
    alive = np.ones(B, dtype=bool)
    failed = np.zeros(B, dtype=bool)
    causes: list[str] = [""] * B
    # saturated: a component within 0.1 % of its limit (the reward module's exact-limit flag
    # flips on sub-newton residuals when τ_ref itself sits on the limit)
    sat_lim = (1.0 - SAT_TOL) * env.sim.tau_lim
    # per-step records (reduced after the loop: far fewer numpy calls per step)
    live = np.zeros((T, B), dtype=bool)
    rew = np.zeros((T, B))
    Y = np.zeros((T, B, N))
    Z = np.zeros((T, B, N))
    W = np.zeros((T, B, N))
    G = np.zeros((T, B, N))
    TAU = np.zeros((T,) + env.sim.tau.shape)
    t_end = T
    for t in range(T):
        if policy is None:
            act = None
        else:
            obs = env.obs.reshape(B * N, -1).astype(np.float32)
            act = np.asarray(policy(obs), dtype=np.float64).reshape(B, N, 3)
        _, reward, term, trunc, _ = env.step(step_rng, act)
        a = alive
        live[t] = a
        rew[t] = reward.mean(axis=1)
        Y[t] = env.extra[:, :, 3]
        Z[t] = env.extra[:, :, 4]
        W[t] = env.extra[:, :, 0]
        G[t] = env.sim.gamma
        TAU[t] = env.sim.tau
        newly = a & term
        if newly.any():
            for b in np.flatnonzero(newly):
                causes[b] = ",".join(sorted({c for c in env.failure_names(b) if c}))
            failed |= newly
        alive = a & ~(term | trunc)
        if not alive.any():
            t_end = t + 1
            break
    live, rew, Y, Z, W, G, TAU = (x[:t_end] for x in (live, rew, Y, Z, W, G, TAU))
    # an episode that has ended keeps being stepped with the batch and may run off to huge
    # or non-finite values: zero its records so that 0 · inf never turns a metric into NaN
    dead = ~live
    for x in (rew, Y, Z, W, G):
        x[dead] = 0.0
    TAU[dead] = 0.0
    lf = live.astype(np.float64)
    cost = -(rew * lf).sum(axis=0)
    n = np.maximum(lf.sum(axis=0), 1)
    sq_y = ((Y**2).mean(axis=2) * lf).sum(axis=0)
    sq_z = ((Z**2).mean(axis=2) * lf).sum(axis=0)
    sp = G.max(axis=2) - G.min(axis=2)
    sq_sp = (sp**2 * lf).sum(axis=0)
    energy = (W.mean(axis=2) * lf).sum(axis=0)
    satd = (np.abs(TAU) >= sat_lim).any(axis=3).mean(axis=2)
    sat = (satd * lf).sum(axis=0)
    # steady state: steps with t >= SS_T0
    in_ss = (env.scenario.dt * np.arange(1, t_end + 1) >= SS_T0 - 1e-9)[:, None] & live
    lss = in_ss.astype(np.float64)
    n_ss = lss.sum(axis=0)
    ss_y = (np.abs(Y).mean(axis=2) * lss).sum(axis=0)
    ss_z = (np.abs(Z).mean(axis=2) * lss).sum(axis=0)
    rms_y = np.sqrt(sq_y / n)
    rms_z = np.sqrt(sq_z / n)
    surv = ~failed & (n_ss > 0)
    ss_y_ep = np.where(surv, ss_y / np.maximum(n_ss, 1), np.nan)
    ss_z_ep = np.where(surv, ss_z / np.maximum(n_ss, 1), np.nan)
    if traces:
        n_live = np.maximum(live.sum(axis=1), 1) * N
        tr_y = np.full(T, np.nan)
        tr_z = np.full(T, np.nan)
        tr_y[:t_end] = (np.abs(Y) * lf[:, :, None]).sum(axis=(1, 2)) / n_live
        tr_z[:t_end] = (np.abs(Z) * lf[:, :, None]).sum(axis=(1, 2)) / n_live
        tr_g = np.full(T, np.nan)
        tr_g[:t_end] = (G * lf[:, :, None]).sum(axis=(1, 2)) / n_live
    out: dict[str, Any] = {
        "mean_cost": float(cost.mean()),
        "std_cost": float(cost.std()),
        "rms_cross_track_m": float(rms_y.mean()),
        "rms_vertical_m": float(rms_z.mean()),
        "rms_spacing_m": float(np.sqrt(sq_sp / n).mean()),
        "energy_J": float(energy.mean()),
        "saturation_frac": float((sat / n).mean()),
        "failure_rate": float(failed.mean()),
        "ss_abs_cross_track_m": float(ss_y_ep[surv].mean()) if surv.any() else None,
        "ss_abs_vertical_m": float(ss_z_ep[surv].mean()) if surv.any() else None,
        "costs": cost.tolist(),
        "rms_cross_track_per_seed": rms_y.tolist(),
        "rms_vertical_per_seed": rms_z.tolist(),
        "failed": failed.tolist(),
        "ss_abs_cross_track_per_seed": [None if np.isnan(x) else float(x) for x in ss_y_ep],
        "ss_abs_vertical_per_seed": [None if np.isnan(x) else float(x) for x in ss_z_ep],
        "failure_causes": causes,
        "steps": n.astype(int).tolist(),
    }
    if traces:
        out["trace_t"] = (np.arange(1, T + 1) * env.scenario.dt).tolist()
        out["trace_cross_track"] = tr_y.tolist()
        out["trace_vertical"] = tr_z.tolist()
        out["trace_gamma"] = tr_g.tolist()
    return out


def analytic_cost(scenario, seeds, gains=None, overrides=None) -> dict[str, Any]:
    """Metrics of the analytic law (paper gains, or ``gains``) on ``seeds``."""
    return run_episodes(scenario, seeds, None, gains=gains, overrides=overrides)
