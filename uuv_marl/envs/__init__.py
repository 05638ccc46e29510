"""Environments over the batched simulator (imported lazily).

- :class:`BatchEnv` — the batched core (arrays in, arrays out);
- :func:`parallel_env` / :func:`env` / :data:`raw_env` — PettingZoo parallel and AEC
  views (``formation_v0``), :class:`FormationParallelEnv`;
- :class:`PathFollowingEnv` / :class:`FormationEnv` — Gymnasium envs registered as
  ``uuv_marl/PathFollowing-v0`` and ``uuv_marl/Formation-v0``;
- :class:`VehicleVectorEnv` — Gymnasium ``VectorEnv``, B environments × N vehicles as B·N
  sub-environments (``gymnasium.make_vec("uuv_marl/VehicleVector-v0", num_envs=...)``),
  and :class:`GroupedVehicleVectorEnv` — the same grouped by environment (B
  sub-environments of N vehicles; RLlib's grouped env path);
- :class:`FormationViewer`, :func:`record_episode`, :func:`save_episode_gif` — rendering.
"""

from __future__ import annotations

from uuv_marl._lazy import lazy_exports

_WHERE = {
    "BatchEnv": "batch",
    "FormationParallelEnv": "parallel",
    "parallel_env": "parallel",
    "env": "parallel",
    "raw_env": "parallel",
    "PathFollowingEnv": "gym_envs",
    "FormationEnv": "gym_envs",
    "VehicleVectorEnv": "vector",
    "GroupedVehicleVectorEnv": "vector",
    "FormationViewer": "viewer",
    "record_episode": "viewer",
    "save_episode_gif": "viewer",
}

__all__ = list(_WHERE)


__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
