"""Integral LOS (docs/controller.md, Integral LOS): off by default, and under a constant
cross current it removes the steady path error that the proportional LOS (4)-(5) leaves."""

import json
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.control import layout as L
from uuv_marl.control.paper import ilos_rate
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
