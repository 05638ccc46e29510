"""The kernel experiments kept as patches (agents/generalist/experiments/*.patch, README
rounds 18 and 21) apply to the commit recorded for each in experiments/BASES.json, so their
documented commands reproduce the tables; a grid script refuses to run without its patch
instead of running the plain law."""

import json
import os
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


BASES = json.loads((ROOT / "agents/generalist/experiments/BASES.json").read_text())


def test_every_patch_has_a_base():
    assert {p.name for p in PATCHES} == set(BASES) - {"note"}


@pytest.mark.parametrize("patch", PATCHES, ids=lambda p: p.name)
def test_patch_applies_to_its_base(patch, tmp_path):
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    env = dict(os.environ, GIT_INDEX_FILE=str(tmp_path / "index"))
    base = BASES[patch.name]
    r = subprocess.run(["git", "read-tree", base], cwd=ROOT, env=env, capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"commit {base} not in this clone (shallow?)")
    r = subprocess.run(
        ["git", "apply", "--check", "--cached", str(patch)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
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
