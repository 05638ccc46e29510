"""RLlib backend (uuv_marl.rl.rllib): a real local Ray, ``uuv-marl train --backend
rllib``, ``uuv-marl evaluate`` on the result, Ray stopped and its temp files removed.

Skipped when ray[rllib] is not installed (``pip install 'uuv-marl[rllib]'``)."""

import json
import os
import shutil
import tempfile

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="needs the rllib extra: pip install 'uuv-marl[rllib]'")

import ray  # noqa: E402

from uuv_marl.cli import main  # noqa: E402
from uuv_marl.rl import rllib as R  # noqa: E402

SHORT = ["--scenario", "paper_v0", "--duration", "2", "--n-envs", "2", "--eval-episodes", "2"]


@pytest.fixture
def ray_tmp(monkeypatch):
    """A short private temp root for Ray's session files; checked and removed after."""
    root = tempfile.mkdtemp(prefix="uuvr", dir="/tmp")
    monkeypatch.setattr(tempfile, "tempdir", root)
    yield root
    assert not ray.is_initialized()
    # start_ray's session dir ("ray*") must be gone (torch may leave its own cache here)
    left = [e for e in os.listdir(root) if e.startswith("ray")]
    shutil.rmtree(root, ignore_errors=True)
    assert left == [], f"Ray left files in its temp dir: {left}"


def test_rejects_sb3_only_options(tmp_path, capsys):
    rc = main(["train", "--backend", "rllib", "--algo", "sac", "--out", str(tmp_path / "a")])
    assert rc == 2 and "--algo sac" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse range check (uuv_marl.cli_types)
        main(["train", "--backend", "rllib", "--num-env-runners", "-1", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--num-env-runners" in err and ">= 0" in err
    with pytest.raises(ValueError, match="per_agent"):
        R.build_config("paper_v0", path="batched", per_agent=True)


def test_hyperparams_schedule_and_reward_scaling(tmp_path, capsys):
    """lr_final makes RLlib's linear [[0, lr], [T, lr_final]] schedule; reward_scale /
    reward_clip reach the vector envs; bad keys and values are refused by name."""
    h = {"lr_final": 1e-5, "reward_scale": 0.01, "reward_clip": 100.0}
    cfg = R.build_config("paper_v0", n_envs=1, hp=h, timesteps=30_000)
    assert cfg.lr == [[0, 3e-4], [30_000, 1e-5]]
    assert cfg.env_config["reward_scale"] == 0.01 and cfg.env_config["reward_clip"] == 100.0
    env = R.make_grouped_env({**cfg.env_config, "num_envs": 1})
    assert (env.reward_scale, env.reward_clip) == (0.01, 100.0)
    # the default schedule decays to 0 over train's timesteps; without them lr is constant
    assert R.build_config("paper_v0", n_envs=1).lr == 3e-4
    assert R.build_config("paper_v0", n_envs=1, timesteps=9).lr == [[0, 3e-4], [9, 0.0]]
    assert R.build_config("paper_v0", n_envs=1, hp={"lr_final": None}, timesteps=9).lr == 3e-4
    # reward_norm: the env's running normaliser with the learner's gamma, and the clip at
    # 100 after it (SB3's VecNormalize), on by default on the vector paths ...
    env_cfg = R.build_config("paper_v0", n_envs=1).env_config
    assert (env_cfg["reward_norm_gamma"], env_cfg["reward_clip"]) == (0.99, 100.0)
    off = R.build_config("paper_v0", n_envs=1, hp={"reward_norm": False, "reward_clip": None})
    assert (off.env_config["reward_norm_gamma"], off.env_config["reward_clip"]) == (None, None)
    # ... and off on the naive path, which has no normaliser (asking for one is an error)
    assert R.check_hyperparams({}, "naive")["reward_norm"] is False
    assert R.check_hyperparams({}, "naive")["reward_clip"] is None
    assert (
        R.build_config("paper_v0", path="naive", n_envs=1).env_config["reward_norm_gamma"] is None
    )
    cfg = R.build_config("paper_v0", n_envs=1, hp={"reward_norm": True, "gamma": 0.98})
    assert cfg.env_config["reward_norm_gamma"] == 0.98
    env = R.make_grouped_env({**cfg.env_config, "num_envs": 1})
    assert env.reward_norm_gamma == 0.98 and env.return_rms is not None
    with pytest.raises(ValueError, match="reward_norm: must be true or false"):
        R.check_hyperparams({"reward_norm": 1})
    # obs_norm: the analytic law's observation statistics, computed once, in the env config
    from uuv_marl.envs.vector import base_law_obs_stats

    assert R.build_config("paper_v0", n_envs=1).env_config["obs_norm"] is None
    cfg = R.build_config("paper_v0", n_envs=1, hp={"obs_norm": True}, seed=2)
    assert cfg.env_config["obs_norm"] == base_law_obs_stats("paper_v0", seed=2)
    env = R.make_grouped_env({**cfg.env_config, "num_envs": 1})
    assert env.obs_norm == cfg.env_config["obs_norm"]
    with pytest.raises(ValueError, match="obs_norm: must be true or false"):
        R.check_hyperparams({"obs_norm": "yes"})
    with pytest.raises(ValueError, match="naive PettingZoo path"):
        R.build_config("paper_v0", path="naive", hp={"obs_norm": True})
    with pytest.raises(ValueError, match="naive PettingZoo path"):
        R.build_config("paper_v0", path="naive", hp={"reward_norm": True})
    assert R.build_config("paper_v0", n_envs=1).grad_clip_by == "global_norm"
    assert R.build_config("paper_v0", n_envs=1, hp={"grad_clip_by": "norm"}).grad_clip_by == "norm"
    with pytest.raises(ValueError, match=r"grad_clip_by: must be one of \['global_norm'"):
        R.check_hyperparams({"grad_clip_by": "max"})
    with pytest.raises(ValueError, match="grad_clip: must be > 0"):
        R.check_hyperparams({"grad_clip": -1})
    with pytest.raises(ValueError, match="needs timesteps"):
        R.build_config("paper_v0", n_envs=1, hp={"lr_final": 0.0})
    with pytest.raises(ValueError, match="naive PettingZoo path"):
        R.build_config("paper_v0", path="naive", hp={"reward_scale": 0.1})
    with pytest.raises(ValueError, match=r"unknown \['bogus'\]"):
        R.check_hyperparams({"bogus": 1})
    with pytest.raises(ValueError, match=r"lr_final: must be a number in \[0, lr"):
        R.check_hyperparams({"lr_final": 1e-3})
    with pytest.raises(ValueError, match="reward_clip: must be > 0"):
        R.check_hyperparams({"reward_clip": 0})
    rc = main(["train", "--backend", "rllib", "--set", "bogus=1", "--out", str(tmp_path)])
    assert rc == 2 and "--set: RLlib hyperparameters: unknown ['bogus']" in capsys.readouterr().err


@pytest.mark.slow
def test_zero_residual_at_init(ray_tmp):
    tmp = R.start_ray()
    try:
        assert ray.is_initialized() and tmp.startswith(ray_tmp)
        algo = R.build_config("paper_v0", n_envs=1, overrides={"sim.duration": 1.0}).build_algo()
        ids = R.zero_init_residual(algo, log_std_init=-1.0)
        assert ids == ["default_policy"]
        mods = R._learner_modules(algo)
        pol = R.module_policy(mods, 5, per_agent=False)
        obs = np.random.default_rng(0).uniform(-3, 3, (10, 29)).astype(np.float32)
        assert np.array_equal(pol(obs), np.zeros((10, 3), np.float32))
        algo.stop()
    finally:
        R.stop_ray(tmp)
    assert not os.path.exists(tmp)


@pytest.mark.slow
@pytest.mark.parametrize(
    "per_agent, normed", [(False, False), (True, False), (False, True)],
    ids=["shared", "per_agent", "shared_normalised"],
)  # fmt: skip
def test_train_then_evaluate(tmp_path, ray_tmp, per_agent, normed, capsys):
    out = tmp_path / "agent"
    argv = ["train", "--backend", "rllib", *SHORT, "--timesteps", "1000", "--out", str(out)]
    if per_agent:
        argv.append("--per-agent-policies")
    if normed:  # reward and observation normalisers; evaluation must apply the same map
        argv += ["--set", "obs_norm=true", "--set", "reward_norm=true"]
    assert main(argv) == 0
    assert "trained" in capsys.readouterr().out
    assert not ray.is_initialized()  # the local Ray was shut down
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["agent_kind"] == "rllib" and cfg["per_agent_policies"] is per_agent
    assert cfg["module_ids"] == (
        [f"uuv_{i}" for i in range(5)] if per_agent else ["default_policy"]
    )
    assert cfg["timesteps"] >= 1000 and cfg["iterations"] >= 1 and cfg["status"] == "done"
    assert (cfg["obs_norm"] is not None) is normed
    assert (out / "checkpoint" / "rllib_checkpoint.json").exists()
    assert (out / "best_checkpoint").is_dir()
    h = cfg["eval"]["history"]
    assert h and h[-1]["timesteps"] == cfg["timesteps"]
    assert cfg["eval"]["best_cost"] == min(r["mean_cost"] for r in h)

    js = tmp_path / "eval.json"
    rc = main(["evaluate", "--agent", str(out), "--scenario", "paper_v0", "--duration", "2",
               "--episodes", "2", "--json", str(js), "--no-plots"])  # fmt: skip
    assert rc == 0
    assert "residual" in capsys.readouterr().out
    rep = json.loads(js.read_text())
    pol = rep["policies"]
    assert set(pol["residual"]) == set(pol["analytic"])  # same JSON keys as any agent
    assert rep["residual_agent"]["algo"] == "rllib_ppo"
    assert rep["residual_agent"]["model"].endswith("best_checkpoint")
    assert np.isfinite(pol["residual"]["mean_cost"]) and pol["residual"]["failure_rate"] == 0.0
    # the loaded best checkpoint is the policy that scored best_cost at training time:
    # re-running the training's held-out seeds reproduces that cost exactly
    from uuv_marl.rl.evaluate import run_episodes
    from uuv_marl.scenario import load_scenario

    fn, info = R.load_agent(str(out), cfg)
    sc = load_scenario("paper_v0").replace(**{"sim.duration": 2.0})
    m = run_episodes(sc, cfg["eval"]["seeds"], fn, mode=info["mode"], alpha=info["alpha"])
    assert m["mean_cost"] == cfg["eval"]["best_cost"]
    if normed:  # without the map the same modules act differently
        raw = R.module_policy(*_modules_of(out, cfg), per_agent=False)
        obs = np.random.default_rng(2).uniform(-2, 2, (10, 29)).astype(np.float32)
        assert not np.array_equal(raw(obs), fn(obs))
    obs = np.random.default_rng(1).uniform(-2, 2, (10, 29)).astype(np.float32)
    a = fn(obs)
    assert a.shape == (10, 3) and np.abs(a).max() <= 1.0


@pytest.mark.slow
def test_a_run_cut_short_leaves_a_loadable_agent(tmp_path, ray_tmp, monkeypatch):
    """config.json is written with each new best checkpoint (status "running"), so a run
    killed mid-way is still an agent directory that evaluate loads."""
    calls = {"n": 0}
    real = R._sampled

    def sampled_then_die(res):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt  # as if the user pressed Ctrl-C in the third iteration
        return real(res)

    monkeypatch.setattr(R, "_sampled", sampled_then_die)
    out = tmp_path / "agent"
    argv = ["train", "--backend", "rllib", *SHORT, "--timesteps", "100000", "--eval-freq", "1",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 130  # the CLI's "uuv-marl: interrupted"
    assert not ray.is_initialized()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["status"] == "running" and not (out / "checkpoint").exists()
    assert cfg["eval"]["best_timesteps"] == cfg["timesteps"] > 0
    monkeypatch.chdir(tmp_path)  # a relative agent path loads too (not a pyarrow URI)
    fn, info = R.load_agent("agent", cfg)
    assert info["model"].endswith("best_checkpoint")
    assert fn(np.zeros((5, 29), np.float32)).shape == (5, 3)


@pytest.mark.slow
def test_train_joins_a_running_cluster(tmp_path, capsys):
    """``ray start --head`` on 127.0.0.1 (as on a cluster's head node), then
    ``uuv-marl train --backend rllib --address HOST:PORT --num-env-runners 1`` joins it,
    trains on a remote env runner, and leaves the cluster running; ``ray stop`` ends it."""
    import socket
    import subprocess
    import sys

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    root = tempfile.mkdtemp(prefix="uuvc", dir="/tmp")
    ray_bin = os.path.join(os.path.dirname(sys.executable), "ray")
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    start = [ray_bin, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
             "--num-cpus", "2", "--include-dashboard", "false", "--temp-dir", root,
             "--disable-usage-stats"]  # fmt: skip
    subprocess.run(start, check=True, env=env, capture_output=True, timeout=120)
    try:
        out = tmp_path / "agent"
        argv = ["train", "--backend", "rllib", *SHORT, "--timesteps", "1000", "--out", str(out),
                "--address", f"127.0.0.1:{port}", "--num-env-runners", "1"]  # fmt: skip
        assert main(argv) == 0
        assert "trained" in capsys.readouterr().out
        assert not ray.is_initialized()  # the driver disconnected ...
        cfg = json.loads((out / "config.json").read_text())
        assert cfg["timesteps"] >= 1000 and cfg["num_env_runners"] == 1
        status = subprocess.run([ray_bin, "status", "--address", f"127.0.0.1:{port}"],
                                env=env, capture_output=True, text=True, timeout=60)  # fmt: skip
        assert status.returncode == 0  # ... and the cluster it joined is still up
        fn, _ = R.load_agent(str(out), cfg)
        assert fn(np.zeros((5, 29), np.float32)).shape == (5, 3)
    finally:
        subprocess.run([ray_bin, "stop", "--force"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(root, ignore_errors=True)


def _modules_of(out, cfg):
    """The RL modules of agent ``out``'s best checkpoint and its vehicle count."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    root = out / "best_checkpoint" / "learner_group" / "learner" / "rl_module"
    mods = {mid: RLModule.from_checkpoint(str(root / mid)) for mid in cfg["module_ids"]}
    return mods, int(cfg["n_vehicles"])


#: The CPU that wrote agents/rllib_ppo's report (vendor, torch CPU capability).
RLLIB_REPORT_CPU = ("AuthenticAMD", "AVX2")


@pytest.mark.slow
def test_shipped_rllib_agent():
    """agents/rllib_ppo re-measured on its held-out seeds: the committed report (1e-9 on the
    CPU type that wrote it, 2e-2 elsewhere: torch's float32 kernels) and the issue-13
    target, at least 50 % below the paper-gain law."""
    from conftest import report_rel

    from uuv_marl.rl.evaluate import load_agent, run_episodes
    from uuv_marl.scenario import load_scenario

    root = os.path.join(os.path.dirname(__file__), "..", "agents", "rllib_ppo")
    with open(os.path.join(root, "eval_paper_disturbed_v0.json")) as f:
        rep = json.load(f)
    fn, info = load_agent(root)
    assert info["algo"] == "rllib_ppo" and info["model"].endswith("best_checkpoint")
    m = run_episodes(load_scenario("paper_disturbed_v0"), rep["seeds"], fn,
                     mode=info["mode"], alpha=info["alpha"])  # fmt: skip
    want = rep["policies"]["residual"]
    assert m["mean_cost"] == pytest.approx(want["mean_cost"], rel=report_rel(RLLIB_REPORT_CPU))
    analytic = rep["policies"]["analytic"]["mean_cost"]
    assert m["mean_cost"] <= 0.5 * analytic, (m["mean_cost"], analytic)
