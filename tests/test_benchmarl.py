"""BenchMARL task ``uuv_marl.integrations.benchmarl.FormationTask`` (``.[benchmarl]``, own venv)."""

import numpy as np
import pytest

pytest.importorskip("benchmarl")
torch = pytest.importorskip("torch")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from uuv_marl.envs.parallel import FLAT_INFO_KEYS  # noqa: E402
from uuv_marl.integrations.benchmarl import FormationTask  # noqa: E402

CYCLES = 40


def test_task_env_and_specs():
    task = FormationTask("paper_v0", {"mode": "residual", "max_cycles": CYCLES})
    env = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    check_env_specs(env, seed=0)
    assert task.group_map(env) == {"uuv": [f"uuv_{i}" for i in range(5)]}
    assert task.max_steps(env) == CYCLES
    assert set(task.observation_spec(env)["uuv"].keys()) == {"observation"}
    assert set(task.info_spec(env)["uuv"].keys()) == {"info"}
    assert set(task.info_spec(env)["uuv", "info"].keys()) == set(FLAT_INFO_KEYS)
    assert task.action_spec(env)["uuv", "action"].shape == (5, 3)
    td = env.rollout(CYCLES + 5, break_when_any_done=True)
    assert td.batch_size == (CYCLES,)  # truncated by max_cycles
    assert td["next", "truncated"][-1].all()
    assert np.isfinite(td["next", "uuv", "info", "reward_cross_track"].numpy()).all()


def test_bad_config_is_named():
    with pytest.raises(ValueError, match="continuous_actions"):
        FormationTask("paper_v0", {}).get_env_fun(1, False, 0, "cpu")
    with pytest.raises(ValueError, match="flat_info"):
        FormationTask("paper_v0", {"flat_info": False}).get_env_fun(1, True, 0, "cpu")
    with pytest.raises(ValueError, match="max_cycles"):
        FormationTask("paper_v0", {"max_cycles": 0}).get_env_fun(1, True, 0, "cpu")


def test_mappo_experiment_runs(tmp_path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = 2 * CYCLES
    cfg.on_policy_collected_frames_per_batch = CYCLES
    cfg.on_policy_n_envs_per_worker = 1
    cfg.on_policy_minibatch_size = CYCLES // 2
    cfg.on_policy_n_minibatch_iters = 1
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.save_folder = str(tmp_path)
    task = FormationTask("paper_v0", {"mode": "residual", "max_cycles": CYCLES})
    exp = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
    )
    exp.run()
    assert exp.total_frames == 2 * CYCLES
    assert exp.n_iters_performed == 2
    params = torch.cat([p.detach().flatten() for p in exp.policy.parameters()])
    assert torch.isfinite(params).all()
