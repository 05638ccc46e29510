"""Lazy module attributes (PEP 562), shared by the package ``__init__`` files."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping


def lazy_exports(
    package: str, where: Mapping[str, str], submodules: Iterable[str] = ()
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` that import ``name`` from module
    ``where[name]`` on first access (a dotted name is absolute, a bare one is a submodule
    of ``package``) and cache it in the package; names in ``submodules`` are submodules.

    Any other public (not underscored) name that is a submodule of ``package`` is imported
    on first access too, so that ``import uuv_marl`` followed by
    ``uuv_marl.distribution.SEED_RANGES`` works as if ``uuv_marl.distribution`` had been
    imported.  An ImportError raised inside such a submodule (a missing optional
    dependency) propagates as it is."""
    subs = frozenset(submodules)

    def __getattr__(name: str):
        if name in subs:
            value = importlib.import_module(f"{package}.{name}")
        else:
            mod = where.get(name)
            if mod is None:
                if not _is_submodule(package, name):
                    raise AttributeError(f"module {package!r} has no attribute {name!r}")
                value = importlib.import_module(f"{package}.{name}")
            else:
                full = mod if "." in mod else f"{package}.{mod}"
                value = getattr(importlib.import_module(full), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where) | subs)

    return __getattr__, __dir__


def _is_submodule(package: str, name: str) -> bool:
    """Whether ``package.name`` is a public submodule (found without importing it)."""
    if not name.isidentifier() or name.startswith("_"):
        return False  # (dunders such as __path__ / __wrapped__ probes, private modules)
    import importlib.util  # (here: ``import uuv_marl`` does not need it)

    try:
        return importlib.util.find_spec(f"{package}.{name}") is not None
    except (ImportError, ValueError):
        return False
