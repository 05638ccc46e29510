"""Parsers of a scenario's tables: TOML-shaped mappings -> the dataclasses of
:mod:`uuv_marl.scenario.types`, validated against :mod:`uuv_marl.scenario.schema`."""

from __future__ import annotations

from typing import Any

from uuv_marl.errors import GraphError, ScenarioError
from uuv_marl.paths.registry import parse_path_spec
from uuv_marl.scenario.schema import (
    _CONTROLLER_SPEC,
    _COORDINATION_KEYS,
    _DISTURBANCE_SPECS,
    _VEHICLE_KEYS,
)
from uuv_marl.scenario.types import (
    ControllerGains,
    Coordination,
    Disturbances,
    PathSpec,
    VehicleSpec,
)
from uuv_marl.validators import (
    _check_keys,
    _fmt,
    _int,
    _join,
    _num,
    _parse_simple,
    _pos,
    _seq,
    _table,
    _vec,
)


def _parse_path(raw: Any, fld: str) -> PathSpec:
    kind, params = parse_path_spec(raw, fld)  # the kind's spec in uuv_marl.paths.registry
    return PathSpec(kind=kind, params=tuple(sorted(params.items())))


def _parse_controller(raw: Any) -> ControllerGains:
    c = _parse_simple(ControllerGains, raw, "controller", _CONTROLLER_SPEC)
    for k, e in (("k1", "eps1"), ("k2", "eps2")):
        kv, ev = getattr(c, k), getattr(c, e)
        if kv * kv > 4.0 * ev:
            raise ScenarioError(
                f"controller.{k}",
                f"{k}²={_fmt(kv * kv)} must be <= 4*{e}={_fmt(4.0 * ev)} "
                "(LOS angle condition, docs/controller.md)",
            )
    if c.v_min is not None and c.v_max is not None and not c.v_min < c.v_max:
        raise ScenarioError(
            "controller.v_min", f"must be < controller.v_max={_fmt(c.v_max)}, got {_fmt(c.v_min)}"
        )
    return c


def _parse_coordination(raw: Any, n: int) -> Coordination:
    fld = "coordination"
    if raw is None:
        raise ScenarioError(fld, "required table [coordination] is missing")
    d = _table(raw, fld)
    _check_keys(d, _COORDINATION_KEYS, fld)
    if "v_D" not in d:
        raise ScenarioError("coordination.v_D", "required key is missing")
    v_D = _pos(d["v_D"], "coordination.v_D")
    if "K" not in d:
        raise ScenarioError("coordination.K", "required key is missing")
    K = _vec(d["K"], "coordination.K", gt=0.0)
    if len(K) != n:
        raise ScenarioError("coordination.K", f"must have n_vehicles={n} entries, got {len(K)}")
    if ("adjacency" in d) == ("neighbours" in d):
        raise ScenarioError(
            "coordination.adjacency", "give exactly one of 'adjacency' or 'neighbours'"
        )
    if "adjacency" in d:
        f = "coordination.adjacency"
        rows = _seq(d["adjacency"], f)
        if len(rows) != n:
            raise ScenarioError(f, f"must be {n}x{n} (n_vehicles), got {len(rows)} rows")
        adj = []
        for i, r in enumerate(rows):
            row = _vec(r, f"{f}[{i}]")
            if len(row) != n:
                raise ScenarioError(
                    f"{f}[{i}]", f"must have n_vehicles={n} entries, got {len(row)}"
                )
            for j, a in enumerate(row):
                if a not in (0.0, 1.0):
                    raise ScenarioError(f"{f}[{i}][{j}]", f"must be 0 or 1, got {_fmt(a)}")
            if row[i] != 0.0:
                raise ScenarioError(f"{f}[{i}][{i}]", "diagonal must be 0 (no self-loops)")
            adj.append(row)
    else:
        f = "coordination.neighbours"
        lists = _seq(d["neighbours"], f)
        if len(lists) != n:
            raise ScenarioError(f, f"must have n_vehicles={n} lists, got {len(lists)}")
        adj = [[0.0] * n for _ in range(n)]
        for i, lst in enumerate(lists):
            for k, j in enumerate(_seq(lst, f"{f}[{i}]")):
                jj = _int(j, f"{f}[{i}][{k}]", ge=0)
                if jj >= n:
                    raise ScenarioError(
                        f"{f}[{i}][{k}]", f"vehicle index must be in [0, {n - 1}], got {jj}"
                    )
                if jj == i:
                    raise ScenarioError(f"{f}[{i}][{k}]", "a vehicle cannot be its own neighbour")
                adj[i][jj] = 1.0
        adj = [tuple(r) for r in adj]
    _check_graph(adj, f)
    return Coordination(v_D=v_D, K=K, adjacency=tuple(tuple(r) for r in adj))


def _check_graph(adj, fld: str) -> None:
    """The graph checks of :class:`uuv_marl.graph.CommGraph`, reported under ``fld``."""
    from uuv_marl.graph import CommGraph  # numpy / scipy: only when a scenario is built

    try:
        CommGraph(adj)
    except GraphError as exc:
        raise GraphError(fld, exc.detail) from None


def _parse_disturbances(raw: Any) -> Disturbances:
    fld = "disturbances"
    d = {} if raw is None else _table(raw, fld)
    _check_keys(d, list(_DISTURBANCE_SPECS), fld)
    parts = {
        key: _parse_simple(cls, d.get(key), _join(fld, key), spec)
        for key, (cls, spec) in _DISTURBANCE_SPECS.items()
    }
    return Disturbances(**parts)


def _parse_vehicle(raw: Any, fld: str) -> VehicleSpec:
    d = _table(raw, fld)
    _check_keys(d, _VEHICLE_KEYS, fld)
    for key in ("path", "eta0", "nu0"):
        if key not in d:
            raise ScenarioError(_join(fld, key), "required key is missing")
    return VehicleSpec(
        path=_parse_path(d["path"], _join(fld, "path")),
        eta0=_vec(d["eta0"], _join(fld, "eta0"), 5),
        nu0=_vec(d["nu0"], _join(fld, "nu0"), 5),
        s0=_num(d.get("s0", 0.0), _join(fld, "s0")),
        path_scale=_pos(d.get("path_scale", 1.0), _join(fld, "path_scale")),
    )
