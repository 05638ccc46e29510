"""Integral LOS (docs/controller.md, Integral LOS): off by default, and under a constant
cross current it removes the steady path error that the proportional LOS (4)-(5) leaves."""

import json
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.control import layout as L
from uuv_marl.control.paper import ilos_deadband, ilos_rate, ilos_zone
from uuv_marl.distribution import load_distribution
from uuv_marl.rl.episodes import run_episodes
from uuv_marl.rl.tune import apply_gains
from uuv_marl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
# line8_v0 under a constant 0.3 m/s current across the lines (no Gauss-Markov part), 120 s
CURRENT = {
    "sim.duration": 120.0,
    "disturbances.current.enabled": True,
    "disturbances.current.speed": 0.3,
    "disturbances.current.direction": 1.2,
}


def _tuned(**extra):
    g = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    return {**g, **extra}


def _law(name):
    """A committed tuned law's gains over mixed_v1_guards'."""
    return _tuned(**json.loads((ROOT / f"agents/tuned/{name}.json").read_text())["gains"])


def test_off_by_default_and_keys_switch_it_on():
    sc = load_scenario("line8_v0")
    G = L.pack_gains(sc)
    assert (G[:, L.ILOS_Y] == 0.0).all() and (G[:, L.ILOS_Z] == 0.0).all()
    G = apply_gains(sc, _tuned(ilos_y=0.5, ilos_z=0.25))
    assert (G[:, L.ILOS_Y] == 0.5).all() and (G[:, L.ILOS_Z] == 0.25).all()
    with pytest.raises(ValueError, match="ilos_y"):
        apply_gains(sc, _tuned(ilos_y=-0.1))
    with pytest.raises(ValueError, match="ilos_z"):
        apply_gains(sc, _tuned(ilos_z=11.0))


def test_rate_is_bounded_and_vanishes_at_zero_error():
    rate = getattr(
        ilos_rate, "py_func", ilos_rate
    )  # the plain function (also under NUMBA_DISABLE_JIT)
    assert rate(25.0, 0.0, 3.0) == 0.0
    e = np.linspace(-50, 50, 2001)
    r = np.array([rate(25.0, x, x) for x in e])
    assert np.all(np.sign(r) == np.sign(e))
    assert np.abs(r).max() <= 0.5 + 1e-12  # √ε·y/(y²+ε) <= 1/2 at y = √ε
    assert abs(r[0]) < 0.1  # far off (50 m) the integrator barely moves


def test_integral_los_removes_the_steady_error_under_a_constant_current():
    sc = load_scenario("line8_v0").replace(**CURRENT)
    seeds = [0, 1]
    p = run_episodes(sc, seeds, None, gains=apply_gains(sc, _tuned()))
    i = run_episodes(sc, seeds, None, gains=apply_gains(sc, _tuned(ilos_y=0.5, ilos_z=0.5)))
    assert p["failure_rate"] == 0.0 and i["failure_rate"] == 0.0
    # the proportional LOS leans into the current only at a non-zero cross-track error
    assert p["ss_abs_cross_track_m"] > 0.1
    assert i["ss_abs_cross_track_m"] < 0.2 * p["ss_abs_cross_track_m"]
    assert i["ss_abs_vertical_m"] <= p["ss_abs_vertical_m"] + 1e-3


def test_zone_factor():
    zone = getattr(ilos_zone, "py_func", ilos_zone)
    assert zone(float("inf"), 1e6) == 1.0  # no zone
    for e in (0.0, 0.3, -0.5):
        assert zone(0.5, e) == 1.0
    assert zone(0.5, 0.75) == pytest.approx(0.5) and zone(0.5, -0.75) == pytest.approx(0.5)
    for e in (1.0, -1.0, 20.0):
        assert zone(0.5, e) == 0.0
    sc = load_scenario("line8_v0")
    assert (L.pack_gains(sc)[:, L.ILOS_BAND] == np.inf).all()
    assert (apply_gains(sc, _tuned(ilos_y=0.5, ilos_band_m=0.5))[:, L.ILOS_BAND] == 0.5).all()
    for bad in (0.0, -1.0, float("nan"), 1e3):
        with pytest.raises(ValueError, match="ilos_band_m"):
            apply_gains(sc, _tuned(ilos_y=0.5, ilos_band_m=bad))
    assert (L.pack_gains(sc)[:, L.ILOS_RATE_BAND] == np.inf).all()
    G = apply_gains(sc, _tuned(ilos_y=0.5, ilos_rate_band_m_s=0.02))
    assert (G[:, L.ILOS_RATE_BAND] == 0.02).all()
    with pytest.raises(ValueError, match="ilos_rate_band_m_s"):
        apply_gains(sc, _tuned(ilos_y=0.5, ilos_rate_band_m_s=0.0))


def test_a_closed_settle_gate_stops_the_integrators():
    """With the settle gate's r far below any error rate the integrators never run: the law
    is the proportional LOS's, to round-off, even with a large integral gain."""
    sc = load_scenario("line8_v0").replace(**CURRENT)
    p = run_episodes(sc, [0], None, gains=apply_gains(sc, _tuned()))
    shut = _tuned(ilos_y=0.5, ilos_z=0.5, ilos_rate_band_m_s=1e-12)
    g = run_episodes(sc, [0], None, gains=apply_gains(sc, shut))
    o = run_episodes(sc, [0], None, gains=apply_gains(sc, _tuned(ilos_y=0.5, ilos_z=0.5)))
    assert g["ss_abs_cross_track_m"] == pytest.approx(p["ss_abs_cross_track_m"], rel=1e-3)
    assert o["ss_abs_cross_track_m"] < 0.2 * p["ss_abs_cross_track_m"]


def test_zone_stops_the_windup_of_a_far_off_start_and_keeps_the_current_removed():
    """Tune draw 100006 of mixed_v1 (no current; starts metres off the paths): the plain
    integral LOS winds up on the approach and leaves centimetres of steady error where the
    law without it reaches ~0; with the 0.5 m zone the integrators barely move.  Under the
    constant current the zone still removes the steady error."""
    il = json.loads((ROOT / "agents/tuned/mixed_v1_ilos.json").read_text())["gains"]
    ilos = {"ilos_y": il["ilos_y"], "ilos_z": il["ilos_z"]}
    sc = load_distribution("mixed_v1").sample(100_006)
    res = {
        k: run_episodes(sc, [0], None, gains=apply_gains(sc, _tuned(**v)))
        for k, v in (("p", {}), ("i", ilos), ("z", dict(ilos, ilos_band_m=0.5)))
    }
    assert all(r["failure_rate"] == 0.0 for r in res.values())
    ss = {k: r["ss_abs_cross_track_m"] for k, r in res.items()}
    assert ss["p"] < 0.005 and ss["i"] > 0.02  # the plain integral LOS has wound up
    assert ss["z"] < 0.2 * ss["i"]
    cur = load_scenario("line8_v0").replace(**CURRENT)
    p = run_episodes(cur, [0], None, gains=apply_gains(cur, _tuned()))
    z = run_episodes(cur, [0], None, gains=apply_gains(cur, _tuned(ilos_y=0.5, ilos_band_m=0.5)))
    assert z["failure_rate"] == 0.0
    assert z["ss_abs_cross_track_m"] < 0.2 * p["ss_abs_cross_track_m"]


def test_deadband_factor_defaults_and_validation():
    dead = getattr(ilos_deadband, "py_func", ilos_deadband)
    assert dead(0.0, 0.0) == 1.0 and dead(0.0, 1e-9) == 1.0  # no deadband
    for e in (0.0, 0.02, -0.03):
        assert dead(0.03, e) == 0.0
    assert dead(0.03, 0.045) == pytest.approx(0.5) and dead(0.03, -0.045) == pytest.approx(0.5)
    for e in (0.06, -0.06, 5.0):
        assert dead(0.03, e) == 1.0
    sc = load_scenario("line8_v0")
    G = L.pack_gains(sc)
    assert (G[:, L.ILOS_TF] == 0.0).all() and (G[:, L.ILOS_DEAD] == 0.0).all()
    assert (G[:, L.ILOS_LEAK] == np.inf).all()
    G = apply_gains(sc, _law("mixed_v1_zone4"))
    assert (G[:, L.ILOS_TF] == 10.0).all() and (G[:, L.ILOS_DEAD] == 0.03).all()
    assert (G[:, L.ILOS_LEAK] == 5.0).all()
    for key, bad in (
        ("ilos_filter_s", -1.0),
        ("ilos_filter_s", 1e4),
        ("ilos_deadband_m", -0.01),
        ("ilos_deadband_m", float("nan")),
        ("ilos_leak_s", 0.0),
        ("ilos_leak_s", float("inf")),
    ):
        with pytest.raises(ValueError, match=key):
            apply_gains(sc, _tuned(ilos_y=0.5, **{key: bad}))


def test_deadband_keeps_the_sensor_noise_out_of_the_integrator():
    """paper_noise_v0 (sensor noise, no current): round 15's fast lateral integrator adds
    over a millimetre of noise-driven cross-track error to the law without integral action;
    with the deadband on the 10 s filtered error (mixed_v1_zone4) the integrator stays
    nearly still and the steady error is the law's own to a few hundredths of a mm."""
    sc = load_scenario("paper_noise_v0")
    ss = {
        k: run_episodes(sc, [0, 1], None, gains=apply_gains(sc, g))["ss_abs_cross_track_m"]
        for k, g in (
            ("p", _tuned()),
            ("z3", _law("mixed_v1_zone3")),
            ("z4", _law("mixed_v1_zone4")),
        )
    }
    assert ss["z3"] > ss["p"] + 1e-3
    assert abs(ss["z4"] - ss["p"]) < 1e-4


def test_deadband_integrates_a_current_down_to_the_band():
    """Under the constant current the deadband's integrator takes the proportional LOS's
    ~0.36 m offset down to the band d … 2d, where the leak and the integration balance;
    without the leak it stops wherever it entered the deadband (below 2d)."""
    sc = load_scenario("line8_v0").replace(**CURRENT)
    g4 = _law("mixed_v1_zone4")
    d = g4["ilos_deadband_m"]
    p = run_episodes(sc, [0], None, gains=apply_gains(sc, _tuned()))
    z = run_episodes(sc, [0], None, gains=apply_gains(sc, g4))
    n = run_episodes(sc, [0], None, gains=apply_gains(sc, dict(g4, ilos_leak_s=1e12)))
    assert p["ss_abs_cross_track_m"] > 0.3
    assert d <= z["ss_abs_cross_track_m"] <= 2 * d
    assert n["ss_abs_cross_track_m"] < z["ss_abs_cross_track_m"]
    assert max(r["failure_rate"] for r in (p, z, n)) == 0.0


def test_settle_test_off_by_default_closed_stops_the_integrators_wide_is_no_test():
    """Round 17's settle test (the integrators run only where the T_s- and T_f-filtered
    errors agree within the band): off by default; a band far below any filter difference
    stops the integrators (the law without integral action, to round-off), a band far
    above it is no test (round 16's law exactly)."""
    sc = load_scenario("line8_v0").replace(**CURRENT)
    G = L.pack_gains(sc)
    assert (G[:, L.ILOS_TS] == 0.0).all() and (G[:, L.ILOS_SETTLE] == np.inf).all()
    with pytest.raises(ValueError, match="ilos_settle_filter_s"):
        apply_gains(sc, _tuned(ilos_y=0.5, ilos_settle_m=0.02))
    with pytest.raises(ValueError, match="ilos_settle_filter_s"):
        apply_gains(sc, _tuned(ilos_y=0.5, ilos_settle_filter_s=2.0))
    with pytest.raises(ValueError, match="ilos_settle_m"):
        apply_gains(sc, _tuned(ilos_y=0.5, ilos_settle_filter_s=2.0, ilos_settle_m=0.0))
    g4 = _law("mixed_v1_zone4")

    def ss(g):
        m = run_episodes(sc, [0], None, gains=apply_gains(sc, g))
        assert m["failure_rate"] == 0.0
        return m["ss_abs_cross_track_m"]

    p, z4 = ss(_tuned()), ss(g4)
    shut = ss(dict(g4, ilos_settle_filter_s=2.0, ilos_settle_m=1e-12))
    wide = ss(dict(g4, ilos_settle_filter_s=2.0, ilos_settle_m=100.0))
    assert z4 < 0.2 * p
    assert shut == pytest.approx(p, rel=1e-6)
    assert wide == z4
