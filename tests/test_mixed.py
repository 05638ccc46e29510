"""Mixed-scenario VecEnv (uuv_marl.rl.mixed_vec_env) and the gated residual (uuv_marl.rl.gated)."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import ConstantModel

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from uuv_marl.envs.reward import TERM_NAMES  # noqa: E402
from uuv_marl.rl.episodes import run_episodes  # noqa: E402
from uuv_marl.rl.gated import (  # noqa: E402
    FEATURE_DIM,
    GateConfig,
    GatedPolicy,
    GatedResidualWrapper,
    gate,
)
from uuv_marl.rl.mixed_vec_env import (  # noqa: E402
    NORM_COST,
    MixedVecEnv,
    ScenarioListSource,
    base_law_cost,
)
from uuv_marl.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ["paper_v0", "paper_disturbed_v0", "helix3_v0", "lawnmower4_v0", "line8_v0"]
SHORT = {"sim.duration": 1.0}  # 20 steps


def _source():
    return ScenarioListSource(SCENARIOS)


def _env(seed=0, slots=(3, 4, 5, 8, 5), **kw):
    return MixedVecEnv(_source(), slot_vehicles=slots, seed=seed, **kw)


def _rollout(v, n, seed=1):
    rng = np.random.default_rng(seed)
    obs = [v.reset()]
    rews = []
    for _ in range(n):
        o, r, d, _ = v.step(rng.uniform(-1, 1, (v.num_envs, 3)).astype(np.float32))
        obs.append(o)
        rews.append(r)
    return np.stack(obs), np.stack(rews)


def test_spaces_and_mixed_n():
    v = _env()
    assert v.num_envs == 3 + 4 + 5 + 8 + 5
    obs = v.reset()
    assert obs.shape == (v.num_envs, 29) and obs.dtype == np.float32
    assert [e.N for e in v.slots] == [3, 4, 5, 8, 5]
    assert v.observation_space.contains(obs[0])


def test_unknown_n_and_bad_weights_are_rejected():
    with pytest.raises(ValueError, match="no scenario with N = 7"):
        _env(slots=(7,)).reset()
    with pytest.raises(ValueError, match="abs_error_weight"):
        _env(abs_error_weight=-1.0)
    with pytest.raises(ValueError, match="slot_vehicles"):
        _env(slots=())


@pytest.mark.jit_only
def test_same_seed_identical_different_seed_differs():
    a_obs, a_rew = _rollout(_env(seed=3, overrides=SHORT), 45)
    b_obs, b_rew = _rollout(_env(seed=3, overrides=SHORT), 45)
    c_obs, _ = _rollout(_env(seed=4, overrides=SHORT), 45)
    assert np.array_equal(a_obs, b_obs) and np.array_equal(a_rew, b_rew)
    assert not np.array_equal(a_obs, c_obs)


@pytest.mark.jit_only
def test_episode_end_infos_and_redraw_keeps_n():
    v = _env(overrides=SHORT)
    v.reset()
    zeros = np.zeros((v.num_envs, 3), dtype=np.float32)
    for t in range(20):
        obs, rew, dones, infos = v.step(zeros)
        if t < 19:
            assert not dones.any()
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (29,)
        assert set(info["episode_cost_terms"]) >= {"cross_track", "vertical", "energy"}
        assert info["scenario"] in SCENARIOS
    assert [e.N for e in v.slots] == [3, 4, 5, 8, 5]
    assert v.n_draws == 10  # 5 at reset + 5 redraws
    assert all((e.sim.steps == 0).all() for e in v.slots)
    # the two N = 5 slots draw among paper_v0 / paper_disturbed_v0 over many episodes
    for _ in range(10):
        for _ in range(20):
            v.step(zeros)
    names5 = {name for k, name, _ in v.slot_history if v.slot_vehicles[k] == 5}
    assert names5 == {"paper_v0", "paper_disturbed_v0"}


def test_termination_not_truncated():
    v = _env(overrides={"episode.max_path_distance": 1e-3})
    v.reset()
    _, _, dones, infos = v.step(np.zeros((v.num_envs, 3), dtype=np.float32))
    assert dones.all()
    assert all(i["TimeLimit.truncated"] is False and i["failure"] for i in infos)


def test_abs_error_shaping_lowers_reward_by_true_errors():
    zeros = np.zeros((22, 3), dtype=np.float32)
    a, b = _env(seed=5, slots=(3, 4, 5, 5, 5)), _env(seed=5, slots=(3, 4, 5, 5, 5),
                                                     abs_error_weight=2.0)  # fmt: skip
    a.reset(), b.reset()
    _, ra, _, _ = a.step(zeros)
    _, rb, _, _ = b.step(zeros)
    err = np.concatenate([np.abs(e.extra[0, :, 3]) + np.abs(e.extra[0, :, 4]) for e in b.slots])
    assert np.allclose(ra - rb, 2.0 * err, rtol=1e-5, atol=1e-4)
    assert (err > 0).all()


def test_coord_weight_adds_the_coordination_cost_term():
    """coord_weight c: the reward loses c times the step's coordination cost term, nothing
    else changes (the same trajectory: the shaping does not act on the plant)."""
    rng = np.random.default_rng(3)
    a, b = _env(seed=5, slots=(3, 4, 5)), _env(seed=5, slots=(3, 4, 5), coord_weight=1.5)
    a.reset(), b.reset()
    seen = 0.0
    for _ in range(40):
        act = rng.uniform(-1, 1, (12, 3)).astype(np.float32)
        oa, ra, _, _ = a.step(act)
        ob, rb, _, _ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        coord = np.concatenate([-e.terms[0, :, TERM_NAMES.index("coordination")] for e in b.slots])
        # the rewards are float32: each difference carries up to one rounding of each
        tol = 2 * np.finfo(np.float32).eps * np.maximum(np.abs(ra), np.abs(rb)) + 1e-9
        assert (np.abs((ra - rb) - 1.5 * coord) <= tol).all()
        seen = max(seen, coord.max())
    assert seen > 0  # the term was not zero throughout
    assert b.describe()["coord_weight"] == 1.5
    with pytest.raises(ValueError, match="coord_weight must be a finite number >= 0"):
        _env(seed=5, slots=(3,), coord_weight=-1.0)


def test_coord_credit_adds_the_listeners_coordination_terms():
    """coord_credit β: vehicle i's reward loses β times the coordination cost terms of the
    vehicles that receive γ_i (j with i in N_j), read from each drawn scenario's graph;
    the trajectory is unchanged.  Checked against neighbour lists walked by hand, on slots
    whose graphs include a directed one (where listeners ≠ neighbours)."""
    rng = np.random.default_rng(4)
    slots = (3, 4, 5, 8)
    a, b = _env(seed=6, slots=slots), _env(seed=6, slots=slots, coord_credit=0.7)
    a.reset(), b.reset()
    directed = [
        any(j not in nb[i] for j in range(len(nb)) for i in nb[j])
        for nb in (e.scenario.coordination.neighbours for e in b.slots)
    ]
    assert any(directed), "need a directed graph among the slots for this test to bite"
    seen = 0.0
    for _ in range(30):
        act = rng.uniform(-1, 1, (sum(slots), 3)).astype(np.float32)
        oa, ra, da, _ = a.step(act)
        ob, rb, db, _ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        assert not da.any()
        want = []
        for e in b.slots:
            cost = -e.terms[0, :, TERM_NAMES.index("coordination")]
            nb = e.scenario.coordination.neighbours
            for i in range(e.N):
                want.append(sum(cost[j] for j in range(e.N) if i in nb[j]))
        want = 0.7 * np.array(want)
        tol = 2 * np.finfo(np.float32).eps * np.maximum(np.abs(ra), np.abs(rb)) + 1e-9
        assert (np.abs((ra - rb) - want) <= tol).all()
        seen = max(seen, want.max())
    assert seen > 0
    assert b.describe()["coord_credit"] == 0.7
    with pytest.raises(ValueError, match="coord_credit must be a finite number >= 0"):
        _env(seed=5, slots=(3,), coord_credit=float("nan"))


@pytest.mark.jit_only
def test_base_cost_normalization_scales_each_slots_reward_by_its_base_law_cost():
    off, on = _env(seed=3), _env(seed=3, base_cost_normalization=True)
    o_off, r_off = _rollout(off, 30)
    o_on, r_on = _rollout(on, 30)
    # the base-law episodes never touch the VecEnv's generator: same trajectories
    assert np.array_equal(o_off, o_on)
    assert off.slot_base_cost == [None] * 5
    costs = {}
    for k, env in enumerate(on.slots):
        c = on.slot_base_cost[k]
        assert np.isfinite(c) and c > 0
        costs[env.scenario.name] = c
        rows = slice(on.offsets[k], on.offsets[k + 1])
        want = r_off[:, rows].astype(np.float64) * (NORM_COST / c)
        np.testing.assert_allclose(r_on[:, rows], want, rtol=1e-6)
    # a cheap and an expensive scenario: their rewards are brought to one scale
    assert max(costs.values()) / min(costs.values()) > 10
    assert on.describe()["base_cost_normalization"] is True


@pytest.mark.jit_only
def test_base_law_cost_is_the_analytic_laws_episode_cost():
    sc = load_scenario("paper_v0")  # deterministic: the episode seeds do not matter
    assert base_law_cost(sc, 7) == pytest.approx(run_episodes(sc, [1])["mean_cost"], rel=1e-12)
    sd = load_scenario("paper_disturbed_v0")
    c7 = base_law_cost(sd, 7)
    assert c7 == base_law_cost(sd, 7)
    assert c7 != base_law_cost(sd, 8)


def test_sb3_wrappers_accept_it():
    v = VecNormalize(VecMonitor(GatedResidualWrapper(_env(overrides=SHORT), GateConfig())))
    obs = v.reset()
    assert obs.shape == (25, FEATURE_DIM)
    for t in range(20):
        obs, rew, dones, infos = v.step(np.zeros((25, 3), dtype=np.float32))
        assert dones.all() == (t == 19)
    assert np.isfinite(obs).all() and np.isfinite(rew).all()
    assert all(i["terminal_observation"].shape == (FEATURE_DIM,) for i in infos)
    assert all("episode" in i for i in infos)  # VecMonitor's episode record


# ------------------------------------------------------------------ gate / features
def _obs_with_errors(pos, psi=0.0, th=0.0):
    o = np.zeros((1, 29), dtype=np.float32)
    o[0, 0:3] = np.asarray(pos) / 10.0
    o[0, 3], o[0, 4] = np.sin(psi), np.cos(psi)
    o[0, 5], o[0, 6] = np.sin(th), np.cos(th)
    return o


def test_gate_vanishes_quadratically_and_saturates():
    cfg = GateConfig(e0_m=2.0, phi0_rad=0.5, power=2.0)
    assert gate(_obs_with_errors([0, 0, 0]), cfg)[0] == 0.0
    g1 = gate(_obs_with_errors([0, 0.2, 0]), cfg)[0]
    g2 = gate(_obs_with_errors([0, 0.1, 0]), cfg)[0]
    assert g1 == pytest.approx(0.01) and g2 == pytest.approx(g1 / 4)
    assert gate(_obs_with_errors([0, 0, 0], psi=0.25), cfg)[0] == pytest.approx(0.25)
    assert gate(_obs_with_errors([30, 0, 0]), cfg)[0] == 1.0
    assert gate(_obs_with_errors([0, 0, 0], psi=3.0), cfg)[0] == 1.0


@pytest.mark.parametrize(
    "kw, msg",
    [({"power": 1.0}, "power"), ({"e0_m": 0.0}, "e0_m"), ({"filter_steps": 0.5}, "filter")],
)
def test_gate_config_rejects_bad_values(kw, msg):
    with pytest.raises(ValueError, match=msg):
        GateConfig(**kw)
    with pytest.raises(ValueError, match="unknown key"):
        GateConfig.from_dict({"e0": 1.0})


def test_wrapper_applies_gated_action_and_transforms_terminal_obs():
    cfg = GateConfig(e0_m=2.0)
    raw = _env(overrides=SHORT)
    w = GatedResidualWrapper(raw, cfg)
    feat = w.reset()
    assert feat.shape == (25, FEATURE_DIM)
    raw_obs = np.concatenate([e.obs[0] for e in raw.slots])
    g = gate(raw_obs, cfg)
    assert np.array_equal(feat[:, 28:31], raw_obs[:, 0:3] / 200.0)  # f = e/n after 1 update
    assert np.array_equal(feat[:, :28], raw_obs[:, :28]) and np.allclose(feat[:, 31], g)
    a = np.full((25, 3), 0.5, dtype=np.float32)
    w.step_async(a)
    assert np.allclose(raw._actions, 0.5 * g[:, None])
    w.step_wait()
    for _ in range(19):
        _, _, dones, infos = w.step(a)
    assert dones.all()
    assert all(i["terminal_observation"].shape == (FEATURE_DIM,) for i in infos)
    assert np.abs(w.state.f).max() <= np.abs(raw_obs[:, 0:3]).max() + 1.0  # restarted


def test_axis_scale_scales_the_applied_residual_in_training_and_evaluation():
    cfg = GateConfig(e0_m=2.0, axis_scale=(1.0, 0.25, 0.5))
    raw = _env(overrides=SHORT)
    w = GatedResidualWrapper(raw, cfg)
    w.reset()
    raw_obs = np.concatenate([e.obs[0] for e in raw.slots])
    g = gate(raw_obs, cfg)
    w.step_async(np.full((25, 3), -0.8, dtype=np.float32))
    assert np.allclose(raw._actions, -0.8 * g[:, None] * np.array([1.0, 0.25, 0.5]))
    pol = GatedPolicy(ConstantModel([0.4, 0.4, 0.4]), None, cfg)
    assert np.allclose(pol(raw_obs), 0.4 * g[:, None] * np.array([1.0, 0.25, 0.5]))
    # saved and loaded with the agent's config; old configs without it keep (1, 1, 1)
    assert GateConfig.from_dict(cfg.to_dict()) == cfg
    assert GateConfig.from_dict({"e0_m": 2.0}).axis_scale == (1.0, 1.0, 1.0)
    for bad in ((1.0, 1.5, 1.0), (1.0, -0.1, 1.0), (1.0, 1.0)):
        with pytest.raises(ValueError, match="axis_scale"):
            GateConfig(axis_scale=bad)


def test_policy_features_match_the_training_wrapper():
    cfg = GateConfig(filter_steps=5.0)
    raw = MixedVecEnv(ScenarioListSource(["paper_disturbed_v0"]), [5], seed=2)
    w = GatedResidualWrapper(raw, cfg)
    rec = ConstantModel([0.1, -0.2, 0.3])
    pol = GatedPolicy(rec, None, cfg)
    pol.reset(5)
    feats = [w.reset()]
    raws = [raw.slots[0].obs[0].copy()]
    for _ in range(30):
        o, _, _, _ = w.step(np.zeros((5, 3), dtype=np.float32))
        feats.append(o)
        raws.append(raw.slots[0].obs[0].copy())
    for r in raws:
        act = pol(r)
        assert np.allclose(act, np.array([0.1, -0.2, 0.3]) * gate(r, cfg)[:, None])
    assert np.array_equal(np.stack(rec.inputs), np.stack(feats))


def test_gate_keeps_the_laws_clean_steady_state():
    """A constant residual leaves a steady-state bias; gated, the law's equilibrium stays."""
    from uuv_marl.rl.evaluate import run_episodes
    from uuv_marl.rl.tune import gains_from_json
    from uuv_marl.scenario import load_scenario

    sc = load_scenario("paper_v0").replace(**{"sim.duration": 100.0})
    g = gains_from_json(sc, json.loads((ROOT / "agents/tuned/paper_disturbed_v0.json").read_text()))
    c = np.array([0.0, 0.0, 0.1])

    def ss(m):
        t = np.asarray(m["trace_t"])
        return np.nanmean(np.asarray(m["trace_cross_track"])[t >= 60])

    ungated = run_episodes(sc, [1000], lambda o: np.broadcast_to(c, (o.shape[0], 3)), gains=g,
                           traces=True)  # fmt: skip
    gated = run_episodes(sc, [1000], GatedPolicy(ConstantModel(c), None, GateConfig()), gains=g,
                         traces=True)  # fmt: skip
    assert ss(ungated) > 0.03
    assert ss(gated) < 1e-4


def test_train_mixed_writes_a_loadable_gated_agent(tmp_path):
    from uuv_marl.rl.evaluate import load_agent, run_episodes
    from uuv_marl.rl.train_mixed import train_mixed
    from uuv_marl.scenario import load_scenario

    scs = [load_scenario(n).replace(**{"sim.duration": 2.0}) for n in ("paper_v0", "helix3_v0")]
    out = tmp_path / "agent"
    cfg = train_mixed(
        scenarios=scs,
        out=str(out),
        timesteps=256,
        base_gains=str(ROOT / "agents/tuned/paper_disturbed_v0.json"),
        progress=False,
        hp_overrides={"slot_vehicles": [3, 5], "slot_repeats": 1, "n_steps": 16,
                      "batch_size": 64, "n_epochs": 1, "eval_freq": 128, "select_episodes": 1},
    )  # fmt: skip
    assert cfg["status"] == "done" and cfg["timesteps"] >= 256
    assert cfg["agent"]["kind"] == "gated_residual" and cfg["sub_envs"] == 8
    assert len(cfg["eval"]["history"]) >= 2
    for f in ("best_model.zip", "best_model_vecnormalize.pkl", "model.zip", "base_gains.json"):
        assert (out / f).exists(), f
    policy, info = load_agent(str(out))
    assert isinstance(policy, GatedPolicy) and info["kind"] == "gated_residual"
    zero = _obs_with_errors([0, 0, 0]).repeat(4, axis=0)
    policy.reset(4)
    assert np.array_equal(policy(zero), np.zeros((4, 3)))  # gate closed at zero error
    # the saved best model + VecNormalize reproduce its selection cost exactly
    from uuv_marl.rl.tune import gains_from_json

    hist = json.loads((out / "evaluations.json").read_text())["history"]
    best = next(h for h in hist if h["timesteps"] == cfg["eval"]["best_timesteps"])
    for sc, rec in zip(scs, best["per_scenario"], strict=True):
        g = gains_from_json(sc, info["base_gains"])
        m = run_episodes(sc, cfg["eval"]["episode_seeds"], policy, gains=g)
        assert m["mean_cost"] == pytest.approx(rec["mean_cost"], rel=1e-9)


def test_base_gains_resolution_order():
    from uuv_marl.rl import agent_files as AF
    from uuv_marl.rl.train import load_hyperparams
    from uuv_marl.rl.train_mixed import resolve_base_gains

    assert resolve_base_gains("x/cli.json", "mixed_v1_guards", "mixed_v1") == "x/cli.json"
    bundled = resolve_base_gains(None, "mixed_v1_guards", "mixed_v1")
    assert bundled == str(AF.bundled_tuned_file("mixed_v1_guards"))
    assert Path(bundled).exists()
    assert resolve_base_gains(None, "some/file.json", "mixed_v1") == "some/file.json"
    assert resolve_base_gains(None, None, "mixed_v1") == str(AF.bundled_tuned_file("mixed_v1"))
    assert resolve_base_gains(None, None, None) is None
    # the shipped generalist's block names the guarded law
    hp = load_hyperparams(str(AF.hyperparams_file("ppo")), "mixed_v1")
    assert resolve_base_gains(None, hp.get("base_gains"), "mixed_v1") == bundled
