"""Evaluation suite heldout_v0: suite data, summary arithmetic, a tiny suite run."""

from __future__ import annotations

import json
import os

import pytest

from uuv_marl.cli import main
from uuv_marl.distribution import SEED_RANGES, is_deterministic
from uuv_marl.rl.episodes import run_episodes
from uuv_marl.rl.suite import SUMMARY_KEYS, TARGETS, format_summary, load_suite, summarize
from uuv_marl.scenario import list_scenarios, load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
AGENT = os.path.join(ROOT, "agents", "paper_disturbed_ppo")


def _m(cost, fail=0.0, ss=(0.0, 0.0)):
    return {
        "mean_cost": cost,
        "failure_rate": fail,
        "ss_abs_cross_track_m": ss[0],
        "ss_abs_vertical_m": ss[1],
    }


@pytest.mark.jit_only
def test_heldout_v1_is_heldout_v0_with_the_mixed_v1_tuned_gains():
    v0, v1 = load_suite("heldout_v0"), load_suite("heldout_v1")
    key = [(e.scenario.name, e.kind, tuple(e.seeds)) for e in v0.entries()]
    assert [(e.scenario.name, e.kind, tuple(e.seeds)) for e in v1.entries()] == key
    assert v1.tuned.endswith("mixed_v1.json") and os.path.exists(v1.tuned_path())
    with open(v1.tuned_path()) as f:
        tuned = json.load(f)
    assert tuned["distribution"] == "mixed_v1" and tuned["gains"]["pitch_guard_deg"] > 0


@pytest.mark.jit_only
def test_heldout_v2_is_heldout_v1_with_the_guarded_tuned_law():
    v1, v2 = load_suite("heldout_v1"), load_suite("heldout_v2")
    key = [(e.scenario.name, e.kind, tuple(e.seeds)) for e in v1.entries()]
    assert [(e.scenario.name, e.kind, tuple(e.seeds)) for e in v2.entries()] == key
    with open(v1.tuned_path()) as f1, open(v2.tuned_path()) as f2:
        g1, g2 = json.load(f1)["gains"], json.load(f2)["gains"]
    assert g2 == dict(g1, surge_guard_mps=0.5)  # same gains, the surge guard added


@pytest.mark.jit_only
def test_heldout_v3_is_heldout_v2_with_the_integral_los_tuned_law():
    v2, v3 = load_suite("heldout_v2"), load_suite("heldout_v3")
    key = [(e.scenario.name, e.kind, tuple(e.seeds)) for e in v2.entries()]
    assert [(e.scenario.name, e.kind, tuple(e.seeds)) for e in v3.entries()] == key
    with open(v3.tuned_path()) as f:
        g = json.load(f)["gains"]
    assert g["ilos_y"] > 0 and g["ilos_z"] > 0
    assert g["pitch_guard_deg"] == 45.0 and g["surge_guard_mps"] == 0.5


@pytest.mark.jit_only
def test_heldout_v0_covers_bundled_and_heldout_draws():
    suite = load_suite("heldout_v0")
    assert set(suite.bundled) == set(list_scenarios())
    lo, hi = SEED_RANGES["heldout"]
    assert len(suite.draw_seeds) >= 20 and all(lo <= s <= hi for s in suite.draw_seeds)
    assert suite.episodes == 20
    assert os.path.exists(suite.tuned_path()) or suite.tuned.endswith("mixed_v0.json")
    entries = suite.entries()
    by = {e.scenario.name: e for e in entries}
    assert by["paper_v0"].kind == "clean" and len(by["paper_v0"].seeds) == 1
    assert by["paper_noise_v0"].kind == "disturbed" and len(by["paper_noise_v0"].seeds) == 20
    for n in ("helix3", "lawnmower4", "line8", "paper"):
        assert by[f"{n}_disturbed_v0"].kind == "disturbed"
    assert {e.kind for e in entries if e.source != "bundled"} == {"clean", "disturbed"}
    for e in entries:
        assert len(e.seeds) == (1 if e.deterministic else 20)


def test_deterministic_scenarios_give_identical_episodes():
    sc = load_scenario("paper_v0").replace(**{"sim.duration": 3.0})
    assert is_deterministic(sc)
    m = run_episodes(sc, [1000, 1001, 1234], None)
    assert m["costs"][0] == m["costs"][1] == m["costs"][2]
    noisy = load_scenario("paper_noise_v0").replace(**{"sim.duration": 3.0})
    assert not is_deterministic(noisy)
    m = run_episodes(noisy, [1000, 1001], None)
    assert m["costs"][0] != m["costs"][1]


def test_summary_arithmetic_on_a_hand_made_report():
    rep = {
        "c1": {"kind": "clean", "policies": {
            "analytic": _m(100.0), "analytic_tuned": _m(80.0, ss=(0.001, 0.002)),
            "residual": _m(104.0, ss=(0.01, 0.03))}},
        "c2": {"kind": "clean", "policies": {
            "analytic": _m(200.0), "analytic_tuned": _m(150.0),
            "residual": _m(190.0, ss=(0.2, 0.02))}},
        "d1": {"kind": "disturbed", "policies": {
            "analytic": _m(1000.0, 0.5), "analytic_tuned": _m(500.0, 0.1, (0.4, 0.05)),
            "residual": _m(250.0, 0.0, (0.3, 0.1))}},
        "d2": {"kind": "disturbed", "policies": {
            "analytic": _m(400.0), "analytic_tuned": _m(200.0, 0.05),
            "residual": _m(220.0, 0.25, (None, None))}},
    }  # fmt: skip
    s = summarize(rep)
    assert set(SUMMARY_KEYS) <= set(s)
    assert s["disturbed_cost_vs_analytic"] == pytest.approx((-0.75 - 0.45) / 2)
    assert s["disturbed_cost_vs_tuned"] == pytest.approx((-0.5 + 0.1) / 2)
    assert s["worst_disturbed_cost_vs_tuned"] == pytest.approx(0.1)
    assert s["max_clean_ss_abs_m"] == pytest.approx(0.2)
    assert s["max_clean_cost_vs_analytic"] == pytest.approx(0.04)
    assert s["max_failure_rate_excess"] == pytest.approx(0.2)
    assert s["max_disturbed_ss_excess_m"] == pytest.approx(0.05)
    assert s["ss_missing"] == ["d2"]
    assert (s["n_clean"], s["n_disturbed"]) == (2, 2)
    assert s["met"] == {
        "disturbed_cost_vs_analytic": False,
        "disturbed_cost_vs_tuned": False,
        "worst_disturbed_cost_vs_tuned": False,
        "max_clean_ss_abs_m": False,
        "max_clean_cost_vs_analytic": True,
        "max_failure_rate_excess": False,
        "max_disturbed_ss_excess_m": False,
    }
    text = format_summary(s)
    for k, v in TARGETS.items():
        assert k in text and f"<= {v:+g}" in text
    # a residual that beats everything meets every target
    good = {
        "c": {"kind": "clean", "policies": {"analytic": _m(100.0), "analytic_tuned": _m(90.0),
              "residual": _m(100.0, ss=(0.01, 0.01))}},
        "d": {"kind": "disturbed", "policies": {"analytic": _m(1000.0, 0.5),
              "analytic_tuned": _m(500.0, 0.0, (0.4, 0.1)), "residual": _m(200.0, 0.0, (0.1, 0.1))}},
    }  # fmt: skip
    assert all(summarize(good)["met"].values())


@pytest.fixture(scope="module")
def agent():
    if not os.path.exists(os.path.join(AGENT, "best_model.zip")):
        pytest.skip("shipped agent not present")
    pytest.importorskip("stable_baselines3")
    return AGENT


def _tiny_suite(tmp_path):
    suite = tmp_path / "tiny.toml"
    suite.write_text(
        '[suite]\nname = "tiny"\ntuned = "agents/tuned/paper_disturbed_v0.json"\n'
        'episodes = 2\nepisode_seed0 = 1000\nbundled = ["paper_v0", "paper_disturbed_v0"]\n'
        '[suite.generated]\ndistribution = "mixed_v0"\nseed0 = 900000\ncount = 1\n'
    )
    return suite


def test_tiny_suite_run_analytic_only(tmp_path):
    suite = _tiny_suite(tmp_path)
    out = tmp_path / "suite.json"
    args = ["evaluate", "--suite", str(suite), "--json", str(out), "--duration", "3.0"]
    assert main([*args, "--no-progress"]) == 0
    res = json.loads(out.read_text())
    assert list(res["scenarios"]) == ["paper_v0", "paper_disturbed_v0", "mixed_v0_s900000"]
    assert res["tuned_file"].endswith("agents/tuned/paper_disturbed_v0.json")
    assert "summary" not in res  # no residual agent, nothing to summarise
    pv, pd = res["scenarios"]["paper_v0"], res["scenarios"]["paper_disturbed_v0"]
    assert (pv["kind"], pv["episodes"], pv["deterministic"]) == ("clean", 1, True)
    assert (pd["kind"], pd["episodes"], pd["seeds"]) == ("disturbed", 2, [1000, 1001])
    assert not (tmp_path / "suite_vs_tuned.png").exists()  # no residual, nothing to plot
    for rep in res["scenarios"].values():
        assert set(rep["policies"]) == {"analytic", "analytic_tuned"}
        assert rep["duration_s"] == 3.0
        assert (
            rep["policies"]["analytic_tuned"]["mean_cost"]
            != rep["policies"]["analytic"]["mean_cost"]
        )


@pytest.mark.slow
def test_tiny_suite_run(tmp_path, agent):
    suite = _tiny_suite(tmp_path)
    out = tmp_path / "suite.json"
    args = ["evaluate", "--agent", agent, "--suite", str(suite), "--json", str(out)]
    assert main([*args, "--duration", "62.0", "--no-progress"]) == 0
    res = json.loads(out.read_text())
    assert list(res["scenarios"]) == ["paper_v0", "paper_disturbed_v0", "mixed_v0_s900000"]
    assert res["tuned_file"].endswith("agents/tuned/paper_disturbed_v0.json")
    pv = res["scenarios"]["paper_v0"]
    assert pv["kind"] == "clean" and pv["episodes"] == 1
    assert res["scenarios"]["paper_disturbed_v0"]["episodes"] == 2
    for rep in res["scenarios"].values():
        assert set(rep["policies"]) == {"analytic", "analytic_tuned", "residual"}
        assert rep["duration_s"] == 62.0
        for m in rep["policies"].values():
            assert "ss_abs_cross_track_m" in m and "ss_abs_vertical_m" in m
    assert (tmp_path / "suite_vs_tuned.png").stat().st_size > 0
    r = pv["policies"]["residual"]
    assert r["ss_abs_cross_track_m"] > 0
    assert res["summary"] == summarize(res["scenarios"]) | {"targets": res["summary"]["targets"]}
    # the suite refuses draws outside the held-out range
    suite.write_text(suite.read_text().replace("seed0 = 900000", "seed0 = 100"))
    assert main([*args, "--no-progress"]) == 2


def test_single_scenario_json_has_ss_keys(tmp_path):
    out = tmp_path / "e.json"
    args = ["evaluate", "--scenario", "paper_v0", "--episodes", "1", "--duration", "61.0"]
    assert main([*args, "--json", str(out), "--no-plots"]) == 0
    m = json.loads(out.read_text())["policies"]["analytic"]
    assert m["ss_abs_cross_track_m"] >= 0 and m["ss_abs_vertical_m"] >= 0


def _fake_report(costs):
    def pol(c):
        return {"mean_cost": c}

    return {
        "suite": "fake",
        "scenarios": {
            name: {"kind": kind, "policies": {"analytic_tuned": pol(100.0), "residual": pol(c)}}
            for name, (kind, c) in costs.items()
        },
    }


def test_suite_plot_bars_are_the_cost_ratios(tmp_path, monkeypatch):
    """write_suite_plot draws one bar per scenario and report, of length residual/tuned − 1,
    ordered by the first report."""
    from matplotlib.axes import Axes

    from uuv_marl.rl import evaluate

    a = _fake_report({"s_loss": ("disturbed", 150.0), "s_gain": ("disturbed", 40.0),
                      "s_clean": ("clean", 90.0)})  # fmt: skip
    b = _fake_report({"s_loss": ("disturbed", 500.0), "s_gain": ("disturbed", 70.0),
                      "s_clean": ("clean", 100.0)})  # fmt: skip
    widths = []
    real_barh = Axes.barh

    def spy(self, y, w, **kw):
        widths.append([float(v) for v in w])
        return real_barh(self, y, w, **kw)

    monkeypatch.setattr(Axes, "barh", spy)
    out = evaluate.write_suite_plot({"a": a, "b": b}, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 0 and out.endswith("p.png")
    # ordered by a: s_gain (-0.6), s_clean (-0.1), s_loss (+0.5)
    assert widths == [pytest.approx([-0.6, -0.1, 0.5]), pytest.approx([-0.3, 0.0, 4.0])]
    bad = _fake_report({"s": ("disturbed", 1.0)})
    del bad["scenarios"]["s"]["policies"]["residual"]
    with pytest.raises(ValueError, match="report 'x', scenario s: needs the 'residual'"):
        evaluate.write_suite_plot({"x": bad}, tmp_path / "q.png")
    with pytest.raises(ValueError, match="no reports"):
        evaluate.write_suite_plot({}, tmp_path / "r.png")
