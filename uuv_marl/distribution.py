"""Scenario distributions: deterministic random scenarios drawn from a TOML description.

A distribution file (``envs/mixed_v0.toml``) has a top-level ``[distribution]`` table;
:func:`uuv_marl.scenario.load_scenario` refuses such files and ``list_scenarios`` skips
them.  :func:`load_distribution` reads one; :meth:`Distribution.sample` turns a seed into a
normal, validated :class:`~uuv_marl.scenario.Scenario` named ``<name>_s<seed>``::

    from uuv_marl.distribution import load_distribution
    dist = load_distribution("mixed_v0")
    sc = dist.sample(123)                   # same seed -> identical Scenario
    sc4 = dist.sample(123, n_vehicles=4)    # force N (fixed-N slots)

Every draw uses its own generator ``np.random.default_rng([crc32(name), seed])`` (never the
global RNG).  Paths whose curvature exceeds ``paths.max_curvature`` are redrawn from the
same generator, so the result is still a function of the seed alone.

Seed ranges (:data:`SEED_RANGES`, inclusive) keep training, tuning, model selection and the
held-out suite disjoint; :func:`check_seeds` enforces them.

CLI: ``uuv-marl generate --distribution mixed_v0 --seed S --out f.toml``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uuv_marl.cli_types import nonneg_int
from uuv_marl.paths.registry import path_kinds
from uuv_marl.paths.sampling import FamilySampler, uniform
from uuv_marl.scenario import (
    DISTRIBUTION_MARKER,
    Scenario,
    ScenarioError,
    _scenario_dirs,
    find_toml,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    tomllib,
)

__all__ = [
    "SEED_RANGES",
    "GRAPH_KINDS",
    "Distribution",
    "DistributionError",
    "load_distribution",
    "list_distributions",
    "check_seeds",
    "seed_range",
    "make_adjacency",
    "is_clean",
    "is_deterministic",
    "add_parser",
]

#: Disjoint seed ranges (inclusive bounds) of the scenario draws.  Episode seeds inside one
#: scenario (disturbance draws) are separate: ``evaluate`` uses 1000…1019.
SEED_RANGES: dict[str, tuple[int, int]] = {
    "train": (0, 99_999),
    "tune": (100_000, 109_999),
    "select": (200_000, 200_999),
    "heldout": (900_000, 900_999),
}

GRAPH_KINDS = ("directed_ring", "undirected_ring", "line", "random_strongly_connected", "complete")

_MAX_REDRAWS = 50


class DistributionError(ScenarioError):
    """Invalid distribution file or request; ``field`` is the dotted key."""


def seed_range(purpose: str) -> range:
    """The seeds reserved for ``purpose`` (a key of :data:`SEED_RANGES`) as a ``range``."""
    if purpose not in SEED_RANGES:
        raise ValueError(f"purpose: must be one of {', '.join(SEED_RANGES)}, got {purpose!r}")
    lo, hi = SEED_RANGES[purpose]
    return range(lo, hi + 1)


def check_seeds(seeds: Iterable[int], purpose: str) -> list[int]:
    """Return ``seeds`` as ints; raise ValueError if one lies outside ``purpose``'s range."""
    r = seed_range(purpose)
    out = [int(s) for s in seeds]
    bad = [s for s in out if s not in r]
    if bad:
        raise ValueError(
            f"{purpose} scenario seeds must be in {r.start}…{r.stop - 1} "
            f"(SEED_RANGES[{purpose!r}]), got {bad[0]}"
            + (f" and {len(bad) - 1} more" if len(bad) > 1 else "")
        )
    return out


def is_deterministic(sc: Scenario) -> bool:
    """True if every episode of ``sc`` is identical whatever its seed: no sensor noise, no
    random current (an enabled current with a drawn direction or a Gauss-Markov part), no
    model mismatch, no comm dropout and no initial-state perturbation.  (Actuator limits and
    a fixed comm delay are deterministic.)"""
    d = sc.disturbances
    random_current = d.current.enabled and (d.current.direction is None or d.current.gm_sigma > 0)
    return not (
        d.noise.enabled
        or random_current
        or d.mismatch.p > 0
        or d.comm.dropout > 0
        or d.init.pos > 0
        or d.init.heading_deg > 0
    )


def is_clean(sc: Scenario) -> bool:
    """True if ``sc`` has no disturbance at all (deterministic, no limits, no comm delay)."""
    d = sc.disturbances
    return (
        is_deterministic(sc)
        and not d.limits.enabled
        and not (d.current.enabled and d.current.speed > 0)
        and d.comm.delay == 0
    )


# --------------------------------------------------------------------------------------
# File parsing
# --------------------------------------------------------------------------------------


def _get(d: Mapping[str, Any], key: str, fld: str) -> Any:
    if key not in d:
        raise DistributionError(f"{fld}.{key}" if fld else key, "required key is missing")
    return d[key]


def _number(v: Any, fld: str, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DistributionError(fld, f"expected a number in [{lo:g}, {hi:g}], got {v!r}")
    x = float(v)
    if not (lo <= x <= hi):
        raise DistributionError(fld, f"must be in [{lo:g}, {hi:g}], got {x:g}")
    return x


def _interval(v: Any, fld: str, lo: float, hi: float) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise DistributionError(fld, f"expected [low, high] within [{lo:g}, {hi:g}], got {v!r}")
    a = _number(v[0], f"{fld}[0]", lo, hi)
    b = _number(v[1], f"{fld}[1]", lo, hi)
    if a > b:
        raise DistributionError(fld, f"low must be <= high, got [{a:g}, {b:g}]")
    return a, b


def _kinds(v: Any, fld: str, allowed: Sequence[str]) -> tuple[str, ...]:
    if not isinstance(v, list) or not v:
        raise DistributionError(fld, f"expected a non-empty list of {', '.join(allowed)}")
    for k in v:
        if k not in allowed:
            raise DistributionError(fld, f"unknown kind {k!r}; allowed: {', '.join(allowed)}")
    return tuple(v)


def _check_keys(d: Any, allowed: Sequence[str], fld: str) -> Mapping[str, Any]:
    if not isinstance(d, Mapping):
        raise DistributionError(fld, f"expected a table, got {d!r}")
    for k in d:
        if k not in allowed:
            raise DistributionError(
                f"{fld}.{k}" if fld else k, f"unknown key {k!r}; allowed keys: {', '.join(allowed)}"
            )
    return d


_RANGE_SPEC: dict[str, tuple[float, float]] = {
    "n_vehicles": (2, 32),
    "duration_s": (90.0, 3600.0),
    "v_D": (1.5, 4.5),
    "K": (0.01, 100.0),
    "initial_speed": (0.0, 6.0),
    "start_offset_m": (0.0, 45.0),
    "heading_offset_deg": (0.0, 180.0),
    "vehicle_spacing_m": (1.0, 200.0),
    "start_depth_m": (-1000.0, 1000.0),
}
_SCALAR_SPEC: dict[str, tuple[float, float]] = {
    "max_depth_offset_m": (0.0, 45.0),
    "length_factor": (1.0, 10.0),
    "length_margin_m": (0.0, 10_000.0),
}


def _samplers() -> dict[str, FamilySampler]:
    """The path families a distribution may draw: each registered path kind with a sampler
    (:attr:`uuv_marl.paths.registry.PathKind.sampler`), in registry order."""
    return {name: k.sampler for name, k in path_kinds().items() if k.sampler is not None}


@dataclass(frozen=True)
class Distribution:
    """A parsed distribution file; :meth:`sample` draws scenarios from it."""

    name: str
    version: int
    description: str
    base: Scenario
    reference: Scenario
    ranges: Mapping[str, tuple[float, float]]
    scalars: Mapping[str, float]
    path_kinds: tuple[str, ...]
    max_curvature: float
    climb: tuple[float, float]
    families: Mapping[str, Mapping[str, tuple[float, float]]]
    graph_kinds: tuple[str, ...]
    extra_edge_prob: float
    p_clean: float
    p_off: float
    #: probability that a draw that is not clean has every component at the reference
    #: magnitude (level 1, like the bundled ``*_disturbed`` scenarios); 0 by default
    p_full: float = 0.0
    source: str = ""

    # ---------------------------------------------------------------- sampling
    def sample(self, seed: int, n_vehicles: int | None = None) -> Scenario:
        """The scenario of draw ``seed`` (an int >= 0); ``n_vehicles`` forces N."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise DistributionError("seed", f"must be an integer >= 0, got {seed!r}")
        lo, hi = (int(x) for x in self.ranges["n_vehicles"])
        if n_vehicles is not None and (
            isinstance(n_vehicles, bool)
            or not isinstance(n_vehicles, (int, np.integer))
            or not lo <= n_vehicles <= hi
        ):
            raise DistributionError(
                "n_vehicles",
                f"must be an integer in [{lo}, {hi}] ({self.name}), got {n_vehicles!r}",
            )
        rng = np.random.default_rng([zlib.crc32(self.name.encode()), int(seed)])
        return _draw(self, rng, int(seed), None if n_vehicles is None else int(n_vehicles))

    def sample_many(self, seeds: Iterable[int], n_vehicles: int | None = None) -> list[Scenario]:
        """``[self.sample(s, n_vehicles) for s in seeds]``."""
        return [self.sample(s, n_vehicles) for s in seeds]


def list_distributions() -> list[str]:
    """Names of the bundled distribution files (``envs/*.toml`` with ``[distribution]``)."""
    from uuv_marl.scenario import is_distribution_file

    names: set[str] = set()
    for d in _scenario_dirs():
        names.update(p.stem for p in d.glob("*.toml") if is_distribution_file(p))
    return sorted(names)


def _resolve(name_or_path: str | os.PathLike[str]) -> Path:
    p = find_toml(name_or_path, "distribution")
    if p is None:
        raise DistributionError(
            "distribution",
            f"unknown distribution {os.fspath(name_or_path)!r}; bundled distributions: "
            f"{', '.join(list_distributions())}",
        )
    return p


def load_distribution(name_or_path: str | os.PathLike[str]) -> Distribution:
    """Load a bundled distribution by name (``"mixed_v0"``) or a ``.toml`` file by path."""
    path = _resolve(name_or_path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise DistributionError("", f"{path}: invalid TOML: {exc}") from exc
    if DISTRIBUTION_MARKER not in data and ("vehicles" in data or "sim" in data):
        name = os.fspath(name_or_path)
        raise DistributionError(
            "distribution",
            f"{name} is a scenario, not a scenario distribution; use it with --scenario "
            f"{name}, or give a distribution (bundled: {', '.join(list_distributions())})",
        )
    return distribution_from_dict(data, source=str(path))


def distribution_from_dict(data: Mapping[str, Any], source: str = "") -> Distribution:
    """Validate a TOML-shaped mapping (see ``envs/mixed_v0.toml``) -> :class:`Distribution`."""
    top = _check_keys(data, [DISTRIBUTION_MARKER, "ranges", "paths", "graph", "disturbances"], "")
    if DISTRIBUTION_MARKER not in top:
        raise DistributionError(
            DISTRIBUTION_MARKER, "required table [distribution] is missing (is this a scenario?)"
        )
    head = _check_keys(
        top[DISTRIBUTION_MARKER], ["name", "version", "description", "base"], "distribution"
    )
    name = _get(head, "name", "distribution")
    if not isinstance(name, str) or not name:
        raise DistributionError("distribution.name", f"expected a non-empty string, got {name!r}")
    version = head.get("version", 0)
    if isinstance(version, bool) or not isinstance(version, int) or version < 0:
        raise DistributionError("distribution.version", f"must be an integer >= 0, got {version!r}")
    base = load_scenario(str(head.get("base", "paper_v0")))

    rd = _check_keys(_get(top, "ranges", ""), [*_RANGE_SPEC, *_SCALAR_SPEC], "ranges")
    ranges = {
        k: _interval(_get(rd, k, "ranges"), f"ranges.{k}", *b) for k, b in _RANGE_SPEC.items()
    }
    for k in ("n_vehicles",):
        a, b = ranges[k]
        if a != int(a) or b != int(b):
            raise DistributionError(f"ranges.{k}", f"must be integers, got [{a:g}, {b:g}]")
    scalars = {
        k: _number(_get(rd, k, "ranges"), f"ranges.{k}", *b) for k, b in _SCALAR_SPEC.items()
    }

    samplers = _samplers()
    pd = _check_keys(
        _get(top, "paths", ""), ["kinds", "max_curvature", "climb", *samplers], "paths"
    )
    kinds = _kinds(_get(pd, "kinds", "paths"), "paths.kinds", tuple(samplers))
    max_curv = _number(_get(pd, "max_curvature", "paths"), "paths.max_curvature", 1e-4, 1.0)
    climb = _interval(_get(pd, "climb", "paths"), "paths.climb", -0.5, 0.5)
    families: dict[str, dict[str, tuple[float, float]]] = {}
    for kind in kinds:
        bounds = samplers[kind].ranges
        fd = _check_keys(pd.get(kind, {}), list(bounds), f"paths.{kind}")
        families[kind] = {
            k: _interval(_get(fd, k, f"paths.{kind}"), f"paths.{kind}.{k}", *b)
            for k, b in bounds.items()
        }
    for kind in samplers:  # registry order
        check = samplers[kind].check
        if kind in families and check is not None:
            try:
                check(families[kind], max_curv)
            except ScenarioError as exc:
                raise DistributionError(f"paths.{kind}.{exc.field}", exc.detail) from None

    gd = _check_keys(_get(top, "graph", ""), ["kinds", "extra_edge_prob"], "graph")
    gkinds = _kinds(_get(gd, "kinds", "graph"), "graph.kinds", GRAPH_KINDS)
    pe = _number(gd.get("extra_edge_prob", 0.3), "graph.extra_edge_prob", 0.0, 1.0)

    dd = _check_keys(
        _get(top, "disturbances", ""), ["reference", "p_clean", "p_off", "p_full"], "disturbances"
    )
    reference = load_scenario(str(_get(dd, "reference", "disturbances")))
    p_clean = _number(_get(dd, "p_clean", "disturbances"), "disturbances.p_clean", 0.0, 1.0)
    p_off = _number(_get(dd, "p_off", "disturbances"), "disturbances.p_off", 0.0, 1.0)
    p_full = _number(dd.get("p_full", 0.0), "disturbances.p_full", 0.0, 1.0)

    return Distribution(
        name=name,
        version=int(version),
        description=str(head.get("description", "")),
        base=base,
        reference=reference,
        ranges=ranges,
        scalars=scalars,
        path_kinds=kinds,
        max_curvature=max_curv,
        climb=climb,
        families=families,
        graph_kinds=gkinds,
        extra_edge_prob=pe,
        p_clean=p_clean,
        p_off=p_off,
        p_full=p_full,
        source=source,
    )


# --------------------------------------------------------------------------------------
# Drawing
# --------------------------------------------------------------------------------------


def make_adjacency(kind: str, n: int, rng: np.random.Generator, extra_edge_prob: float = 0.3):
    """n×n 0/1 adjacency of graph family ``kind`` (``A[i][j] = 1``: i receives γ_j).

    ``directed_ring``: i listens to i−1; ``undirected_ring``: to i±1; ``line``: the
    undirected path 0–1–…–(n−1); ``complete``: to everybody; ``random_strongly_connected``:
    a directed ring through a random permutation plus each other directed edge with
    probability ``extra_edge_prob``.  All are strongly connected."""
    A = np.zeros((n, n))
    if kind == "directed_ring":
        for i in range(n):
            A[i, (i - 1) % n] = 1.0
    elif kind == "undirected_ring":
        for i in range(n):
            A[i, (i - 1) % n] = A[i, (i + 1) % n] = 1.0
    elif kind == "line":
        for i in range(n - 1):
            A[i, i + 1] = A[i + 1, i] = 1.0
    elif kind == "complete":
        A[:] = 1.0
    elif kind == "random_strongly_connected":
        perm = rng.permutation(n)
        for k in range(n):
            A[perm[k], perm[(k - 1) % n]] = 1.0
        extra = rng.random((n, n)) < extra_edge_prob
        A[extra] = 1.0
    else:
        raise DistributionError(
            "graph.kinds", f"unknown graph kind {kind!r}; allowed: {GRAPH_KINDS}"
        )
    np.fill_diagonal(A, 0.0)
    return A


def _max_curvature(spec: dict[str, Any]) -> float:
    from uuv_marl.paths import make_path

    p = make_path(spec)
    tau = np.linspace(0.0, p.tau_max, 4001)
    c1, c2 = p.curvature(tau)
    return float(max(np.abs(c1).max(), np.abs(c2).max()))


def _disturbances(dist: Distribution, rng) -> tuple[dict[str, Any], dict[str, float]]:
    """Disturbance tables of one draw and the drawn levels (0 = off)."""
    ref = dist.reference.disturbances
    clean = bool(rng.random() < dist.p_clean)
    # the p_full draw only when p_full > 0, so distributions without it keep their draws
    full = not clean and dist.p_full > 0.0 and bool(rng.random() < dist.p_full)
    levels: dict[str, float] = {}
    for key in ("limits", "noise", "current", "mismatch", "comm", "init"):
        off = clean or bool(rng.random() < dist.p_off)
        lv = float(rng.uniform(0.0, 1.0))
        levels[key] = 1.0 if full else (0.0 if off else lv)
    lim, noi, cur = ref.limits, ref.noise, ref.current
    lv = levels
    tables: dict[str, Any] = {
        "limits": {
            "enabled": lv["limits"] > 0.0,
            "T_x": lim.T_x / max(lv["limits"], 1e-3),
            "M_y": lim.M_y / max(lv["limits"], 1e-3),
            "M_z": lim.M_z / max(lv["limits"], 1e-3),
        },
        "noise": {
            "enabled": lv["noise"] > 0.0,
            "pos": noi.pos * lv["noise"],
            "ang": noi.ang * lv["noise"],
            "lin": noi.lin * lv["noise"],
            "rate": noi.rate * lv["noise"],
        },
        "current": {
            "enabled": lv["current"] > 0.0,
            "speed": cur.speed * lv["current"],
            "direction": cur.direction,
            "gm_sigma": cur.gm_sigma * lv["current"],
            "gm_tau": cur.gm_tau,
        },
        "mismatch": {"p": ref.mismatch.p * lv["mismatch"]},
        "comm": {
            "dropout": ref.comm.dropout * lv["comm"],
            "delay": int(round(ref.comm.delay * lv["comm"])),
        },
        "init": {
            "pos": ref.init.pos * lv["init"],
            "heading_deg": ref.init.heading_deg * lv["init"],
        },
    }
    if not tables["limits"]["enabled"]:
        tables["limits"].update(T_x=lim.T_x, M_y=lim.M_y, M_z=lim.M_z)
    return tables, levels


def _draw(
    dist: Distribution, rng: np.random.Generator, seed: int, n_forced: int | None
) -> Scenario:
    from uuv_marl.paths import make_path

    R = dist.ranges
    n_lo, n_hi = (int(x) for x in R["n_vehicles"])
    n = int(rng.integers(n_lo, n_hi + 1))
    if n_forced is not None:
        n = n_forced
    duration = round(uniform(rng, R["duration_s"]), 1)
    v_D = uniform(rng, R["v_D"])
    length = dist.scalars["length_factor"] * v_D * duration + dist.scalars["length_margin_m"]
    kind = dist.path_kinds[int(rng.integers(len(dist.path_kinds)))]
    gkind = dist.graph_kinds[int(rng.integers(len(dist.graph_kinds)))]
    spacing = uniform(rng, R["vehicle_spacing_m"])
    d_max = uniform(rng, R["start_offset_m"])
    h_max = math.radians(uniform(rng, R["heading_offset_deg"]))
    origin = (
        float(rng.uniform(-100.0, 100.0)),
        float(rng.uniform(-100.0, 100.0)),
        uniform(rng, R["start_depth_m"]),
    )
    psi = float(rng.uniform(-math.pi, math.pi))
    climb = uniform(rng, dist.climb)
    sampler = _samplers()[kind]
    fam = dist.families[kind]
    for _ in range(_MAX_REDRAWS):
        spec = sampler.draw(
            rng, fam, length=length, origin=origin, psi=psi, climb=climb, climb_range=dist.climb
        )
        if _max_curvature(spec) <= dist.max_curvature * (1.0 + 1e-9):
            break
    else:  # pragma: no cover - the bundled ranges redraw a few times at most
        raise DistributionError(
            "paths.max_curvature",
            f"no {kind} path within curvature {dist.max_curvature:g} after {_MAX_REDRAWS} draws "
            f"(seed {seed}); widen the family's ranges",
        )
    paths = sampler.copies(spec, n, spacing, psi)
    A = make_adjacency(gkind, n, rng, dist.extra_edge_prob)
    K = [uniform(rng, R["K"]) for _ in range(n)]
    vehicles = []
    for i, ps in enumerate(paths):
        p = make_path(ps, field=f"vehicles[{i}].path")
        p0 = p.point(0.0)
        psi_f, _ = p.angles(0.0)
        # offset: direction uniform on the sphere, vertical part clipped, distance U[0, d_max]
        v = rng.normal(size=3)
        v /= max(np.linalg.norm(v), 1e-12)
        dist_i = float(rng.uniform(0.0, d_max))
        off = v * dist_i
        off[2] = float(
            np.clip(off[2], -dist.scalars["max_depth_offset_m"], dist.scalars["max_depth_offset_m"])
        )
        heading = float(psi_f) + float(rng.uniform(-h_max, h_max))
        heading = (heading + math.pi) % (2 * math.pi) - math.pi
        u0 = uniform(rng, R["initial_speed"])
        vehicles.append(
            {
                "eta0": [*(float(x) for x in p0 + off), 0.0, heading],
                "nu0": [u0, 0.0, 0.0, 0.0, 0.0],
                "s0": 0.0,
                "path_scale": 1.0,
                "path": ps,
            }
        )
    tables, levels = _disturbances(dist, rng)
    base = scenario_to_dict(dist.base)
    active = ", ".join(f"{k} {v:.2f}" for k, v in levels.items() if v > 0) or "none"
    data = {
        "name": f"{dist.name}_s{seed}",
        "version": dist.version,
        "description": (
            f"Draw {seed} of distribution {dist.name}: {n} UUVs on {kind} paths, {gkind} graph, "
            f"{duration:g} s, v_D {v_D:.2f} m/s, starts up to {d_max:.1f} m / "
            f"{math.degrees(h_max):.0f} deg off; disturbance levels: {active}."
        ),
        "sim": {"dt": dist.base.dt, "duration": duration, "params": dist.base.params},
        "controller": base["controller"],
        "coordination": {"v_D": v_D, "K": K, "adjacency": A.tolist()},
        "disturbances": tables,
        "reward": base["reward"],
        "episode": base["episode"],
        "vehicles": vehicles,
    }
    try:
        sc = scenario_from_dict(data)
    except ScenarioError as exc:  # pragma: no cover - a generator bug, not user input
        raise DistributionError(exc.field, f"draw {seed} of {dist.name} is invalid: {exc}") from exc
    return sc


# --------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "generate",
        help="draw a scenario from a distribution and write it as a scenario TOML file",
        description=(
            "Draw scenario SEED from a scenario distribution (a bundled name such as mixed_v0 "
            "or a .toml file with a [distribution] table) and write it as a normal scenario "
            "file (loadable with --scenario FILE). The same seed always gives the same "
            "scenario. Seed ranges: "
            + ", ".join(f"{k} {a}…{b}" for k, (a, b) in SEED_RANGES.items())
            + "."
        ),
        epilog=(
            "examples:\n"
            "  uuv-marl generate --distribution mixed_v0 --seed 123 --out s123.toml\n"
            "  uuv-marl generate --distribution mixed_v0 --seed 900000 --n-vehicles 4\n"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--distribution", default="mixed_v0", metavar="NAME|FILE",
                   help="distribution name or file (default: mixed_v0)")  # fmt: skip
    p.add_argument("--seed", type=nonneg_int, required=True, help="draw index, an integer >= 0")
    p.add_argument("--n-vehicles", type=int, default=None, metavar="N",
                   help="force the number of vehicles (within the distribution's range); the "
                   "name gets the suffix _n<N> (mixed_v0_s123_n4), since the draw differs "
                   "from the unforced one")  # fmt: skip
    p.add_argument("--out", default=None, metavar="FILE", help="output .toml (default: stdout)")
    p.set_defaults(handler=_run)
    return p


def _run(args: argparse.Namespace) -> int:
    from uuv_marl.scenario import dump_scenario, toml_dumps

    dist = load_distribution(args.distribution)
    sc = dist.sample(args.seed, n_vehicles=args.n_vehicles)
    if args.n_vehicles is not None:  # unforced names stay <name>_s<seed> (reports key on them)
        sc = sc.replace(name=f"{sc.name}_n{args.n_vehicles}")
    if args.out is None:
        sys.stdout.write(toml_dumps(scenario_to_dict(sc)))
        return 0
    d = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(d, exist_ok=True)
    dump_scenario(sc, args.out)
    print(f"wrote {args.out}: {sc.description}")
    return 0
