"""Residual RL: zero-initialised residual, train → evaluate through the CLI, save/load."""

import json
import os

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402

from uuv_marl.cli import main  # noqa: E402
from uuv_marl.rl.evaluate import METRIC_KEYS, load_agent, run_episodes  # noqa: E402
from uuv_marl.rl.policies import (  # noqa: E402
    CriticWarmupCallback,
    actor_parameters,
    zero_init_residual,
)
from uuv_marl.rl.train import linear_schedule, load_hyperparams  # noqa: E402
from uuv_marl.rl.tune import apply_gains, paper_gains, sample_gains  # noqa: E402
from uuv_marl.rl.vec_env import UUVVecEnv  # noqa: E402
from uuv_marl.scenario import load_scenario  # noqa: E402

HP = """\
default:
  n_envs: 2
  n_steps: 32
  batch_size: 64
  n_epochs: 1
  learning_rate: lin_3e-4
  eval_freq: 500
  eval_episodes: 2
  checkpoint_freq: 500
  policy_kwargs: {log_std_init: -0.5, net_arch: [16, 16]}
paper_disturbed_v0:
  n_timesteps: 1000
"""


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_zero_init_first_action_is_zero(algo):
    v = UUVVecEnv("paper_disturbed_v0", n_envs=1, seed=0)
    cls = {"ppo": PPO, "sac": SAC}[algo]
    model = cls("MlpPolicy", v, policy_kwargs={"log_std_init": -0.5}, device="cpu")
    zero_init_residual(model)
    obs = v.reset()
    a, _ = model.predict(obs, deterministic=True)
    assert np.all(a == 0.0)


def test_critic_warmup_freezes_actor():
    v = UUVVecEnv("paper_v0", n_envs=1, seed=0)
    model = PPO("MlpPolicy", v, n_steps=16, batch_size=16, device="cpu")
    model.set_logger(configure(None, []))
    cb = CriticWarmupCallback(10_000)
    cb.init_callback(model)
    cb.on_training_start({}, {})
    assert cb.frozen and all(not p.requires_grad for p in actor_parameters(model))
    assert all(p.requires_grad for p in model.policy.value_net.parameters())
    model.num_timesteps = 10_000
    cb.on_step()
    assert not cb.frozen and all(p.requires_grad for p in actor_parameters(model))


def test_hyperparams_and_schedule(tmp_path):
    f = tmp_path / "ppo.yml"
    f.write_text(HP)
    hp = load_hyperparams(str(f), "paper_disturbed_v0")
    assert hp["n_timesteps"] == 1000 and hp["n_envs"] == 2
    s = linear_schedule(3e-4)
    assert s(1.0) == pytest.approx(3e-4) and s(0.0) == 0.0


def test_tune_gains_respect_los_condition():
    sc = load_scenario("paper_disturbed_v0")
    rng = np.random.default_rng(0)
    base = paper_gains(sc)
    for _ in range(50):
        g = sample_gains(rng, base)
        assert g["k1"] ** 2 <= 4 * g["eps1"] and g["k2"] ** 2 <= 4 * g["eps2"]
        apply_gains(sc, g)


def test_run_episodes_same_seeds_same_result():
    a = run_episodes("paper_disturbed_v0", [1, 2], None, overrides={"sim.duration": 2.0})
    b = run_episodes("paper_disturbed_v0", [1, 2], None, overrides={"sim.duration": 2.0})
    assert a["costs"] == b["costs"]
    # episode k depends on seed k only for its initial state: reorder changes nothing there
    for key in METRIC_KEYS:
        assert np.isfinite(a[key])


def _train_eval(tmp_path, extra=()):
    hp = tmp_path / "ppo.yml"
    hp.write_text(HP)
    out = tmp_path / "agent"
    rc = main(
        ["train", "--scenario", "paper_disturbed_v0", "--algo", "ppo", "--timesteps", "1000"]
        + ["--out", str(out), "--n-envs", "2", "--seed", "1", "--hyperparams", str(hp)]
        + ["--duration", "2.0", "--no-progress", *extra]
    )
    assert rc == 0
    return out


@pytest.mark.jit_only
def test_train_evaluate_cli_smoke(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no agents/tuned/ here: analytic_tuned is skipped
    out = _train_eval(tmp_path)
    for f in ("model.zip", "vecnormalize.pkl", "best_model.zip", "config.json"):
        assert (out / f).exists(), f
    assert (out / "best_model_vecnormalize.pkl").exists()
    assert any(p.endswith(".zip") for p in os.listdir(out / "checkpoints"))
    assert os.listdir(out / "tb")
    cfg = json.loads((out / "config.json").read_text())
    for k in ("command", "hyperparams", "wall_time_s", "versions", "timesteps_per_s"):
        assert k in cfg
    assert cfg["hyperparams"]["learning_rate"] == "lin_3e-4"
    assert cfg["eval"]["analytic_cost"] > 0
    hist = cfg["eval"]["history"]
    best = min(hist, key=lambda h: h["mean_cost"])  # the first of equal costs, as kept
    assert cfg["eval"]["best_cost"] == best["mean_cost"]
    assert cfg["eval"]["best_timesteps"] == best["timesteps"]

    tuned = tmp_path / "tuned.json"
    assert main(["tune", "--scenario", "paper_disturbed_v0", "--budget", "2", "--episodes", "1"]
                + ["--duration", "2.0", "--out", str(tuned), "--no-progress"]) == 0  # fmt: skip
    assert json.loads(tuned.read_text())["name"] == "analytic_tuned"

    js = tmp_path / "eval.json"
    rc = main(
        ["evaluate", "--agent", str(out), "--scenario", "paper_disturbed_v0", "--episodes", "2"]
        + ["--seed0", "1000", "--json", str(js), "--duration", "2.0", "--tuned", str(tuned)]
        + ["--direct-agent", str(out)]
    )
    assert rc == 0
    res = json.loads(js.read_text())
    assert res["seeds"] == [1000, 1001]
    assert res["scenario"] == "paper_disturbed_v0"
    assert set(res["policies"]) == {"analytic", "analytic_tuned", "residual", "direct"}
    for m in res["policies"].values():
        for k in METRIC_KEYS:
            assert np.isfinite(m[k]), k
        assert len(m["costs"]) == 2
    assert (tmp_path / "eval_error_traces.png").exists()
    assert (tmp_path / "eval_costs.png").exists()

    # save -> load -> identical deterministic actions
    fn1, info = load_agent(str(out))
    fn2, _ = load_agent(str(out))
    obs = np.random.default_rng(0).normal(size=(10, 29)).astype(np.float32)
    np.testing.assert_array_equal(fn1(obs), fn2(obs))
    assert info["vecnormalize"] is True

    # resume from a checkpoint
    ckpt = sorted(p for p in os.listdir(out / "checkpoints") if p.endswith(".zip"))[0]
    out2 = tmp_path / "resumed"
    rc = main(
        ["train", "--scenario", "paper_disturbed_v0", "--timesteps", "500", "--out", str(out2)]
        + ["--hyperparams", str(tmp_path / "ppo.yml"), "--duration", "2.0", "--no-progress"]
        + ["--resume", str(out / "checkpoints" / ckpt), "--n-envs", "2"]
    )
    assert rc == 0
    assert json.loads((out2 / "config.json").read_text())["timesteps"] > 1000


def test_save_load_identical_actions(tmp_path):
    v = UUVVecEnv("paper_v0", n_envs=1, seed=0)
    model = PPO("MlpPolicy", v, n_steps=16, batch_size=16, device="cpu")
    model.learn(32)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    obs = v.reset()
    np.testing.assert_array_equal(
        model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )


def test_cli_bad_input(capsys):
    with pytest.raises(SystemExit) as e:  # an argparse usage error (uuv_marl.cli_types)
        main(["train", "--out", "/tmp/x", "--timesteps", "0"])
    assert e.value.code == 2
    assert "argument --timesteps: must be an integer >= 1" in capsys.readouterr().err
    assert main(["tune", "--seed0", "995", "--episodes", "4"]) == 2
