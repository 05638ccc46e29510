"""Per-version numba cache directories (uuv_marl._cache): stale kernels are never loaded
after an edit of an inlined callee, and concurrent processes never break each other."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from uuv_marl import _cache

PKG = Path(_cache.__file__).resolve().parent


def _write(path, text=""):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)


def test_digest_scoped_to_kernel_sources(tmp_path):
    pkg = tmp_path / "uuv_marl"
    _write(pkg / "__init__.py")
    _write(pkg / "consts.py", "K = 1\n")
    _write(pkg / "sub" / "__init__.py")
    _write(pkg / "sub" / "callee.py", "from numba import njit\nfrom uuv_marl.consts import K\n")
    _write(pkg / "sub" / "kern.py", "from numba import njit\nfrom uuv_marl.sub import callee\n")
    _write(pkg / "cli.py", "import argparse\n")
    names = {os.path.relpath(p, pkg) for p in _cache.kernel_sources(str(pkg))}
    assert names == {"consts.py", "sub/callee.py", "sub/kern.py"}
    d0 = _cache.sources_digest(str(pkg))
    _write(pkg / "cli.py", "import argparse  # edited\n")  # not a kernel source
    assert _cache.sources_digest(str(pkg)) == d0
    _write(pkg / "consts.py", "K = 2\n")  # a constant frozen into a kernel
    d1 = _cache.sources_digest(str(pkg))
    _write(pkg / "sub" / "callee.py", "from numba import njit\n# edited\n")
    assert len({d0, d1, _cache.sources_digest(str(pkg))}) == 3


def test_real_package_scope():
    names = {os.path.relpath(p, PKG) for p in _cache.kernel_sources()}
    for f in ("kernel.py", "envs/batch.py", "envs/reward.py", "frame.py", "control/layout.py"):
        assert f in names
    for f in ("cli.py", "bench.py", "plots.py", "rl/train.py", "envs/viewer.py"):
        assert f not in names


def test_cache_root_and_prune(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "nc"))
    root = _cache.cache_root("ab" * 20)
    assert root == str(tmp_path / "nc" / f"uuv_marl-{'ab' * 8}")
    parent = tmp_path / "nc"
    os.makedirs(root)
    now = time.time()
    old = []
    for k in range(5):
        d = parent / f"uuv_marl-old{k}"
        d.mkdir()
        (d / "f.nbi").write_text("")
        t = now - 3 * 86400 - k  # old{0} is the newest
        os.utime(d, (t, t))
        old.append(d)
    fresh = parent / "uuv_marl-fresh"
    fresh.mkdir()
    other = parent / "someone_else"
    other.mkdir()
    gone = _cache.prune(root, now)
    # kept: the current dir, the fresh one and old0 (KEEP = 3 newest), never foreign dirs
    assert sorted(map(os.path.basename, gone)) == ["uuv_marl-old1", "uuv_marl-old2",
                                                   "uuv_marl-old3", "uuv_marl-old4"]  # fmt: skip
    assert os.path.isdir(root) and fresh.is_dir() and old[0].is_dir() and other.is_dir()


CALLER = """\
from numba import njit

from uuv_marl.zz_callee import value


@njit(cache=True)
def caller():
    return value() + 0
"""
CALLEE = """\
from numba import njit


@njit(cache=True, inline="always")
def value():
    return {v}
"""
PROBE = (
    "import uuv_marl, uuv_marl._cache as c; from uuv_marl.zz_caller import caller;"
    "r = caller(); print(r, caller.stats.cache_hits.__len__() > 0 and "
    "sum(caller.stats.cache_hits.values()) > 0, c._state['root'])"
)


def _run_four(root_dir: Path) -> list[tuple[int, bool, str]]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["PYTHONPATH"] = str(root_dir)
    env.pop("NUMBA_DISABLE_JIT", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", PROBE],
            env=env,
            cwd=root_dir,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )  # fmt: skip
        for _ in range(4)
    ]
    out = []
    for p in procs:
        so, se = p.communicate(timeout=300)
        assert p.returncode == 0, se
        v, hit, root = so.split()
        out.append((int(v), hit == "True", root))
    return out


def test_four_processes_after_an_edit_of_an_inlined_callee(tmp_path):
    """A temp copy of the package with a cached kernel that inlines a function of another
    file: 4 processes at once, an edit of the callee, 4 processes at once again."""
    copy = tmp_path / "site"
    shutil.copytree(PKG, copy / "uuv_marl", ignore=shutil.ignore_patterns("__pycache__"))
    pkg = copy / "uuv_marl"
    _write(pkg / "zz_caller.py", CALLER)
    _write(pkg / "zz_callee.py", CALLEE.format(v=1))

    first = _run_four(copy)
    assert {v for v, _, _ in first} == {1}
    (root1,) = {r for _, _, r in first}
    assert root1.startswith(str(pkg / "__pycache__" / "numba-"))
    assert list(Path(root1).glob("*.nbi"))  # the kernel was cached there

    again = _run_four(copy)  # unchanged sources: every process loads the cache
    assert all(hit for _, hit, _ in again) and {r for _, _, r in again} == {root1}

    _write(pkg / "zz_callee.py", CALLEE.format(v=2))  # numba alone would load the stale 1
    second = _run_four(copy)
    assert {v for v, _, _ in second} == {2}
    (root2,) = {r for _, _, r in second}
    assert root2 != root1 and os.path.isdir(root1)  # the old version's files were not deleted
