"""Stable-Baselines3 ``VecEnv`` over many scenarios at once (mixed-scenario training).

Description
    ``MixedVecEnv(source, slot_vehicles=[2, 3, …, 8])`` runs K *slots*.  Slot k is one
    :class:`~uuv_marl.envs.batch.BatchEnv` (one environment) of a scenario with
    ``slot_vehicles[k]`` vehicles.  To SB3 the slots appear as ``Σ_k N_k``
    sub-environments, one per vehicle, slot after slot (slot k's vehicles at rows
    ``offset_k … offset_k + N_k − 1``).  All vehicles share **one policy**.  Because each
    slot keeps its N, the sub-environment count is fixed at construction while N is mixed
    across slots.

Scenario draws
    When a slot's episode ends (failure or duration), its scenario is replaced by a new one
    with the same N, taken from ``source`` (:class:`DistributionSource`: a fresh draw from a
    scenario distribution on a seed range, e.g. ``train``; :class:`ScenarioListSource`: a
    fixed list of scenarios, for tests and small experiments).  Each draw is recorded in
    ``slot_history`` (slot, scenario name, source seed).

Action Space / Observation Space / Rewards
    As :class:`~uuv_marl.rl.vec_env.UUVVecEnv`: ``Box(-1, 1, (3,))`` residual actions,
    ``Box(-10, 10, (29,))`` observations (a new array every call), the scenario's reward
    per vehicle (plus the failure penalty).

Training-only shaping
    ``action_penalty`` w subtracts w·Σ a_j²; ``abs_error_weight`` w subtracts
    w·(|y1| + |z1|) of the *true* path-frame errors, so that a constant 1 m bias is not
    nearly free next to the quadratic transient cost; ``coord_weight`` c subtracts c times
    the step's own coordination cost term, so the learner weighs coordination (1 + c)
    times as much as the scenario cost does; ``coord_credit`` β subtracts β times the
    coordination cost terms of the vehicles that *listen* to the vehicle (every j with i in
    N_j).  None of them is part of the scenario cost (``episode_cost_terms``), which
    evaluation and model selection use.

Coordination credit (``coord_credit``)
    Vehicle j's coordination term is ``w·((D⁻¹Lγ)_j)²``: it depends on γ_j and on the γ of
    j's neighbours.  So vehicle i's progress along its path moves its own term *and* the
    terms of the vehicles that receive γ_i, while its own reward sees only the first: with
    one shared policy and per-vehicle rewards each vehicle is trained to be selfish about
    the formation.  With β = 1 vehicle i's reward holds every coordination term of the
    scenario cost that γ_i enters directly, so the learner's per-vehicle returns add up to
    the gradient of the scenario cost (the mean over vehicles) with respect to each
    vehicle's own progress.  The listeners are read from the drawn scenario's graph, so a
    directed ring credits one vehicle and a complete graph all others.

Base-cost normalization (``base_cost_normalization=True``)
    Every reward of a slot's episode (shaping included) is multiplied by
    ``NORM_COST / C_base``, where ``C_base`` is the mean per-vehicle episode cost of the
    slot's own analytic law (the ``base_gains`` law, zero residual) on that scenario: the
    mean over ``BASE_COST_EPISODES`` episodes seeded from the draw's source seed
    (:func:`base_law_cost`), cached per draw.  A positive constant per scenario leaves each
    scenario's optimal policy unchanged; it only changes how the one shared policy weighs
    scenarios against each other.  Without it, a scenario whose base law costs 200k
    outweighs one that costs 600 by 300×, so the policy is free to lose 40 % on the cheap
    one for 1 % on the expensive one.  With it, the training return of an episode is about
    ``−NORM_COST · cost / C_base``: the same relative cost that evaluation
    (``disturbed_cost_vs_tuned``) and model selection (``cost_vs_base``) average.
    ``infos`` at episode end then also hold ``base_cost``.

Prioritised draws
    A source with ``wants_regret`` (:class:`~uuv_marl.rl.prioritized.PrioritizedSource`)
    gets, at each episode end, the episode's regret ``cost / C_base − 1`` (scenario cost
    per vehicle, failure penalty included, against :func:`base_law_cost` of the draw) via
    ``source.record(N, seed, regret)``, and ``infos`` also hold ``regret``.

Episode End
    As :class:`~uuv_marl.rl.vec_env.UUVVecEnv` (same ``infos`` contract:
    ``terminal_observation``, ``TimeLimit.truncated``, ``episode_cost_terms``, ``failure``,
    ``energy_J``, ``action_penalty``), plus ``scenario`` (the finished scenario's name).

Base gains
    ``base_gains`` (a ``uuv-marl tune`` JSON dict) puts the residual on top of the analytic
    law with those gains, re-packed for every drawn scenario
    (:func:`uuv_marl.rl.tune.gains_from_json`).

Seeding
    One ``np.random.default_rng(seed)`` drives the scenario draws and every slot's episode
    draws and per-step noise, slot by slot in a fixed order: same seed → identical
    scenario sequence and trajectories.

Version History
    v0: initial version; training-only options added since, each off by default (the
    rewards are unchanged unless set): ``abs_error_weight``, ``coord_weight``,
    ``base_cost_normalization``, ``coord_credit``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from uuv_marl.envs.batch import BatchEnv, nonfinite_rows
from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM
from uuv_marl.envs.reward import TERM_NAMES
from uuv_marl.residual import MODES, check_alpha
from uuv_marl.rl.vec_env import EMPTY_INFO, copy_actions
from uuv_marl.scenario import Scenario, load_scenario

_COORD = TERM_NAMES.index("coordination")

__all__ = [
    "MixedVecEnv",
    "DistributionSource",
    "ScenarioListSource",
    "DEFAULT_SLOT_VEHICLES",
]

#: One slot per N = 2 … 8 (repeat it for more sub-environments).
DEFAULT_SLOT_VEHICLES = (2, 3, 4, 5, 6, 7, 8)
#: Base-cost normalization: rewards are scaled by NORM_COST / C_base (module doc).
NORM_COST = 1.0e4
#: Episodes of the base law per draw that C_base averages.
BASE_COST_EPISODES = 2
#: Salt of the base-law episodes' generators (disjoint from the training draws).
BASE_COST_SALT = 0xBA5E
#: C_base below this (a base law that costs nothing) counts as this.
BASE_COST_FLOOR = 1.0


def base_law_cost(sc: Scenario, source_seed: int, gains=None, alpha: float = 1.0) -> float:
    """Mean per-vehicle episode cost (failure penalty included) of the analytic law with
    ``gains`` (zero residual) on ``sc``: ``BASE_COST_EPISODES`` episodes run as one batch,
    episode j's draws from ``default_rng([source_seed, BASE_COST_SALT, j])`` and the per-step
    noise from ``default_rng([source_seed, BASE_COST_SALT])``.  Deterministic in its
    arguments; it never touches the VecEnv's generator."""
    B = BASE_COST_EPISODES
    env = BatchEnv(sc, batch_size=B, mode="reference", alpha=alpha, gains=gains)
    for j in range(B):
        env.reset(np.random.default_rng([int(source_seed), BASE_COST_SALT, j]), envs=[j])
    rng = np.random.default_rng([int(source_seed), BASE_COST_SALT])
    alive = np.ones(B, dtype=bool)
    cost = np.zeros(B)
    for _ in range(env.n_steps):
        _, reward, term, trunc, _ = env.step(rng, None)
        cost[alive] -= reward[alive].mean(axis=1)
        alive &= ~(term | trunc)
        if not alive.any():
            break
    c = float(cost.mean())
    return c if np.isfinite(c) else float("inf")


class DistributionSource:
    """Fresh draws ``dist.sample(seed, n_vehicles=N)`` with ``seed`` uniform in
    ``[lo, hi]`` (inclusive), drawn from the VecEnv's generator."""

    def __init__(self, dist, seed_range: tuple[int, int]):
        lo, hi = int(seed_range[0]), int(seed_range[1])
        if hi < lo:
            raise ValueError(f"seed_range: need lo <= hi, got {seed_range}")
        self.dist = dist
        self.seed_range = (lo, hi)
        self.name = getattr(dist, "name", str(dist))

    def draw(self, rng: np.random.Generator, n_vehicles: int) -> tuple[Scenario, int]:
        seed = int(rng.integers(self.seed_range[0], self.seed_range[1] + 1))
        return self.dist.sample(seed, n_vehicles=int(n_vehicles)), seed

    def describe(self) -> dict:
        return {"kind": "distribution", "name": self.name, "seed_range": list(self.seed_range)}


class ScenarioListSource:
    """Uniform draws from a fixed list of scenarios (names, paths or Scenarios) with the
    requested N.  Slots whose N no scenario has raise ``ValueError``."""

    def __init__(self, scenarios: Sequence):
        self.scenarios = [load_scenario(s) if isinstance(s, str) else s for s in scenarios]
        if not self.scenarios:
            raise ValueError("ScenarioListSource: empty scenario list")
        self.by_n: dict[int, list[int]] = {}
        for j, sc in enumerate(self.scenarios):
            self.by_n.setdefault(sc.n_vehicles, []).append(j)
        self.name = "+".join(sc.name for sc in self.scenarios)

    def draw(self, rng: np.random.Generator, n_vehicles: int) -> tuple[Scenario, int]:
        idx = self.by_n.get(int(n_vehicles))
        if not idx:
            raise ValueError(
                f"slot_vehicles: no scenario with N = {n_vehicles}; "
                f"available N: {sorted(self.by_n)}"
            )
        j = idx[int(rng.integers(len(idx)))]
        return self.scenarios[j], j

    def describe(self) -> dict:
        return {"kind": "list", "scenarios": [sc.name for sc in self.scenarios]}


def listener_matrix(sc: Scenario) -> np.ndarray:
    """``M[i, j] = 1`` if vehicle j receives γ_i (i is one of j's neighbours), else 0: the
    transpose of the scenario's adjacency pattern (``coord_credit``)."""
    a = np.asarray(sc.coordination.adjacency, dtype=float)
    return (a != 0.0).T.astype(float)


class MixedVecEnv(VecEnv):
    """K scenario slots of fixed N each = Σ N_k SB3 sub-environments (see module doc)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        source,
        slot_vehicles: Sequence[int] = DEFAULT_SLOT_VEHICLES,
        mode: str = "residual",
        alpha: float = 1.0,
        base_gains: dict | None = None,
        seed: int | None = None,
        action_penalty: float = 0.0,
        abs_error_weight: float = 0.0,
        coord_weight: float = 0.0,
        coord_credit: float = 0.0,
        overrides: dict | None = None,
        history_limit: int = 10_000,
        base_cost_normalization: bool = False,
    ):
        slot_vehicles = [int(n) for n in slot_vehicles]
        if not slot_vehicles:
            raise ValueError("slot_vehicles: need at least one slot")
        bad = [n for n in slot_vehicles if not 1 <= n <= 64]
        if bad:
            raise ValueError(f"slot_vehicles: N must be in [1, 64], got {bad}")
        for name, v in (("action_penalty", action_penalty), ("abs_error_weight", abs_error_weight),
                        ("coord_weight", coord_weight), ("coord_credit", coord_credit)):  # fmt: skip
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if mode not in MODES:
            raise ValueError(f"mode: unknown {mode!r}; allowed: {sorted(MODES)}")
        self.source = source
        self.slot_vehicles = slot_vehicles
        self.mode = mode
        self.alpha = check_alpha(alpha)
        self.base_gains = base_gains
        self.action_penalty = float(action_penalty)
        self.abs_error_weight = float(abs_error_weight)
        self.coord_weight = float(coord_weight)
        self.coord_credit = float(coord_credit)
        #: per slot: listeners[k][i, j] = 1 if vehicle j of slot k receives γ_i
        self.listeners: list[np.ndarray | None] = [None] * len(slot_vehicles)
        self.overrides = dict(overrides or {})
        self.base_cost_normalization = bool(base_cost_normalization)
        #: a source with ``record(n, seed, regret)`` gets each episode's cost / C_base − 1
        self._wants_regret = bool(getattr(source, "wants_regret", False))
        self._base_cost_cache: dict[tuple, float] = {}
        self.render_mode = None
        self.history_limit = int(history_limit)
        self.offsets = np.concatenate([[0], np.cumsum(slot_vehicles)]).astype(int)
        obs_space = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, (OBS_DIM,), np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        super().__init__(int(self.offsets[-1]), obs_space, act_space)
        self._rng = np.random.default_rng(seed)
        self._pending_seed: int | None = None
        self.slots: list[BatchEnv | None] = [None] * len(slot_vehicles)
        self.slot_seed: list[int | None] = [None] * len(slot_vehicles)
        self.slot_history: list[tuple[int, str, int]] = []
        self.n_draws = 0
        self._ep_shape = np.zeros(self.num_envs)
        self._rew = np.zeros(self.num_envs, dtype=np.float32)
        self._scale = np.ones(self.num_envs)
        self.slot_base_cost: list[float | None] = [None] * len(slot_vehicles)
        self._slot_cost = np.zeros(len(slot_vehicles))  # scenario cost so far, per vehicle
        self._actions = np.zeros((self.num_envs, 3))

    # ------------------------------------------------------------------ slots
    @property
    def rng(self) -> np.random.Generator:
        return self._rng

    def _gains_for(self, sc: Scenario):
        if self.base_gains is None:
            return None
        from uuv_marl.rl.tune import gains_from_json

        return gains_from_json(sc, self.base_gains)

    def _new_scenario(self, k: int) -> None:
        """Replace slot k's scenario by a new draw with the same N and reset it."""
        n = self.slot_vehicles[k]
        sc, sseed = self.source.draw(self._rng, n)
        if sc.n_vehicles != n:
            raise ValueError(f"scenario source returned N = {sc.n_vehicles} for a slot of N = {n}")
        if self.overrides:
            sc = sc.replace(**self.overrides)
        gains = self._gains_for(sc)
        self.slots[k] = BatchEnv(sc, batch_size=1, mode=self.mode, alpha=self.alpha, gains=gains)
        if self.coord_credit > 0.0:
            self.listeners[k] = listener_matrix(sc)
        if self.base_cost_normalization or self._wants_regret:
            key = (sc.name, int(sseed), n)
            c = self._base_cost_cache.get(key)
            if c is None:
                c = base_law_cost(sc, sseed, gains, self.alpha)
                if len(self._base_cost_cache) < self.history_limit:
                    self._base_cost_cache[key] = c
            self.slot_base_cost[k] = c
            if self.base_cost_normalization:
                o0, o1 = self.offsets[k], self.offsets[k + 1]
                self._scale[o0:o1] = NORM_COST / max(c, BASE_COST_FLOOR)
        self._slot_cost[k] = 0.0
        self.slot_seed[k] = sseed
        self.n_draws += 1
        if len(self.slot_history) < self.history_limit:
            self.slot_history.append((k, sc.name, sseed))
        self.slots[k].reset(self._rng)

    def _obs(self) -> np.ndarray:
        return np.concatenate([e.obs[0] for e in self.slots], axis=0)

    @property
    def scenario_names(self) -> list[str]:
        """Current scenario of every slot."""
        return [e.scenario.name for e in self.slots]

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        if self._pending_seed is not None:
            self._rng = np.random.default_rng(self._pending_seed)
            self._pending_seed = None
        for k in range(len(self.slots)):
            self._new_scenario(k)
        self._ep_shape[:] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._obs()

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seed the generator used from the next ``reset()`` on (``default_rng(seed)``)."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._pending_seed = int(seed)
        return [int(seed)] * self.num_envs

    def step_async(self, actions: np.ndarray) -> None:
        """``actions`` (Σ N_k, 3); NaN/inf or a wrong size raise ValueError."""
        copy_actions(self._actions, actions, f"vehicle of the slots {self.slot_vehicles}")
        bad = nonfinite_rows(
            self._actions,
            lambda k: f"slot {self._slot_of(k)}, vehicle {k - self.offsets[self._slot_of(k)]}",
            "row k: vehicle k of the slots in order",
        )
        if bad:
            raise ValueError(f"actions: {bad}")

    def step_wait(self):
        rng = self._rng
        infos: list[dict] = [EMPTY_INFO] * self.num_envs
        dones = np.zeros(self.num_envs, dtype=bool)
        obs_parts = []
        for k, env in enumerate(self.slots):
            o0, o1 = self.offsets[k], self.offsets[k + 1]
            act = env.action
            np.copyto(act[0], self._actions[o0:o1])
            _, reward, terminated, truncated, _ = env._step(rng, act)  # (checked in step_async)
            r = reward[0].astype(np.float64)
            shape = 0.0
            if self.action_penalty > 0.0:
                shape = self.action_penalty * np.square(act[0]).sum(axis=1)
            if self.abs_error_weight > 0.0:
                ex = env.extra[0]
                err = np.abs(ex[:, 3]) + np.abs(ex[:, 4])
                shape = shape + self.abs_error_weight * np.where(np.isfinite(err), err, 0.0)
            if self.coord_weight > 0.0:
                shape = shape - self.coord_weight * env.terms[0][:, _COORD]  # terms are −cost
            if self.coord_credit > 0.0:
                shape = shape - self.coord_credit * (self.listeners[k] @ env.terms[0][:, _COORD])
            self._rew[o0:o1] = (r - shape) * self._scale[o0:o1]
            if self._wants_regret:
                self._slot_cost[k] -= r.mean()
            self._ep_shape[o0:o1] += shape
            if terminated[0] or truncated[0]:
                trunc = bool(truncated[0] and not terminated[0])
                causes = env.failure_names(0)
                term_obs = env.obs[0]
                for i in range(o1 - o0):
                    infos[o0 + i] = {
                        "terminal_observation": term_obs[i].copy(),
                        "TimeLimit.truncated": trunc,
                        "episode_cost_terms": dict(
                            zip(TERM_NAMES, env.ep_cost[0, i].tolist(), strict=True)
                        ),
                        "energy_J": float(env.ep_energy[0, i]),
                        "action_penalty": float(self._ep_shape[o0 + i]),
                        "failure": causes[i],
                        "scenario": env.scenario.name,
                    }
                    if self.base_cost_normalization:
                        infos[o0 + i]["base_cost"] = self.slot_base_cost[k]
                if self._wants_regret:
                    c = max(self.slot_base_cost[k], BASE_COST_FLOOR)
                    regret = self._slot_cost[k] / c - 1.0
                    self.source.record(o1 - o0, self.slot_seed[k], regret)
                    for i in range(o1 - o0):
                        infos[o0 + i]["regret"] = regret
                dones[o0:o1] = True
                self._ep_shape[o0:o1] = 0.0
                self._new_scenario(k)
            obs_parts.append(self.slots[k].obs[0])
        obs = np.concatenate(obs_parts, axis=0)
        return obs, self._rew.copy(), dones, infos

    def close(self) -> None:
        return None

    # ------------------------------------------------------------------ attributes
    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def _slot_of(self, row: int) -> int:
        return int(np.searchsorted(self.offsets, row, side="right") - 1)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The attribute of this VecEnv, or else of the row's slot BatchEnv, per index."""
        rows = self._indices(indices)
        if hasattr(self, attr_name) and attr_name != "slots":
            return [getattr(self, attr_name)] * len(rows)
        return [getattr(self.slots[self._slot_of(r)], attr_name) for r in rows]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if len(self._indices(indices)) != self.num_envs:
            raise ValueError("set_attr: MixedVecEnv attributes are shared; use all indices")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        rows = self._indices(indices)
        if method_name == "get_wrapper_attr":
            return self.get_attr(method_args[0], indices)
        fn: Callable = getattr(self, method_name)
        result = fn(*method_args, **method_kwargs)
        return [result] * len(rows)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _get_indices(self, indices) -> Iterable[int]:
        return self._indices(indices)

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    def describe(self) -> dict:
        """JSON-able description (recorded in the agent's config.json)."""
        return {
            "source": self.source.describe(),
            "slot_vehicles": list(self.slot_vehicles),
            "sub_envs": int(self.num_envs),
            "action_penalty": self.action_penalty,
            "abs_error_weight": self.abs_error_weight,
            "coord_weight": self.coord_weight,
            "coord_credit": self.coord_credit,
            "base_cost_normalization": self.base_cost_normalization,
            "norm_cost": NORM_COST if self.base_cost_normalization else None,
            "base_cost_episodes": BASE_COST_EPISODES if self.base_cost_normalization else None,
        }
