"""Scenario files: the bundled directories, listing, loading and writing."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path

from uuv_marl.errors import ScenarioError
from uuv_marl.scenario.core import Scenario, scenario_from_dict, scenario_to_dict
from uuv_marl.scenario.toml_writer import toml_dumps

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib


def _scenario_dirs() -> list[Path]:
    pkg = Path(__file__).resolve().parent.parent  # uuv_marl/
    return [d for d in (pkg / "_scenarios", pkg.parent / "envs") if d.is_dir()]


#: Top-level table that marks a TOML file as a scenario *distribution*
#: (:mod:`uuv_marl.distribution`), not a scenario.
DISTRIBUTION_MARKER = "distribution"


def is_distribution_file(path: str | os.PathLike[str]) -> bool:
    """True if the TOML file at ``path`` has a top-level ``[distribution]`` table."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return False
    return isinstance(data.get(DISTRIBUTION_MARKER), Mapping)


def list_scenarios() -> list[str]:
    """Names of the bundled scenarios (``envs/*.toml``; distribution files are skipped)."""
    names: set[str] = set()
    for d in _scenario_dirs():
        names.update(p.stem for p in d.glob("*.toml") if not is_distribution_file(p))
    return sorted(names)


def find_toml(name_or_path: str | os.PathLike[str], what: str) -> Path | None:
    """The TOML file named by ``name_or_path``: a path (a PathLike, ``*.toml`` or anything
    with a path separator) must exist, else FileNotFoundError naming ``what`` ("scenario",
    "distribution"); a bare name is looked up in the bundled directories (None if absent)."""
    s = os.fspath(name_or_path)
    looks_like_path = (
        isinstance(name_or_path, os.PathLike)
        or s.endswith(".toml")
        or (os.sep in s or (os.altsep is not None and os.altsep in s))
    )
    if looks_like_path:
        p = Path(s)
        if not p.is_file():
            raise FileNotFoundError(f"{what} file not found: {s}")
        return p
    for d in _scenario_dirs():
        cand = d / f"{s}.toml"
        if cand.is_file():
            return cand
    return None


def _resolve(name_or_path: str | os.PathLike[str]) -> Path:
    p = find_toml(name_or_path, "scenario")
    if p is None:
        raise ScenarioError(
            "name",
            f"unknown scenario {os.fspath(name_or_path)!r}; bundled scenarios: "
            f"{', '.join(list_scenarios())}",
        )
    return p


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a bundled scenario by name (``"paper_v0"``) or a ``.toml`` file by path."""
    path = _resolve(name_or_path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("", f"{path}: invalid TOML: {exc}") from exc
    if isinstance(data.get(DISTRIBUTION_MARKER), Mapping):
        raise ScenarioError(
            DISTRIBUTION_MARKER,
            f"{path.name} is a scenario distribution, not a scenario; draw one with "
            f"uuv_marl.distribution.load_distribution({path.stem!r}).sample(seed) or "
            f"`uuv-marl generate --distribution {path.stem} --seed S --out FILE`",
        )
    return scenario_from_dict(data, default_name=path.stem)


def dump_scenario(sc: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write ``sc`` as a TOML scenario file; ``load_scenario(path) == sc``."""
    p = Path(path)
    p.write_text(toml_dumps(scenario_to_dict(sc)), encoding="utf-8")
    return p
