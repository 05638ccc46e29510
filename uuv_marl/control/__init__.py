"""Reference controllers: the paper's law, corrected, and a PID comparison autopilot.

Public names (imported lazily, so ``from uuv_marl.control import layout`` stays light):

- :class:`ReferenceController` — policy object, measured (η, ν) → τ, for your own plant;
- :func:`paper_control` / :func:`pid_control` — the compiled per-vehicle kernels;
- :func:`pack_gains`, :func:`check_gains`, :func:`check_los_gains`, :data:`PID_DEFAULTS`, :data:`CONTROLLERS`
  — packed gain layout (see :mod:`uuv_marl.control.layout`).
"""

from __future__ import annotations

from uuv_marl._lazy import lazy_exports

__all__ = [
    "ReferenceController",
    "DIAGNOSTICS",
    "paper_control",
    "pid_control",
    "pack_gains",
    "check_gains",
    "check_los_gains",
    "PID_DEFAULTS",
    "CONTROLLERS",
]

_WHERE = {
    "ReferenceController": "policy",
    "DIAGNOSTICS": "policy",
    "paper_control": "paper",
    "pid_control": "pid",
    "pack_gains": "layout",
    "check_gains": "layout",
    "check_los_gains": "layout",
    "PID_DEFAULTS": "layout",
    "CONTROLLERS": "layout",
}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
