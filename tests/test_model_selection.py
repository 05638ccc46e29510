"""The evaluation schedule, history and best-model files shared by the trainers' callbacks
(uuv_marl.rl.model_selection; used by train.CostEvalCallback and train_mixed.SelectCallback)."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

from uuv_marl.rl import agent_files as AF  # noqa: E402
from uuv_marl.rl.model_selection import model_selection_callback  # noqa: E402


class Scripted(model_selection_callback()):
    """Scores from a list; remembers the policy parameters at each evaluation."""

    def __init__(self, scores, eval_freq, out):
        super().__init__(eval_freq, out, verbose=0)
        self.scores = list(scores)
        self.params: dict[int, dict] = {}

    def evaluate(self) -> dict:
        rec = {"timesteps": int(self.num_timesteps), "score": self.scores[len(self.history)]}
        self.history.append(rec)
        self.record_log_std()
        rec["log_std_logged"] = "train/log_std_mean" in self.logger.name_to_value
        rec["new_best"] = self.keep_if_best(rec["score"])
        self.params[rec["timesteps"]] = {
            k: v.detach().clone() for k, v in self.model.policy.state_dict().items()
        }
        return rec


def _model(normalize: bool):
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    if normalize:
        env = VecNormalize(env)
    return PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")


@pytest.mark.parametrize("normalize", [False, True])
def test_schedule_history_and_best_files(tmp_path, normalize):
    model = _model(normalize)
    cb = Scripted([3.0, 1.0, 2.0, 0.5], eval_freq=64, out=str(tmp_path))
    model.learn(total_timesteps=160, callback=cb)
    # every 64 steps, then once at the end (160 was not evaluated yet)
    assert [h["timesteps"] for h in cb.history] == [64, 128, 160]
    assert [h["new_best"] for h in cb.history] == [True, True, False]
    assert cb.best_score == 1.0 and cb.best_step == 128
    assert all(h["log_std_logged"] for h in cb.history)  # Gaussian policy: log_std logged
    assert (tmp_path / AF.BEST_MODEL).exists()
    assert (tmp_path / AF.BEST_VECNORMALIZE).exists() is normalize
    best = PPO.load(str(tmp_path / AF.BEST_MODEL), device="cpu").policy.state_dict()
    at_best, at_end = cb.params[128], cb.params[160]
    assert any(not np.array_equal(at_best[k], at_end[k]) for k in at_best)  # it trained on
    for k, v in best.items():
        np.testing.assert_array_equal(v.numpy(), at_best[k].numpy())  # the step-128 model


def test_no_periodic_evaluation_without_eval_freq_and_no_repeat_at_the_end(tmp_path):
    cb = Scripted([2.0], eval_freq=0, out=str(tmp_path))
    _model(False).learn(total_timesteps=64, callback=cb)
    assert [h["timesteps"] for h in cb.history] == [64] and cb.best_step == 64
    (tmp_path / "b").mkdir()
    cb2 = Scripted([2.0, 1.0], eval_freq=32, out=str(tmp_path / "b"))
    _model(False).learn(total_timesteps=64, callback=cb2)
    assert [h["timesteps"] for h in cb2.history] == [32, 64]  # 64 evaluated once, not twice
