"""The grouped RLlib env path (uuv_marl.rl.rllib_grouped): one RLlib sub-environment per
environment of N vehicles, yet the same per-vehicle data and the same PPO update as the
per-vehicle sub-env path (``path="batched"``).

Skipped when ray[rllib] is not installed (``pip install 'uuv-marl[rllib]'``)."""

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="needs the rllib extra: pip install 'uuv-marl[rllib]'")

import torch  # noqa: E402
from ray.rllib.utils.metrics import NUM_ENV_STEPS_SAMPLED  # noqa: E402

from uuv_marl.rl import rllib as R  # noqa: E402
from uuv_marl.rl.rllib_grouped import GroupedEnvRunner  # noqa: E402

# 10 steps per episode; 7 env steps per sample() call, so chunks are cut mid-episode
SHORT = {"sim.duration": 0.5}


def _runner(path, seed=3, n_envs=2):
    cfg = R.build_config("paper_v0", path=path, n_envs=n_envs, seed=seed, overrides=SHORT)
    return R._runner(cfg, multi=path == "naive")


def _sample(r, calls, k):
    eps = []
    for _ in range(calls):
        eps += r.sample(num_timesteps=k, explore=True)
    return eps


def test_grouped_runner_returns_the_per_vehicle_episodes():
    """Same seed: the grouped runner's per-vehicle episode chunks are bit-identical to the
    per-vehicle sub-env runner's (observations, actions, rewards, log-probs, distribution
    inputs, episode ends), including chunks cut at sample() boundaries and episode ends."""
    out = {}
    for path in ("batched", "grouped"):
        r = _runner(path)
        out[path] = _sample(r, 4, 2 * 5 * 7)
        r.stop()
    a, b = out["batched"], out["grouped"]
    assert isinstance(_runner("grouped"), GroupedEnvRunner)
    assert len(a) == len(b) > 10
    assert any(e.is_done for e in b) and any(not e.is_done for e in b)
    # a chunk keeps its episode's id (as RLlib's): one id per vehicle episode
    assert len({(e.id_, e.t_started) for e in b}) == len(b)
    assert len({e.id_ for e in b}) == len({e.id_ for e in a})
    for x, y in zip(a, b, strict=True):
        assert (len(x), x.t_started) == (len(y), y.t_started)
        assert (x.is_terminated, x.is_truncated) == (y.is_terminated, y.is_truncated)
        assert x.is_numpy and y.is_numpy
        for get in ("get_observations", "get_actions", "get_rewards"):
            u, v = getattr(x, get)(), getattr(y, get)()
            assert u.shape == v.shape and u.dtype == v.dtype and np.array_equal(u, v), get
        for k in ("action_logp", "action_dist_inputs", "weights_seq_no"):
            u, v = x.get_extra_model_outputs(k), y.get_extra_model_outputs(k)
            assert np.array_equal(u, v), k
    assert b[0].get_observations().shape[1:] == (29,) and b[0].get_actions().shape[1:] == (3,)


def test_grouped_runner_counts_vehicle_steps():
    r = _runner("grouped", n_envs=3)
    r.get_metrics()
    eps = r.sample(num_timesteps=100, explore=True)  # 100 vehicle steps -> 20 env steps
    n = sum(len(e) for e in eps)
    assert 100 <= n < 100 + 3 * 5 and n % 5 == 0
    assert r.get_metrics()[NUM_ENV_STEPS_SAMPLED] == n
    eps = r.sample(explore=True)  # one rollout fragment of every environment
    assert sum(len(e) for e in eps) == R.DEFAULTS["rollout_fragment_length"] * 3 * 5
    r.stop()


def test_bench_sampling_paths_and_keys():
    with pytest.raises(ValueError, match="paths"):
        R.bench_sampling("paper_v0", n_envs=1, paths=("batched",))
    with pytest.raises(ValueError, match="path"):
        R.build_config("paper_v0", path="bogus")
    r = R.bench_sampling("paper_v0", n_envs=1, repeats=1, min_time=0.0, steps_per_call=2)
    assert len(r["naive_rates"]) == len(r["batched_rates"]) == len(r["vehicle_subenv_rates"]) == 1
    assert r["ratios"] == [r["batched_rates"][0] / r["naive_rates"][0]]
    assert all(x > 0 for x in r["naive_rates"] + r["batched_rates"])


def test_bench_report_keys(monkeypatch):
    """``uuv-marl bench``'s rllib keys: medians of the measured lists; the details under
    ``"rllib"`` hold scalars only (the per-vehicle sub-env path's median and ratio)."""
    from uuv_marl import bench

    def tiny(quick, repeats):
        return R.bench_sampling(
            "paper_v0", n_envs=1, repeats=repeats, min_time=0.0, steps_per_call=2
        )

    monkeypatch.setattr(bench, "bench_rllib", tiny)
    rep, spread = {}, {}
    assert bench._rllib_keys(rep, spread, True, 3) is None
    assert rep["ratio_rllib_batched_vs_naive"] == spread["ratio_rllib_batched_vs_naive"]["median"]
    assert spread["ratio_rllib_batched_vs_naive"]["n"] == 3
    d = rep["rllib"]
    assert d["n_envs"] == 1 and d["n_vehicles"] == 5 and d["steps_per_call"] == 2
    assert d["vehicle_subenv_agent_steps_per_s"] > 0 and d["ratio_vehicle_subenv_vs_naive"] > 0
    assert not any(isinstance(v, (list, dict)) for v in d.values())


@pytest.mark.slow
def test_one_ppo_iteration_identical_to_per_vehicle_path(monkeypatch):
    """One PPO iteration (sampling, GAE, two epochs of minibatch updates) from the same
    seed leaves bit-identical weights on the grouped and the per-vehicle sub-env path."""
    import os
    import shutil
    import tempfile

    import ray

    root = tempfile.mkdtemp(prefix="uuvg", dir="/tmp")  # short: Ray's socket paths
    monkeypatch.setattr(tempfile, "tempdir", root)
    hp = {"rollout_fragment_length": 32, "minibatch_size": 64, "num_epochs": 2}
    tmp = R.start_ray()
    try:
        weights, sampled = {}, {}
        for path in ("batched", "grouped"):
            cfg = R.build_config("paper_v0", path=path, n_envs=1, seed=5, overrides=SHORT, hp=hp)
            algo = cfg.build_algo()
            R.zero_init_residual(algo)
            res = algo.train()
            sampled[path] = R._sampled(res)
            m = R._learner_modules(algo)["default_policy"]
            weights[path] = {k: v.clone() for k, v in m.state_dict().items()}
            algo.stop()
    finally:
        R.stop_ray(tmp)
        left = [e for e in os.listdir(root) if e.startswith("ray")]
        shutil.rmtree(root, ignore_errors=True)
    assert not ray.is_initialized() and left == []
    assert sampled["grouped"] == sampled["batched"] == 32 * 5
    w0, w1 = weights["batched"], weights["grouped"]
    assert w0.keys() == w1.keys()
    pi_out = [k for k in w0 if k.startswith("pi.") and k.endswith("weight")][-1]
    assert w1[pi_out].abs().max() > 0  # the update moved the zero-initialised head
    assert all(torch.equal(w0[k], w1[k]) for k in w0)
