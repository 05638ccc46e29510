"""OMP_WAIT_POLICY and the torch import order (issue 10 item 5)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import os, sys, warnings
first = sys.argv[1]
if first == "torch":
    import torch
    import uuv_marl.rl as r
else:
    import uuv_marl.rl as r
    import torch
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    n = r.torch_threads(2)
print(r.OMP_POLICY_MISSED, n, os.environ["OMP_WAIT_POLICY"], len(w))
"""


def _probe(first: str, **env_extra) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    env.update(env_extra)
    out = subprocess.run(
        [sys.executable, "-c", PROBE, first], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


@pytest.mark.parametrize(
    "first, env, expected",
    [
        ("uuv_marl", {}, ["False", "2", "PASSIVE", "0"]),  # policy set before torch starts
        ("torch", {}, ["True", "1", "PASSIVE", "1"]),  # too late: one thread, one warning
        ("torch", {"OMP_WAIT_POLICY": "PASSIVE"}, ["False", "2", "PASSIVE", "0"]),  # user's
    ],
)
def test_import_order_detected(first, env, expected):
    pytest.importorskip("torch")
    assert _probe(first, **env) == expected
