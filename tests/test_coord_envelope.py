"""Coordination envelope of the gated residual agent (uuv_marl.rl.gated, "State envelope",
the coordination item): a surge residual that widens |(D⁻¹Lγ)_i| fades out."""

import numpy as np
import pytest
from conftest import ConstantModel

pytest.importorskip("stable_baselines3")

from uuv_marl.envs.observation import IX, OBS_DIM, SCALE  # noqa: E402
from uuv_marl.rl.gated import (  # noqa: E402
    OUTPUT_STAGE_KEYS,
    GateConfig,
    GatedPolicy,
    GatedResidualWrapper,
    applied_residual,
    envelope,
)
from uuv_marl.rl.mixed_vec_env import MixedVecEnv, ScenarioListSource  # noqa: E402

CO = dict(coord_start_m=1.0, coord_stop_m=3.0)


def _obs(ce=0.0, du=0.0, n=1):
    o = np.zeros((n, OBS_DIM), dtype=np.float32)
    o[:, IX.coord_error] = np.asarray(ce) * SCALE.coord_error
    o[:, IX.u_minus_vD] = du * SCALE.u_minus_vD
    return o


def test_off_by_default_and_for_old_configs():
    cfg = GateConfig.from_dict({"e0_m": 2.0})
    assert (cfg.coord_start_m, cfg.coord_stop_m) == (0.0, 0.0)
    f = envelope(_obs(ce=50.0), np.array([[1.0, 1.0, 1.0]]), cfg)
    assert np.array_equal(f, np.ones((1, 3)))
    assert {"coord_start_m", "coord_stop_m"} <= set(OUTPUT_STAGE_KEYS)  # settable after training
    assert not cfg.envelope_on and GateConfig(**CO).envelope_on  # applied_residual runs it


@pytest.mark.parametrize(
    "ce, a_x, h",
    [(0.5, 1.0, 1.0), (1.0, 1.0, 1.0), (2.0, 1.0, 0.5), (3.0, 0.2, 0.0), (8.0, 1.0, 0.0),
     (-2.0, -1.0, 0.5), (-8.0, -0.3, 0.0),   # braking while behind widens the gap too
     (8.0, -1.0, 1.0), (-8.0, 1.0, 1.0),     # closing the gap: never limited
     (0.0, 1.0, 1.0)],
)  # fmt: skip
def test_a_surge_residual_that_widens_the_gap_fades_one_that_closes_it_never(ce, a_x, h):
    f = envelope(_obs(ce=ce), np.array([[a_x, 0.7, -0.7]]), GateConfig(**CO))
    assert f[0, 0] == pytest.approx(h, abs=1e-6)
    assert f[0, 1] == 1.0 and f[0, 2] == 1.0  # the moments are not touched


def test_combines_with_the_braking_envelope_as_a_product():
    cfg = GateConfig(du_start_mps=0.5, du_stop_mps=1.0, **CO)
    f = envelope(_obs(ce=-2.0, du=-0.75), np.array([[-1.0, 0.0, 0.0]]), cfg)
    assert f[0, 0] == pytest.approx(0.25, abs=1e-6)  # 0.5 (braking) x 0.5 (behind)


def test_beyond_the_stop_value_no_policy_output_widens_the_gap():
    """Property, for any policy output: with |(D⁻¹Lγ)_i| ≥ coord_stop the applied surge
    residual never has the sign of the coordination error; inside coord_start it is whole."""
    rng = np.random.default_rng(1)
    n = 20000
    o = _obs(ce=rng.uniform(-6.0, 6.0, n), n=n)
    ce = o[:, IX.coord_error].astype(np.float64) / SCALE.coord_error
    a = rng.uniform(-3, 3, (n, 3))
    res = applied_residual(o, a, rng.uniform(0, 1, n), GateConfig(**CO), np.ones(3))
    out = np.abs(ce) >= 3.0
    assert out.sum() > 1000 and (res[out, 0] * ce[out] <= 0.0).all()
    inside = np.abs(ce) <= 1.0
    full = applied_residual(o, a, np.ones(n), GateConfig(**CO), np.ones(3))
    assert np.array_equal(full[inside], np.clip(a[inside], -1, 1))


@pytest.mark.parametrize(
    "kw, msg",
    [({"coord_start_m": 3.0, "coord_stop_m": 1.0}, "coord_stop_m must be >"),
     ({"coord_stop_m": -1.0}, "coord_start_m and coord_stop_m")],
)  # fmt: skip
def test_config_rejects_bad_values(kw, msg):
    with pytest.raises(ValueError, match=msg):
        GateConfig(**kw)


def test_training_wrapper_and_evaluation_policy_apply_the_same_coordination_envelope():
    """The same constant action through the training wrapper and through GatedPolicy gives
    the same applied residual on a 5-vehicle scenario whose vehicles start apart."""
    cfg = GateConfig(**CO)
    raw = MixedVecEnv(ScenarioListSource(["paper_disturbed_v0"]), [5], seed=4)
    w = GatedResidualWrapper(raw, cfg)
    pol = GatedPolicy(ConstantModel([1.0, 0.5, -0.5]), None, cfg)
    pol.reset(5)
    w.reset()
    faded = 0
    for _ in range(40):
        o = raw.slots[0].obs[0].copy()
        applied = pol(o)
        w.step_async(np.tile(np.array([1.0, 0.5, -0.5], dtype=np.float32), (5, 1)))
        assert np.allclose(raw._actions, applied)
        # surge = 2 x pitch unless the coordination envelope cut the surge residual
        faded += int(((applied[:, 1] > 0) & (applied[:, 0] < 1.999 * applied[:, 1])).sum())
        w.step_wait()
    assert faded > 0  # the envelope was active on some vehicle-steps
