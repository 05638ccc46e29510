"""The shipped residual agent meets issue 5's targets, re-measured by `uuv-marl evaluate`.

Re-runs the evaluation of ``agents/paper_disturbed_ppo`` on the 20 held-out seeds
(1000-1019) with the code on this branch, checks it reproduces the committed reports, and
checks the targets against the fresh numbers.
"""

import json
from pathlib import Path

import pytest

from uuv_marl.cli import main

ROOT = Path(__file__).resolve().parent.parent
AGENT = ROOT / "agents" / "paper_disturbed_ppo"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = {}
    for sc in ("paper_disturbed_v0", "paper_v0"):
        path = tmp_path_factory.mktemp("eval") / f"eval_{sc}.json"
        args = ["evaluate", "--agent", str(AGENT), "--scenario", sc, "--episodes", "20"]
        assert main([*args, "--seed0", "1000", "--json", str(path)]) == 0
        out[sc] = json.loads(path.read_text())["policies"]
    return out


@pytest.mark.parametrize("sc", ["paper_disturbed_v0", "paper_v0"])
def test_committed_reports_reproduce(fresh, sc, learned_policy_rel):
    committed = json.loads((AGENT / f"eval_{sc}.json").read_text())["policies"]
    for name, pol in committed.items():
        # the analytic rows to 1e-9 everywhere; the network's to 1e-9 on a CPU like the
        # reports' and within conftest.OTHER_CPU_REL elsewhere (float32 MKL kernels)
        rel = learned_policy_rel if name == "residual" else 1e-9
        for key in ("mean_cost", "rms_cross_track_m", "rms_vertical_m", "failure_rate"):
            assert fresh[sc][name][key] == pytest.approx(pol[key], rel=rel), (name, key)


def test_disturbed_targets(fresh):
    p = fresh["paper_disturbed_v0"]
    res, ana, tun = p["residual"], p["analytic"], p["analytic_tuned"]
    assert res["mean_cost"] <= 0.40 * ana["mean_cost"]  # ≥ 60 % lower than paper gains
    assert res["mean_cost"] <= 0.75 * tun["mean_cost"]  # ≥ 25 % lower than tuned gains

    def combined(m):
        return m["rms_cross_track_m"] + m["rms_vertical_m"]

    assert combined(res) < combined(ana) and combined(res) < combined(tun)
    assert res["failure_rate"] <= min(ana["failure_rate"], tun["failure_rate"])


def test_clean_scenario_not_worse(fresh):
    p = fresh["paper_v0"]
    assert p["residual"]["mean_cost"] <= 1.05 * p["analytic"]["mean_cost"]
    assert p["residual"]["failure_rate"] <= p["analytic"]["failure_rate"]
