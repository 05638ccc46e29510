"""The shipped generalist (agents/generalist, an ensemble of six gated residual policies)
re-measured on the heldout_v2 suite.

Re-runs ``uuv-marl evaluate --agent agents/generalist --suite heldout_v2`` with the code on
this branch, checks it reproduces the committed report (agents/generalist/eval_heldout_v2.json)
and checks the issue-12 targets on the fresh numbers.  Targets the shipped agent does not
reach are strict xfails (see agents/generalist/README.md): they fail loudly if the agent
starts meeting them, so the README's claims stay true.
"""

import json
from pathlib import Path

import pytest
from conftest import rerun_suite, suite_target_params

ROOT = Path(__file__).resolve().parent.parent
AGENT = ROOT / "agents" / "generalist"
REPORT = AGENT / "eval_heldout_v2.json"

#: The suite re-measurement (33 scenarios, 20 episodes each, six policies) takes ~4 min on
#: a quiet 2-core machine and took over 15 min on a slower one (2026-12-22, where the
#: whole test stage ran ~3x slower): the default 900 s hang guard is too short for it.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(2700)]

#: Write the committed report as this test runs it, with torch's default thread count (no
#: OMP_NUM_THREADS=1): float32 matrix products on 1 and 2 threads round differently, and
#: over 300 s episodes that moved costs by up to 1.0e-9 relative (round 7, measured).
#: The CPU that wrote the committed report (vendor, torch CPU capability; round 3's
#: 6-member ensemble was evaluated on an AMD EPYC): 1e-9 there, conftest.OTHER_CPU_REL elsewhere.
REPORT_CPU = ("AuthenticAMD", "AVX2")

COMMITTED = json.loads(REPORT.read_text()) if REPORT.exists() else None


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    return rerun_suite(AGENT, tmp_path_factory.mktemp("suite"))


def test_committed_report_reproduces(fresh):
    from conftest import assert_suite_report_reproduces

    assert COMMITTED is not None, f"missing {REPORT}"
    assert_suite_report_reproduces(fresh, COMMITTED, REPORT_CPU)
    agent = fresh["agents"]["residual"]
    assert agent["kind"] == "ensemble" and agent["members"] == [f"member{k}" for k in range(6)]
    assert fresh["tuned_file"].endswith("agents/tuned/mixed_v1_guards.json")
    # rounds 12-22: the members sit on the zone law, not on the comparison law
    zone = json.loads((ROOT / "agents/tuned/mixed_v1_zone6b.json").read_text())["gains"]
    assert agent["base_gains"] == zone
    assert (zone["ilos_band_m"], zone["ilos_z"]) == (0.5, 0.0) and zone["ilos_y"] > 1.0
    # round 16's deadband on the filtered error
    assert (zone["ilos_filter_s"], zone["ilos_deadband_m"], zone["ilos_leak_s"]) == (10, 0.03, 5)
    # round 22c's cycle-triggered look-ahead
    assert (zone["cycle_filter_s"], zone["cycle_share"], zone["cycle_eps_factor"]) == (
        30,
        0.35,
        1.5,
    )
    gate = agent["gate"]
    assert gate["axis_scale"] == [1.0, 0.25, 1.0]
    assert (gate["du_start_mps"], gate["du_stop_mps"]) == (0.5, 1.0)
    assert (gate["rate_start_radps"], gate["rate_stop_radps"]) == (0.6, 0.8)
    assert (gate["hold_start"], gate["hold_stop"]) == (0.3, 0.5)
    # round 7's settle hold (agents/generalist/README.md, "Round 7")
    assert (gate["settle_start"], gate["settle_stop"], gate["settle_steps"]) == (0.19, 0.38, 200.0)


@pytest.mark.parametrize("key", suite_target_params(COMMITTED))
def test_target(fresh, key):
    from uuv_marl.rl.suite import TARGETS

    value = fresh["summary"][key]
    assert value is not None and value <= TARGETS[key], (key, value)
