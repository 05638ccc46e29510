"""Optuna gain tuner: determinism, resume from storage, distribution mode, output format."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("optuna")

from uuv_marl.cli import main  # noqa: E402
from uuv_marl.distribution import load_distribution  # noqa: E402
from uuv_marl.rl.evaluate import load_tuned_gains  # noqa: E402
from uuv_marl.rl.tune import StudyMismatchError, make_units, tune  # noqa: E402
from uuv_marl.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def units():
    sc = load_scenario("paper_disturbed_v0")
    return make_units(scenario=sc, episodes=2, batches=2, seed0=0, duration=4.0)


def test_units_cover_disjoint_seed_batches(units):
    assert [seeds for _, seeds in units] == [[0, 1], [2, 3]]
    assert all(sc.duration == 4.0 for sc, _ in units)


@pytest.mark.jit_only
def test_fixed_seed_is_deterministic_and_paper_gains_come_first(units):
    a = tune(units, 4, storage=None, search_seed=3, progress=False)
    b = tune(units, 4, storage=None, search_seed=3, progress=False)
    assert a["gains"] == b["gains"]
    assert [c["value"] for c in a["candidates"]] == [c["value"] for c in b["candidates"]]
    first = a["candidates"][0]
    assert first["value"] == 1.0  # the paper gains, cost ratio 1 by definition
    assert first["gains"] == pytest.approx(a["paper_gains"])
    assert a["cost_ratio"] <= 1.0
    assert a["budget"] == 4 and len(a["seeds"]) == 4
    c = tune(units, 4, storage=None, search_seed=4, progress=False)
    assert [x["gains"] for x in c["candidates"][1:]] != [x["gains"] for x in a["candidates"][1:]]


@pytest.mark.jit_only
def test_resumes_from_storage(units, tmp_path):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    first = tune(units, 3, storage=url, study_name="s", search_seed=0, progress=False)
    assert first["budget"] == 3
    again = tune(units, 2, storage=url, study_name="s", search_seed=0, progress=False)
    assert again["budget"] == 5 and again["trials_this_run"] == 2
    # the first three trials are the stored ones, unchanged
    assert again["candidates"][:3] == first["candidates"]
    assert again["cost_ratio"] <= first["cost_ratio"]
    # resuming is deterministic too: same history + seed -> same new trials
    url2 = f"sqlite:///{tmp_path / 'study2.db'}"
    tune(units, 3, storage=url2, study_name="s", search_seed=0, progress=False)
    again2 = tune(units, 2, storage=url2, study_name="s", search_seed=0, progress=False)
    assert again2["candidates"] == again["candidates"]
    with pytest.raises(StudyMismatchError, match="other scenarios"):
        tune(units[:1], 1, storage=url, study_name="s", progress=False)


@pytest.mark.jit_only
def test_distribution_cli_writes_gains_that_load(tmp_path, capsys):
    out = tmp_path / "mixed.json"
    args = ["tune", "--distribution", "mixed_v0", "--scenarios", "2", "--episodes", "2"]
    args += ["--budget", "2", "--duration", "3.0", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    res = json.loads(out.read_text())
    assert res["name"] == "analytic_tuned" and res["distribution"] == "mixed_v0"
    assert [u["scenario"] for u in res["units"]] == ["mixed_v0_s100000", "mixed_v0_s100001"]
    assert (tmp_path / "mixed.optuna.db").exists()  # default storage next to the output
    sc = load_distribution("mixed_v0").sample(900001)
    G = load_tuned_gains(sc, str(out))
    assert G.shape[0] == sc.n_vehicles
    # running it again resumes the stored study
    assert main(args) == 0
    assert json.loads(out.read_text())["budget"] == 4
    capsys.readouterr()
    bad = ["tune", "--distribution", "mixed_v0", "--scenario-seed0", "900000", "--budget", "1"]
    assert main([*bad, "--out", str(tmp_path / "x.json"), "--no-progress"]) == 2
    assert "tune scenario seeds" in capsys.readouterr().err


def test_failure_weight_and_pitch_guard_are_recorded_and_checked_on_resume(tmp_path, capsys):
    from uuv_marl.control import layout as L

    out = tmp_path / "g.json"
    args = ["tune", "--distribution", "mixed_v1", "--scenarios", "2", "--episodes", "1"]
    args += ["--budget", "2", "--duration", "2.0", "--out", str(out), "--no-progress"]
    guarded = [*args, "--failure-weight", "2", "--pitch-guard", "45"]
    assert main(guarded) == 0
    res = json.loads(out.read_text())
    assert res["failure_weight"] == 2.0 and "2 * max(0, failure rate" in res["objective"]
    assert res["gains"]["pitch_guard_deg"] == 45.0
    assert all(c["gains"]["pitch_guard_deg"] == 45.0 for c in res["candidates"])
    sc = load_distribution("mixed_v1").sample(900001)
    G = load_tuned_gains(sc, str(out))
    assert np.allclose(G[:, L.PG_TH], np.radians(45.0))
    capsys.readouterr()
    # the same storage with another failure weight or without the guard is refused
    assert main([*args, "--failure-weight", "1", "--pitch-guard", "45"]) == 2
    assert "failure weight" in capsys.readouterr().err
    assert main([*args, "--failure-weight", "2"]) == 2
    assert "fixed gains" in capsys.readouterr().err
    for bad, msg in ((["--failure-weight", "-1"], "--failure-weight: must be a finite number >= 0"),
                     (["--pitch-guard", "95"], "--pitch-guard: must be a finite number in (0, 90)")):  # fmt: skip
        with pytest.raises(SystemExit) as e:  # an argparse usage error (uuv_marl.cli_types)
            main([*args, *bad, "--out", str(tmp_path / "b.json")])
        assert e.value.code == 2
        assert msg in capsys.readouterr().err


def test_ilos_search_surge_guard_and_enqueued_start(tmp_path, capsys):
    from uuv_marl.control import layout as L

    start = tmp_path / "start.json"
    g0 = {"k1": 3.0, "k2": 2.0, "eps1": 9.0, "eps2": 4.0, "k3": 2.5, "k4": 1.5, "K_scale": 0.5}
    start.write_text(json.dumps({"gains": {**g0, "ilos_y": 0.3}}))
    out = tmp_path / "g.json"
    args = ["tune", "--distribution", "mixed_v1", "--scenarios", "2", "--episodes", "1"]
    args += ["--budget", "3", "--duration", "2.0", "--out", str(out), "--no-progress"]
    full = [*args, "--ilos", "--surge-guard", "0.5", "--enqueue", str(start)]
    assert main(full) == 0
    res = json.loads(out.read_text())
    cands = res["candidates"]
    # trial 0: the paper gains with the integral LOS at its lowest; trial 1: the given start
    assert cands[0]["gains"]["ilos_y"] == pytest.approx(0.02)
    assert {k: cands[1]["gains"][k] for k in g0} == pytest.approx(g0)
    assert cands[1]["gains"]["ilos_y"] == pytest.approx(0.3)
    assert cands[1]["gains"]["ilos_z"] == pytest.approx(0.02)  # missing key: lowest
    assert all(c["gains"]["surge_guard_mps"] == 0.5 for c in cands)
    assert {"ilos_y", "ilos_z", "surge_guard_mps"} <= set(res["gains"])
    sc = load_distribution("mixed_v1").sample(900001)
    G = load_tuned_gains(sc, str(out))
    assert np.allclose(G[:, L.ILOS_Y], res["gains"]["ilos_y"]) and (G[:, L.SG_U] == 0.5).all()
    capsys.readouterr()
    # the stored study searched the integral LOS: resuming without --ilos is refused
    assert main([*args, "--surge-guard", "0.5"]) == 2
    assert "--ilos" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"gains": {"k1": 1.0}}))
    assert main([*args, "--enqueue", str(bad), "--out", str(tmp_path / "c.json")]) == 2
    assert "gains lack" in capsys.readouterr().err


def test_unknown_gain_key_is_refused_with_its_name(tmp_path):
    """A misspelt key in a gains file is an error naming it, not a law run without it."""
    from uuv_marl.rl.tune import GAIN_KEYS, apply_gains, gains_from_json

    sc = load_scenario("paper_v0")
    good = json.loads((ROOT / "agents/tuned/mixed_v1_zone4.json").read_text())
    assert set(good["gains"]) <= set(GAIN_KEYS)
    G = gains_from_json(sc, good)
    assert G.shape[0] == sc.n_vehicles
    bad = {"gains": dict(good["gains"], ilos_deadbnd_m=0.05)}
    with pytest.raises(ValueError, match="unknown key 'ilos_deadbnd_m'.*ilos_deadband_m"):
        gains_from_json(sc, bad)
    with pytest.raises(ValueError, match="'k5'"):
        apply_gains(sc, {"k1": 1.0, "k2": 1.0, "eps1": 1.0, "eps2": 1.0, "k3": 2.0,
                         "k4": 2.0, "k5": 3.0})  # fmt: skip
    # a bad file given to evaluate --tuned fails the same way
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="ilos_deadbnd_m"):
        load_tuned_gains(sc, str(f))
