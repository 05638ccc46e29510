"""Scenario values that can only fail are refused at load, with a message naming the field and
the allowed range; every key of the generated scenario reference has a meaning; the seed
table of docs/residual.md is unambiguous.

The step-size bound is not arbitrary: the tests below run the closed loop just past it
(validation bypassed with ``dataclasses.replace``) and see the tracking degrade, and past
twice it the loop diverge (docs/model.md, "Step size")."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from uuv_marl.scenario import (
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
)

ROOT = Path(__file__).resolve().parents[1]


def _raises(fn, fld: str) -> str:
    with pytest.raises(ScenarioError) as info:
        fn()
    err = info.value
    assert err.field == fld
    assert str(err).startswith(fld + ":")
    return str(err)


def _unchecked(sc, **changes):
    """``sc`` with ``changes`` and no validation (what the loader now refuses)."""
    return dataclasses.replace(sc, **changes)


# ------------------------------------------------------------------ sim.dt upper bound


def test_dt_above_the_controller_filter_time_constant_is_refused(paper_scenario):
    msg = _raises(lambda: paper_scenario.replace(dt=10.0), "sim.dt")
    assert "must be <= 0.1 s" in msg
    assert "controller.tau_f = 0.1" in msg and "controller.coord_filter_tau = 0.2" in msg
    assert "forward Euler" in msg and msg.endswith("got 10")
    _raises(lambda: paper_scenario.replace(dt=0.11), "sim.dt")
    assert paper_scenario.replace(dt=0.1).dt == 0.1  # the bound itself is allowed
    # the bound follows the scenario's own time constants
    msg = _raises(lambda: paper_scenario.replace(**{"controller.tau_f": 0.04}), "sim.dt")
    assert "must be <= 0.04 s" in msg and msg.endswith("got 0.05")
    msg = _raises(lambda: paper_scenario.replace(**{"controller.coord_filter_tau": 0.0}), "sim.dt")
    assert "controller.coord_filter_tau = 0)" in msg
    assert paper_scenario.replace(**{"controller.tau_f": 0.3}, dt=0.2).dt == 0.2


def _max_deviation(sc, ref) -> float:
    """Largest position deviation (m) of a run of ``sc`` from the fine-step run ``ref``."""
    from uuv_marl.sim import run_closed_loop

    tr = run_closed_loop(sc)
    assert not tr.aborted, tr.abort_reason
    k = np.round(tr.t / ref.scenario.dt).astype(int)
    ok = k < len(ref.t)
    return float(np.max(np.linalg.norm(tr.eta[ok, :, :3] - ref.eta[k[ok], :, :3], axis=-1)))


def test_a_step_just_past_tau_f_degrades_the_tracking():
    """lawnmower4_v0, 60 s: the deviation from a dt = 0.005 s run is 0.7 m at dt = tau_f
    = 0.1 s, 3.1 m at 0.11 s and 21 m at 0.15 s (docs/model.md, Step size)."""
    from uuv_marl.sim import run_closed_loop

    sc = load_scenario("lawnmower4_v0").replace(duration=60.0)
    ref = run_closed_loop(sc.replace(dt=0.005))
    at_bound = _max_deviation(sc.replace(dt=0.1), ref)
    past = _max_deviation(_unchecked(sc, dt=0.11), ref)
    far = _max_deviation(_unchecked(sc, dt=0.15), ref)
    assert at_bound < 1.0
    assert past > 3.0 * at_bound
    assert far > 10.0 * at_bound


@pytest.mark.parametrize("tau_f", [0.1, 0.05])
def test_a_step_past_twice_tau_f_diverges(tau_f):
    """Past 2·tau_f the forward-Euler command filter amplifies its error every step."""
    from uuv_marl.sim import run_closed_loop

    sc = load_scenario("paper_v0").replace(duration=30.0, **{"controller.tau_f": tau_f})
    assert not run_closed_loop(sc.replace(dt=tau_f)).aborted
    tr = run_closed_loop(_unchecked(sc, dt=2.5 * tau_f))
    assert tr.aborted and tr.abort_reason.startswith("divergence"), tr.abort_reason


def test_dt_10_diverges_at_its_first_step(paper_scenario):
    """The audit's case: `uuv-marl baseline` reported "ABORTED at 10 s: divergence"."""
    from uuv_marl.sim import run_closed_loop

    tr = run_closed_loop(_unchecked(paper_scenario, dt=10.0))
    assert tr.aborted and tr.abort_reason.startswith("divergence") and tr.abort_time == 10.0


# ------------------------------------------------------------------ sim.duration >= dt


def test_duration_shorter_than_one_step_is_refused(paper_scenario):
    msg = _raises(lambda: paper_scenario.replace(duration=0.01), "sim.duration")
    assert "must be >= sim.dt = 0.05 s" in msg and msg.endswith("got 0.01")
    data = scenario_to_dict(paper_scenario)
    data["sim"]["duration"] = 0.02
    _raises(lambda: scenario_from_dict(data), "sim.duration")
    # a dt raised above the duration names the duration too
    msg = _raises(lambda: paper_scenario.replace(duration=0.08, dt=0.1), "sim.duration")
    assert "must be >= sim.dt = 0.1 s" in msg
    one = paper_scenario.replace(duration=0.05)
    assert one.n_steps == 1
    assert _unchecked(paper_scenario, duration=0.01).n_steps == 0  # what it guards against


def test_duration_override_of_the_cli_is_refused(tmp_path, capsys):
    """``uuv-marl baseline --duration 0.01`` (an override sim.duration=0.01) fails at load."""
    from uuv_marl.cli import main

    out = tmp_path / "out"
    rc = main(["baseline", "--scenario", "paper_v0", "--duration", "0.01", "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "sim.duration: must be >= sim.dt = 0.05 s" in err
    assert not out.exists()


# ------------------------------------------------------------------ initial pitch


def test_initial_pitch_beyond_the_episode_pitch_limit_is_refused(paper_scenario):
    data = scenario_to_dict(paper_scenario)
    bad = copy.deepcopy(data)
    bad["vehicles"][2]["eta0"][3] = 2.0
    msg = _raises(lambda: scenario_from_dict(bad), "vehicles[2].eta0[3]")
    assert "must be in (-1.39626, 1.39626) rad" in msg
    assert "episode.max_pitch_deg = 80°" in msg and msg.endswith("got 2")
    bad["vehicles"][2]["eta0"][3] = -2.0
    _raises(lambda: scenario_from_dict(bad), "vehicles[2].eta0[3]")
    # exactly at the limit fails too (the failure check is |θ| >= max pitch)
    bad["vehicles"][2]["eta0"][3] = math.radians(80.0)
    _raises(lambda: scenario_from_dict(bad), "vehicles[2].eta0[3]")
    # the bound is the scenario's own episode limit
    low = copy.deepcopy(data)
    low["episode"]["max_pitch_deg"] = 30.0
    low["vehicles"][0]["eta0"][3] = 0.6  # 34°
    msg = _raises(lambda: scenario_from_dict(low), "vehicles[0].eta0[3]")
    assert "episode.max_pitch_deg = 30°" in msg
    low["vehicles"][0]["eta0"][3] = 0.5  # 29°
    assert scenario_from_dict(low).vehicles[0].eta0[3] == 0.5


def test_a_start_beyond_the_pitch_limit_fails_at_once(paper_scenario):
    """Why: the audit's θ0 = 2 rad aborted at 0.05 s with pitch_limit."""
    from uuv_marl.sim import run_closed_loop

    v = paper_scenario.vehicles
    eta0 = (*v[2].eta0[:3], 2.0, v[2].eta0[4])
    sc = _unchecked(paper_scenario, vehicles=(*v[:2], dataclasses.replace(v[2], eta0=eta0), *v[3:]))
    tr = run_closed_loop(sc)
    assert tr.aborted and tr.abort_reason == "pitch_limit (vehicles 3)"
    assert tr.abort_time == pytest.approx(paper_scenario.dt)


def test_the_start_perturbation_never_moves_the_pitch():
    """The nominal θ0 is the whole check: disturbances.init perturbs x, y, z and ψ only."""
    from uuv_marl.sim import BatchSim

    sc = load_scenario("paper_disturbed_v0")
    assert sc.disturbances.init.pos > 0 and sc.disturbances.init.heading_deg > 0
    sc = sc.replace(**{"vehicles[0].eta0": [*sc.vehicles[0].eta0[:3], 1.2, 0.0]})
    sim = BatchSim(sc, batch_size=16)  # < PARALLEL_MIN_BATCH: the serial kernel
    sim.reset(np.random.default_rng(0))
    theta0 = np.array([v.eta0[3] for v in sc.vehicles])
    assert np.array_equal(sim.eta[:, :, 3], np.broadcast_to(theta0, (16, sc.n_vehicles)))
    assert np.ptp(sim.eta[:, :, 4]) > 0 and np.ptp(sim.eta[:, :, 0]) > 0


# ------------------------------------------------------------------ the reference's meanings


def _reference_tables():
    from conftest import scenario_reference_tree
    from docutils import nodes

    tree = scenario_reference_tree()
    tables = []
    for table in tree.findall(nodes.table):
        rows = [[e.astext() for e in r.children] for r in table.findall(nodes.row)]
        ids = table.parent.get("ids") or ["top"]
        tables.append((ids[0], rows[0], rows[1:]))
    return tables


def test_every_key_of_the_scenario_reference_has_a_meaning():
    from uuv_marl import scenario as S
    from uuv_marl.paths.registry import path_kinds
    from uuv_marl.scenario import schema

    tables = _reference_tables()
    seen: dict[str, list[str]] = {}
    for ident, header, rows in tables:
        assert header[0] == "key" and header[-1] == "meaning", (ident, header)
        for r in rows:
            assert r[-1].strip(), f"{ident}: key {r[0]!r} has no meaning"
        seen[ident] = [r[0] for r in rows]
    # every table of the file format is there, with all its keys
    assert seen["scenario-sim"] == list(S._SIM_SPEC)
    assert seen["scenario-controller"] == list(S._CONTROLLER_SPEC)
    assert seen["scenario-coordination"] == list(schema._COORDINATION_KEYS)
    for key, (_, spec) in S._DISTURBANCE_SPECS.items():
        assert seen[f"scenario-disturbances-{key}"] == list(spec)
    assert seen["scenario-reward"] == list(S._REWARD_SPEC)
    assert seen["scenario-episode"] == list(S._EPISODE_SPEC)
    assert seen["scenario-vehicles"] == list(S._VEHICLE_KEYS)
    for name, kind in path_kinds().items():
        assert seen[f"path-kind-{name}"] == list(kind.spec)
    assert seen["top"] == ["name", "version", "description"]


def test_the_meanings_give_the_units_the_audit_asked_for():
    rows = {(ident, r[0]): r[-1] for ident, _, body in _reference_tables() for r in body}

    def meaning(table: str, key: str) -> str:
        return rows[(f"scenario-{table}", key)]

    d = meaning("disturbances-current", "direction")
    assert "rad" in d and "north (+x) towards east (+y)" in d and "false" in d
    assert "m/s" in meaning("disturbances-current", "gm_sigma")
    assert ", s:" in meaning("disturbances-current", "gm_tau")
    for key, unit in (("pos", "m"), ("ang", "rad"), ("lin", "m/s"), ("rate", "rad/s")):
        assert "standard deviation" in meaning("disturbances-noise", key)
        assert meaning("disturbances-noise", key).endswith(unit)
    assert "half-width" in meaning("disturbances-init", "pos")
    assert "U(−pos, pos)" in meaning("disturbances-init", "pos")
    assert "degrees" in meaning("disturbances-init", "heading_deg")
    assert "control steps" in meaning("disturbances-comm", "delay")
    assert meaning("disturbances-limits", "T_x").endswith(", N")
    assert meaning("disturbances-limits", "M_y").endswith("N·m")
    assert meaning("disturbances-limits", "M_z").endswith("N·m")
    assert "s:" in meaning("sim", "dt") and "RK4" in meaning("sim", "dt")
    assert "in s" in meaning("controller", "tau_f")


def test_a_key_without_a_meaning_fails_the_docs_build(monkeypatch):
    pytest.importorskip("sphinx")
    from docutils.parsers.rst import DirectiveError

    from uuv_marl.scenario import schema

    docs = copy.deepcopy(schema._PATH_KEY_DOCS)
    del docs["helix"]["phase"]
    monkeypatch.setattr(schema, "_PATH_KEY_DOCS", docs)

    with pytest.raises(DirectiveError) as info:
        _reference_tables()
    assert "vehicles[i].path.helix.phase" in info.value.msg
    assert "without a meaning" in info.value.msg


# ------------------------------------------------------------------ docs/residual.md seeds


def _seed_table() -> str:
    text = (ROOT / "docs" / "residual.md").read_text(encoding="utf-8")
    section = text.split("\n## Seeds\n", 1)[1].split("\n## ", 1)[0]
    return "\n".join(line for line in section.splitlines() if line.startswith("|"))


def test_the_seed_table_defines_its_symbols_and_states_the_reserved_ranges():
    from uuv_marl.distribution import SEED_RANGES

    table = _seed_table()
    assert not re.search(r"\d\s*E\s*[−-]", table), "an undefined E (it read as 0.2)"
    # every symbol of a formula is an option, and every formula has its default range
    assert "M = `--batches` (default 4)" in table and "E = `--episodes` (default 4)" in table
    assert "0 … 15 by default" in table
    for lo, hi in SEED_RANGES.values():
        span = f"{lo:,} … {hi:,}".replace(",", " ")
        assert span in table, span
    assert "1000 … 1999" in table and "10 000 … 19 999" in table
