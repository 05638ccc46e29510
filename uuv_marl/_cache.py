"""Per-version numba cache directories for this package's kernels (process-safe).

numba keys a cached function by *its own* source file, not by the files whose functions
or constants it inlines: after editing ``frame.py`` numba would load the cached fused
step of ``envs/batch.py`` and silently run the old code.  So this package's kernels are
cached in a directory named after a digest of the **kernel sources** — the modules that
define compiled functions (they use ``njit``) and the package modules those import
(constants such as :mod:`uuv_marl.control.layout` are frozen into the compiled code):

    <package>/__pycache__/numba-<digest>/<subpackage>/...       (default)
    $NUMBA_CACHE_DIR/uuv_marl-<digest>/<subpackage>/...          (if that is set)
    ~/.cache/uuv_marl/numba-<digest>/...                         (read-only installs)

Any edit of a kernel source gives a new directory, so a stale kernel is never loaded,
and nothing is ever deleted that another process (SubprocVecEnv or Ray workers importing
at once) may be reading: numba writes each cache file atomically, and processes with the
same sources share the directory.  Editing a non-kernel module (the CLI, the scenario
loader, docs) keeps the cache.  Directories of other versions are pruned once they are
more than :data:`PRUNE_AGE_S` old (the :data:`KEEP` newest are always kept).

:func:`guard` runs on ``import uuv_marl`` without importing numba: it computes the digest
(≈ 1 ms) and registers the cache locator the moment numba is imported.
"""

from __future__ import annotations

import glob
import hashlib
import importlib.abc
import os
import re
import shutil
import sys
import tempfile
import time

_PKG = os.path.dirname(os.path.abspath(__file__))
#: Other-version cache directories older than this are deleted (seconds).
PRUNE_AGE_S = 24 * 3600.0
#: ... but the KEEP most recently used ones are always kept.
KEEP = 3
_KERNEL = re.compile(r"^(?:from numba(?:\.\w+)* import|import numba)\b", re.M)
_FROM = re.compile(r"^\s*from (uuv_marl(?:\.\w+)*) import ([^\n(]+|\([^)]*\))", re.M)
_IMPORT = re.compile(r"^\s*import (uuv_marl(?:\.\w+)*)", re.M)
_state: dict = {}


def _module_file(pkg_dir: str, dotted: str) -> str | None:
    parts = dotted.split(".")[1:]
    base = os.path.join(pkg_dir, *parts)
    for cand in (base + ".py", os.path.join(base, "__init__.py")):
        if os.path.isfile(cand):
            return cand
    return None


def kernel_sources(pkg_dir: str = _PKG) -> list[str]:
    """The files whose edits can change a compiled kernel: every module of the package
    that imports numba at module level (defines or compiles kernels) and the package
    modules it imports names from."""
    files = sorted(glob.glob(os.path.join(pkg_dir, "**", "*.py"), recursive=True))
    out = set()
    for path in files:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        if not _KERNEL.search(text):
            continue
        out.add(path)
        for mod, names in _FROM.findall(text):
            names = re.sub(r"\bas\s+\w+", "", names)
            for name in re.findall(r"\w+", names):
                sub = _module_file(pkg_dir, f"{mod}.{name}")  # `from pkg import module`
                f = sub or _module_file(pkg_dir, mod)  # `from module import name`
                if f:
                    out.add(f)
        for mod in _IMPORT.findall(text):
            f = _module_file(pkg_dir, mod)
            if f:
                out.add(f)
    return sorted(out)


def sources_digest(pkg_dir: str = _PKG) -> str:
    """SHA-1 over the relative paths and bytes of :func:`kernel_sources`."""
    h = hashlib.sha1()
    for path in kernel_sources(pkg_dir):
        h.update(os.path.relpath(path, pkg_dir).encode())
        with open(path, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def _writable(d: str) -> bool:
    try:
        os.makedirs(d, exist_ok=True)
        tempfile.TemporaryFile(dir=d).close()
        return True
    except OSError:
        return False


def cache_root(digest: str, pkg_dir: str = _PKG) -> str:
    """The cache directory of this version of the kernels (see the module docstring)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return os.path.join(user, f"uuv_marl-{digest[:16]}")
    root = os.path.join(pkg_dir, "__pycache__", f"numba-{digest[:16]}")
    if _writable(root):
        return root
    return os.path.join(os.path.expanduser("~"), ".cache", "uuv_marl", f"numba-{digest[:16]}")


def prune(root: str, now: float | None = None) -> list[str]:
    """Delete sibling cache directories of other versions that are older than
    PRUNE_AGE_S, keeping the KEEP most recent; returns the deleted paths."""
    parent, name = os.path.split(root)
    prefix = name.rsplit("-", 1)[0] + "-"
    now = time.time() if now is None else now
    try:
        others = [
            os.path.join(parent, n)
            for n in os.listdir(parent)
            if n.startswith(prefix) and n != name
        ]
        others.sort(key=os.path.getmtime, reverse=True)
    except OSError:
        return []
    gone = []
    for d in others[KEEP - 1 :]:
        try:
            if now - os.path.getmtime(d) > PRUNE_AGE_S:
                shutil.rmtree(d, ignore_errors=True)
                gone.append(d)
        except OSError:
            pass
    return gone


def install_locator(root: str, pkg_dir: str = _PKG) -> bool:
    """Register (first in numba's list) a cache locator that puts the package's kernels
    under ``root``; True if numba's cache API was found."""
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    base = getattr(caching, "InTreeCacheLocator", None) or getattr(
        caching, "_InTreeCacheLocator", None
    )
    if impl is None or base is None:  # pragma: no cover - unknown numba version
        return False
    prefix = os.path.join(pkg_dir, "")

    class PackageVersionLocator(base):
        """This package's kernels → ``root``/<subpackage> (see :mod:`uuv_marl._cache`)."""

        def __init__(self, py_func, py_file):
            super().__init__(py_func, py_file)
            rel = os.path.relpath(os.path.dirname(os.path.abspath(py_file)), pkg_dir)
            self._cache_path = os.path.normpath(os.path.join(root, rel))

        @classmethod
        def from_function(cls, py_func, py_file):
            if not os.path.abspath(py_file).startswith(prefix):
                return None
            return super().from_function(py_func, py_file)

    impl._locator_classes = [
        c for c in impl._locator_classes if c.__name__ != "PackageVersionLocator"
    ]
    impl._locator_classes.insert(0, PackageVersionLocator)
    return True


class _NumbaHook(importlib.abc.MetaPathFinder):
    """Install the locator right after ``numba.core.caching`` is imported."""

    def find_spec(self, name, path, target=None):
        if name != "numba.core.caching":
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        orig = loader.exec_module

        def exec_module(module):
            orig(module)
            _install_pending()

        loader.exec_module = exec_module
        return spec


def _install_pending() -> None:
    root = _state.get("root")
    if root and not _state.get("installed"):
        _state["installed"] = install_locator(root, _state["pkg"])


def guard(pkg_dir: str = _PKG) -> str | None:
    """Point numba's cache for this package at the per-version directory; returns it
    (None if the digest cannot be computed).  Never raises for file-system problems."""
    try:
        digest = sources_digest(pkg_dir)
    except OSError:
        return None
    root = cache_root(digest, pkg_dir)
    _state.update(root=root, pkg=pkg_dir, installed=False)
    try:
        os.makedirs(root, exist_ok=True)
        os.utime(root)  # mark as recently used (pruning keeps the newest)
    except OSError:
        pass
    prune(root)
    if "numba.core.caching" in sys.modules:
        _install_pending()
    elif not any(isinstance(f, _NumbaHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _NumbaHook())
    return root
