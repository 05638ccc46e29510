"""Model selection during SB3 training: the part shared by the trainers' evaluation callbacks.

Both :func:`uuv_marl.rl.train.train` (``CostEvalCallback``: held-out episode cost on one
scenario) and :func:`uuv_marl.rl.train_mixed.train_mixed` (``SelectCallback``: cost vs the
base law over the selection scenarios) evaluate the deterministic policy every
``eval_freq`` training steps and once at the end, keep a history of records and save the
best model.  :func:`model_selection_callback` returns that common base class; a trainer's
callback adds what it evaluates and how it scores it.  SB3 is imported on the first call.
"""

from __future__ import annotations

import functools
import os

import numpy as np

from uuv_marl.rl import agent_files as AF

__all__ = ["model_selection_callback"]


@functools.cache
def model_selection_callback() -> type:
    """The base class ``ModelSelectionCallback`` (an SB3 ``BaseCallback``)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class ModelSelectionCallback(BaseCallback):
        """Periodic evaluation that keeps the best model (SB3 EvalCallback's role).

        Calls :meth:`evaluate` once ``eval_freq`` training steps have passed since the start
        or the last evaluation (never if ``eval_freq`` <= 0), and at the end of training
        unless the last record is of the final step.  A subclass implements
        :meth:`evaluate`: it appends a record with ``"timesteps"`` to :attr:`history`, logs
        it, calls :meth:`record_log_std` and :meth:`keep_if_best` with its score (lower is
        better) and writes its files.  A subclass that needs reference runs before training
        does them in ``_on_training_start`` and then calls this class's.
        """

        def __init__(self, eval_freq: int, out: str, verbose: int = 1):
            super().__init__(verbose)
            self.eval_freq = int(eval_freq)
            self.out = out
            self.best_score = np.inf
            self.best_step: int | None = None
            self.history: list[dict] = []
            self._last = -np.inf

        def evaluate(self) -> dict:
            raise NotImplementedError

        def record_log_std(self) -> None:
            """Log the policy's mean log standard deviation (``train/log_std_mean``)."""
            policy = self.model.policy
            if hasattr(policy, "log_std"):
                self.logger.record("train/log_std_mean", float(policy.log_std.detach().mean()))

        def keep_if_best(self, score: float) -> bool:
            """If ``score`` beats :attr:`best_score`: remember it and the step, and save the
            model and its VecNormalize statistics as the agent's best files.  Returns True
            on a new best."""
            if not score < self.best_score:
                return False
            self.best_score = score
            self.best_step = int(self.num_timesteps)
            self.model.save(os.path.join(self.out, AF.BEST_MODEL))
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                vn.save(os.path.join(self.out, AF.BEST_VECNORMALIZE))
            return True

        def _on_training_start(self) -> None:
            self._last = self.num_timesteps

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.num_timesteps - self._last >= self.eval_freq:
                self._last = self.num_timesteps
                self.evaluate()
            return True

        def _on_training_end(self) -> None:
            if not self.history or self.history[-1]["timesteps"] != self.num_timesteps:
                self.evaluate()

    return ModelSelectionCallback
