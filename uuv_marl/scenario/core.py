""":class:`Scenario`, its validation from a TOML-shaped mapping and its conversion back,
and the dotted overrides of :meth:`Scenario.replace`."""

from __future__ import annotations

import dataclasses
import math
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
from uuv_marl.validators import (
    _check_keys,
    _fmt,
    _int,
    _parse_simple,
    _range_text,
    _seq,
    _str,
    _table,
)


@dataclass(frozen=True)
class Scenario:
    #: the scenario's name (default: the file name without ``.toml``); a distribution's
    #: draws are named ``<distribution>_s<seed>``
    name: str
    #: version number of the scenario, an integer >= 0 (bundled scenarios are versioned by
    #: name as well: ``paper_v0``)
    version: int
    #: free text shown by ``uuv-marl scenarios`` and in reports
    description: str
    #: control period and integration step, s: every step the controller computes τ once
    #: and holds it (zero-order hold) while the plant advances by one classical RK4 step
    #: of dt (docs/model.md); the controller's own filters advance by forward Euler, so dt
    #: is at most min(controller.tau_f, controller.coord_filter_tau) (docs/model.md, Step
    #: size)
    dt: float
    #: episode length, s: round(duration / dt) steps (``n_steps``), after which the
    #: environments truncate; at least dt
    duration: float
    #: vehicle parameter set of uuv_marl.params (docs/model.md, Parameters):
    #: "completed" (the paper's values, completed and made physical) or "paper-literal"
    #: (exactly as printed; its heave-pitch mode is violently unstable)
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
    if not sim["duration"] >= sim["dt"]:  # else n_steps = round(duration / dt) may be 0
        raise ScenarioError(
            "sim.duration",
            f"must be >= sim.dt = {_fmt(sim['dt'])} s (an episode of at least one step), "
            f"got {_fmt(sim['duration'])}",
        )

    if "vehicles" not in d:
        raise ScenarioError("vehicles", "at least 1 [[vehicles]] entry is required")
    vlist = _seq(d["vehicles"], "vehicles")
    if len(vlist) < 1:
        raise ScenarioError("vehicles", "at least 1 [[vehicles]] entry is required, got 0")
    vehicles = tuple(_parse_vehicle(v, f"vehicles[{i}]") for i, v in enumerate(vlist))

    sc = Scenario(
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
    _check_step(sc)
    _check_initial_pitch(sc)
    return sc


def _check_step(sc: Scenario) -> None:
    """``sim.dt`` <= the time constant of the controller's fastest first-order filter.

    The reference law (uuv_marl.control.paper.paper_control) advances its command filters
    r1_f, q1_f (``controller.tau_f``) and its speed-command filter v̄_d
    (``controller.coord_filter_tau``) by forward Euler once per step, x ← x + dt (u − x)/T:
    the filter error is multiplied by 1 − dt/T per step.  For dt <= T it decays
    monotonically (dt = T reaches the input in one step); beyond T it changes sign every
    step (the commands overshoot and the tracking degrades), beyond 2T it grows and the
    closed loop diverges.  Measured (tau_f = 0.1 s, 60 s runs; tests/test_scenario_limits.py
    keeps the two ends): paper_v0, helix3_v0, line8_v0 and lawnmower4_v0 all run for every
    dt <= 0.2 s, but on lawnmower4_v0 the largest position deviation from a dt = 0.005 s run
    grows from 0.7 m at dt = 0.1 s to 3.1 m at 0.11 s and 21 m at 0.15 s; at dt >= 0.22 s
    all four diverge (three already fail at 0.21 s).  coord_filter_tau < dt/2 diverges the same way.  The plant's
    RK4 step is not the binding limit: its fastest open-loop mode at 3 m/s is 1.8 1/s (RK4
    is stable up to 2.8/1.8 = 1.5 s; at dt = 0.2 s an open-loop run is within 5 µm of a
    fine-step one after 30 s).  Every bundled scenario and distribution draw has
    dt = 0.05 s, half the bound tau_f = 0.1 s."""
    c = sc.controller
    bound = min(c.tau_f, c.coord_filter_tau)
    if not sc.dt <= bound:
        raise ScenarioError(
            "sim.dt",
            f"must be <= {_fmt(bound)} s = min(controller.tau_f = {_fmt(c.tau_f)}, "
            f"controller.coord_filter_tau = {_fmt(c.coord_filter_tau)}): the controller "
            "advances these first-order filters by forward Euler once per step, so a longer "
            "step overshoots at every step and one longer than twice the time constant "
            f"diverges (docs/model.md, Step size), got {_fmt(sc.dt)}",
        )


def _check_initial_pitch(sc: Scenario) -> None:
    """|θ0| < ``episode.max_pitch_deg`` for every vehicle: the failure check
    (uuv_marl.kernel.failure_code, |θ| >= max pitch) would end the episode at its first
    step.  The start perturbation (``disturbances.init``: position and yaw) never moves θ,
    so the nominal θ0 is the whole check."""
    lim = math.radians(sc.episode.max_pitch_deg)  # as uuv_marl.sim.BatchSim.max_pitch
    for i, v in enumerate(sc.vehicles):
        th = v.eta0[3]
        if not abs(th) < lim:
            raise ScenarioError(
                f"vehicles[{i}].eta0[3]",
                f"the initial pitch θ must be {_range_text(gt=-lim, lt=lim)} rad, i.e. "
                f"|θ| < episode.max_pitch_deg = {_fmt(sc.episode.max_pitch_deg)}°: a start at "
                f"or beyond the episode's pitch limit fails (pitch_limit) at once, got {_fmt(th)}",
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
