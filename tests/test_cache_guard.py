"""The numba cache guard: stale cache files go when any package source changes."""

from __future__ import annotations

import os

from uuv_marl import _cache


def _touch(path, text=""):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)


def test_guard_deletes_cache_only_when_sources_change(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = str(tmp_path / "pkg")
    _touch(os.path.join(pkg, "a.py"), "x = 1\n")
    _touch(os.path.join(pkg, "sub", "b.py"), "y = 2\n")
    nbi = os.path.join(pkg, "sub", "__pycache__", "b.f-1.py311.nbi")
    nbc = os.path.join(pkg, "sub", "__pycache__", "b.f-1.py311.1.nbc")
    _touch(nbi)
    _touch(nbc)
    assert _cache.guard(pkg) is True  # no stamp yet: caches of unknown provenance go
    assert not os.path.exists(nbi) and not os.path.exists(nbc)
    _touch(nbi)
    assert _cache.guard(pkg) is False  # unchanged sources: the cache stays
    assert os.path.exists(nbi)
    _touch(os.path.join(pkg, "a.py"), "x = 3\n")  # an inlined callee's file changes
    assert _cache.guard(pkg) is True
    assert not os.path.exists(nbi)
    assert _cache.guard(pkg) is False


def test_digest_depends_on_content_and_names(tmp_path):
    pkg = str(tmp_path / "p")
    _touch(os.path.join(pkg, "a.py"), "x = 1\n")
    d1 = _cache.sources_digest(pkg)
    _touch(os.path.join(pkg, "a.py"), "x = 2\n")
    d2 = _cache.sources_digest(pkg)
    os.rename(os.path.join(pkg, "a.py"), os.path.join(pkg, "c.py"))
    d3 = _cache.sources_digest(pkg)
    assert len({d1, d2, d3}) == 3
