"""Settle hold of the gated residual agent (uuv_marl.rl.gated, "Settle hold")."""

import numpy as np
import pytest
from conftest import ConstantModel

pytest.importorskip("stable_baselines3")

from uuv_marl.envs.observation import IX, OBS_DIM  # noqa: E402
from uuv_marl.rl.gated import (  # noqa: E402
    OUTPUT_STAGE_KEYS,
    FeatureState,
    GateConfig,
    GatedPolicy,
    GatedResidualWrapper,
    applied_residual,
    gate,
    settle_sigma,
)
from uuv_marl.rl.mixed_vec_env import MixedVecEnv, ScenarioListSource  # noqa: E402

SETTLE = dict(settle_start=0.05, settle_stop=0.1, settle_steps=20.0)


def _obs(y1=0.0, psi=0.0, n=1):
    """Raw observations with a cross-track error y1 (m) and heading error psi (rad)."""
    o = np.zeros((n, OBS_DIM), dtype=np.float32)
    o[:, IX.y1] = y1 / 10.0
    o[:, IX.sin_psi_e] = np.sin(psi)
    o[:, IX.cos_psi_e] = np.cos(psi)
    o[:, IX.cos_theta_e] = 1.0
    return o


def test_off_by_default_and_for_old_configs():
    cfg = GateConfig.from_dict({"e0_m": 2.0})
    assert cfg.settle_stop == 0.0 and cfg.settle_steps == 200.0
    st = FeatureState(2, cfg)
    for _ in range(50):  # a constant (settled) error: without the hold nothing changes
        st.transform(_obs(y1=1.0, psi=0.3, n=2))
    assert np.array_equal(st.settle, np.ones(2))
    a = np.array([[0.5, -0.5, 0.5]])
    g = np.array([0.4])
    assert np.array_equal(applied_residual(_obs(), a, g, cfg, np.ones(3)), a * 0.4)


def test_sigma_is_the_gate_norm_of_the_deviation_from_the_filter():
    cfg = GateConfig(e0_m=2.0, phi0_rad=0.5)
    o = _obs(y1=1.0, psi=0.25)
    # against a zero filter, sigma is the gate's rho (both terms 0.5^2)
    assert settle_sigma(o, np.zeros((1, 5)), cfg)[0] == pytest.approx(np.sqrt(0.5), rel=1e-6)
    # against a filter that holds the same errors, sigma is 0
    ef = np.array([[0.0, 0.1, 0.0, 0.25, 0.0]])
    assert settle_sigma(o, ef, cfg)[0] == pytest.approx(0.0, abs=1e-6)


def test_a_settled_error_of_any_size_closes_it_a_change_reopens_it():
    cfg = GateConfig(**SETTLE)
    st = FeatureState(1, cfg)
    pol = GatedPolicy(ConstantModel([1.0, 1.0, 1.0]), None, cfg)
    pol.reset(1)
    big = _obs(y1=3.0, psi=0.4)  # rho > 1: the gate is fully open
    assert gate(big, cfg)[0] == 1.0
    f0 = st.update_settle(big).copy()
    assert f0[0] == 1.0  # episode start: the filters are 0, so the errors look unsettled
    assert np.all(pol(big) == 1.0)
    for _ in range(400):  # 20 filter time constants of the same error
        s = st.update_settle(big)
        a = pol(big)
    assert s[0] == 0.0 and np.all(a == 0.0)  # settled: exactly the law, whatever its size
    s = st.update_settle(_obs(y1=1.5, psi=0.4))  # the error jumps by 1.5 m
    assert s[0] == 1.0
    a = pol(_obs(y1=1.5, psi=0.4))
    assert np.all(a > 0.0)


def test_factor_is_linear_in_the_band():
    cfg = GateConfig(**SETTLE)
    st = FeatureState(3, cfg)
    # sigma = |dy| / e0 with the filter at 0: 0.05 -> 0, 0.075 -> 0.5, 0.1 -> 1
    o = np.concatenate([_obs(y1=2.0 * s) for s in (0.05, 0.075, 0.1)])
    np.testing.assert_allclose(st.update_settle(o), [0.0, 0.5, 1.0], atol=1e-6)


def test_reset_rows_restart_only_their_filters():
    cfg = GateConfig(**SETTLE)
    st = FeatureState(2, cfg)
    for _ in range(400):
        st.transform(_obs(y1=2.0, n=2))
    assert np.array_equal(st.settle, np.zeros(2))
    st.reset([1])
    assert st.settle[0] == 0.0 and st.settle[1] == 1.0
    assert np.all(st.err_f[1] == 0.0) and st.err_f[0, 1] == pytest.approx(0.2, rel=1e-6)
    st.transform(_obs(y1=2.0, n=2))
    assert st.settle[0] == 0.0 and st.settle[1] == 1.0


def test_training_wrapper_and_policy_apply_the_same_factor():
    # a wide band, so that in these 2 s the factor takes values strictly inside (0, 1)
    cfg = GateConfig(filter_steps=5.0, settle_start=1.0, settle_stop=2.0, settle_steps=20.0)
    raw = MixedVecEnv(ScenarioListSource(["paper_disturbed_v0"]), [5], seed=2)
    w = GatedResidualWrapper(raw, cfg)
    pol = GatedPolicy(ConstantModel([0.3, -0.2, 0.1]), None, cfg)
    pol.reset(5)
    w.reset()
    a = np.tile(np.array([0.3, -0.2, 0.1], dtype=np.float32), (5, 1))
    factors = []
    for _ in range(40):
        want = pol(raw.slots[0].obs[0].copy())
        w.step_async(a)
        np.testing.assert_allclose(raw._actions, want, rtol=0, atol=1e-12)
        factors.append(w.state.settle.copy())
        w.step_wait()
    f = np.concatenate(factors)
    assert ((f > 0.0) & (f < 1.0)).any() and (f < 0.5).any()


def test_bad_values_name_the_field_and_it_is_an_output_stage_key():
    for bad in (dict(settle_start=0.2, settle_stop=0.1), dict(settle_stop=-1.0)):
        with pytest.raises(ValueError, match="settle_stop"):
            GateConfig(**bad)
    with pytest.raises(ValueError, match="settle_steps"):
        GateConfig(settle_steps=0.5)
    with pytest.raises(ValueError, match="settle factor"):
        applied_residual(_obs(), np.ones((1, 3)), np.ones(1), GateConfig(**SETTLE), np.ones(3))
    assert {"settle_start", "settle_stop", "settle_steps"} <= set(OUTPUT_STAGE_KEYS)
    assert GateConfig.from_dict(GateConfig(**SETTLE).to_dict()) == GateConfig(**SETTLE)
