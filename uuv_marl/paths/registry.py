"""The path-kind registry: per kind, its scenario-file spec, the class that builds it, its
docs and its random family for scenario distributions, in one :class:`PathKind` that the
kind's own module registers.

A path kind is one module in :mod:`uuv_marl.paths.kinds` that defines a :class:`Path`
subclass and calls :func:`register` with its :class:`PathKind`.  Every consumer reads this
registry: the scenario parser (:mod:`uuv_marl.scenario`, ``PATH_KINDS``), :func:`make_path`,
the scenario-file reference of the docs (``docs/_ext/uuv_docs.py``) and the scenario
distributions (:mod:`uuv_marl.distribution`, which draw the kinds that have a ``sampler``).
The kind modules are found on first use (:func:`path_kinds`), so adding a kind means adding
its module and nothing else.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from uuv_marl.errors import PathSpecError, ScenarioError
from uuv_marl.paths.base import Path
from uuv_marl.paths.sampling import FamilySampler
from uuv_marl.validators import _REQUIRED, _check_keys, _join, _str, _table

__all__ = ["PathKind", "register", "path_kinds", "parse_path_spec", "make_path"]

#: The package whose modules are the path kinds.
KINDS_PACKAGE = "uuv_marl.paths.kinds"


@dataclass(frozen=True)
class PathKind:
    """One path kind.

    ``spec`` maps each key of the kind's ``path = { kind = ..., ... }`` table to
    ``(validator, default)`` (:mod:`uuv_marl.validators`; ``_REQUIRED`` marks a required key);
    its keys are the keyword arguments of ``cls`` (with the same defaults) and its order is
    the docs table's.
    ``doc`` is the one-line description of the scenario-file reference, ``example`` a minimal
    table (the required keys) that builds a valid path.  ``order`` is the kind's position
    in ``PATH_KINDS`` (docs, error messages, the kinds a distribution file may list): a new
    kind takes the next free number.  ``sampler`` (:class:`~uuv_marl.paths.sampling.FamilySampler`)
    draws random paths of the kind for a scenario distribution; a kind without one cannot be
    listed in a distribution file.
    """

    name: str
    cls: type[Path]
    spec: Mapping[str, tuple[Callable[[Any, str], Any], Any]]
    doc: str
    example: Mapping[str, Any]
    order: int
    sampler: FamilySampler | None = None

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(k for k, (_, d) in self.spec.items() if d is _REQUIRED)

    @property
    def optional(self) -> dict[str, Any]:
        return {k: d for k, (_, d) in self.spec.items() if d is not _REQUIRED}


_REGISTRY: dict[str, PathKind] = {}
_discovered = False


def register(kind: PathKind) -> PathKind:
    """Add ``kind`` to the registry (called by the kind's module at import).

    Checks that the name and order are unique, that ``cls.kind`` is the name and that the
    spec keys are exactly the keyword arguments of ``cls``, with the same defaults (so every
    validated table builds the class, and the Python API and the file format agree)."""
    if kind.name in _REGISTRY and _REGISTRY[kind.name] is not kind:
        raise ValueError(f"path kind {kind.name!r} is registered twice")
    clash = [k.name for k in _REGISTRY.values() if k.order == kind.order and k.name != kind.name]
    if clash:
        raise ValueError(f"path kind {kind.name!r}: order {kind.order} is taken by {clash[0]!r}")
    if getattr(kind.cls, "kind", None) != kind.name:
        raise ValueError(f"path kind {kind.name!r}: {kind.cls.__name__}.kind must be {kind.name!r}")
    sig = list(inspect.signature(kind.cls.__init__).parameters.values())[1:]
    if sorted(p.name for p in sig) != sorted(kind.spec):
        raise ValueError(
            f"path kind {kind.name!r}: spec keys {sorted(kind.spec)} must be the keyword "
            f"arguments of {kind.cls.__name__} {sorted(p.name for p in sig)}"
        )
    for p in sig:
        default = kind.spec[p.name][1]
        want = inspect.Parameter.empty if default is _REQUIRED else default
        if p.default != want:
            raise ValueError(
                f"path kind {kind.name!r}: {kind.cls.__name__}({p.name}=...) default "
                f"{p.default!r} differs from the spec's {want!r}"
            )
    _REGISTRY[kind.name] = kind
    return kind


def path_kinds() -> dict[str, PathKind]:
    """Every registered path kind by name, in ``order``.  On the first call, imports each
    module of :mod:`uuv_marl.paths.kinds` (each registers its kind)."""
    global _discovered
    if not _discovered:
        pkg = importlib.import_module(KINDS_PACKAGE)
        for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
            if not info.name.startswith("_"):
                importlib.import_module(f"{KINDS_PACKAGE}.{info.name}")
        _discovered = True
    return {k.name: k for k in sorted(_REGISTRY.values(), key=lambda k: k.order)}


def parse_path_spec(raw: Any, fld: str) -> tuple[str, dict[str, Any]]:
    """Validate a ``path`` table against its kind's spec: ``(kind, params)`` with every
    default filled in.  Raises :class:`~uuv_marl.errors.ScenarioError` naming the field
    (``vehicles[2].path.radius``); an unknown kind's error lists every registered kind."""
    kinds = path_kinds()
    d = _table(raw, fld)
    if "kind" not in d:
        raise ScenarioError(_join(fld, "kind"), f"required; one of {', '.join(kinds)}")
    name = _str(d["kind"], _join(fld, "kind"))
    if name not in kinds:
        raise ScenarioError(
            _join(fld, "kind"), f"unknown path kind {name!r}; known kinds: {', '.join(kinds)}"
        )
    spec = kinds[name].spec
    body = {k: v for k, v in d.items() if k != "kind"}
    _check_keys(body, ["kind", *spec], fld)
    params = {}
    for key, (parse, default) in spec.items():
        if key in body:
            params[key] = parse(body[key], _join(fld, key))
        elif default is _REQUIRED:
            raise ScenarioError(_join(fld, key), f"required for path kind {name!r}; missing")
        else:
            params[key] = default
    return name, params


def make_path(spec: Mapping, field: str = "path") -> Path:
    """Build a path from a table with a ``kind`` key, validated as in a scenario file.

    Raises :class:`~uuv_marl.errors.PathSpecError` naming ``field.key``."""
    try:
        name, params = parse_path_spec(spec, field)
        return path_kinds()[name].cls(**params)
    except PathSpecError as e:  # from a class: fields are "path.key"
        if e.field.startswith("path.") and field != "path":
            raise PathSpecError(field + e.field[4:], e.detail) from None
        raise
    except ScenarioError as e:
        raise PathSpecError(e.field, e.detail) from None


def build_paths(vehicles) -> list[Path]:
    """The path of every vehicle of a scenario (``scenario.vehicles``, each with a ``path``
    spec), validated as in a scenario file (errors name ``vehicles[i].path.key``)."""
    return [
        make_path({"kind": v.path.kind, **v.path.as_dict()}, field=f"vehicles[{i}].path")
        for i, v in enumerate(vehicles)
    ]


def __getattr__(name: str):
    if name == "PATH_CLASSES":  # kind name -> class (the registry's view before it existed)
        return {k: v.cls for k, v in path_kinds().items()}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
