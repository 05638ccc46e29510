"""uuv-marl: coordinated 3D path following by underactuated UUVs.

Multi-agent (PettingZoo, ``formation_v0``)::

    import uuv_marl
    env = uuv_marl.parallel_env("paper_v0")      # or uuv_marl.env() (AEC), uuv_marl.raw_env
    obs, infos = env.reset(seed=0)

Gymnasium (registered on import)::

    import gymnasium as gym
    env = gym.make("uuv_marl/PathFollowing-v0", scenario="paper_v0", vehicle=0)
    env = gym.make("uuv_marl/Formation-v0", scenario="paper_v0")
    envs = gym.make_vec("uuv_marl/VehicleVector-v0", num_envs=5 * 64)  # B·N vehicles

Everything except the Gymnasium registration is imported lazily, so ``import uuv_marl``
stays light (no numba, matplotlib or simulator until used).
"""

from __future__ import annotations

from uuv_marl._cache import guard as _cache_guard
from uuv_marl._lazy import lazy_exports

_cache_guard()  # before any kernel module is imported (see uuv_marl._cache)

__version__ = "0.1.0"

_WHERE = {
    "parallel_env": "uuv_marl.envs.parallel",
    "env": "uuv_marl.envs.parallel",
    "raw_env": "uuv_marl.envs.parallel",
    "FormationParallelEnv": "uuv_marl.envs.parallel",
    "PathFollowingEnv": "uuv_marl.envs.gym_envs",
    "FormationEnv": "uuv_marl.envs.gym_envs",
    "BatchEnv": "uuv_marl.envs.batch",
    "record_episode": "uuv_marl.envs.viewer",
    "save_episode_gif": "uuv_marl.envs.viewer",
    "load_scenario": "uuv_marl.scenario",
    "list_scenarios": "uuv_marl.scenario",
    "run_closed_loop": "uuv_marl.sim",
    "ReferenceController": "uuv_marl.control",
}
_SUBMODULES = ("formation_v0",)

__all__ = ["__version__", *_WHERE, *_SUBMODULES]

#: Gymnasium ids registered by ``import uuv_marl``.
GYM_IDS = ("uuv_marl/PathFollowing-v0", "uuv_marl/Formation-v0")
#: Gymnasium vector id (``gymnasium.make_vec`` only: B·N vehicles as sub-environments).
GYM_VECTOR_ID = "uuv_marl/VehicleVector-v0"


def _register_gym_envs() -> None:
    import gymnasium

    entry = {
        "uuv_marl/PathFollowing-v0": "uuv_marl.envs.gym_envs:PathFollowingEnv",
        "uuv_marl/Formation-v0": "uuv_marl.envs.gym_envs:FormationEnv",
    }
    for env_id, entry_point in entry.items():
        if env_id not in gymnasium.registry:
            # truncation at the scenario duration is done by the env itself
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=None)
    if GYM_VECTOR_ID not in gymnasium.registry:
        gymnasium.register(
            id=GYM_VECTOR_ID,
            entry_point=None,
            vector_entry_point="uuv_marl.envs.vector:make_vehicle_vector_env",
            max_episode_steps=None,
        )


_register_gym_envs()


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, _SUBMODULES)
