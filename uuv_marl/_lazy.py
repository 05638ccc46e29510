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
    of ``package``) and cache it in the package; names in ``submodules`` are submodules."""
    subs = frozenset(submodules)

    def __getattr__(name: str):
        if name in subs:
            value = importlib.import_module(f"{package}.{name}")
        else:
            mod = where.get(name)
            if mod is None:
                raise AttributeError(f"module {package!r} has no attribute {name!r}")
            full = mod if "." in mod else f"{package}.{mod}"
            value = getattr(importlib.import_module(full), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where) | subs)

    return __getattr__, __dir__
