"""Pitch-attitude and surge guards (uuv_marl.control.guard): off by default, exact ramps
when on; the pitch guard removes the tuned law's early pitch-limit failures on draws of
mixed_v1, the surge guard keeps the law from braking a vehicle backwards."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.control import layout as L
from uuv_marl.control.guard import pitch_guard, surge_guard
from uuv_marl.distribution import load_distribution
from uuv_marl.rl.episodes import analytic_cost
from uuv_marl.rl.tune import apply_gains, paper_gains
from uuv_marl.scenario import load_scenario


def _row(th_deg=None, w_deg=15.0, m=5000.0):
    g = np.zeros(L.NG)
    g[L.PG_TH] = np.inf if th_deg is None else math.radians(th_deg)
    g[L.PG_W] = math.radians(w_deg)
    g[L.PG_M] = m
    return g


def test_pack_gains_leaves_the_guard_off():
    G = L.pack_gains(load_scenario("paper_v0"))
    assert np.all(np.isinf(G[:, L.PG_TH])) and np.all(G[:, L.PG_M] == 0.0)
    # off: the moment passes unchanged at any pitch
    for th in (0.0, 1.0, -1.5, 1.57):
        assert pitch_guard(123.0, th, G[0]) == 123.0


@pytest.mark.parametrize("th_deg, expected", [(30.0, 100.0), (45.0, 100.0), (52.5, 100.0 - 2500.0),
                                              (60.0, 100.0 - 5000.0), (75.0, 100.0 - 5000.0),
                                              (-52.5, 100.0 + 2500.0), (-70.0, 100.0 + 5000.0)])  # fmt: skip
def test_guard_ramp(th_deg, expected):
    g = _row(45.0)
    assert pitch_guard(100.0, math.radians(th_deg), g) == pytest.approx(expected, abs=1e-9)


def test_apply_gains_validates_the_guard():
    sc = load_scenario("paper_v0")
    base = paper_gains(sc)
    G = apply_gains(sc, dict(base, pitch_guard_deg=45.0))
    assert np.allclose(G[:, L.PG_TH], math.radians(45.0))
    assert np.allclose(G[:, L.PG_W], math.radians(15.0)) and np.all(G[:, L.PG_M] == 5000.0)
    for bad in (0.0, 90.0, -10.0):
        with pytest.raises(ValueError, match="pitch_guard_deg"):
            apply_gains(sc, dict(base, pitch_guard_deg=bad))
    with pytest.raises(ValueError, match="pitch_guard_width_deg"):
        apply_gains(sc, dict(base, pitch_guard_deg=45.0, pitch_guard_width_deg=0.0))


def test_guard_off_equals_no_guard_and_far_threshold_changes_nothing():
    """A guard angle above the episode's peak pitch leaves the episode bit-identical."""
    sc = load_scenario("paper_v0")
    base = paper_gains(sc)
    a = analytic_cost(sc, [0], gains=apply_gains(sc, base))
    b = analytic_cost(sc, [0], gains=apply_gains(sc, dict(base, pitch_guard_deg=89.0)))
    assert a["costs"] == b["costs"]


# mixed_v1 draws (select seed range) where the mixed_v0 tuned gains fail by pitch limit
# within ~3 s in some episodes (found with these gains; the list is checked below)
_TUNED_V0 = {"k1": 5.943073362145859, "k2": 3.4418642368159422, "eps1": 24.526324634669887,
             "eps2": 11.759259297845407, "k3": 5.552589684066402, "k4": 1.6684436030222445,
             "K_scale": 0.3506078211373258}  # fmt: skip


@pytest.mark.jit_only
@pytest.mark.parametrize("seed", [200110, 200120, 200128])
def test_guard_removes_early_pitch_limit_failures(seed):
    sc = load_distribution("mixed_v1").sample(seed)
    eps = list(range(10000, 10004))
    off = analytic_cost(sc, eps, gains=apply_gains(sc, _TUNED_V0))
    on = analytic_cost(sc, eps, gains=apply_gains(sc, dict(_TUNED_V0, pitch_guard_deg=45.0)))
    assert off["failure_rate"] > 0 and "pitch_limit" in off["failure_causes"]
    assert on["failure_rate"] == 0.0
    assert on["mean_cost"] < 0.5 * off["mean_cost"]


# ---------------------------------------------------------------------------- surge guard
def _srow(u0=None, w=0.5, t=2000.0):
    g = np.zeros(L.NG)
    g[L.SG_U] = -np.inf if u0 is None else u0
    g[L.SG_W] = w
    g[L.SG_T] = t
    return g


def test_pack_gains_leaves_the_surge_guard_off():
    G = L.pack_gains(load_scenario("paper_v0"))
    assert np.all(np.isneginf(G[:, L.SG_U])) and np.all(G[:, L.SG_T] == 0.0)
    for u in (-5.0, -0.1, 0.0, 3.0):
        assert surge_guard(-1234.0, u, G[0]) == -1234.0


@pytest.mark.parametrize("u, tx, expected", [(1.0, -1500.0, -1500.0), (0.5, -1500.0, -1500.0),
                                             (0.25, -1500.0, 1000.0), (0.0, -1500.0, 2000.0),
                                             (-2.0, -1500.0, 2000.0), (0.25, 1800.0, 1800.0),
                                             (0.4, 300.0, 400.0)])  # fmt: skip
def test_surge_guard_ramp(u, tx, expected):
    assert surge_guard(tx, u, _srow(0.5)) == pytest.approx(expected, abs=1e-9)


def test_apply_gains_validates_the_surge_guard():
    sc = load_scenario("paper_v0")
    base = paper_gains(sc)
    G = apply_gains(sc, dict(base, surge_guard_mps=0.5))
    assert np.all(G[:, L.SG_U] == 0.5) and np.all(G[:, L.SG_W] == 0.5)
    assert np.all(G[:, L.SG_T] == 2000.0)  # tau_max of T_x
    for bad in (-0.1, 11.0, float("nan")):
        with pytest.raises(ValueError, match="surge_guard_mps"):
            apply_gains(sc, dict(base, surge_guard_mps=bad))
    with pytest.raises(ValueError, match="surge_guard_width_mps"):
        apply_gains(sc, dict(base, surge_guard_mps=0.5, surge_guard_width_mps=0.0))


def test_surge_guard_keeps_the_tuned_law_from_braking_backwards():
    """Held-out draw 900018 of mixed_v0, episode seed 1008: the mixed_v1 tuned law (total-
    speed law (26)) brakes one vehicle to u ~ -4 m/s and the episode fails; with the surge
    guard at 0.5 m/s the surge stays positive and the episode survives."""
    from uuv_marl.envs.batch import BatchEnv
    from uuv_marl.rl.episodes import STEP_SALT
    from uuv_marl.rl.tune import gains_from_json

    root = Path(__file__).resolve().parents[1]
    tuned = json.loads((root / "agents/tuned/mixed_v1.json").read_text())
    guarded = json.loads((root / "agents/tuned/mixed_v1_guards.json").read_text())
    assert guarded["gains"] == dict(tuned["gains"], surge_guard_mps=0.5)
    sc = load_distribution("mixed_v0").sample(900018)
    out = {}
    for name, data in (("tuned", tuned), ("guarded", guarded)):
        env = BatchEnv(sc, batch_size=1, mode="residual", gains=gains_from_json(sc, data))
        env.reset(np.random.default_rng(1008))
        rng = np.random.default_rng([1008, STEP_SALT])
        umin, failed = np.inf, False
        for _ in range(env.n_steps):
            _, _, term, trunc, _ = env.step(rng, np.zeros((1, env.N, 3)))
            umin = min(umin, float(env.sim.nu[0, :, 0].min()))
            if term[0] or trunc[0]:
                failed = bool(term[0])
                break
        out[name] = (umin, failed)
    assert out["tuned"][1] and out["tuned"][0] < -1.0
    assert not out["guarded"][1] and out["guarded"][0] > 0.0
