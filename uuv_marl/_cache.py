"""Drop numba's on-disk cache of this package when any of its sources changed.

numba keys a cached function by the timestamp of *its own* file, not of the files whose
functions it inlines: editing ``frame.py`` leaves the cached fused step of
``envs/batch.py`` in place, silently running the old code (after a ``git pull`` into an
editable install, for example).  :func:`guard` runs on ``import uuv_marl``: it hashes the
package's sources (≈ 1 ms) and, when the digest differs from the one recorded beside the
cache, deletes the package's ``*.nbi`` / ``*.nbc`` files so every kernel is recompiled.
"""

from __future__ import annotations

import glob
import hashlib
import os

STAMP = "uuv_marl_sources.sha1"
_PKG = os.path.dirname(os.path.abspath(__file__))


def sources_digest(pkg_dir: str = _PKG) -> str:
    """SHA-1 over the relative paths and bytes of every ``*.py`` file under ``pkg_dir``."""
    h = hashlib.sha1()
    for path in sorted(glob.glob(os.path.join(pkg_dir, "**", "*.py"), recursive=True)):
        h.update(os.path.relpath(path, pkg_dir).encode())
        with open(path, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def _cache_files(pkg_dir: str) -> list[str]:
    files = []
    for ext in ("nbi", "nbc"):
        files += glob.glob(os.path.join(pkg_dir, "**", "__pycache__", f"*.{ext}"), recursive=True)
        user_dir = os.environ.get("NUMBA_CACHE_DIR")
        if user_dir:  # numba mirrors the source tree below NUMBA_CACHE_DIR
            pattern = os.path.join(user_dir, "**", os.path.basename(pkg_dir), "**", f"*.{ext}")
            files += glob.glob(pattern, recursive=True)
    return files


def guard(pkg_dir: str = _PKG) -> bool:
    """Delete stale cache files if the sources changed; True if it deleted or re-stamped.

    Never raises for file-system problems (read-only installs keep numba's own behaviour).
    """
    try:
        digest = sources_digest(pkg_dir)
        stamp = os.path.join(pkg_dir, "__pycache__", STAMP)
        try:
            with open(stamp) as fh:
                if fh.read().strip() == digest:
                    return False
        except OSError:
            pass
        for path in _cache_files(pkg_dir):
            try:
                os.remove(path)
            except OSError:
                pass
        os.makedirs(os.path.dirname(stamp), exist_ok=True)
        with open(stamp, "w") as fh:
            fh.write(digest + "\n")
        return True
    except OSError:
        return False
