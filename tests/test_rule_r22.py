"""Round 22's selection rule R22 (agents/generalist/scripts/rule_r22.py): R16 with the mean
compared with the reference's and the noisy-draw term allowed to tie."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "agents/generalist/scripts"))

from rule_r22 import choose  # noqa: E402

REF = {"name": "ref", "mean": -0.31, "worst": 0.05, "noisy": 0.004, "quiet": 0.0, "ss": 0.17}


def _cand(**kw):
    return {**REF, "name": "cand", **kw}


def test_a_tie_on_every_term_passes():
    assert choose([REF, _cand()])[0] == "cand"


def test_each_term_can_fail():
    for kw in (
        {"mean": -0.3099},
        {"worst": 0.0511},
        {"noisy": 0.00401},
        {"quiet": 0.00051},
        {"ss": 0.1711},
    ):
        win, ok = choose([REF, _cand(**kw)])
        assert win == "ref" and ok == [], kw


def test_slack_inside_the_bounds_passes_and_the_lowest_noisy_wins():
    a = _cand(name="a", worst=0.0509, quiet=0.0004, ss=0.1709, noisy=0.003)
    b = _cand(name="b", noisy=0.002)
    win, ok = choose([REF, a, b])
    assert win == "b" and {r["name"] for r in ok} == {"a", "b"}
