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
    failure additionally costs ``episode.failure_penalty`` per remaining step.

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
    ``overrides`` (dotted scenario overrides, e.g. ``{"sim.duration": 1.0}``).

Version History
    v0: initial version.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.vector.utils import batch_space

from uuv_marl.envs.batch import BatchEnv
from uuv_marl.residual import MODES
from uuv_marl.scenario import Scenario, load_scenario

__all__ = ["VehicleVectorEnv", "ENV_ID", "make_vehicle_vector_env"]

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
        self._started = True
        return obs.reshape(self.num_envs, -1), {}

    def step(self, actions):
        """One step of every environment (module doc: NEXT_STEP autoreset)."""
        if not self._started:
            raise RuntimeError("VehicleVectorEnv.step() called before reset()")
        env = self.env
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 3) and a.size != self.num_envs * 3:
            raise ValueError(f"actions: expected shape ({self.num_envs}, 3), got {a.shape}")
        act = env.action
        np.copyto(act, a.reshape(act.shape), casting="unsafe")
        if not np.isfinite(act).all():
            bad = int(np.flatnonzero(~np.isfinite(act).reshape(self.num_envs, 3).all(1))[0])
            raise ValueError(f"actions: sub-environment {bad} has a NaN/inf action")
        _, reward, term, trunc, failure = env.step(self._rng, act)
        rew = reward.astype(np.float32).reshape(-1)
        term_b = term.copy()
        trunc_b = trunc & ~term
        ar = self._autoreset
        infos: dict = {}
        if ar.any():  # finished last step: reset now, this step's results are discarded
            env.reset(self._rng, ar)
            rew.reshape(self.B, self.N)[ar] = 0.0
            term_b[ar] = False
            trunc_b[ar] = False
        done = term_b | trunc_b
        if done.any():
            mask = np.repeat(done, self.N)
            infos = {
                "failure_code": np.where(mask, failure.reshape(-1), 0),
                "_failure_code": mask,
                "episode_cost": np.where(mask, env.ep_cost.sum(axis=2).reshape(-1), 0.0),
                "_episode_cost": mask,
                "episode_energy_J": np.where(mask, env.ep_energy.reshape(-1), 0.0),
                "_episode_energy_J": mask,
            }
        self._autoreset = done
        obs = env.obs.reshape(self.num_envs, -1)  # a fresh buffer each step: no copy needed
        return obs, rew, np.repeat(term_b, self.N), np.repeat(trunc_b, self.N), infos

    def close_extras(self, **kwargs) -> None:
        pass


def make_vehicle_vector_env(num_envs: int | None = None, **kwargs) -> VehicleVectorEnv:
    """``vector_entry_point`` of :data:`ENV_ID` (``gymnasium.make_vec`` passes ``num_envs``)."""
    kwargs.pop("max_episode_steps", None)  # truncation is the env's own (scenario duration)
    return VehicleVectorEnv(num_envs=num_envs, **kwargs)
