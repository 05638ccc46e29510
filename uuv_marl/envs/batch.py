"""Batched environment core: arrays in, arrays out, no per-agent Python objects.

:class:`BatchEnv` adds observations, rewards and episode logic on top of
:class:`~uuv_marl.sim.BatchSim`.  The PettingZoo env, the Gymnasium envs and the SB3
VecEnv are thin adapters over it, so they all share one observation, reward, termination
and action-composition implementation.
"""

from __future__ import annotations

import numpy as np

from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM, build_observations
from uuv_marl.envs.reward import EXTRA_NAMES, TERM_NAMES, weight_vector
from uuv_marl.kernel import env_buffers
from uuv_marl.residual import MODES, TAU_MAX
from uuv_marl.scenario import Scenario, load_scenario
from uuv_marl.sim import F_OK, FAILURES, BatchSim

__all__ = ["BatchEnv", "FAILURES", "OBS_DIM", "TERM_NAMES", "EXTRA_NAMES"]


class BatchEnv:
    """B copies of a scenario with N vehicles each.

    ``mode``: "residual" (τ = clip(τ_ref + α a⊙τ_max)), "direct" (τ = clip(a⊙τ_max)) or
    "reference" (actions ignored, the analytic law alone).  Actions outside [−1, 1] are
    clipped.  An environment's episode ends for all its vehicles at once: ``terminated``
    when any vehicle fails (non-finite state, |θ| ≥ max pitch, distance to its virtual
    target above the bound, or the target past the path's end), ``truncated`` at the
    scenario duration.  A failure costs ``episode.failure_penalty`` per remaining step.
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
        bufs = env_buffers(B, N)
        self.obs = bufs["obs"]  # (B, N, OBS_DIM)
        self.prev_action = bufs["prev_act"]  # (B, N, 3)
        self.action = np.zeros((B, N, 3))
        self.reward = bufs["reward"]  # (B, N)
        self.terms = bufs["terms"]  # (B, N, N_TERMS)
        self.extra = bufs["extra"]  # (B, N, len(EXTRA_NAMES))
        self.failure = bufs["failure"]  # (B, N) int64
        self.terminated = bufs["terminated"]  # (B,) bool
        self.truncated = bufs["truncated"]  # (B,) bool
        self._all = np.ones(B, dtype=np.bool_)
        # one fused kernel call per step fills all of the above (uuv_marl.kernel)
        self.sim._attach_env(self.w, self.n_steps, self.failure_penalty, bufs)

    # ------------------------------------------------------------------
    def _observe(self, active) -> None:
        s = self.sim
        build_observations(
            s.eta, s.nu, s.noise, s.sigma, s.use_noise, s.diag, s.ctrl, s.G, s.ce, s.recv,
            s.use_recv, s.A, s.bank.breaks, s.bank.kinds, s.bank.coef, s.bank.nseg, s.tau_ref,
            s.tau_max, self.prev_action, s.steps / self.n_steps, active, self.obs,
        )  # fmt: skip

    def reset(self, rng: np.random.Generator, envs=None) -> np.ndarray:
        """Reset all environments (or the mask/index ``envs``); returns ``obs`` (B, N, D)."""
        active = self._all if envs is None else np.zeros(self.B, dtype=np.bool_)
        if envs is not None:
            active[envs] = True
        self.prev_action[active] = 0.0
        self.failure[active] = F_OK
        self.terminated[active] = False
        self.truncated[active] = False
        self.sim._reset(rng, active, True)  # also fills obs of the reset environments
        return self.obs

    def step(self, rng: np.random.Generator, action: np.ndarray | None = None):
        """Advance all environments; ``action`` (B, N, 3) or None (zero residual).

        Returns ``(obs, reward, terminated, truncated, failure)`` with shapes (B, N, D),
        (B, N), (B,), (B,), (B, N).  The arrays are reused between calls; copy them if you
        keep them.  Reset finished environments yourself (the VecEnv does it for you).
        """
        mode = self.mode
        if action is None or mode == "reference":
            self.sim._advance(rng, self.action, False, MODES[mode], True)
        else:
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
