"""The speed-scheduled LOS look-ahead (docs/controller.md, "Speed-scheduled look-ahead"):
off unless asked for, unchanged below the reference speed, validated; and the limit cycle
it was made for: at v_D = 3.48 m/s the tuned law porpoises on four of ten vehicles of one
mixed_v1_turns draw, and ε × 1.5 on both axes ends it (agent README, "Round 22")."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.control import layout as L
from uuv_marl.distribution import load_distribution
from uuv_marl.rl.tune import apply_gains, los_speed_factor

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "agents/generalist/scripts"))


def _law(**extra):
    g = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    z = json.loads((ROOT / "agents/tuned/mixed_v1_zone4.json").read_text())["gains"]
    return {**g, **z, **extra}


def test_factor_is_one_below_the_reference_and_grows_with_speed():
    f = los_speed_factor(np.array([1.5, 2.5, 3.0, 3.5]), 2.5, 1.0)
    np.testing.assert_allclose(f, [1.0, 1.0, 1.2, 1.4])
    np.testing.assert_allclose(los_speed_factor([3.5], 2.5, 2.0), [1.96])
    for bad in ({"v_ref": 0.0}, {"v_ref": float("nan")}, {"power": 0.1}, {"power": 5.0}):
        kw = {"v_ref": 2.5, "power": 1.0, **bad}
        with pytest.raises(ValueError, match="los_speed"):
            los_speed_factor([3.0], kw["v_ref"], kw["power"])


def test_gains_scaled_only_with_the_key_and_only_eps():
    sc = load_distribution("mixed_v1").sample(100000)  # v_D 2.19 m/s
    base = apply_gains(sc, _law())
    same = apply_gains(sc, _law(los_speed_ref_mps=3.0))  # below v_ref: unchanged
    np.testing.assert_array_equal(base, same)
    G = apply_gains(sc, _law(los_speed_ref_mps=2.0, los_speed_power=2.0))
    f = (sc.coordination.v_D / 2.0) ** 2
    np.testing.assert_allclose(G[:, L.EPS1], base[:, L.EPS1] * f)
    np.testing.assert_allclose(G[:, L.EPS2], base[:, L.EPS2] * f)
    other = np.ones(L.NG, bool)
    other[[L.EPS1, L.EPS2]] = False
    np.testing.assert_array_equal(G[:, other], base[:, other])
    with pytest.raises(ValueError, match="los_speed_power"):
        apply_gains(sc, _law(los_speed_power=2.0))
    with pytest.raises(ValueError, match="los_speed_ref_mps"):
        apply_gains(sc, _law(los_speed_ref_mps=-1.0))


def test_the_tuned_law_cycles_at_high_speed_and_a_longer_look_ahead_ends_it():
    from latch_trace import _gains, _n_large, trace
    from steady_diagnosis import _scenario

    sc, seeds = _scenario("mixed_v1_turns:200022")
    assert sc.coordination.v_D > 3.4
    law = str(ROOT / "agents/tuned/mixed_v1_zone4.json")  # round 16's law (it cycles)
    rows = trace(sc, seeds, _gains(law, []))
    cyc = [r for r in rows if r["max_abs_z1_m"] > 1.0]
    assert len(cyc) == 4
    assert all(r["max_abs_z1_m"] > 3.0 and r["max_abs_q"] >= 0.45 for r in cyc)  # at the cap
    longer = trace(sc, seeds, _gains(law, ["eps1=x1.5", "eps2=x1.5"]))
    assert _n_large(longer) == 0
    slow = sc.replace(**{"controller.rate_cap": 1.0})
    assert _n_large(trace(slow, seeds, _gains(law, []))) > 0  # a higher rate cap is no cure
