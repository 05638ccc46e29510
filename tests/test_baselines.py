"""The committed baselines (baselines/) are reproduced by the CLI code path.

Each case re-runs ``uuv-marl baseline`` in-process (``uuv_marl.cli.main``, metrics only) and
checks the fresh ``metrics.json`` against the committed one with
:func:`uuv_marl.metrics.compare_metrics` (relative tolerance 1e-6).  If a change to the
model, controller or metrics is intended, regenerate the baselines with the commands in
``baselines/README.md`` and commit them together with the change.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from uuv_marl.cli import main
from uuv_marl.metrics import compare_metrics, read_metrics

BASELINES = Path(__file__).resolve().parents[1] / "baselines"

CASES = [
    # (committed directory, CLI arguments) -- exactly the commands of baselines/README.md
    ("paper_v0/paper", ["--scenario", "paper_v0", "--controller", "paper"]),
    ("paper_v0/pid", ["--scenario", "paper_v0", "--controller", "pid"]),
    ("paper_noise_v0/paper", ["--scenario", "paper_noise_v0", "--noise", "--controller", "paper"]),
    ("paper_noise_v0/pid", ["--scenario", "paper_noise_v0", "--noise", "--controller", "pid"]),
]


@pytest.mark.parametrize("subdir, args", CASES, ids=[c[0] for c in CASES])
def test_baseline_metrics_reproduced(subdir, args, tmp_path, capsys):
    ref_file = BASELINES / subdir / "metrics.json"
    if not ref_file.exists():
        pytest.skip(f"{ref_file} not present (not running from a source checkout)")
    out = tmp_path / "out"
    rc = main(["baseline", *args, "--out", str(out), "--no-progress", "--no-figures"])
    assert rc == 0
    new = read_metrics(out / "metrics.json")
    ref = read_metrics(ref_file)
    diff = compare_metrics(new, ref, rtol=1e-6)
    assert diff == [], f"{subdir}: metrics differ from the committed baseline at {diff[:10]}"
    assert new["aborted"] is False


def test_compare_baseline_present():
    """The committed Fig. 9 comparison (noisy paper vs noisy PID) exists and is consistent."""
    cmp_file = BASELINES / "paper_noise_v0" / "compare" / "compare_metrics.json"
    if not cmp_file.exists():
        pytest.skip("baselines not present")
    assert (cmp_file.parent / "fig9_compare.png").stat().st_size > 0
    cmp = read_metrics(cmp_file)
    for ctrl in ("paper", "pid"):
        ref = read_metrics(BASELINES / "paper_noise_v0" / ctrl / "metrics.json")
        assert compare_metrics(cmp[ctrl], ref, rtol=1e-6) == [], ctrl
