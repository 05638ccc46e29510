"""The formation's path-parameter trace and the phase-shift diagnosis of the generalist
agent (``agents/generalist/scripts/phase_shift.py``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.rl.episodes import run_episodes
from uuv_marl.rl.tune import gains_from_json
from uuv_marl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _script():
    from conftest import load_script

    return load_script(ROOT / "agents/generalist/scripts/phase_shift.py")


def test_traces_are_the_per_step_means_of_the_seeded_batch():
    """``trace_gamma`` is the mean path parameter γ of each step and ``trace_cross_track``
    the mean |y1|, stepping by hand the batch ``seeded_batch`` builds (the one the scripts'
    per-step loops start from); no seeds is a clear error."""
    from uuv_marl.rl.episodes import seeded_batch

    sc = load_scenario("paper_disturbed_v0").replace(**{"sim.duration": 3.0})
    seeds = [1000, 1001]
    m = run_episodes(sc, seeds, None, traces=True)
    env, rng = seeded_batch(sc, seeds)
    assert env.mode == "reference" and env.B == 2
    gamma, cross = [], []
    for _ in range(env.n_steps):
        env.step(rng, None)
        gamma.append(env.sim.gamma.mean())
        cross.append(np.abs(env.extra[:, :, 3]).mean())
    assert len(m["trace_gamma"]) == env.n_steps
    np.testing.assert_allclose(m["trace_gamma"], gamma, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m["trace_cross_track"], cross, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="seeds: need at least one"):
        seeded_batch(sc, [])


@pytest.mark.jit_only  # ~8 runs of 65 s: too slow uncompiled; pure episode logic
def test_a_surge_pulse_moves_the_law_along_the_path_and_match_lead_finds_its_length():
    """The tuned law with its guards on paper_v0 (65 s): a forward pulse puts the formation
    ahead, a braking one behind, and match_lead recovers a 3 s pulse from its lead."""
    ps = _script()
    sc, seeds = load_scenario("paper_v0").replace(**{"sim.duration": 65.0}), [1000]
    g = gains_from_json(sc, json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text()))
    ref = run_episodes(sc, seeds, None, gains=g, traces=True)
    zero = run_episodes(sc, seeds, ps.SurgePulse(1.0, 0.0, sc.dt), gains=g, traces=True)
    assert ps._lead_at(zero, ref) == 0.0  # a pulse of length 0 is the law itself
    assert zero["trace_cross_track"] == ref["trace_cross_track"]
    ahead = run_episodes(sc, seeds, ps.SurgePulse(1.0, 3.0, sc.dt), gains=g, traces=True)
    back = run_episodes(sc, seeds, ps.SurgePulse(-1.0, 3.0, sc.dt), gains=g, traces=True)
    lead, lag = ps._lead_at(ahead, ref), ps._lead_at(back, ref)
    assert lead > 0.3 and lag < -0.3
    d, reached, run, matched = ps.match_lead(sc, seeds, g, ref, lead)
    assert matched and abs(reached - lead) <= ps.LEAD_RTOL * abs(lead)
    assert abs(d - 3.0) < 0.5 and run["failure_rate"] == 0.0


@pytest.mark.jit_only  # 2 × 20 episodes of 120 s
def test_the_same_law_ahead_along_the_path_has_a_steady_state_excess_on_mixed_v0_s900006():
    """The suite's steady-state excess compares fixed time windows: the tuned law itself,
    2.3 m ahead along its paths (a 20 s surge pulse, nothing else changed), is worse than
    itself in the window t >= 60 s on the draw of the shipped agent's largest excess, by
    about what the agent has there (+0.035 mm), and better when it is behind
    (agents/generalist/README.md, "Round 19")."""
    from uuv_marl.distribution import load_distribution

    ps = _script()
    sc, seeds = load_distribution("mixed_v0").sample(900006), list(range(1000, 1020))
    g = gains_from_json(sc, json.loads((ROOT / "agents/tuned/mixed_v1_guards.json").read_text()))
    ref = run_episodes(sc, seeds, None, gains=g, traces=True)
    ahead = run_episodes(sc, seeds, ps.SurgePulse(1.0, 20.0, sc.dt), gains=g, traces=True)
    behind = run_episodes(sc, seeds, ps.SurgePulse(-1.0, 20.0, sc.dt), gains=g, traces=True)
    assert 2.0 < ps._lead_at(ahead, ref) < 2.6 and -2.6 < ps._lead_at(behind, ref) < -2.0
    ex_ahead = ahead["ss_abs_cross_track_m"] - ref["ss_abs_cross_track_m"]
    ex_behind = behind["ss_abs_cross_track_m"] - ref["ss_abs_cross_track_m"]
    assert 2e-5 < ex_ahead < 5e-5  # measured +3.3e-5 m (lead +2.31 m)
    assert ex_behind < -1e-5  # measured -2.1e-5 m (lead -2.36 m)


def test_ss_excess_paired_error_matches_the_committed_suite_report():
    """``ss_excess_plot.paired_mm``: on the shipped agent's committed heldout_v2 report the
    largest excess (the summary key) is the mean of the paired per-seed differences on its
    axis, and its standard error is the sample std / √n of the same differences; a
    hand-built report with one failed seed pairs only the seeds both policies survived."""
    from conftest import load_script

    mod = load_script(ROOT / "agents/generalist/scripts/ss_excess_plot.py")
    rep = json.loads((ROOT / "agents/generalist/eval_heldout_v2.json").read_text())
    ex, pr = mod.excess_mm(rep), mod.paired_mm(rep)
    worst = max(ex, key=ex.get)
    assert ex[worst] / 1000 == pytest.approx(rep["summary"]["max_disturbed_ss_excess_m"], abs=1e-12)
    se, pos, n, ax = pr[worst]
    P = rep["scenarios"][worst]["policies"]
    key = f"ss_abs_{mod.AXES[ax]}_per_seed"
    d = np.subtract(P["residual"][key], P["analytic_tuned"][key])
    assert n == d.size and pos == int((d > 0).sum())
    assert d.mean() * 1000 == pytest.approx(ex[worst], rel=1e-9)
    assert se == pytest.approx(1000 * d.std(ddof=1) / np.sqrt(d.size), rel=1e-12)

    pol = {
        "residual": {
            "ss_abs_cross_track_m": 2.0,
            "ss_abs_vertical_m": 0.0,
            "ss_abs_cross_track_per_seed": [1.0, 3.0, None, 2.0],
            "ss_abs_vertical_per_seed": [0.0, 0.0, None, 0.0],
        },
        "analytic_tuned": {
            "ss_abs_cross_track_m": 1.0,
            "ss_abs_vertical_m": 0.0,
            "ss_abs_cross_track_per_seed": [1.0, 1.0, 5.0, 1.0],
            "ss_abs_vertical_per_seed": [0.0, 0.0, 0.0, 0.0],
        },
    }
    toy = {"scenarios": {"s": {"kind": "disturbed", "policies": pol}}}
    se, pos, n, ax = mod.paired_mm(toy)["s"]
    assert (pos, n, mod.AXES[ax]) == (2, 3, "cross_track")
    assert se == pytest.approx(1000 * np.std([0.0, 2.0, 1.0], ddof=1) / np.sqrt(3))
