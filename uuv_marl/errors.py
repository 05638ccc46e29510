"""The package's exception hierarchy (bottom layer: imports nothing from ``uuv_marl``).

::

    UUVMarlError
    ├── ScenarioError (also a ValueError)   invalid scenario; ``field`` = dotted path
    │   ├── PathSpecError                    invalid path specification
    │   └── GraphError                       invalid communication graph
    ├── ConfigError (also a ValueError)     invalid training/agent configuration
    │                                        (hyperparameter overrides, gate settings)
    └── CLIError                             bad command-line input (exit status 2)

The CLI (:func:`uuv_marl.cli.main`) reports every ``UUVMarlError`` as a one-line
``uuv-marl: error: ...`` with exit status 2.

The old import locations keep working: ``uuv_marl.scenario.ScenarioError``,
``uuv_marl.paths.PathSpecError``, ``uuv_marl.graph.GraphError`` and
``uuv_marl.cli.CLIError`` are these classes.
"""

from __future__ import annotations

__all__ = [
    "UUVMarlError",
    "ScenarioError",
    "PathSpecError",
    "GraphError",
    "ConfigError",
    "CLIError",
]


class UUVMarlError(Exception):
    """Base class of every error the package raises on purpose."""


class ScenarioError(UUVMarlError, ValueError):
    """Invalid scenario. ``field`` is the dotted path of the offending entry
    (``controller.k1``, ``vehicles[2].path.radius``, ``coordination.adjacency``); the
    message starts with it and names the allowed range or type."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.detail = message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self):  # picklable (SubprocVecEnv / Ray workers re-raise it)
        return (type(self), (self.field, self.detail))


class PathSpecError(ScenarioError):
    """Invalid path specification; ``field`` names the offending key (``path.radius``)."""


class GraphError(ScenarioError):
    """Invalid communication graph; ``field`` is ``adjacency`` (or
    ``coordination.adjacency`` / ``coordination.neighbours`` when raised at load)."""


class ConfigError(UUVMarlError, ValueError):
    """Invalid training or agent configuration: an unknown or out-of-range hyperparameter
    (``train --set KEY=VALUE``, a hyperparameter file's block) or gate setting
    (``ensemble --gate``).  The message names the key and the allowed keys or range.  A
    ValueError too, so code that caught the plain ValueError keeps working."""


class CLIError(UUVMarlError):
    """Bad command-line input; reported as a one-line message with exit status 2."""
