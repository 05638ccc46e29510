"""State envelope of the gated residual agent (uuv_marl.rl.gated, "State envelope")."""

import numpy as np
import pytest
from conftest import ConstantModel

pytest.importorskip("stable_baselines3")

from uuv_marl.envs.observation import IX, OBS_DIM, SCALE  # noqa: E402
from uuv_marl.rl.gated import (  # noqa: E402
    GateConfig,
    GatedPolicy,
    GatedResidualWrapper,
    applied_residual,
    envelope,
    gate,
)
from uuv_marl.rl.mixed_vec_env import MixedVecEnv, ScenarioListSource  # noqa: E402

ENV = dict(du_start_mps=0.5, du_stop_mps=1.0, rate_start_radps=0.6, rate_stop_radps=0.8)


def _obs(du=0.0, q=0.0, r=0.0, n=1):
    o = np.zeros((n, OBS_DIM), dtype=np.float32)
    o[:, IX.u_minus_vD] = du * SCALE.u_minus_vD
    o[:, IX.q] = q * SCALE.q
    o[:, IX.r] = r * SCALE.r
    return o


def test_off_by_default_and_for_old_configs():
    assert GateConfig.from_dict({"e0_m": 2.0}).du_stop_mps == 0.0
    cfg = GateConfig()
    o = _obs(du=-5.0, q=2.0, r=-2.0)
    a = np.array([[-1.0, 1.0, -1.0]])
    assert np.array_equal(envelope(o, a, cfg), np.ones((1, 3)))
    g = np.array([0.7])
    scale = np.array([1.0, 0.25, 1.0])
    assert np.array_equal(applied_residual(o, a, g, cfg, scale), a * 0.7 * scale)


@pytest.mark.parametrize(
    "du, a_x, h",
    [(0.0, -1.0, 1.0), (-0.5, -1.0, 1.0), (-0.75, -1.0, 0.5), (-1.0, -1.0, 0.0),
     (-3.0, -0.4, 0.0), (-3.0, 0.4, 1.0), (-0.9, 1.0, 1.0)],
)  # fmt: skip
def test_braking_fades_out_below_the_speed_band_accelerating_never(du, a_x, h):
    f = envelope(_obs(du=du), np.array([[a_x, 0.0, 0.0]]), GateConfig(**ENV))
    assert f[0, 0] == pytest.approx(h, abs=1e-6)
    assert f[0, 1] == 1.0 and f[0, 2] == 1.0


@pytest.mark.parametrize("axis, name", [(1, "q"), (2, "r")])
@pytest.mark.parametrize(
    "w, a, h",
    [(0.5, 1.0, 1.0), (0.7, 1.0, 0.5), (-0.7, -1.0, 0.5), (0.9, 0.3, 0.0),
     (0.9, -0.3, 1.0), (-1.5, 1.0, 1.0), (-1.5, -1.0, 0.0)],
)  # fmt: skip
def test_rotation_increasing_moments_fade_out_braking_moments_never(axis, name, w, a, h):
    act = np.zeros((1, 3))
    act[0, axis] = a
    f = envelope(_obs(**{name: w}), act, GateConfig(**ENV))
    assert f[0, axis] == pytest.approx(h, abs=1e-6)
    assert f[0, 3 - axis] == 1.0 and f[0, 0] == 1.0


def test_outside_the_envelope_no_policy_output_pushes_further_out():
    """Property, for any policy output: beyond the stop values the applied residual never
    brakes and never speeds up a rotation."""
    rng = np.random.default_rng(0)
    n = 20000
    du, q, r = rng.uniform(-3, 1, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    o = np.zeros((n, OBS_DIM), dtype=np.float32)
    o[:, IX.u_minus_vD], o[:, IX.q], o[:, IX.r] = du, q * SCALE.q, r * SCALE.r
    du, q, r = (o[:, i].astype(np.float64) / s for i, s in
                ((IX.u_minus_vD, SCALE.u_minus_vD), (IX.q, SCALE.q), (IX.r, SCALE.r)))  # fmt: skip
    a = rng.uniform(-3, 3, (n, 3))  # out of range too: clipped first
    res = applied_residual(o, a, rng.uniform(0, 1, n), GateConfig(**ENV), np.ones(3))
    assert (res[du <= -1.0, 0] >= 0.0).all()
    assert (res[np.abs(q) >= 0.8, 1] * q[np.abs(q) >= 0.8] <= 0.0).all()
    assert (res[np.abs(r) >= 0.8, 2] * r[np.abs(r) >= 0.8] <= 0.0).all()
    inside = (du >= -0.5) & (np.abs(q) <= 0.6) & (np.abs(r) <= 0.6)
    assert inside.sum() > 300
    g = np.ones(n)
    full = applied_residual(o, a, g, GateConfig(**ENV), np.ones(3))
    assert np.array_equal(full[inside], np.clip(a[inside], -1, 1))  # full authority inside


@pytest.mark.parametrize(
    "kw, msg",
    [({"du_start_mps": 1.0, "du_stop_mps": 0.5}, "du_stop_mps must be >"),
     ({"rate_start_radps": 0.8, "rate_stop_radps": 0.8}, "rate_stop_radps must be >"),
     ({"du_stop_mps": -1.0}, "du_start_mps and du_stop_mps"),
     ({"rate_stop_radps": float("nan")}, "rate_start_radps and rate_stop_radps")],
)  # fmt: skip
def test_envelope_config_rejects_bad_values(kw, msg):
    with pytest.raises(ValueError, match=msg):
        GateConfig(**kw)


@pytest.mark.parametrize(
    "d, msg",
    [({"e0_m": "2"}, r"gate e0_m must be a number, got str '2'"),
     ({"hold_start": True, "hold_stop": 0.5}, "gate hold_start must be a number, got bool"),
     ({"axis_scale": 1.0}, "gate axis_scale must be a list of 3 numbers"),
     ({"axis_scale": [1.0, "x", 1.0]}, "gate axis_scale must be a number, got str"),
     ({"e0m": 2.0}, r"unknown key\(s\) \['e0m'\]")],
)  # fmt: skip
def test_gate_config_from_dict_names_the_bad_field(d, msg):
    with pytest.raises(ValueError, match=msg):
        GateConfig.from_dict(d)
    assert GateConfig.from_dict({"e0_m": 2, "axis_scale": [1, 0.25, 1]}).axis_scale == (
        1.0, 0.25, 1.0)  # fmt: skip


def test_training_wrapper_and_evaluation_policy_apply_the_same_envelope():
    cfg = GateConfig(axis_scale=(1.0, 0.25, 1.0), **ENV)
    raw = MixedVecEnv(ScenarioListSource(["paper_disturbed_v0"]), [5], seed=3)
    w = GatedResidualWrapper(raw, cfg)
    pol = GatedPolicy(ConstantModel([-1.0, 1.0, -1.0]), None, cfg)
    pol.reset(5)
    w.reset()
    seen_fade = False
    for _ in range(60):
        o = raw.slots[0].obs[0].copy()
        expect = pol(o)
        w.step_async(np.tile([-1.0, 1.0, -1.0], (5, 1)).astype(np.float32))
        assert np.allclose(raw._actions, expect)
        g = gate(o, cfg)
        seen_fade |= bool((np.abs(expect) < 0.999 * g[:, None] * cfg.axis_scale).any())
        w.step_wait()
    assert seen_fade  # the envelope acted on this rollout


# ------------------------------------------------------------------ filtered-error gate
def test_filtered_error_gate_term_opens_on_a_persistent_offset_only():
    o = np.zeros((1, OBS_DIM), dtype=np.float32)
    o[0, 4] = o[0, 6] = 1.0  # cos psi_e = cos theta_e = 1
    o[0, 1] = 0.03  # y1 = 0.3 m
    plain = GateConfig(e0_m=2.0)
    cfg = GateConfig(e0_m=2.0, filter_m=0.5)
    assert gate(o, plain)[0] == pytest.approx((0.3 / 2.0) ** 2)
    f_new, f_old = np.array([[0.0, 0.003, 0.0]]), np.array([[0.0, 0.03, 0.0]])  # 0.03 m, 0.3 m
    assert gate(o, cfg, f_old)[0] == pytest.approx((0.3 / 2.0) ** 2 + (0.3 / 0.5) ** 2)
    assert gate(o, cfg, f_new)[0] == pytest.approx((0.3 / 2.0) ** 2 + (0.03 / 0.5) ** 2)
    o0 = o.copy()
    o0[0, 1] = 0.0
    assert gate(o0, cfg, np.zeros((1, 3)))[0] == 0.0  # the equilibrium stays closed
    with pytest.raises(ValueError, match="filt"):
        gate(o, cfg)
    with pytest.raises(ValueError, match="filter_m"):
        GateConfig(filter_m=-1.0)
    assert GateConfig.from_dict({"e0_m": 2.0}).filter_m == 0.0


def test_filtered_error_gate_matches_between_training_and_evaluation():
    cfg = GateConfig(filter_steps=5.0, filter_m=0.5, **ENV)
    raw = MixedVecEnv(ScenarioListSource(["paper_disturbed_v0"]), [5], seed=4)
    w = GatedResidualWrapper(raw, cfg)
    pol = GatedPolicy(ConstantModel([0.3, -0.2, 0.1]), None, cfg)
    pol.reset(5)
    feat = w.reset()
    for _ in range(40):
        expect = pol(raw.slots[0].obs[0].copy())
        assert np.allclose(pol.state.f, w.state.f)
        w.step_async(np.tile([0.3, -0.2, 0.1], (5, 1)).astype(np.float32))
        assert np.allclose(raw._actions, expect)
        feat, _, _, _ = w.step_wait()
    g = gate(raw.slots[0].obs[0], cfg, w.state.f)
    assert np.allclose(feat[:, -1], g)


@pytest.mark.parametrize(
    "y1, h", [(0.0, 0.0), (0.4, 0.0), (0.6, 0.0), (0.8, 0.5), (1.0, 1.0), (5.0, 1.0)]
)
def test_steady_state_hold_zeroes_the_residual_near_the_equilibrium(y1, h):
    # e0 = 2 m: ρ = |y1| / 2, so the hold band ρ 0.3 … 0.5 is |y1| 0.6 … 1.0 m
    cfg = GateConfig(e0_m=2.0, hold_start=0.3, hold_stop=0.5)
    o = _obs(n=1)
    o[:, 1] = y1 / 10.0  # obs 0-2 are the path-frame errors ÷ 10
    o[:, 4] = 1.0  # cos ψ_e = 1, sin ψ_e = 0 (obs 3, 4 = sin, cos)
    o[:, 6] = 1.0
    a = np.array([[0.3, -0.7, 1.0]])
    np.testing.assert_allclose(envelope(o, a, cfg), np.full((1, 3), h), atol=1e-6)
    g = gate(o, cfg)
    scale = np.ones(3)
    np.testing.assert_allclose(applied_residual(o, a, g, cfg, scale), a * g[:, None] * h, atol=1e-9)
    # the gate value (a policy input) does not depend on the hold
    np.testing.assert_array_equal(g, gate(o, GateConfig(e0_m=2.0)))
    with pytest.raises(ValueError, match="hold_stop must be >"):
        GateConfig(hold_start=0.5, hold_stop=0.3)
