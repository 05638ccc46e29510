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
import sys as _sys

from uuv_marl._lazy import lazy_exports as _lazy_exports

# SB3 (torch) and the numba kernels each run a thread pool on the same cores; with the
# default busy-wait policy torch's OpenMP threads spin while the kernels work (measured:
# 640 vs 33 000 steps/s on 2 cores).  OpenMP reads the policy once, when its runtime
# starts: at ``import torch``.
_OMP_PRESET = _os.environ.get("OMP_WAIT_POLICY")
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
#: True when torch was imported before this package set ``OMP_WAIT_POLICY=PASSIVE`` (and
#: the user had not set it): torch's OpenMP pool then busy-waits, and training uses one
#: torch thread instead (:func:`torch_threads`), which avoids the spinning.
OMP_POLICY_MISSED = "torch" in _sys.modules and _OMP_PRESET is None


def torch_threads(want: int) -> int:
    """The torch intra-op thread count to use for training: ``want``, or 1 (with a
    warning) when :data:`OMP_POLICY_MISSED` (torch imported before ``uuv_marl.rl``)."""
    if not OMP_POLICY_MISSED or want <= 1:
        return want
    import warnings

    warnings.warn(
        "torch was imported before uuv_marl.rl, so OMP_WAIT_POLICY=PASSIVE came too late "
        "for its OpenMP pool; training with torch.set_num_threads(1) to avoid busy-waiting "
        "threads (import uuv_marl.rl first, or export OMP_WAIT_POLICY=PASSIVE, to use "
        f"{want} threads)",
        RuntimeWarning,
        stacklevel=2,
    )
    return 1


__all__ = ["UUVVecEnv", "OMP_POLICY_MISSED", "torch_threads"]


# UUVVecEnv and every public submodule (``uuv_marl.rl.vec_env`` …) load on first access
__getattr__, __dir__ = _lazy_exports(__name__, {"UUVVecEnv": "vec_env"})
