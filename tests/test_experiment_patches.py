"""The kernel experiments kept as patches (agents/generalist/experiments/*.patch, README
rounds 18 and 21) still apply to this tree, so their documented commands reproduce the
tables; a grid script refuses to run without its patch instead of running the plain law."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PATCHES = sorted((ROOT / "agents/generalist/experiments").glob("*.patch"))


def test_there_are_patches():
    assert {p.name for p in PATCHES} >= {
        "round18_los_observer.patch",
        "round21_settled_bandwidth.patch",
    }


@pytest.mark.parametrize("patch", PATCHES, ids=lambda p: p.name)
def test_patch_applies(patch):
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    r = subprocess.run(
        ["git", "apply", "--check", str(patch)], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr


def test_settled_bandwidth_script_needs_its_patch():
    r = subprocess.run(
        [sys.executable, "agents/generalist/scripts/settled_bandwidth.py", "--draws", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0
    assert "round21_settled_bandwidth.patch" in r.stderr
