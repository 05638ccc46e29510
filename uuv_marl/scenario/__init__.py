"""Typed scenario files: load, validate, override and write back.

A scenario is one TOML file (``envs/<name>.toml``, shipped in the wheel as
``uuv_marl/_scenarios``). Loading yields a frozen, hashable :class:`Scenario`.
Every validation problem raises :class:`ScenarioError`; its ``field`` attribute is the
dotted path of the offending entry (``controller.k1``, ``vehicles[2].path.radius``) and its
message names the field and the allowed range or type.

TOML layout::

    name = "paper_v0"
    version = 0
    description = "..."
    [sim]            dt, duration, params ("completed" | "paper-literal")
    [controller]     k1..k8, eps1, eps2, rate_cap, tau_f, cross_terms, u_guard,
                     coord_sign, coord_filter_tau, v_min, v_max
    [coordination]   v_D, K, adjacency (n x n of 0/1) or neighbours (lists of 0-based indices)
    [disturbances.limits|noise|current|mismatch|comm|init]
    [reward]         weights, all >= 0
    [episode]        max_path_distance, max_pitch_deg, max_speed, max_rate, failure_penalty
    [[vehicles]]     eta0 = [x, y, z, theta, psi], nu0 = [u, v, w, q, r], s0, path_scale,
                     path = { kind = "...", ... }

Missing optional tables and keys take their defaults. TOML has no null: in the fields that
may be ``None`` (``controller.rate_cap``, ``controller.v_min``, ``controller.v_max``,
``disturbances.current.direction``) the value ``false`` stands for ``None`` (off / drawn per
episode).

Conventions (docs/model.md, Conventions): NED, z down; angles in radians unless the key says ``_deg``.
The communication graph is validated at load by :class:`uuv_marl.graph.CommGraph` (in-degree,
strong connectivity): a bad one raises :class:`~uuv_marl.errors.GraphError` (a
``ScenarioError``) naming ``coordination.adjacency`` / ``coordination.neighbours``, with the
same message an env would give.

Modules (bottom to top): :mod:`~uuv_marl.scenario.types` (the frozen table dataclasses),
:mod:`~uuv_marl.scenario.schema` (per-table specs: validators and defaults),
:mod:`~uuv_marl.scenario.parse` (table parsers), :mod:`~uuv_marl.scenario.core`
(:class:`Scenario`, dict conversion, overrides), :mod:`~uuv_marl.scenario.toml_writer` and
:mod:`~uuv_marl.scenario.io` (files).  The primitive validators are in
:mod:`uuv_marl.validators`.  Every name is re-exported here.
"""

from __future__ import annotations

# ``X as X``: names outside __all__ that other modules (uuv_marl.distribution, uuv_marl.rl.suite)
# and the docs extension (docs/_ext/uuv_docs.py) import from here.
from uuv_marl.errors import ScenarioError
from uuv_marl.scenario.core import Scenario, scenario_from_dict, scenario_to_dict
from uuv_marl.scenario.io import DISTRIBUTION_MARKER as DISTRIBUTION_MARKER
from uuv_marl.scenario.io import _scenario_dirs as _scenario_dirs
from uuv_marl.scenario.io import dump_scenario, is_distribution_file, list_scenarios, load_scenario
from uuv_marl.scenario.io import find_toml as find_toml
from uuv_marl.scenario.io import tomllib as tomllib
from uuv_marl.scenario.schema import _CONTROLLER_SPEC as _CONTROLLER_SPEC
from uuv_marl.scenario.schema import _DISTURBANCE_SPECS as _DISTURBANCE_SPECS
from uuv_marl.scenario.schema import _EPISODE_SPEC as _EPISODE_SPEC
from uuv_marl.scenario.schema import _PATH_SPECS as _PATH_SPECS
from uuv_marl.scenario.schema import _REWARD_SPEC as _REWARD_SPEC
from uuv_marl.scenario.schema import _SIM_SPEC as _SIM_SPEC
from uuv_marl.scenario.schema import _TOP_KEYS as _TOP_KEYS
from uuv_marl.scenario.schema import _VEHICLE_KEYS as _VEHICLE_KEYS
from uuv_marl.scenario.schema import PARAM_SETS, PATH_KINDS
from uuv_marl.scenario.toml_writer import toml_dumps
from uuv_marl.scenario.types import (
    Comm,
    ControllerGains,
    Coordination,
    Current,
    Disturbances,
    EpisodeSpec,
    InitPerturb,
    Limits,
    Mismatch,
    Noise,
    PathSpec,
    RewardWeights,
    VehicleSpec,
)
from uuv_marl.validators import _REQUIRED as _REQUIRED

__all__ = [
    "PATH_KINDS",
    "PARAM_SETS",
    "ScenarioError",
    "PathSpec",
    "VehicleSpec",
    "ControllerGains",
    "Coordination",
    "Limits",
    "Noise",
    "Current",
    "Mismatch",
    "Comm",
    "InitPerturb",
    "Disturbances",
    "RewardWeights",
    "EpisodeSpec",
    "Scenario",
    "load_scenario",
    "list_scenarios",
    "is_distribution_file",
    "scenario_from_dict",
    "scenario_to_dict",
    "dump_scenario",
    "toml_dumps",
]
