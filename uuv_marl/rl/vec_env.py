"""Stable-Baselines3 ``VecEnv`` over one :class:`~uuv_marl.envs.batch.BatchEnv`.

Description
    ``UUVVecEnv(scenario, n_envs=B)`` runs B copies of a scenario with N vehicles each
    in a single batched simulator.  To SB3 they appear as ``B·N`` sub-environments, one
    per vehicle, with index ``k = b·N + i`` (environment b, vehicle i).  All vehicles
    share **one policy** (parameter sharing, decentralised execution: each vehicle acts
    on its own local observation).

Action Space
    ``Box(-1, 1, (3,), float32)`` per vehicle: the residual ``a`` in
    ``τ = clip(τ_ref + α a⊙τ_max)`` (``mode="residual"``), or the normalised control in
    ``mode="direct"``; composed by :mod:`uuv_marl.residual` inside the simulator kernel.
    ``step`` takes (B·N, 3) actions; out-of-range actions are clipped, a NaN/inf action or a
    wrong size raises ``ValueError`` naming the rows k = b·N + i (environment, vehicle).

Observation Space
    ``Box(-10, 10, (OBS_DIM,), float32)``: the table of :mod:`uuv_marl.envs.observation`.
    ``reset``/``step_wait`` return a new (B·N, OBS_DIM) array each call, written directly by
    the simulator kernel and never overwritten afterwards (so no defensive copy is made).

Rewards
    Per vehicle, the negative weighted cost of :mod:`uuv_marl.envs.reward`; a failure
    additionally costs ``episode.failure_penalty`` per remaining step; |reward| ≤
    ``REWARD_BOUND`` = 1e7 (:mod:`uuv_marl.envs.reward`) before training-only shaping.

Training-only shaping
    ``action_penalty`` w > 0 subtracts w·Σ a_j² (clipped action) from each vehicle's
    reward, pulling the residual towards 0 where it does not pay (steady state).  It is not
    part of the scenario's cost: evaluation and model selection use the scenario reward.

Episode End
    A vehicle's episode ends with its environment's: if any vehicle of environment b
    fails, all N sub-environments ``b·N … b·N+N−1`` are done (``TimeLimit.truncated``
    False); at the scenario duration they are all truncated (``TimeLimit.truncated``
    True).  Finished environments are reset automatically; ``infos[k]`` then holds
    ``terminal_observation`` (the observation before the reset), ``TimeLimit.truncated``,
    ``episode_cost_terms`` (dict of the vehicle's summed weighted reward terms, as
    costs ≥ 0), ``failure`` (cause string, "" if none) and ``energy_J``.  Every other
    entry of ``infos`` is one shared, read-only empty dict (:class:`EmptyInfo`): building
    B·N fresh dicts per step cost more than the simulation step at 4096 environments.
    Copy it (``dict(info)``) before adding keys; writing to it raises ``TypeError``.

Seeding
    ``seed(s)`` and ``set_options(o)`` take effect at the next ``reset()``; all randomness
    comes from ``np.random.default_rng(seed)`` (never the global RNG).  Without a seed
    the generator is seeded from OS entropy once, at construction.

Arguments
    ``scenario`` (name, path or Scenario), ``n_envs`` (B, an integer >= 1), ``mode``,
    ``alpha`` (in [0, 10], also settable with ``set_options``),
    ``controller``, ``gains`` (packed gain array for a tuned analytic law), ``seed``, and
    dotted scenario ``overrides`` (e.g. ``{"sim.duration": 1.0}``).

Version History
    v0: initial version.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from uuv_marl.envs.batch import BatchEnv
from uuv_marl.envs.reward import TERM_NAMES
from uuv_marl.errors import ScenarioError
from uuv_marl.residual import check_alpha

__all__ = ["EmptyInfo", "UUVVecEnv", "make_vec_env"]

#: Options accepted by :meth:`UUVVecEnv.set_options` (applied at the next reset).
OPTION_KEYS = ("alpha",)


class EmptyInfo(dict):
    """The read-only empty ``info`` shared by all sub-environments that did not finish.

    It is a ``dict`` (``isinstance`` checks, ``.get``, ``in`` and ``.copy()`` work as
    usual); every mutating method raises ``TypeError`` naming the fix.
    """

    __slots__ = ()

    def _readonly(self, *args, **kwargs):
        raise TypeError(
            "UUVVecEnv infos: the info of a sub-environment that did not finish this step "
            "is one shared read-only empty dict; copy it first (info = dict(info))"
        )

    __setitem__ = __delitem__ = __ior__ = _readonly
    update = setdefault = pop = popitem = clear = _readonly

    def __reduce__(self):
        return (EmptyInfo, ())


#: The one shared instance (see :class:`EmptyInfo`).
EMPTY_INFO = EmptyInfo()


def check_n_envs(n_envs, fld: str = "n_envs") -> int:
    """``n_envs`` (the number B of batched environments) as an int >= 1, else
    :class:`~uuv_marl.errors.ScenarioError` (a ValueError) naming ``fld``."""
    ok = isinstance(n_envs, numbers.Real) and not isinstance(n_envs, (bool, np.bool_))
    if not ok or not math.isfinite(n_envs) or n_envs != int(n_envs) or n_envs < 1:
        raise ScenarioError(
            fld, f"the number of batched environments B must be an integer >= 1, got {n_envs!r}"
        )
    return int(n_envs)


def copy_actions(dst: np.ndarray, actions, per: str) -> None:
    """Copy ``actions`` (any shape with ``dst.size`` entries) into the float64 ``dst``;
    ValueError naming the expected shape (K, 3), one (3,) action per ``per``, otherwise.
    (NaN/inf entries are refused before the step, naming the rows:
    :func:`uuv_marl.envs.batch.nonfinite_rows`.)"""
    a = np.asarray(actions)
    if a.size != dst.size:
        raise ValueError(
            f"actions: expected shape ({dst.size // 3}, 3), one (3,) action per {per}, "
            f"got shape {a.shape}"
        )
    np.copyto(dst, a.reshape(dst.shape), casting="unsafe")


def put_actions(act: np.ndarray, actions) -> None:
    """:func:`copy_actions` of the (B·N, 3) ``actions`` (row k = b·N + i: environment b,
    vehicle i) into ``act`` (B, N, 3)."""
    B, N, _ = act.shape
    per = f"sub-environment k = b·N + i ({B} environments × {N} vehicles)"
    copy_actions(act, actions, per)


class UUVVecEnv(VecEnv):
    """B batched environments × N vehicles = B·N SB3 sub-environments (see module doc)."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        scenario="paper_disturbed_v0",
        n_envs: int = 8,
        mode: str = "residual",
        alpha: float = 1.0,
        controller: str = "paper",
        gains: np.ndarray | None = None,
        seed: int | None = None,
        overrides: dict | None = None,
        render_mode: str | None = None,
        action_penalty: float = 0.0,
    ):
        self.env = BatchEnv(
            scenario,
            batch_size=check_n_envs(n_envs),
            mode=mode,
            alpha=alpha,
            controller=controller,
            gains=gains,
            **(overrides or {}),
        )
        self.B, self.N = self.env.B, self.env.N
        self.scenario = self.env.scenario
        self.mode = mode
        self.render_mode = render_mode
        self.action_penalty = float(action_penalty)
        self._viewer = None
        obs_space = gym.spaces.Box(
            -self.env.obs_clip, self.env.obs_clip, (self.env.obs_dim,), np.float32
        )
        act_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        super().__init__(self.B * self.N, obs_space, act_space)
        self._rng = np.random.default_rng(seed)
        self._pending_seed: int | None = None
        self._pending_options: dict = {}
        self._ep_apen = np.zeros((self.B, self.N))
        self._rew = np.zeros(self.num_envs, dtype=np.float32)
        self._dones = np.zeros(self.num_envs, dtype=bool)

    # ------------------------------------------------------------------ helpers
    @property
    def rng(self) -> np.random.Generator:
        """The generator used for resets and steps (replaced by ``seed()`` at reset)."""
        return self._rng

    def _flat_obs(self) -> np.ndarray:
        """(B·N, D) float32 view of the batch's observations (no copy)."""
        return self.env.obs.reshape(self.num_envs, -1)

    def _apply_options(self) -> None:
        opts = self._pending_options
        self._pending_options = {}
        if "alpha" in opts:
            self.env.sim.alpha = check_alpha(opts["alpha"])

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        if self._pending_seed is not None:
            self._rng = np.random.default_rng(self._pending_seed)
            self._pending_seed = None
        self._apply_options()
        self.env.reset(self._rng)
        self._ep_apen[...] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._flat_obs()  # a fresh buffer (BatchEnv._new_obs)

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seed the generator used from the next ``reset()`` on (``default_rng(seed)``)."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._pending_seed = int(seed)
        return [int(seed)] * self.num_envs

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Options applied at the next reset; supported keys: ``alpha``."""
        if options is None:
            return
        if isinstance(options, (list, tuple)):
            merged: dict = {}
            for o in options:
                merged.update(o or {})
            options = merged
        bad = sorted(set(options) - set(OPTION_KEYS))
        if bad:
            raise ValueError(f"set_options: unknown option(s) {bad}; allowed: {list(OPTION_KEYS)}")
        if "alpha" in options:
            check_alpha(options["alpha"])  # refused now, not at the next reset
        self._pending_options.update(options)

    def step_async(self, actions: np.ndarray) -> None:
        """``actions`` (B·N, 3), row k = b·N + i; a wrong size raises ValueError here, a
        NaN/inf entry in :meth:`step_wait` (from :meth:`BatchEnv.step`, naming the rows)."""
        # straight into the batch's action buffer (float64; clipped in the kernel)
        put_actions(self.env.action, actions)

    def step_wait(self):
        env = self.env
        _, reward, terminated, truncated, _ = env.step(self._rng, env.action)
        np.copyto(self._rew, reward.reshape(-1), casting="unsafe")
        if self.action_penalty > 0.0:
            pen = self.action_penalty * np.square(env.action).sum(axis=2)
            self._rew -= pen.reshape(-1)
            self._ep_apen += pen
        done_b = terminated | truncated
        obs = self._flat_obs()
        infos: list[dict] = [EMPTY_INFO] * self.num_envs
        if done_b.any():
            self._dones.reshape(self.B, self.N)[...] = done_b[:, None]
            for b in np.flatnonzero(done_b):
                trunc = bool(truncated[b] and not terminated[b])
                causes = env.failure_names(b)
                for i in range(self.N):
                    k = b * self.N + i
                    infos[k] = {
                        "terminal_observation": obs[k].copy(),
                        "TimeLimit.truncated": trunc,
                        "episode_cost_terms": dict(
                            zip(TERM_NAMES, env.ep_cost[b, i].tolist(), strict=True)
                        ),
                        "energy_J": float(env.ep_energy[b, i]),
                        "action_penalty": float(self._ep_apen[b, i]),
                        "failure": causes[i],
                    }
            self._ep_apen[done_b] = 0.0
            env.reset(self._rng, done_b)
            obs = self._flat_obs()
        else:
            self._dones[...] = False
        # obs: the batch writes each step into a fresh buffer (BatchEnv._new_obs): no copy
        return obs, self._rew.copy(), self._dones.copy(), infos

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # ------------------------------------------------------------------ attributes
    def _target(self, name: str):
        if hasattr(self, name) and name not in ("env",):
            return self
        if hasattr(self.env, name):
            return self.env
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def _n(self, indices) -> int:
        return len(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The attribute of this VecEnv (or its BatchEnv), once per requested index."""
        value = getattr(self._target(attr_name), attr_name)
        return [value] * self._n(indices)

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute on this VecEnv (if it has it) or else on the BatchEnv.

        All sub-environments share one simulator, so ``indices`` must be all of them."""
        if self._n(indices) != self.num_envs:
            raise ValueError("set_attr: sub-environments share one simulator; use all indices")
        try:
            target = self._target(attr_name)
        except AttributeError:
            target = self.env
        setattr(target, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Call a method once and return its result per requested index.

        ``get_wrapper_attr(name)`` returns the attribute like :meth:`get_attr`; other names
        are looked up on this VecEnv, then on the BatchEnv."""
        n = self._n(indices)
        if method_name == "get_wrapper_attr":
            return self.get_attr(method_args[0], indices)
        fn = getattr(self._target(method_name), method_name)
        result = fn(*method_args, **method_kwargs)
        return [result] * n

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * self._n(indices)

    def _get_indices(self, indices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_images(self) -> Sequence[np.ndarray | None]:
        img = self.render("rgb_array")
        return [img] * self.num_envs

    def render(self, mode: str | None = None):
        """Draw environment 0 with :class:`uuv_marl.envs.viewer.FormationViewer`.

        Returns an (H, W, 3) uint8 array in ``rgb_array`` mode, None in ``human`` mode or if
        the viewer is unavailable.  Trails accumulate over render calls only (stepping stays
        free of drawing work)."""
        try:
            from uuv_marl.envs.viewer import FormationViewer
        except ImportError:
            return None
        sim = self.env.sim
        if self._viewer is None:
            self._viewer = FormationViewer(
                sim.paths, mode=mode or self.render_mode or "rgb_array", title=self.scenario.name
            )
            self._viewer.reset(sim.eta[0], float(sim.t[0]))
        else:
            self._viewer.record(sim.eta[0], float(sim.t[0]))
        return self._viewer.render()


def make_vec_env(scenario, n_envs: int = 8, seed: int | None = None, **kwargs) -> UUVVecEnv:
    """Convenience constructor: ``UUVVecEnv(...)`` seeded for its first reset."""
    venv = UUVVecEnv(scenario, n_envs=n_envs, seed=seed, **kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv
