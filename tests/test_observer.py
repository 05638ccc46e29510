"""The navigation observer of the reference law (docs/controller.md, "Navigation observer";
agent README, rounds 26 and 26b): off by default, validated, bit-identical where its noise
gate stays closed, an unbiased estimate under a constant current, a noise statistic that
reads the sensor's σ, and an estimate closer to the truth than the raw measurement."""

import json
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.control import layout as L
from uuv_marl.rl.episodes import run_episodes
from uuv_marl.rl.tune import apply_gains
from uuv_marl.scenario import load_scenario
from uuv_marl.sim import BatchSim

ROOT = Path(__file__).resolve().parent.parent
OBS = {"obs_pos_rad_s": 0.5, "obs_vel_rad_s": 0.5}


def _law(name):
    g = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    return {**g, **json.loads((ROOT / f"agents/tuned/{name}.json").read_text())["gains"]}


def _run(sc, gains, steps, seed=0):
    """BatchSim of one environment: (true η, measured η, observer estimate) per step."""
    sim = BatchSim(sc, 1, gains=gains)
    rng = np.random.default_rng(seed)
    sim.reset(rng)
    true, meas, est = [], [], []
    for _ in range(steps):
        sim.step(rng)
        true.append(sim.eta[0].copy())
        meas.append(sim.eta[0, :, :3] + sim.sigma[:3] * sim.noise[0, :, :3] * sim.use_noise)
        est.append(sim.ctrl[0, :, L.C_OBS : L.C_OBS + 3].copy())
    return sim, np.array(true), np.array(meas), np.array(est)


def test_off_by_default_and_validated():
    sc = load_scenario("line8_v0")
    G = L.pack_gains(sc)
    assert (G[:, L.OBS_WP] == 0.0).all() and (G[:, L.OBS_BAND] == np.inf).all()
    G = apply_gains(sc, _law("mixed_v1_zone7"))
    assert (G[:, L.OBS_WP] == 0.5).all() and (G[:, L.OBS_WV] == 0.5).all()
    assert (G[:, L.OBS_SLO] == 0.02).all() and (G[:, L.OBS_BAND] == 0.1).all()
    for key, bad in (("obs_pos_rad_s", 0.0), ("obs_vel_rad_s", -1.0), ("obs_noise_m", -0.1),
                     ("obs_noise_filter_s", 0.0), ("obs_band_m", 0.0)):  # fmt: skip
        with pytest.raises(ValueError, match=key):
            apply_gains(sc, dict(_law("mixed_v1_zone7"), **{key: bad}))
    g = dict(_law("mixed_v1_zone6b"), obs_band_m=0.1)  # a setting without the observer
    with pytest.raises(ValueError, match="obs_band_m: needs obs_pos_rad_s"):
        apply_gains(sc, g)
    # the near-path gate reads the integral LOS's filtered errors: without that filter
    # they stay 0 and the gate would always be open
    g = dict(_law("mixed_v1_guards"), obs_pos_rad_s=0.5, obs_band_m=0.1)
    with pytest.raises(ValueError, match="obs_band_m: needs ilos_filter_s > 0"):
        apply_gains(sc, g)


def test_closed_gate_is_bit_identical():
    """Without sensor noise the second difference of the measured position is the
    vehicle's own motion, far below the 20 mm threshold: the gate stays shut and the law,
    current and model mismatch and all, is round 22c's to the bit."""
    sc = load_scenario("paper_disturbed_v0").replace(**{"disturbances.noise.enabled": False})
    a = run_episodes(sc, [0], None, gains=apply_gains(sc, _law("mixed_v1_zone6b")))
    b = run_episodes(sc, [0], None, gains=apply_gains(sc, _law("mixed_v1_zone7")))
    assert a["mean_cost"] == b["mean_cost"]
    assert a["ss_abs_cross_track_m"] == b["ss_abs_cross_track_m"]


def test_unbiased_under_a_constant_current():
    """No noise, no mismatch, a constant 0.3 m/s current and the estimate always read
    (no gate): the NED velocity bias converges to the current, the position estimate to
    the true position."""
    sc = load_scenario("paper_v0").replace(
        **{
            "disturbances.current.enabled": True,
            "disturbances.current.speed": 0.3,
            "disturbances.current.gm_sigma": 0.0,
        }  # fmt: skip
    )
    G = apply_gains(sc, dict(_law("mixed_v1_guards"), **OBS))
    sim, true, _, est = _run(sc, G, 2000)
    bias = sim.ctrl[0, :, L.C_OBS_C : L.C_OBS_C + 3]
    assert np.hypot(*sim.cur[0, :2]) == pytest.approx(0.3)
    assert np.abs(bias - sim.cur[0]).max() < 1e-4
    assert np.abs(est[-200:] - true[-200:, :, :3]).max() < 1e-3


def test_noise_statistic_and_estimate():
    """paper_noise_v0 (σ = 0.1 m on each position axis): σ̂ reads the sensor's σ to 10 %,
    the gate is fully open (σ̂ ≥ 2s) and the estimate's position error is below 0.3 times
    the raw measurement's."""
    sc = load_scenario("paper_noise_v0")
    G = apply_gains(sc, dict(_law("mixed_v1_guards"), **OBS, obs_noise_m=0.02,
                             obs_noise_filter_s=10.0))  # fmt: skip
    sim, true, meas, est = _run(sc, G, 1200)
    sig = np.sqrt(sim.ctrl[0, :, L.C_OBS_V])
    assert sig == pytest.approx(0.1, rel=0.1)
    e_meas = np.sqrt(((meas[-600:] - true[-600:, :, :3]) ** 2).mean())
    e_est = np.sqrt(((est[-600:] - true[-600:, :, :3]) ** 2).mean())
    assert e_est < 0.3 * e_meas, (e_est, e_meas)  # measured 18 mm against 100 mm


def test_observer_on_is_deterministic_and_reset():
    """With the observer on and the gate open (sensor noise), the same seed gives the same
    trajectory bit for bit, and a second reset of the same BatchSim starts the observer
    afresh (its state is the controller state, zeroed by reset)."""
    sc = load_scenario("paper_noise_v0")
    G = apply_gains(sc, dict(_law("mixed_v1_zone7"), obs_band_m=None))
    _, t1, _, e1 = _run(sc, G, 300, seed=7)
    sim, t2, _, e2 = _run(sc, G, 300, seed=7)
    assert np.array_equal(t1, t2) and np.array_equal(e1, e2)
    rng = np.random.default_rng(7)
    sim.reset(rng)
    again = []
    for _ in range(300):
        sim.step(rng)
        again.append(sim.eta[0].copy())
    assert np.array_equal(np.array(again), t1)
    assert np.isfinite(e1).all()
    # the observer acts here: the law without it moves the vehicles differently
    _, t0, _, _ = _run(sc, apply_gains(sc, _law("mixed_v1_zone6b")), 300, seed=7)
    assert np.abs(t1 - t0).max() > 0.01
