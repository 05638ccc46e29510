"""Batched environment core: arrays in, arrays out, no per-agent Python objects.

:class:`BatchEnv` adds observations, rewards and episode logic on top of
:class:`~uuv_marl.sim.BatchSim`.  The PettingZoo env, the Gymnasium envs and the SB3
VecEnv are thin adapters over it, so they all share one observation, reward, termination
and action-composition implementation.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM, vehicle_observation
from uuv_marl.envs.reward import (
    EXTRA_NAMES,
    N_TERMS,
    REWARD_BOUND,
    TERM_NAMES,
    failure_penalty,
    vehicle_reward,
    weight_vector,
)
from uuv_marl.kernel import (
    compile_twins,
    env_apply,
    env_control,
    env_processes,
    failure_code,
    pick,
)
from uuv_marl.residual import MODES, TAU_MAX
from uuv_marl.scenario import Scenario, load_scenario
from uuv_marl.sim import F_OK, FAILURES, BatchSim

__all__ = ["BatchEnv", "FAILURES", "OBS_DIM", "TERM_NAMES", "EXTRA_NAMES", "REWARD_BOUND"]


def _env_step_impl(
    eta, nu, C, D, Pplant, Pm, G, br, kd, cf, ns, A, deg, ell, recv, use_recv, ce, noise,
    use_noise, sigma, cur, cur_mean, gm, gm_z, gm_c1, gm_c2, use_gm, hist, drop, dropout, act,
    use_act, mode, alpha, tau_max, tau_lim, ctrl_kind, dt, tau_ref, tau_out, t, steps,
    do_proc, do_apply, do_control, active, env_on, obs_on, w, inv_tau_max, path_tau_max, max_dist,
    max_pitch, max_speed, max_rate, n_steps, penalty, reward, terms, extra, ep_cost, ep_energy, failure,
    terminated, truncated, obs,
):  # fmt: skip
    """The whole env step in one compiled call, per ``active`` environment b:
    the simulator phases of :mod:`uuv_marl.kernel` (with ``env_on`` the clipped action is
    stored back in ``act``: the observation's previous action), then (``env_on``)
    rewards, episode sums, failure codes, termination, truncation and the failure penalty,
    then (``obs_on``) observations.  Env outputs: reward (B, N), terms (B, N, N_TERMS),
    extra (B, N, 5), ep_cost (B, N, N_TERMS) += −terms, ep_energy (B, N) += energy_J,
    failure (B, N) int64, terminated / truncated (B,) bool, obs (B, N, OBS_DIM)."""
    B = eta.shape[0]
    N = eta.shape[1]
    for b in prange(B):
        if not active[b]:
            continue
        if do_proc:
            env_processes(b, C, A, ell, recv, use_recv, cur, cur_mean, gm, gm_z, gm_c1, gm_c2,
                          use_gm, hist, drop, dropout)  # fmt: skip
        if do_apply:
            env_apply(b, eta, nu, Pplant, cur, act, use_act, mode, alpha, tau_max, tau_lim, dt,
                      tau_ref, tau_out, env_on)  # fmt: skip
        if do_control:
            env_control(b, eta, nu, C, D, Pm, G, br, kd, cf, ns, A, deg, recv, use_recv, ce,
                        noise, use_noise, sigma, ctrl_kind, dt, tau_ref)  # fmt: skip
        if do_proc:
            t[b] += dt
            steps[b] += 1
        if env_on:
            term = False
            for i in range(N):
                vehicle_reward(
                    b, i, eta, nu, D, C, G, A, deg, br, kd, cf, ns, tau_out, inv_tau_max, tau_lim,
                    w, dt, reward, terms, extra, not use_noise,
                )  # fmt: skip
                for k in range(terms.shape[2]):
                    ep_cost[b, i, k] -= terms[b, i, k]
                ep_energy[b, i] += extra[b, i, 0]
                code = failure_code(
                    eta[b, i], nu[b, i], D[b, i], C[b, i], path_tau_max[i], max_dist, max_pitch,
                    max_speed, max_rate,
                )  # fmt: skip
                failure[b, i] = code
                if code != F_OK:
                    term = True
            terminated[b] = term
            truncated[b] = steps[b] >= n_steps and not term
            if term:
                pen = failure_penalty(penalty, n_steps - steps[b])
                for i in range(N):
                    reward[b, i] -= pen
        if obs_on:
            tfrac = steps[b] / n_steps
            for i in range(N):
                vehicle_observation(
                    b, i, eta, nu, noise, sigma, use_noise, D, C, G, ce, recv, use_recv, A, br,
                    kd, cf, ns, tau_ref, inv_tau_max, act, tfrac, obs,
                )  # fmt: skip


_ENV_STEP = compile_twins(_env_step_impl, "env_step")


class BatchEnv:
    """B copies of a scenario with N vehicles each.

    ``mode``: "residual" (τ = clip(τ_ref + α a⊙τ_max)), "direct" (τ = clip(a⊙τ_max)) or
    "reference" (actions ignored, the analytic law alone).  Actions outside [−1, 1] are
    clipped.  An environment's episode ends for all its vehicles at once: ``terminated``
    when any vehicle fails (``FAILURES``: non-finite state, divergence — a body velocity
    above ``episode.max_speed`` or rate above ``episode.max_rate`` —, |θ| ≥ max pitch,
    distance to its virtual target above the bound, or the target past the path's end),
    ``truncated`` at the scenario duration.  A failure costs ``episode.failure_penalty``
    per remaining step (capped, :func:`~uuv_marl.envs.reward.failure_penalty`).  Every
    reward satisfies ``|reward| <= REWARD_BOUND`` (1e7, :mod:`uuv_marl.envs.reward`).
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper_v0",
        batch_size: int = 1,
        mode: str = "residual",
        alpha: float = 1.0,
        controller: str = "paper",
        tau_max=TAU_MAX,
        gains: np.ndarray | None = None,
        **overrides,
    ):
        sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
        if overrides:
            sc = sc.replace(**overrides)
        if mode not in MODES:
            raise ValueError(f"mode: unknown {mode!r}; allowed: {sorted(MODES)}")
        self.scenario = sc
        self.mode = mode
        self.sim = BatchSim(sc, batch_size, controller, alpha, tau_max, gains)
        self.B, self.N = self.sim.B, self.sim.N
        self.n_steps = sc.n_steps
        self.obs_dim = OBS_DIM
        self.obs_clip = OBS_CLIP
        self.w = weight_vector(sc.reward)
        self.failure_penalty = float(sc.episode.failure_penalty)
        B, N = self.B, self.N
        self.action = np.zeros((B, N, 3))  # the last clipped action (also observed)
        self.reward = np.zeros((B, N))
        self.terms = np.zeros((B, N, N_TERMS))
        self.extra = np.zeros((B, N, len(EXTRA_NAMES)))
        self.ep_cost = np.zeros((B, N, N_TERMS))  # episode sums of the weighted costs ≥ 0
        self.ep_energy = np.zeros((B, N))  # episode sum of energy_J
        self.failure = np.zeros((B, N), dtype=np.int64)
        self.terminated = np.zeros(B, dtype=bool)
        self.truncated = np.zeros(B, dtype=bool)
        self._all = np.ones(B, dtype=np.bool_)
        # one fused compiled call per step / reset fills all of the above
        s = self.sim
        self._kern = pick(_ENV_STEP, B)
        self._envargs = (
            np.ascontiguousarray(self.w, dtype=np.float64), 1.0 / s.tau_max, s.bank.tau_max,
            s.max_dist, s._max_pitch, s.max_speed, s.max_rate, int(self.n_steps),
            self.failure_penalty, self.reward,
            self.terms, self.extra, self.ep_cost, self.ep_energy, self.failure,
            self.terminated, self.truncated,
        )  # fmt: skip
        self._new_obs(np.zeros)  # zeros until the first reset

    def _new_obs(self, alloc=np.empty) -> None:
        """A fresh float32 observation buffer for the next full step / reset (the kernel
        writes every row), so arrays handed out earlier are never overwritten and adapters
        need not copy."""
        self.obs = alloc((self.B, self.N, OBS_DIM), dtype=np.float32)
        self.sim._attach_env(self._kern, self._envargs + (self.obs,))

    def reset(self, rng: np.random.Generator, envs=None) -> np.ndarray:
        """Reset all environments (or the mask/index ``envs``); returns ``obs`` (B, N, D)."""
        if envs is None:
            active = self._all
            self._new_obs()
        else:  # partial reset: rows of the current buffer (the VecEnv's auto-reset)
            active = np.zeros(self.B, dtype=np.bool_)
            active[envs] = True
        self.action[active] = 0.0
        self.ep_cost[active] = 0.0
        self.ep_energy[active] = 0.0
        self.failure[active] = F_OK
        self.terminated[active] = False
        self.truncated[active] = False
        self.sim._reset(rng, active, True)  # also fills obs of the reset environments
        return self.obs

    def step(self, rng: np.random.Generator, action: np.ndarray | None = None):
        """Advance all environments; ``action`` (B, N, 3) or None (zero residual).

        Returns ``(obs, reward, terminated, truncated, failure)`` with shapes (B, N, D),
        (B, N), (B,), (B,), (B, N).  ``obs`` is a new array every step (and every full
        reset); the other arrays are reused between calls, copy them if you keep them.
        Reset finished environments yourself (the VecEnv does it for you: partial resets
        rewrite those environments' rows of the current ``obs``).
        """
        self._new_obs()
        mode = self.mode
        if action is None or mode == "reference":
            self.sim._advance(rng, self.action, False, MODES[mode], True)
        else:
            if action is not self.action:  # (the VecEnv writes into it directly)
                np.copyto(self.action, action)  # clipped to [-1, 1] in the kernel
            self.sim._advance(rng, self.action, True, MODES[mode], True)
        return self.obs, self.reward, self.terminated, self.truncated, self.failure

    # ------------------------------------------------------------------
    def failure_names(self, b: int) -> list[str]:
        """Per-vehicle failure cause strings of environment ``b`` ("" if none)."""
        return [FAILURES[c] for c in self.failure[b]]

    def global_state(self) -> np.ndarray:
        """Centralised-critic view (B, N·D + 1): all agents' observations and time."""
        flat = self.obs.reshape(self.B, -1)
        return np.concatenate([flat, (self.sim.steps / self.n_steps)[:, None]], axis=1)
