"""Regret-prioritised draws (uuv_marl.rl.prioritized) and fine-tuning (train --set init_from)."""

import json
import pickle

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from uuv_marl.distribution import SEED_RANGES, load_distribution  # noqa: E402
from uuv_marl.rl.mixed_vec_env import BASE_COST_FLOOR, MixedVecEnv, base_law_cost  # noqa: E402
from uuv_marl.rl.prioritized import PrioritizedSource  # noqa: E402

SHORT = {"sim.duration": 1.0}  # 20 steps


@pytest.fixture(scope="module")
def dist():
    return load_distribution("mixed_v1")


def _src(dist, **kw):
    return PrioritizedSource(dist, SEED_RANGES["train"], **kw)


def test_replay_probabilities_follow_the_regret_rank_and_staleness_by_hand(dist):
    src = _src(dist, temperature=0.5, staleness=0.2)
    src.counts[3] = 10
    # regrets 0.1, 0.5, -0.3 drawn last at counts 10, 4, 9 -> ranks 2, 1, 3; staleness 0, 6, 1
    for seed, reg, last in ((11, 0.1, 10), (12, 0.5, 4), (13, -0.3, 9)):
        src.buffers.setdefault(3, {})[seed] = [reg, last]
    seeds, p = src.replay_probabilities(3)
    h = np.array([1 / 2, 1 / 1, 1 / 3]) ** 2.0
    want = 0.8 * h / h.sum() + 0.2 * np.array([0, 6, 1]) / 7
    assert seeds == [11, 12, 13]
    np.testing.assert_allclose(p, want, rtol=1e-12)
    assert p[1] > p[0] > p[2]  # the highest regret is replayed most


@pytest.mark.jit_only  # ~60 s uncompiled (scenario draws, tiny training runs)
def test_fresh_until_min_fill_then_replays_from_the_buffer(dist):
    src = _src(dist, replay_prob=1.0, min_fill=3, buffer_size=5)
    rng = np.random.default_rng(0)
    fresh = []
    for _ in range(3):
        _, s = src.draw(rng, 2)
        fresh.append(s)
        src.record(2, s, 0.0)
    assert src.n_fresh == 3 and src.n_replays == 0
    for _ in range(20):
        sc, s = src.draw(rng, 2)
        assert s in fresh and sc.n_vehicles == 2
    assert src.n_replays == 20
    never = _src(dist, replay_prob=0.0, min_fill=1)
    for _ in range(10):
        _, s = never.draw(rng, 2)
        never.record(2, s, 1.0)
    assert never.n_replays == 0 and never.n_fresh == 10


def test_a_full_buffer_evicts_the_lowest_regret_and_blow_ups_score_high(dist):
    src = _src(dist, buffer_size=3)
    for seed, reg in ((1, 0.2), (2, -0.5), (3, 0.1)):
        src.record(4, seed, reg)
    src.record(4, 4, 0.3)  # evicts seed 2 (-0.5)
    assert sorted(src.buffers[4]) == [1, 3, 4]
    src.record(4, 5, -1.0)  # the new entry is the lowest: not kept
    assert sorted(src.buffers[4]) == [1, 3, 4]
    src.record(4, 3, float("nan"))  # a re-score in place; a blow-up is replayed first
    assert src.buffers[4][3][0] == 1e6
    assert src.replay_probabilities(4)[1].argmax() == [1, 3, 4].index(3)


@pytest.mark.parametrize(
    "kw, msg",
    [
        ({"replay_prob": 1.5}, "prioritized.replay_prob must be in [0.0, 1.0]"),
        ({"temperature": 0.0}, "prioritized.temperature must be in (0.0"),
        ({"staleness": -0.1}, "prioritized.staleness must be in [0.0, 1.0]"),
        ({"buffer_size": 0}, "prioritized.buffer_size must be in [1"),
    ],
)
def test_bad_settings_name_the_field_and_range(dist, kw, msg):
    with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace("[", r"\[")):
        _src(dist, **kw)


def _run(dist, seed, steps=120):
    src = _src(dist, min_fill=2, replay_prob=0.5)
    env = MixedVecEnv(src, slot_vehicles=[2, 3], seed=seed, overrides=SHORT)
    env.reset()
    rng = np.random.default_rng(1)
    rews, infos = [], []
    for _ in range(steps):
        _, r, _, inf = env.step(rng.uniform(-1, 1, (env.num_envs, 3)).astype(np.float32))
        rews.append(r)
        infos += [x for x in inf if "regret" in x]
    return env, src, np.stack(rews), infos


@pytest.mark.jit_only
def test_mixed_vec_env_reports_each_episodes_regret_and_replays_deterministically(dist):
    env, src, rews, infos = _run(dist, seed=5)
    assert src.n_replays > 0 and src.n_fresh > 0
    # replays repeat earlier draws: fewer distinct seeds than draws
    seeds = [s for _, _, s in env.slot_history]
    assert len(set(seeds)) < len(seeds)
    # the first episode of slot 0 (N = 2), by hand: its scenario cost per vehicle (no
    # failure penalty in 20 steps) over the draw's base-law cost, minus 1
    _, name, s = env.slot_history[0]
    sc = dist.sample(s, n_vehicles=2).replace(**SHORT)
    c_base = max(base_law_cost(sc, s), BASE_COST_FLOOR)
    ep = [x for x in infos if x["scenario"] == name][:2]  # its two vehicles
    assert len(ep) == 2 and not any(x["failure"] for x in ep)
    cost = np.mean([sum(x["episode_cost_terms"].values()) for x in ep])
    assert ep[0]["regret"] == ep[1]["regret"]
    assert ep[0]["regret"] == pytest.approx(cost / c_base - 1.0, rel=1e-9)
    assert src.buffers[2][s][0] != 0.0
    # same seed: same draws (replays included) and rewards; another seed differs
    env2, src2, rews2, _ = _run(dist, seed=5)
    assert env2.slot_history == env.slot_history and np.array_equal(rews2, rews)
    assert src2.buffers == src.buffers
    env3, _, rews3, _ = _run(dist, seed=6)
    assert env3.slot_history != env.slot_history


def _tiny(tmp_path, name, **hp):
    from uuv_marl.rl.train_mixed import train_mixed

    base = {"slot_vehicles": [2, 3], "slot_repeats": 1, "n_steps": 32, "batch_size": 80,
            "n_epochs": 1, "eval_freq": 10**9, "select_scenarios": 1, "select_episodes": 1,
            "zero_init": False}  # fmt: skip
    out = tmp_path / name
    cfg = train_mixed(distribution="mixed_v1", out=str(out), timesteps=160, progress=False,
                      hp_overrides={**base, **hp})  # fmt: skip
    return out, cfg


@pytest.mark.jit_only
def test_init_from_continues_the_sources_policy_and_normalizer(tmp_path):
    from stable_baselines3 import PPO

    src, _ = _tiny(tmp_path, "src")
    # lr 0: fine-tuning must leave the source's network exactly as it was
    out, cfg = _tiny(tmp_path, "ft", init_from=str(src), learning_rate=0.0,
                     prioritized={"min_fill": 1})  # fmt: skip
    a = PPO.load(src / "best_model.zip", device="cpu").policy.state_dict()
    b = PPO.load(out / "model.zip", device="cpu").policy.state_dict()
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)

    # the normaliser statistics continue from the source's
    def count(p):
        with open(p, "rb") as f:
            return pickle.load(f).obs_rms.count

    n0, n1 = count(src / "best_model_vecnormalize.pkl"), count(out / "vecnormalize.pkl")
    assert n1 > n0 > 1
    assert cfg["training_env"]["source"]["kind"] == "prioritized"
    stats = json.loads((out / "config.json").read_text())["prioritized_stats"]
    assert stats["fresh"] == 2 and stats["replays"] == 0  # the two slots' first draws
    # with a learning rate it moves
    out2, _ = _tiny(tmp_path, "ft2", init_from=str(src), learning_rate=1e-3)
    c = PPO.load(out2 / "model.zip", device="cpu").policy.state_dict()
    assert any(not np.array_equal(a[k], c[k]) for k in a)


@pytest.mark.jit_only  # ~60 s uncompiled (scenario draws, tiny training runs)
def test_init_from_refuses_another_gate_and_a_missing_source(tmp_path):
    src, _ = _tiny(tmp_path, "src")
    with pytest.raises(ValueError, match=r"gate differs .* in e0_m \(2.0 vs 1.0\)"):
        _tiny(tmp_path, "ft", init_from=str(src), gate={"e0_m": 1.0})
    with pytest.raises(FileNotFoundError, match="init_from: .* has no best_model.zip"):
        _tiny(tmp_path, "ft", init_from=str(tmp_path / "nowhere"))
    with pytest.raises(ValueError, match=r"prioritized: unknown keys \['replay'\]"):
        _tiny(tmp_path, "ft", prioritized={"replay": 0.5})
