"""The distilled generalist (agents/generalist_distilled: one 128×128 gated residual policy
distilled from the shipped ensemble, agents/generalist/README.md "Round 23").

Fast: the agent loads as a single policy on the ensemble's base law and gate, and its
committed selection reports pass rule R19D against the ensemble's (the rule it was kept
by).  Slow: ``uuv-marl evaluate --agent agents/generalist_distilled --suite heldout_v2``
re-run with the code on this branch reproduces the committed report, and the issue-12
targets are checked on the fresh numbers (those the committed report misses are strict
xfails, so the README's claims stay true).
"""

import json
from pathlib import Path

import pytest
from conftest import rerun_suite, suite_target_params

ROOT = Path(__file__).resolve().parent.parent
AGENT = ROOT / "agents" / "generalist_distilled"
TEACHER = ROOT / "agents" / "generalist"
REPORT = AGENT / "eval_heldout_v2.json"
#: the CPU that wrote the committed report (as in test_generalist_agent.py)
REPORT_CPU = ("AuthenticAMD", "AVX2")

COMMITTED = json.loads(REPORT.read_text()) if REPORT.exists() else None


def test_it_is_one_policy_on_the_ensembles_law_and_gate():
    import torch as th

    from uuv_marl.rl.evaluate import load_agent

    pol, info = load_agent(str(AGENT))
    teacher, tinfo = load_agent(str(TEACHER))
    assert info["kind"] != "ensemble" and tinfo["kind"] == "ensemble"
    assert info["base_gains"] == tinfo["base_gains"]
    assert pol.cfg.to_dict() == teacher.cfg.to_dict()
    layers = [m for m in pol.model.policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)]
    assert [m.out_features for m in layers] == [128, 128]
    cfg = json.loads((AGENT / "config.json").read_text())
    assert cfg["distilled"]["from"] == "agents/generalist"
    rep = json.loads((AGENT / "distill.json").read_text())
    assert [r["kind"] for r in rep["rounds"]] == ["behaviour cloning", "DAgger", "DAgger"]
    # the data draws lie inside the training range (0-99 999), away from selection and suite
    assert all(90_000 <= s <= 99_999 for r in rep["rounds"] for s in r["draws"])


@pytest.mark.jit_only  # the rule's noisy-draw term samples ~160 draws: ~4 s each uncompiled
def test_committed_selection_passes_r19d_against_the_ensemble():
    import sys

    sys.path.insert(0, str(TEACHER / "scripts"))  # the rule scripts import each other
    import rule_r19d as r

    ref, cand = r.scores("E16z6b"), r.scores("D23")
    assert r.passes(ref, cand)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    return rerun_suite(AGENT, tmp_path_factory.mktemp("suite"))


@pytest.mark.slow
@pytest.mark.timeout(2700)
def test_committed_report_reproduces(fresh):
    from conftest import assert_suite_report_reproduces

    assert COMMITTED is not None, f"missing {REPORT}"
    assert_suite_report_reproduces(fresh, COMMITTED, REPORT_CPU)
    assert fresh["tuned_file"].endswith("agents/tuned/mixed_v1_guards.json")


@pytest.mark.slow
@pytest.mark.timeout(2700)
@pytest.mark.parametrize("key", suite_target_params(COMMITTED))
def test_target(fresh, key):
    from uuv_marl.rl.suite import TARGETS

    value = fresh["summary"][key]
    assert value is not None and value <= TARGETS[key], (key, value)
