"""The cycle-triggered look-ahead (docs/controller.md, "Cycle-triggered look-ahead"): off
by default and bit-identical then, validated, and it ends the high-speed limit cycle of
the tuned law (agent README, "Round 22b") while leaving a settled law alone."""

import json
import sys
from pathlib import Path

import pytest

from uuv_marl.control import layout as L
from uuv_marl.control.paper import cycle_weight
from uuv_marl.rl.episodes import run_episodes
from uuv_marl.rl.tune import apply_gains
from uuv_marl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "agents/generalist/scripts"))


def _law(name):
    g = json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text())["gains"]
    return {**g, **json.loads((ROOT / f"agents/tuned/{name}.json").read_text())["gains"]}


def test_weight():
    w = getattr(cycle_weight, "py_func", cycle_weight)
    assert w(0.35, 0.0) == 0.0 and w(0.35, 0.35) == 0.0
    assert w(0.35, 0.525) == pytest.approx(0.5)
    assert w(0.35, 0.7) == 1.0 and w(0.35, 1.0) == 1.0


def test_off_by_default_and_validated():
    sc = load_scenario("line8_v0")
    G = L.pack_gains(sc)
    assert (G[:, L.CYC_TS] == 0.0).all()
    G = apply_gains(sc, _law("mixed_v1_zone6b"))
    assert (G[:, L.CYC_TS] == 30.0).all() and (G[:, L.CYC_S0] == 0.35).all()
    assert (G[:, L.CYC_F] == 1.5).all()
    for key, bad in (("cycle_filter_s", 0.0), ("cycle_share", 0.5), ("cycle_eps_factor", 0.9)):
        g = dict(_law("mixed_v1_zone6b"), **{key: bad})
        with pytest.raises(ValueError, match=key):
            apply_gains(sc, g)


def test_a_law_that_does_not_cycle_is_nearly_unchanged():
    """paper_noise_v0 (1.5 m/s): the rate commands sit at the cap only briefly in the
    approach, so round 22c's law is round 16's to 1e-6 in cost and 1 µm in steady state;
    the option itself off is bit-identical."""
    sc = load_scenario("paper_noise_v0")
    a = run_episodes(sc, [0, 1], None, gains=apply_gains(sc, _law("mixed_v1_zone4")))
    b = run_episodes(sc, [0, 1], None, gains=apply_gains(sc, _law("mixed_v1_zone6b")))
    assert a["mean_cost"] != b["mean_cost"]  # it does act, a little
    assert b["mean_cost"] == pytest.approx(a["mean_cost"], rel=1e-6)
    for k in ("ss_abs_cross_track_m", "ss_abs_vertical_m"):
        assert abs(a[k] - b[k]) < 1e-6
    off = dict(_law("mixed_v1_zone6b"), cycle_eps_factor=1.0)  # the state runs, ε unchanged
    c = run_episodes(sc, [0, 1], None, gains=apply_gains(sc, off))
    assert c["mean_cost"] == a["mean_cost"]


def test_it_ends_the_high_speed_limit_cycle():
    from latch_trace import _gains, _n_large, trace
    from steady_diagnosis import _scenario

    sc, seeds = _scenario("mixed_v1_turns:200022")
    base = trace(sc, seeds, _gains(str(ROOT / "agents/tuned/mixed_v1_zone4.json"), []))
    assert _n_large(base) == 4
    z6 = trace(sc, seeds, {"gains": _law("mixed_v1_zone6b")})
    assert _n_large(z6) == 0
    assert max(r["max_abs_z1_m"] for r in z6) < 0.2
