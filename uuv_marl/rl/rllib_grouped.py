"""RLlib's single-agent env runner over one sub-environment per *environment* (N vehicles).

The ``"grouped"`` env path of :mod:`uuv_marl.rl.rllib` (imports ray; import it only when
the ``rllib`` extra is installed).  Why: RLlib's env runner does Python work per
sub-environment and step (an episode object's ``add_env_step``, the ``on_episode_*``
callbacks, the per-item ``unbatch`` of observations and actions); over
:class:`~uuv_marl.envs.vector.VehicleVectorEnv` (one sub-environment per vehicle) that
cost is paid B·N times per step and dominates the sampling time.  Here the sub-environment
is a whole environment (:class:`~uuv_marl.envs.vector.GroupedVehicleVectorEnv`, obs
(N, 29), action (N, 3)), so it is paid B times per step.

What the learner sees is unchanged (the same algorithm as the per-vehicle path):

- :class:`GroupedObsToModule` (env-to-module connector) stacks the B observations into
  one (B·N, 29) batch, so the RL module is RLlib's default PPO module built on the
  *vehicle* spaces (obs (29,), action (3,)): one per-vehicle MLP shared by all vehicles;
  its action distribution is per vehicle (a diagonal Gaussian over 3 actions).
- :class:`UngroupVehicles` (module-to-env connector, after RLlib's ``GetActions`` and
  ``TensorToNumpy``) reshapes actions, log-probs and distribution inputs back to (B, N, ·).
- :class:`GroupedEnvRunner` (``SingleAgentEnvRunner`` subclass, set with
  ``env_runners(env_runner_cls=...)``) splits every returned episode chunk into N
  per-vehicle ``SingleAgentEpisode`` chunks with the vehicle's own observations, actions,
  log-probs and reward (``vehicle_reward`` from the env's infos).  RLlib's PPO learner
  pipeline (GAE, value targets, loss) then runs on per-vehicle episodes exactly as for
  the per-vehicle path: per-vehicle rewards, values and advantages, per-vehicle
  probability ratios.  All N vehicles of an environment end together, so each vehicle
  chunk has its environment's terminated / truncated flags.
- Steps are counted in vehicle steps: the runner reports N env steps per environment
  step (``num_env_steps_sampled``), and ``sample(num_timesteps=k)`` samples at least k
  vehicle steps, so ``train_batch_size``, ``rollout_fragment_length`` x
  ``num_envs_per_env_runner`` and the bench count the same quantity as on the
  per-vehicle path.

RLlib's own episode metrics (``episode_return_mean``, ``episode_len_mean``) are computed
on the environment episodes: the return is the mean over the vehicles of their returns
(the env's ``reward`` is the per-vehicle mean), the length is in environment steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.connectors.module_to_env import GetActions, TensorToNumpy
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.env.single_agent_episode import SingleAgentEpisode

__all__ = [
    "GroupedObsToModule",
    "UngroupVehicles",
    "GroupedEnvRunner",
    "env_to_module",
    "module_to_env",
    "split_episode",
]


def _n_vehicles(space) -> int:
    shape = getattr(space, "shape", None)
    if not shape or len(shape) != 2:
        raise ValueError(f"grouped env path: expected an (N, dim) space, got {space}")
    return int(shape[0])


class GroupedObsToModule(ConnectorV2):
    """Env-to-module connector: the B observations (N, 29) -> ``{"obs": (B·N, 29)}``
    float32 tensor (the whole env-to-module pipeline of the grouped path)."""

    def recompute_output_observation_space(self, input_observation_space, input_action_space):
        import gymnasium

        s = input_observation_space
        if s is None:
            return None
        return gymnasium.spaces.Box(s.low[0], s.high[0], s.shape[1:], s.dtype)

    def __call__(self, *, rl_module, batch, episodes, explore=None, shared_data=None, **kw):
        obs = kw.get(Columns.OBS)
        if obs is None:  # not passed by the runner: the episodes' last observations
            obs = [e.get_observations(-1) for e in episodes]
        o = np.asarray(np.stack(obs) if isinstance(obs, (list, tuple)) else obs, np.float32)
        batch[Columns.OBS] = torch.from_numpy(o.reshape(-1, o.shape[-1]))
        return batch


class UngroupVehicles(ConnectorV2):
    """Module-to-env connector: every (B·N, ...) array of the batch -> (B, N, ...)."""

    def __call__(self, *, rl_module, batch, episodes, explore=None, shared_data=None, **kw):
        n = _n_vehicles(self.input_action_space)  # the env's (N, 3)
        for k, v in batch.items():
            if isinstance(v, np.ndarray):
                batch[k] = v.reshape(-1, n, *v.shape[1:])
        return batch


def env_to_module(env=None, spaces=None, device=None):
    """``env_runners(env_to_module_connector=...)`` of the grouped path."""
    return [GroupedObsToModule()]


def module_to_env(env=None, spaces=None):
    """``env_runners(module_to_env_connector=...)`` of the grouped path."""
    return [GetActions(), TensorToNumpy(), UngroupVehicles()]


def split_episode(ep: SingleAgentEpisode, n: int, obs_space=None, act_space=None) -> list:
    """N per-vehicle episode chunks of an environment episode chunk ``ep`` (obs (N, 29),
    action (N, 3), per-vehicle rewards in the infos' ``vehicle_reward``).  Each vehicle
    gets row i of every ``extra_model_outputs`` entry whose per-step shape starts with N
    (log-prob (N,), distribution inputs (N, 6)); per-step scalars (the weights' sequence
    number) are copied.  Chunk i keeps the chunk's ``t_started`` and end flags (an
    environment's vehicles end together) and has id ``<ep.id_>_v<i>``."""
    L = len(ep)
    obs = np.asarray(ep.get_observations())  # (L+1, N, 29)
    act = np.asarray(ep.get_actions())  # (L, N, 3)
    infos = ep.get_infos()
    if L and any("vehicle_reward" not in infos[t] for t in range(1, L + 1)):
        raise ValueError("grouped env path: a step's infos lack 'vehicle_reward'")
    rew = np.stack([infos[t]["vehicle_reward"] for t in range(1, L + 1)]) if L else None
    extra: dict[str, Any] = {
        k: np.asarray(ep.get_extra_model_outputs(k)) for k in ep.extra_model_outputs
    }
    # numpy'd chunks (RLlib's default) get numpy buffers, others lists, as RLlib's own
    conv = np.ascontiguousarray if ep.is_numpy else list
    out = []
    for i in range(n):
        e = SingleAgentEpisode(
            id_=f"{ep.id_}_v{i}",
            observations=conv(obs[:, i]),
            infos=[{} for _ in range(L + 1)],
            actions=conv(act[:, i]),
            rewards=conv(rew[:, i]) if L else conv(np.zeros(0, np.float32)),
            terminated=ep.is_terminated,
            truncated=ep.is_truncated,
            extra_model_outputs={
                k: conv(v[:, i]) if v.ndim >= 2 and v.shape[1] == n else conv(v)
                for k, v in extra.items()
            },
            t_started=ep.t_started,
            len_lookback_buffer=0,
            observation_space=obs_space,
            action_space=act_space,
        )
        out.append(e)
    return out


class GroupedEnvRunner(SingleAgentEnvRunner):
    """``SingleAgentEnvRunner`` over :class:`~uuv_marl.envs.vector.GroupedVehicleVectorEnv`
    that returns per-vehicle episode chunks and counts vehicle steps (module doc)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.env is not None:
            u = self.env.unwrapped
            self.n_vehicles = _n_vehicles(u.single_action_space)
            import gymnasium

            so, sa = u.single_observation_space, u.single_action_space
            self._vehicle_spaces = (
                gymnasium.spaces.Box(so.low[0], so.high[0], so.shape[1:], so.dtype),
                gymnasium.spaces.Box(sa.low[0], sa.high[0], sa.shape[1:], sa.dtype),
            )

    def make_module(self):
        """RLlib's module, put in eval mode once: its ``forward_exploration`` switches a
        module in training mode to eval and back on every step (two walks over the
        module tree per step; the sampling module never trains)."""
        super().make_module()
        if self.module is not None:
            self.module.eval()

    def sample(self, *, num_timesteps=None, num_episodes=None, **kwargs):
        """As ``SingleAgentEnvRunner.sample``, with ``num_timesteps`` in vehicle steps;
        returns per-vehicle episode chunks."""
        n = self.n_vehicles
        if num_timesteps is not None:
            num_timesteps = -(-int(num_timesteps) // n)  # environment steps, rounded up
        eps = super().sample(num_timesteps=num_timesteps, num_episodes=num_episodes, **kwargs)
        return [v for e in eps for v in split_episode(e, n, *self._vehicle_spaces)]

    def _increase_sampled_metrics(self, num_steps, num_episodes_completed):
        # RLlib counts one step per sub-environment (here: an environment of N vehicles)
        return super()._increase_sampled_metrics(
            num_steps * self.n_vehicles, num_episodes_completed
        )
