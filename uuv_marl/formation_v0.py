"""PettingZoo-style versioned module: ``from uuv_marl import formation_v0``.

``formation_v0.env()`` (AEC), ``formation_v0.parallel_env()`` and ``formation_v0.raw_env``
(the unwrapped parallel class); see :class:`uuv_marl.envs.parallel.FormationParallelEnv`.
"""

from uuv_marl.envs.parallel import FormationParallelEnv, env, parallel_env, raw_env

__all__ = ["env", "parallel_env", "raw_env", "FormationParallelEnv"]
