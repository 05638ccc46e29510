"""Residual reinforcement learning on top of the analytic law (SB3).

- :mod:`uuv_marl.rl.vec_env`: :class:`UUVVecEnv`, the SB3 VecEnv over one batched env
  (B environments × N vehicles = B·N sub-environments, one shared policy).
- :mod:`uuv_marl.rl.policies`: residual practice (zero-initialised action head, small
  initial log-std, critic warm-up).
- :mod:`uuv_marl.rl.train`, :mod:`uuv_marl.rl.evaluate`, :mod:`uuv_marl.rl.tune`: the
  ``uuv-marl train``, ``evaluate`` and ``tune`` commands.

Imports are lazy so that ``import uuv_marl.rl`` does not pull in torch.
"""

import os as _os

# SB3 (torch) and the numba kernels each run an OpenMP pool on the same cores; with the
# default busy-wait policy each pool spins while the other works (measured: 640 vs
# 33 000 steps/s on 2 cores).  Must be set before either OpenMP runtime starts.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__all__ = ["UUVVecEnv"]


def __getattr__(name):
    if name == "UUVVecEnv":
        from uuv_marl.rl.vec_env import UUVVecEnv

        return UUVVecEnv
    raise AttributeError(name)
