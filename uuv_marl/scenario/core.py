""":class:`Scenario`, its validation from a TOML-shaped mapping and its conversion back,
and the dotted overrides of :meth:`Scenario.replace`."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from uuv_marl.errors import ScenarioError
from uuv_marl.scenario.parse import (
    _parse_controller,
    _parse_coordination,
    _parse_disturbances,
    _parse_vehicle,
)
from uuv_marl.scenario.schema import _EPISODE_SPEC, _REWARD_SPEC, _SIM_SPEC, _TOP_KEYS
from uuv_marl.scenario.types import (
    ControllerGains,
    Coordination,
    Disturbances,
    EpisodeSpec,
    PathSpec,
    RewardWeights,
    VehicleSpec,
)
from uuv_marl.validators import _check_keys, _int, _parse_simple, _seq, _str, _table


@dataclass(frozen=True)
class Scenario:
    name: str
    version: int
    description: str
    dt: float
    duration: float
    params: str
    vehicles: tuple[VehicleSpec, ...]
    controller: ControllerGains
    coordination: Coordination
    disturbances: Disturbances = field(default_factory=Disturbances)
    reward: RewardWeights = field(default_factory=RewardWeights)
    episode: EpisodeSpec = field(default_factory=EpisodeSpec)

    @property
    def n_vehicles(self) -> int:
        return len(self.vehicles)

    @property
    def n_steps(self) -> int:
        """Number of plant steps in one episode, round(duration / dt)."""
        return int(round(self.duration / self.dt))

    def replace(self, **overrides: Any) -> Scenario:
        """Return a re-validated copy with dotted overrides applied.

        Keys are dotted TOML paths: ``"controller.k1"``, ``"disturbances.noise.enabled"``,
        ``"vehicles[2].path.radius"``, ``"sim.dt"`` (``"dt"``, ``"duration"`` and ``"params"``
        are accepted as aliases for the ``sim.`` keys). ``"__"`` may stand for ``"."`` so that
        plain keyword arguments work: ``sc.replace(controller__k1=0.5)``. Values may be plain
        Python values or the dataclasses of this module.
        """
        data = scenario_to_dict(self)
        for key, value in overrides.items():
            _set_dotted(data, key, _plain(value))
        return scenario_from_dict(data, default_name=self.name)


def scenario_from_dict(data: Mapping[str, Any], *, default_name: str | None = None) -> Scenario:
    """Validate a TOML-shaped mapping and build a :class:`Scenario`."""
    d = _table(data, "")
    _check_keys(d, _TOP_KEYS, "")
    if "name" in d:
        name = _str(d["name"], "name")
    elif default_name is not None:
        name = default_name
    else:
        raise ScenarioError("name", "required key is missing")
    version = _int(d.get("version", 0), "version", ge=0)
    description = _str(d.get("description", ""), "description")
    if "sim" not in d:
        raise ScenarioError("sim", "required table [sim] (dt, duration) is missing")
    sim = _parse_simple(dict, d["sim"], "sim", _SIM_SPEC)

    if "vehicles" not in d:
        raise ScenarioError("vehicles", "at least 1 [[vehicles]] entry is required")
    vlist = _seq(d["vehicles"], "vehicles")
    if len(vlist) < 1:
        raise ScenarioError("vehicles", "at least 1 [[vehicles]] entry is required, got 0")
    vehicles = tuple(_parse_vehicle(v, f"vehicles[{i}]") for i, v in enumerate(vlist))

    return Scenario(
        name=name,
        version=version,
        description=description,
        dt=sim["dt"],
        duration=sim["duration"],
        params=sim["params"],
        vehicles=vehicles,
        controller=_parse_controller(d.get("controller")),
        coordination=_parse_coordination(d.get("coordination"), len(vehicles)),
        disturbances=_parse_disturbances(d.get("disturbances")),
        reward=_parse_simple(RewardWeights, d.get("reward"), "reward", _REWARD_SPEC),
        episode=_parse_simple(EpisodeSpec, d.get("episode"), "episode", _EPISODE_SPEC),
    )


def _plain(v: Any) -> Any:
    """Dataclasses/tuples/arrays -> TOML-shaped plain dicts and lists."""
    if isinstance(v, PathSpec):
        return {"kind": v.kind, **{k: _plain(x) for k, x in v.params}}
    if isinstance(v, Scenario):
        return scenario_to_dict(v)
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if hasattr(v, "tolist") and not isinstance(v, (str, bytes)):
        return _plain(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """TOML-shaped plain dict; ``scenario_from_dict(scenario_to_dict(sc)) == sc``."""
    return {
        "name": sc.name,
        "version": sc.version,
        "description": sc.description,
        "sim": {"dt": sc.dt, "duration": sc.duration, "params": sc.params},
        "controller": _plain(sc.controller),
        "coordination": _plain(sc.coordination),
        "disturbances": _plain(sc.disturbances),
        "reward": _plain(sc.reward),
        "episode": _plain(sc.episode),
        "vehicles": [_plain(v) for v in sc.vehicles],
    }


_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _parse_dotted(key: str) -> list[str | int]:
    key = key.replace("__", ".")
    tokens: list[str | int] = []
    for part in key.split("."):
        pos = 0
        if not part:
            raise ScenarioError(key, "malformed override key")
        while pos < len(part):
            m = _TOKEN.match(part, pos)
            if m is None:
                raise ScenarioError(key, "malformed override key")
            tokens.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
            pos = m.end()
    if tokens and tokens[0] in ("dt", "duration", "params"):
        tokens.insert(0, "sim")
    return tokens


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    tokens = _parse_dotted(key)
    node: Any = data
    for i, tok in enumerate(tokens):
        last = i == len(tokens) - 1
        where = key
        if isinstance(tok, int):
            if not isinstance(node, list) or not 0 <= tok < len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ScenarioError(where, f"index {tok} out of range (length {size})")
            if last:
                node[tok] = value
            else:
                node = node[tok]
            continue
        if not isinstance(node, dict):
            raise ScenarioError(where, f"cannot set key {tok!r} inside a non-table value")
        if last:
            node[tok] = value
            if node is data.get("coordination"):
                other = {"neighbours": "adjacency", "adjacency": "neighbours"}.get(tok)
                if other:
                    node.pop(other, None)
        else:
            nxt = node.get(tok)
            if nxt is None:
                nxt = [] if isinstance(tokens[i + 1], int) else {}
                node[tok] = nxt
            node = nxt
