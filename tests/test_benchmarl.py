"""BenchMARL task ``uuv_marl.integrations.benchmarl.FormationTask`` and the MAPPO/IPPO run
``python -m uuv_marl.integrations.benchmarl`` (``.[benchmarl]``, own venv)."""

import json

import numpy as np
import pytest

pytest.importorskip("benchmarl")
torch = pytest.importorskip("torch")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from uuv_marl.envs.parallel import FLAT_INFO_KEYS  # noqa: E402
from uuv_marl.integrations.benchmarl import FormationTask  # noqa: E402
from uuv_marl.integrations.benchmarl.__main__ import main  # noqa: E402
from uuv_marl.integrations.benchmarl.run import (  # noqa: E402
    _EvalRecorder,
    evaluate,
    make_experiment,
)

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
    obs_dim = task.observation_spec(env)["uuv", "observation"].shape[-1]
    assert task.state_spec(env)["state"].shape == (5 * obs_dim + 1,)  # the env's state()
    td = env.rollout(CYCLES + 5, break_when_any_done=True)
    assert td.batch_size == (CYCLES,)  # truncated by max_cycles
    assert td["next", "truncated"][-1].all()
    assert np.isfinite(td["next", "uuv", "info", "reward_cross_track"].numpy()).all()
    pz = env._env
    np.testing.assert_array_equal(td["next", "state"][-1].numpy(), pz.state())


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


# Tiny budget for the run module: 3 iterations of 20 env steps on 20-step episodes.
SMALL = dict(frames_per_batch=20, minibatch_size=10, minibatch_iters=1, eval_episodes=2)


def _small(alg, tmp_path, frames=60, callbacks=None):
    return make_experiment(
        alg, "paper_disturbed_v0", frames, 3, tmp_path, max_cycles=20, callbacks=callbacks, **SMALL
    )


def test_critic_inputs(tmp_path):
    """MAPPO's critic reads the global state; IPPO's each vehicle's own observation."""
    mappo = _small("mappo", tmp_path / "m")
    ippo = _small("ippo", tmp_path / "i")
    assert list(mappo.losses["uuv"].critic_network.in_keys) == ["state"]
    assert list(ippo.losses["uuv"].critic_network.in_keys) == [("uuv", "observation")]


def test_zero_residual_is_the_analytic_law(tmp_path):
    """Untrained: deterministic action 0, the given exploration std, the analytic law's rewards."""
    exp = make_experiment(
        "mappo", "paper_disturbed_v0", 20, 3, tmp_path, max_cycles=20, init_std=0.25, **SMALL
    )
    env = exp.task.get_env_fun(1, True, 3, "cpu")()
    td = env.reset()
    with torch.no_grad():
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = exp.policy(td)
    assert torch.equal(out["uuv", "action"], torch.zeros(5, 3))
    assert torch.allclose(out["uuv", "scale"], torch.full((5, 3), 0.25), atol=1e-6)
    pol, pol_len = evaluate(exp.task, 3, 2, exp.max_steps, policy=exp.policy)
    ana, ana_len = evaluate(exp.task, 3, 2, exp.max_steps)
    assert pol == ana and pol_len == ana_len == [20, 20]
    assert pol[0] != pol[1]  # two different episodes (the env's RNG advances between them)


def test_final_eval_matches_fresh_env(tmp_path):
    """BenchMARL's static evaluation replays the episodes :func:`evaluate` compares against."""
    rec = _EvalRecorder()
    exp = _small("mappo", tmp_path, callbacks=[rec])
    exp.run()
    assert exp.total_frames == 60
    assert [e["total_frames"] for e in rec.evaluations] == [20, 60]  # first iteration, end
    final = rec.evaluations[-1]["episode_rewards"]
    mine, _ = evaluate(exp.task, 3, 2, exp.max_steps, policy=exp.policy)
    np.testing.assert_allclose(mine, final, rtol=1e-6)
    ana, _ = evaluate(exp.task, 3, 2, exp.max_steps)
    assert mine != ana  # trained for 3 iterations: no longer the analytic law


@pytest.mark.parametrize("alg", ["mappo", "ippo"])
def test_cli_writes_result(tmp_path, alg, capsys):
    out = tmp_path / alg
    argv = ["--algorithm", alg, "--scenario", "paper_disturbed_v0", "--frames", "40"]
    argv += ["--seed", "1", "--out", str(out), "--frames-per-batch", "20", "--max-cycles", "20"]
    argv += ["--minibatch-size", "10", "--minibatch-iters", "1", "--eval-episodes", "2"]
    assert main(argv) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["algorithm"] == alg and r["frames"] == 40 and r["iterations"] == 2
    assert r["eval_episodes"] == 2 and r["eval_episode_lengths"] == [20, 20]
    assert r["analytic_episode_lengths"] == [20, 20]
    assert r["policy_mean_episode_reward_per_agent"] == pytest.approx(
        np.mean(r["policy_episode_rewards"])
    )
    assert r["analytic_mean_episode_reward_per_agent"] == pytest.approx(
        np.mean(r["analytic_episode_rewards"])
    )
    assert np.isfinite(r["policy_episode_rewards"] + r["analytic_episode_rewards"]).all()
    assert r["train_wall_s"] > 0 and r["critic_input"].startswith("centralised") == (alg == "mappo")
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["frames"] == 40


@pytest.mark.parametrize(
    "extra, flag, rng",
    [
        (["--frames", "0"], "--frames", "an integer >= 1"),
        (["--frames", "40", "--lr", "0"], "--lr", "a finite number in (0, 1]"),
        (["--frames", "40", "--init-std", "-1"], "--init-std", "a finite number in (0, 10]"),
        (["--frames", "40", "--seed", "-1"], "--seed", "an integer >= 0"),
        (["--frames", "40", "--max-cycles", "0"], "--max-cycles", "an integer >= 1"),
        (["--frames", "40", "--eval-episodes", "0"], "--eval-episodes", "an integer >= 1"),
        (["--frames", "40", "--threads", "0"], "--threads", "an integer >= 1"),
    ],
)
def test_cli_bad_flag_value_is_a_usage_error(tmp_path, capsys, extra, flag, rng):
    """Single-flag ranges: argparse converters from uuv_marl.cli_types (exit status 2)."""
    argv = ["--algorithm", "mappo", "--out", str(tmp_path), "--frames-per-batch", "20"]
    argv += ["--minibatch-size", "10"] + extra
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.endswith(f"error: argument {flag}: must be {rng}, got '{extra[-1]}'"), last


@pytest.mark.parametrize(
    "extra, flag",
    [
        (["--frames", "30"], "--frames"),  # not a multiple of --frames-per-batch 20
        (["--frames", "40", "--n-envs", "3"], "--frames-per-batch"),
        (["--frames", "40", "--minibatch-size", "21"], "--minibatch-size"),
    ],
)
def test_cli_bad_combination_names_flag(tmp_path, capsys, extra, flag):
    """Checks across flags stay in make_experiment; main names the flag (exit status 2)."""
    argv = ["--algorithm", "mappo", "--out", str(tmp_path), "--frames-per-batch", "20"]
    argv += ["--minibatch-size", "10"] + extra
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {flag}: must be"), err


def test_cli_bad_scenario_and_algorithm(tmp_path, capsys):
    argv = ["--algorithm", "mappo", "--scenario", "nope_v0", "--frames", "20"]
    argv += ["--frames-per-batch", "20", "--minibatch-size", "10", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "nope_v0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--algorithm", "qmix", "--frames", "20", "--out", str(tmp_path)])
    assert "invalid choice: 'qmix'" in capsys.readouterr().err


@pytest.mark.slow
def test_mappo_smoke_full_episodes(tmp_path):
    """Two MAPPO iterations of 6000 env steps on full paper_disturbed_v0 episodes.

    277 s measured at nice 19 on the loaded 2-core machine.
    """
    argv = ["--algorithm", "mappo", "--scenario", "paper_disturbed_v0", "--frames", "12000"]
    argv += ["--seed", "0", "--out", str(tmp_path), "--eval-episodes", "2"]
    assert main(argv) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["frames"] == 12000 and r["iterations"] == 2
    assert np.isfinite(
        [r["policy_mean_episode_reward_per_agent"], r["analytic_mean_episode_reward_per_agent"]]
    ).all()
    assert all(1 <= n <= 3000 for n in r["eval_episode_lengths"])
