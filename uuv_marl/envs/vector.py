"""Gymnasium ``VectorEnv`` over one :class:`~uuv_marl.envs.batch.BatchEnv`.

Description
    ``VehicleVectorEnv(scenario, num_envs=B·N)`` runs B copies of a scenario with N vehicles
    each in one batched simulator and shows every vehicle as one Gymnasium sub-environment,
    index ``k = b·N + i`` (environment b, vehicle i): the shared-policy view (parameter
    sharing, decentralised execution) of :class:`uuv_marl.rl.vec_env.UUVVecEnv`, but with
    Gymnasium's own vector API, so that any Gymnasium-vector client (RLlib's single-agent
    env runner, CleanRL-style scripts, skrl) steps B·N vehicles in one compiled call.
    Registered as ``uuv_marl/VehicleVector-v0`` with a ``vector_entry_point`` only::

        envs = gymnasium.make_vec("uuv_marl/VehicleVector-v0", num_envs=5 * 64,
                                  vectorization_mode="vector_entry_point",
                                  scenario="paper_disturbed_v0")

    ``num_envs`` counts vehicles and must be a multiple of the scenario's vehicle count N.

Spaces
    ``single_action_space`` ``Box(-1, 1, (3,), float32)`` (residual or direct action, as in
    :mod:`uuv_marl.residual`); ``single_observation_space`` ``Box(-10, 10, (29,), float32)``
    (the table of :mod:`uuv_marl.envs.observation`); batched spaces of shape (B·N, ·).
    Actions outside [−1, 1] are clipped; a NaN/inf action or a wrong shape raises
    ``ValueError``.

Rewards
    Per vehicle, the scenario's reward (:mod:`uuv_marl.envs.reward`), float32 (B·N,); a
    failure additionally costs ``episode.failure_penalty`` per remaining step.  With
    ``reward_scale`` s and ``reward_clip`` c the reward is ``clip(s·r, −c, c)`` (defaults
    1 and none: the scenario's reward as is), a fixed stand-in for a running reward
    normaliser for clients that have none (RLlib's PPO; :mod:`uuv_marl.rl.rllib`).
    ``reward_norm_gamma`` γ (default None: off) is that running normaliser, as in SB3's
    ``VecNormalize(norm_reward=True)``: each vehicle's discounted return
    R ← γ·R + s·r (zeroed when its episode ends) feeds one running variance over all
    vehicles (Gymnasium's ``RunningMeanStd``), and the reward is
    ``clip(s·r / sqrt(Var[R] + 1e-8), −c, c)``.  The statistics belong to the env
    instance (``return_rms``; not reset by ``reset()``); the autoreset step's 0 rewards are
    not samples.

Observation normalisation
    ``obs_norm`` (default None: off) is a fixed affine map of every observation row,
    ``clip((o − mean) / std, ±10)``, with ``{"mean": (29,), "std": (29,)}``, e.g. the
    statistics of the analytic law's own rollouts (:func:`base_law_obs_stats`): the frozen
    counterpart of SB3's ``VecNormalize(norm_obs=True)`` for clients without an observation
    normaliser.  A policy trained on it must see the same map at evaluation (the RLlib
    backend stores it in the agent's ``config.json``).

Episode end and autoreset
    A vehicle's episode ends with its environment's (all N sub-environments of environment
    b together): ``terminated`` when any of its vehicles fails, ``truncated`` at the
    scenario duration.  Autoreset is Gymnasium's ``NEXT_STEP`` mode (``metadata
    ["autoreset_mode"]``), the mode RLlib's env runners expect: the step that ends an
    episode returns its last observation; the next ``step`` ignores those sub-environments'
    actions, resets them and returns their first observation with reward 0 and
    terminated = truncated = False.

Infos
    ``{}`` on steps where no episode ended.  On a step that ends episodes, Gymnasium's
    vector-info convention (array + ``_key`` mask, masked to the finished sub-environments):
    ``failure_code`` (int, 0 = none; names in :data:`uuv_marl.sim.FAILURES`), ``episode_cost``
    (the vehicle's summed weighted costs, ≥ 0, without the failure penalty) and
    ``episode_energy_J``.

Seeding
    ``reset(seed=s)`` makes the one generator of the batch ``np.random.default_rng(s)`` (a
    list of seeds is passed to ``default_rng`` as is); ``reset()`` without a seed keeps the
    current generator (seeded from OS entropy at construction).  All randomness comes from
    it, never from the global RNG: same seed and actions ⇒ bit-identical trajectories.

Arguments
    ``scenario`` (name, path or Scenario), ``num_envs`` (B·N sub-environments), ``mode``
    (``"residual"`` | ``"direct"`` | ``"reference"``), ``alpha``, ``controller``
    (``"paper"`` | ``"pid"``), ``gains`` (packed gains of a tuned analytic law),
    ``overrides`` (dotted scenario overrides, e.g. ``{"sim.duration": 1.0}``),
    ``reward_scale`` (> 0, default 1), ``reward_clip`` (> 0 or None, default None) and
    ``reward_norm_gamma`` (in (0, 1] or None, default None), ``obs_norm`` (None or
    ``{"mean", "std"}``, default None).

Grouped by environment
    :class:`GroupedVehicleVectorEnv` is the same simulator with one sub-environment per
    environment (``num_envs`` = B; obs (N, 29), action (N, 3), reward = the mean over the
    vehicles, per-vehicle rewards in the infos' ``vehicle_reward``), for clients that pay a
    cost per sub-environment (RLlib's env runner, :mod:`uuv_marl.rl.rllib_grouped`).

Version History
    v0: initial version.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers.utils import RunningMeanStd

from uuv_marl.envs.batch import BatchEnv
from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM
from uuv_marl.residual import MODES
from uuv_marl.scenario import Scenario, load_scenario
from uuv_marl.validators import _num, _pos

__all__ = [
    "VehicleVectorEnv",
    "GroupedVehicleVectorEnv",
    "ENV_ID",
    "make_vehicle_vector_env",
    "base_law_obs_stats",
    "check_obs_norm",
    "ObsMap",
]

#: Gymnasium id registered by ``import uuv_marl`` (``vector_entry_point`` only).
ENV_ID = "uuv_marl/VehicleVector-v0"

try:  # gymnasium >= 1.1
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP = AutoresetMode.NEXT_STEP
except ImportError:  # pragma: no cover - older gymnasium: next-step is the only mode
    _NEXT_STEP = "NextStep"


class VehicleVectorEnv(gymnasium.vector.VectorEnv):
    """B batched environments × N vehicles = B·N Gymnasium sub-environments (module doc)."""

    metadata = {"autoreset_mode": _NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str = "paper_disturbed_v0",
        num_envs: int | None = None,
        mode: str = "residual",
        alpha: float = 1.0,
        controller: str = "paper",
        gains: np.ndarray | None = None,
        overrides: dict | None = None,
        render_mode: str | None = None,
        reward_scale: float = 1.0,
        reward_clip: float | None = None,
        reward_norm_gamma: float | None = None,
        obs_norm: dict | None = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode: VehicleVectorEnv does not render, got {render_mode!r}")
        if mode not in MODES:
            raise ValueError(f"mode: unknown {mode!r}; allowed: {sorted(MODES)}")
        sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
        if overrides:
            sc = sc.replace(**overrides)
        n = sc.n_vehicles
        if num_envs is None:
            num_envs = n
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < n
            or num_envs % n
        ):
            raise ValueError(
                f"num_envs: the number of vehicle sub-environments must be a positive multiple "
                f"of the scenario's {n} vehicles ({sc.name!r}), got {num_envs!r}"
            )
        self.reward_scale = _pos(reward_scale, "reward_scale")
        self.reward_clip = None if reward_clip is None else _pos(reward_clip, "reward_clip")
        self.reward_norm_gamma = (
            None
            if reward_norm_gamma is None
            else _num(reward_norm_gamma, "reward_norm_gamma", gt=0.0, le=1.0)
        )
        self.env = BatchEnv(
            sc, batch_size=int(num_envs) // n, mode=mode, alpha=alpha, controller=controller,
            gains=gains,
        )  # fmt: skip
        self.B, self.N = self.env.B, self.env.N
        self.scenario = self.env.scenario
        self.mode = mode
        self.num_envs = self.B * self.N
        self.render_mode = None
        clip = self.env.obs_clip
        self.single_observation_space = gymnasium.spaces.Box(
            -clip, clip, (self.env.obs_dim,), np.float32
        )
        self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rng = np.random.default_rng()
        self._autoreset = np.zeros(self.B, dtype=bool)
        self._started = False
        self._obs_map = None if obs_norm is None else ObsMap(obs_norm, self.env.obs_dim)
        self.obs_norm = None if self._obs_map is None else self._obs_map.stats
        #: running variance of the discounted returns (``reward_norm_gamma``), or None
        self.return_rms = None if self.reward_norm_gamma is None else RunningMeanStd()
        self._ret = np.zeros((self.B, self.N))

    @property
    def rng(self) -> np.random.Generator:
        """The generator used for resets and steps."""
        return self._rng

    def reset(self, *, seed=None, options: dict | None = None):
        """Reset every environment; returns ``(obs (B·N, 29) float32, {})``."""
        if options:
            raise ValueError(f"reset: options are not supported, got {sorted(options)}")
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs = self.env.reset(self._rng)
        self._autoreset[:] = False
        self._ret[:] = 0.0
        self._started = True
        return self._normalize_obs(obs.reshape(self.observation_space.shape)), {}

    def step(self, actions):
        """One step of every environment (module doc: NEXT_STEP autoreset)."""
        obs, rew, term_b, trunc_b, infos = self._step_envs(actions)
        n = self.N
        return obs, rew.reshape(-1), np.repeat(term_b, n), np.repeat(trunc_b, n), infos

    def _step_envs(self, actions):
        """The step shared with :class:`GroupedVehicleVectorEnv`: obs (batched space), reward
        (B, N) float32, terminated / truncated per environment (B,), vector infos."""
        if not self._started:
            raise RuntimeError(f"{type(self).__name__}.step() called before reset()")
        env = self.env
        nv = self.B * self.N
        a = np.asarray(actions)
        if a.size != nv * 3:
            raise ValueError(f"actions: expected shape {self.action_space.shape}, got {a.shape}")
        act = env.action
        np.copyto(act, a.reshape(act.shape), casting="unsafe")
        if not np.isfinite(act).all():
            bad = int(np.flatnonzero(~np.isfinite(act).reshape(nv, 3).all(1))[0])
            raise ValueError(f"actions: {self._where(bad)} has a NaN/inf action")
        _, reward, term, trunc, failure = env._step(self._rng, act)  # (checked above)
        rew = reward.astype(np.float32).reshape(self.B, self.N)
        if self.reward_scale != 1.0:
            rew *= np.float32(self.reward_scale)
        term_b = term.copy()
        trunc_b = trunc & ~term
        ar = self._autoreset
        infos: dict = {}
        if ar.any():  # finished last step: reset now, this step's results are discarded
            env.reset(self._rng, ar)
            rew[ar] = 0.0
            term_b[ar] = False
            trunc_b[ar] = False
        done = term_b | trunc_b
        if self.return_rms is not None:
            self._normalize_reward(rew, ar, done)
        if self.reward_clip is not None:
            np.clip(rew, -self.reward_clip, self.reward_clip, out=rew)
        if done.any():
            infos = self._episode_infos(done, failure)
        self._autoreset = done
        obs = env.obs.reshape(self.observation_space.shape)  # a fresh buffer: no copy needed
        return self._normalize_obs(obs), rew, term_b, trunc_b, infos

    def _normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """``obs_norm`` applied in place (module doc); obs unchanged when it is off."""
        return obs if self._obs_map is None else self._obs_map(obs)

    def _normalize_reward(self, rew: np.ndarray, autoreset: np.ndarray, done: np.ndarray):
        """``rew`` (B, N) ← rew / sqrt(Var[R] + 1e-8) in place (``reward_norm_gamma``,
        module doc); the autoreset rows (reward 0, no episode) are not samples."""
        ret = self._ret
        ret *= self.reward_norm_gamma
        ret += rew
        live = ~autoreset
        if live.any():
            self.return_rms.update(ret[live].reshape(-1))
        rew /= np.float32(np.sqrt(self.return_rms.var + 1e-8))
        ret[done] = 0.0

    def _where(self, k: int) -> str:
        """Names vehicle ``k = b·N + i`` in an error message."""
        return f"sub-environment {k}"

    def _episode_infos(self, done: np.ndarray, failure: np.ndarray) -> dict:
        """Vector infos (array + ``_key`` mask) of the vehicles whose episode ended."""
        env = self.env
        mask = np.repeat(done, self.N)
        return {
            "failure_code": np.where(mask, failure.reshape(-1), 0),
            "_failure_code": mask,
            "episode_cost": np.where(mask, env.ep_cost.sum(axis=2).reshape(-1), 0.0),
            "_episode_cost": mask,
            "episode_energy_J": np.where(mask, env.ep_energy.reshape(-1), 0.0),
            "_episode_energy_J": mask,
        }

    def close_extras(self, **kwargs) -> None:
        pass


class GroupedVehicleVectorEnv(VehicleVectorEnv):
    """B batched environments as B Gymnasium sub-environments, each carrying its N vehicles.

    The same simulator, seeding, episode ends and NEXT_STEP autoreset as
    :class:`VehicleVectorEnv`, grouped by environment: ``num_envs`` = B (not B·N),
    ``single_observation_space`` ``Box(-10, 10, (N, 29))``, ``single_action_space``
    ``Box(-1, 1, (N, 3))``; row i of an environment is vehicle i.  A client that pays a
    per-sub-environment cost (RLlib's env runner: one episode object per sub-environment)
    pays it B times per step instead of B·N times.

    Rewards: ``reward`` (B,) is the mean over the environment's vehicles (a summary, e.g.
    for RLlib's episode-return metric); the per-vehicle rewards are in every step's infos
    as ``vehicle_reward`` (B, N) float32 (mask ``_vehicle_reward`` all True), so that a
    learner can keep per-vehicle rewards (:mod:`uuv_marl.rl.rllib_grouped` does).  The
    end-of-episode infos (``failure_code``, ``episode_cost``, ``episode_energy_J``) are
    (B, N) with a (B,) mask.
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper_disturbed_v0",
        num_envs: int | None = None,
        overrides: dict | None = None,
        **kwargs,
    ):
        sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
        if overrides:
            sc = sc.replace(**overrides)
        if num_envs is None:
            num_envs = 1
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(
                f"num_envs: the number of environments (sub-environments of N vehicles each) "
                f"must be an integer >= 1, got {num_envs!r}"
            )
        super().__init__(sc, num_envs=int(num_envs) * sc.n_vehicles, **kwargs)
        self.num_envs = self.B
        n, clip = self.N, self.env.obs_clip
        self.single_observation_space = gymnasium.spaces.Box(
            -clip, clip, (n, self.env.obs_dim), np.float32
        )
        self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, (n, 3), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.B)
        self.action_space = batch_space(self.single_action_space, self.B)
        self._all = np.ones(self.B, dtype=bool)

    def step(self, actions):
        """One step of every environment; reward (B,) = mean over vehicles (class doc)."""
        obs, rew, term_b, trunc_b, infos = self._step_envs(actions)
        infos["vehicle_reward"] = rew
        infos["_vehicle_reward"] = self._all
        return obs, rew.mean(axis=1, dtype=np.float32), term_b, trunc_b, infos

    def _where(self, k: int) -> str:
        return f"sub-environment {k // self.N} (vehicle {k % self.N})"

    def _episode_infos(self, done: np.ndarray, failure: np.ndarray) -> dict:
        env = self.env
        z = ~done[:, None]
        return {
            "failure_code": np.where(z, 0, failure),
            "_failure_code": done,
            "episode_cost": np.where(z, 0.0, env.ep_cost.sum(axis=2)),
            "_episode_cost": done,
            "episode_energy_J": np.where(z, 0.0, env.ep_energy),
            "_episode_energy_J": done,
        }


def make_vehicle_vector_env(num_envs: int | None = None, **kwargs) -> VehicleVectorEnv:
    """``vector_entry_point`` of :data:`ENV_ID` (``gymnasium.make_vec`` passes ``num_envs``)."""
    kwargs.pop("max_episode_steps", None)  # truncation is the env's own (scenario duration)
    return VehicleVectorEnv(num_envs=num_envs, **kwargs)


def check_obs_norm(obs_norm, dim: int) -> dict:
    """``{"mean": [dim floats], "std": [dim floats > 0]}`` from a mapping with those keys;
    ValueError naming the bad entry otherwise."""
    if not isinstance(obs_norm, dict) or set(obs_norm) != {"mean", "std"}:
        raise ValueError(
            f"obs_norm: expected a mapping with keys 'mean' and 'std', got {obs_norm!r}"
        )
    out = {}
    for key in ("mean", "std"):
        v = np.asarray(obs_norm[key], dtype=np.float64)
        if v.shape != (dim,):
            raise ValueError(f"obs_norm.{key}: expected {dim} numbers, got shape {v.shape}")
        if not np.isfinite(v).all():
            k = int(np.flatnonzero(~np.isfinite(v))[0])
            raise ValueError(f"obs_norm.{key}: entry {k} is not finite")
        if key == "std" and not (v > 0).all():
            raise ValueError(f"obs_norm.std: entry {int(np.flatnonzero(v <= 0)[0])} must be > 0")
        out[key] = v.tolist()
    return out


class ObsMap:
    """The ``obs_norm`` map ``clip((o − mean) / std, ±OBS_CLIP)`` (module doc), one
    implementation for the env and for policies evaluated on it; ``stats`` is the checked
    ``{"mean", "std"}``.  ``__call__`` overwrites and returns its float32 argument."""

    def __init__(self, obs_norm, dim: int = OBS_DIM):
        self.stats = check_obs_norm(obs_norm, dim)
        self._mean = np.asarray(self.stats["mean"], dtype=np.float32)
        self._inv = np.float32(1.0) / np.asarray(self.stats["std"], dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs -= self._mean
        obs *= self._inv
        np.clip(obs, -OBS_CLIP, OBS_CLIP, out=obs)
        return obs


def base_law_obs_stats(
    scenario: Scenario | str,
    num_envs: int = 16,
    steps: int | None = None,
    seed: int = 0,
    overrides: dict | None = None,
    std_floor: float = 1e-2,
) -> dict:
    """``{"mean", "std"}`` (29 floats each) of the observations the analytic law itself
    produces (residual 0) in ``num_envs`` environments over ``steps`` steps (default: one
    episode), autoresets included.  An entry whose std is below ``std_floor`` is left as
    it is (mean 0, std 1): it is constant under the law (the previous residual action, 0
    for the law; the curvature of a straight path), and dividing by its std would blow up
    what the policy later sees there.  The ``obs_norm`` of a residual policy's first
    rollouts, where VecNormalize would start."""
    env = GroupedVehicleVectorEnv(scenario, num_envs=int(num_envs), overrides=overrides)
    o, _ = env.reset(seed=seed)
    a = np.zeros(env.action_space.shape, np.float32)
    rms = RunningMeanStd(shape=(env.env.obs_dim,))
    rms.update(o.reshape(-1, o.shape[-1]).astype(np.float64))
    for _ in range(int(env.env.n_steps if steps is None else steps)):
        o, *_ = env.step(a)
        rms.update(o.reshape(-1, o.shape[-1]).astype(np.float64))
    std = np.sqrt(rms.var)
    flat = std < float(std_floor)
    return {
        "mean": np.where(flat, 0.0, rms.mean).tolist(),
        "std": np.where(flat, 1.0, std).tolist(),
    }
