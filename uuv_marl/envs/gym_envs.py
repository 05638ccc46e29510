"""Gymnasium single-agent views: ``uuv_marl/PathFollowing-v0`` and ``uuv_marl/Formation-v0``.

Both are thin adapters over one :class:`~uuv_marl.envs.batch.BatchEnv` (``batch_size=1``)
and share the observation, reward, termination and action-composition machinery of the
PettingZoo env (:mod:`uuv_marl.envs.parallel`).  They are registered on ``import
uuv_marl`` with ``max_episode_steps=None``: the env truncates at the scenario duration
itself, so do not add a ``TimeLimit`` of your own unless you want shorter episodes (or
pass ``duration=...``).

    >>> import gymnasium as gym, uuv_marl
    >>> env = gym.make("uuv_marl/PathFollowing-v0", scenario="helix3_v0", vehicle=1)
    >>> obs, info = env.reset(seed=0)
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.utils import EzPickle

from uuv_marl.envs.batch import BatchEnv, scenario_with_overrides
from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM
from uuv_marl.envs.parallel import (
    INFO_TERM_NAMES,
    RENDER_MODES,
    check_render_mode,
    failure_strings,
    fill_doc,
    make_viewer,
)
from uuv_marl.envs.reward import TERM_NAMES, failure_penalty
from uuv_marl.residual import TAU_MAX, residual_scale
from uuv_marl.scenario import Scenario
from uuv_marl.sim import FAILURES

__all__ = ["PathFollowingEnv", "FormationEnv", "single_vehicle_scenario"]


def single_vehicle_scenario(scenario: Scenario, vehicle: int) -> Scenario:
    """``scenario`` reduced to vehicle ``vehicle`` alone: no neighbours (adjacency [[0]],
    K = [1]), so no coordination; everything else (paths, gains, disturbances, reward,
    episode) is kept."""
    n = scenario.n_vehicles
    if isinstance(vehicle, bool) or not isinstance(vehicle, (int, np.integer)):
        raise ValueError(f"vehicle: expected an integer in [0, {n - 1}], got {vehicle!r}")
    if not 0 <= int(vehicle) < n:
        raise ValueError(
            f"vehicle: must be in [0, {n - 1}] for scenario {scenario.name!r} "
            f"({n} vehicles), got {vehicle}"
        )
    return scenario.replace(
        vehicles=[scenario.vehicles[int(vehicle)]],
        coordination__adjacency=[[0]],
        coordination__K=[1.0],
    )


def _summary(batch: BatchEnv, names) -> str:
    """``"<cause> (uuv_k)"`` for the first vehicle that failed ("" if none)."""
    codes = batch.failure[0].tolist()
    k = next((k for k, c in enumerate(codes) if c), None)
    return "" if k is None else f"{FAILURES[codes[k]]} ({names[k]})"


class _BatchGymEnv(gymnasium.Env):
    """Common machinery: one BatchEnv, seeding, rendering, info assembly."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def _setup(self, sc, mode, render_mode, alpha, controller, tau_max):
        self.render_mode = check_render_mode(render_mode)
        self.batch = BatchEnv(sc, 1, mode, alpha, controller, tau_max)
        self.scenario = self.batch.scenario
        self.mode = mode
        self.alpha = float(alpha)
        self.n_vehicles = n = self.batch.N
        self._scale = residual_scale(mode, alpha, self.batch.sim.tau_max)
        self._penalty = float(self.batch.failure_penalty)
        self._viewer = None
        return n

    def _agent_names(self) -> list[str]:
        return [f"uuv_{i}" for i in range(self.n_vehicles)]

    def _step_batch(self, act: np.ndarray):
        """Step with ``act`` (N, 3) float64 (already validated)."""
        b = self.batch
        tau_ref = b.sim.tau_ref[0].copy()
        obs, rew, term, trunc, _ = b._step(self.np_random, act[None])  # (checked by step)
        terminated = bool(term[0])
        pen = 0.0
        if terminated:
            pen = -failure_penalty(self._penalty, b.n_steps - int(b.sim.steps[0]))
        if self._viewer is not None:
            self._viewer.record(b.sim.eta[0], float(b.sim.t[0]))
        if self.render_mode == "human":
            self.render()
        rew = rew[0].copy()  # |rew| <= REWARD_BOUND by construction (envs.reward)
        return obs[0], rew, terminated, bool(trunc[0]), tau_ref, pen

    def _reset_batch(self, seed, options):
        super().reset(seed=seed, options=options)
        obs = self.batch.reset(self.np_random)
        if self._viewer is not None:
            self._viewer.reset(self.batch.sim.eta[0], 0.0)
        return obs[0]

    def render(self):
        """``"rgb_array"``: (H, W, 3) uint8 frame; ``"human"``: update the window."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; create the env with "
                "render_mode='rgb_array' or 'human'"
            )
            return None
        if self._viewer is None:
            self._viewer = make_viewer(self.batch, self.render_mode, self._agent_names())
        return self._viewer.render()

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


class PathFollowingEnv(_BatchGymEnv, EzPickle):
    """Path following by one underactuated UUV (``uuv_marl/PathFollowing-v0``).

        ## Description

        One five-DOF underactuated vehicle of a scenario follows its own 3D path with no
        coordination (the scenario is reduced to that vehicle: no neighbours, K = 1, so the
        formation speed is v_D).  The corrected analytic controller produces τ_ref at every
        step; in ``"residual"`` mode the agent adds a correction to it, in ``"direct"`` mode it
        commands the actuators itself.  Same dynamics, disturbances, observation, reward and
        termination as the multi-agent env ``uuv_marl.parallel_env``.

        ## Action Space

        ``Box(-1, 1, (3,), float32)``: normalised (T_x, M_y, M_z).  ``"residual"``:
        τ = clip(τ_ref + α·a⊙τ_max, −τ_lim, τ_lim); ``"direct"``: τ = clip(a⊙τ_max);
        ``"reference"``: ignored.  Out-of-range actions are clipped; a NaN/inf action or a
        wrong shape raises ``ValueError``.

        ## Observation Space

        ``Box(-10, 10, ({OBS_DIM},), float32)``, never NaN:

    {OBS_TABLE}

        (entries 19-21 are 0 here: the vehicle has no neighbours.)

        ## Rewards

        Negative weighted cost (cross-track, vertical, along-track, heading, pitch,
        coordination = 0, control effort) at the true state; on failure the remaining steps
        are charged ``episode.failure_penalty`` each.  ``info["reward_terms"]`` holds every
        term (plus ``"failure"``), summing to the reward.  Bounded: |reward| ≤
        ``uuv_marl.envs.reward.REWARD_BOUND`` = 1e7 at every step, penalty included (errors
        clipped to ±1e3 before squaring, terms capped at 1e6, the penalty at 3e6).

        ## Starting State

        The chosen vehicle's initial state from the scenario, perturbed per
        ``disturbances.init``.

        ## Episode End

        ``terminated`` on failure (non-finite state, divergence — |u|, |v|, |w| above
        ``episode.max_speed`` or |q|, |r| above ``episode.max_rate`` —, pitch limit, distance
        to the virtual target, end of path; cause in ``info["failure"]``); ``truncated`` at the scenario
        duration (handled by the env: registered with ``max_episode_steps=None``).

        ## Info

        ``reward_terms``, ``tau_ref`` (composed this step), ``residual`` (α·a⊙τ_max added,
        a⊙τ_max in direct mode), ``tau`` (applied), ``energy_J``, ``saturated``, ``failure``.

        ## Arguments

        ``scenario`` (name, path or Scenario, default ``"paper_v0"``), ``vehicle`` (index in
        the scenario, default 0), ``mode`` (``"residual"`` | ``"direct"`` | ``"reference"``),
        ``render_mode`` (``None`` | ``"human"`` | ``"rgb_array"``), ``alpha``, ``controller``
        (``"paper"`` | ``"pid"``), ``tau_max``, ``**overrides`` (dotted overrides of the full
        scenario, applied before the reduction, e.g. ``duration=60``).

        ## Version History

        - v0: initial release.
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper_v0",
        vehicle: int = 0,
        mode: str = "residual",
        render_mode: str | None = None,
        alpha: float = 1.0,
        controller: str = "paper",
        tau_max=TAU_MAX,
        **overrides,
    ):
        EzPickle.__init__(
            self, scenario, vehicle, mode, render_mode, alpha, controller, tau_max, **overrides
        )
        sc = scenario_with_overrides(scenario, overrides, type(self))
        self.vehicle = int(vehicle) if isinstance(vehicle, (int, np.integer)) else vehicle
        sc = single_vehicle_scenario(sc, vehicle)
        self._setup(sc, mode, render_mode, alpha, controller, tau_max)
        self._name = f"uuv_{self.vehicle}"
        self.observation_space = gymnasium.spaces.Box(-OBS_CLIP, OBS_CLIP, (OBS_DIM,), np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)

    def _agent_names(self) -> list[str]:
        return [self._name]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs = self._reset_batch(seed, options)
        return obs[0].astype(np.float32), {}

    def step(self, action):
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action for {self._name} is not numeric: {exc}") from None
        if a.shape != (3,):
            raise ValueError(f"action for {self._name} must have shape (3,), got {a.shape}")
        if not np.isfinite(a).all():  # (not a sum: huge finite entries overflow it, warning)
            raise ValueError(f"action for {self._name} is not finite: {a.tolist()}")
        obs, rew, terminated, truncated, tau_ref, pen = self._step_batch(a[None])
        b = self.batch
        t = b.terms[0, 0].tolist()
        e = b.extra[0, 0].tolist()
        terms = dict(zip(TERM_NAMES, t, strict=True))
        terms["failure"] = pen
        fail = failure_strings(b, [self._name])[0] if terminated else ""
        info = {
            "reward_terms": terms,
            "tau_ref": tau_ref[0],
            "residual": self._scale * b.action[0, 0],
            "tau": b.sim.tau[0, 0].copy(),
            "energy_J": e[0],
            "saturated": e[1] > 0.0,
            "failure": fail,
        }
        return obs[0].astype(np.float32), float(rew[0]), terminated, truncated, info


class FormationEnv(_BatchGymEnv, EzPickle):
    """All vehicles of a scenario as one centralised agent (``uuv_marl/Formation-v0``).

        ## Description

        The multi-agent coordinated path-following task of ``uuv_marl.parallel_env`` seen as a
        single-agent problem: one policy observes every vehicle and commands all of them.
        Same dynamics, disturbances, composition, reward terms and termination.

        ## Action Space

        ``Box(-1, 1, (N·3,), float32)``: the per-vehicle (T_x, M_y, M_z) actions concatenated
        in vehicle order, composed as in ``parallel_env`` (``"residual"``: τ = clip(τ_ref +
        α·a⊙τ_max); ``"direct"``: τ = clip(a⊙τ_max)).  Clipped to [−1, 1]; NaN/inf or a wrong
        shape raises ``ValueError`` (naming the vehicle for non-finite entries).

        ## Observation Space

        ``Box(-10, 10, (N·{OBS_DIM},), float32)``: the N per-vehicle observations concatenated, each:

    {OBS_TABLE}

        ## Rewards

        The sum over vehicles of the per-vehicle rewards of ``parallel_env`` (including the
        failure penalty), so bounded by N · ``REWARD_BOUND`` (each vehicle's reward is within
        ±1e7).  ``info["reward_terms"]`` holds each term summed over vehicles,
        ``info["agent_rewards"]`` (N,) and ``info["agent_reward_terms"]`` (term → (N,)) the
        per-vehicle values.

        ## Starting State

        The scenario's initial states, perturbed per ``disturbances.init``.

        ## Episode End

        ``terminated`` when any vehicle fails (the causes of ``parallel_env``, including
        ``"divergence"``; ``info["failure"]``, e.g. ``"pitch_limit (uuv_2)"``; ``info["failures"]`` per vehicle); ``truncated`` at the
        scenario duration (handled by the env: registered with ``max_episode_steps=None``).

        ## Info

        ``reward_terms``, ``agent_rewards``, ``agent_reward_terms``, ``tau_ref``, ``residual``,
        ``tau`` (N, 3), ``energy_J`` (N,), ``saturated`` (N,), ``failure``, ``failures``.

        ## Arguments

        ``scenario``, ``mode``, ``render_mode``, ``alpha``, ``controller``, ``tau_max``,
        ``**overrides`` as for ``uuv_marl.parallel_env``.

        ## Version History

        - v0: initial release.
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper_v0",
        mode: str = "residual",
        render_mode: str | None = None,
        alpha: float = 1.0,
        controller: str = "paper",
        tau_max=TAU_MAX,
        **overrides,
    ):
        EzPickle.__init__(
            self, scenario, mode, render_mode, alpha, controller, tau_max, **overrides
        )
        sc = scenario_with_overrides(scenario, overrides, type(self))
        n = self._setup(sc, mode, render_mode, alpha, controller, tau_max)
        self._names = self._agent_names()
        self.observation_space = gymnasium.spaces.Box(
            -OBS_CLIP, OBS_CLIP, (n * OBS_DIM,), np.float32
        )
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (n * 3,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs = self._reset_batch(seed, options)
        return obs.reshape(-1).astype(np.float32), {}

    def step(self, action):
        n = self.n_vehicles
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action is not numeric: {exc}") from None
        if a.shape != (n * 3,):
            raise ValueError(
                f"action must have shape ({n * 3},) = 3 per vehicle {', '.join(self._names)}; "
                f"got {a.shape}"
            )
        a = a.reshape(n, 3)
        if not np.isfinite(a).all():  # (not a sum: huge finite entries overflow it, warning)
            bad = [self._names[i] for i in np.nonzero(~np.isfinite(a).all(axis=1))[0]]
            raise ValueError(f"action for {', '.join(bad)} is not finite")
        obs, rew, terminated, truncated, tau_ref, pen = self._step_batch(a)
        b = self.batch
        terms = b.terms[0].T.copy()  # (7, N)
        fails = failure_strings(b, self._names) if terminated else [""] * n
        agent_terms = dict(zip(TERM_NAMES, terms, strict=True))
        agent_terms["failure"] = np.full(n, pen)
        info = {
            "reward_terms": {k: float(v.sum()) for k, v in agent_terms.items()},
            "agent_rewards": rew.copy(),
            "agent_reward_terms": agent_terms,
            "tau_ref": tau_ref,
            "residual": self._scale * b.action[0],
            "tau": b.sim.tau[0].copy(),
            "energy_J": b.extra[0, :, 0].copy(),
            "saturated": b.extra[0, :, 1] > 0.0,
            "failure": _summary(b, self._names) if terminated else "",
            "failures": fails,
        }
        return obs.reshape(-1).astype(np.float32), float(rew.sum()), terminated, truncated, info


for _cls in (PathFollowingEnv, FormationEnv):
    _cls.__doc__ = fill_doc(_cls.__doc__)
assert INFO_TERM_NAMES[:-1] == TERM_NAMES
