"""No function of the package takes more than MAX_PARAMS parameters (issue 11 §2).

Walks every module of ``uuv_marl`` (importing it; optional dependencies that are not
installed skip their module) and every function and method in it, compiled numba
functions through their ``py_func``."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import uuv_marl

MAX_PARAMS = 20
_PKG_DIR = uuv_marl.__path__[0]


def _modules():
    out = []
    for m in pkgutil.walk_packages(uuv_marl.__path__, "uuv_marl."):
        if m.name.endswith("__main__"):  # runs the CLI when imported
            continue
        try:
            out.append(importlib.import_module(m.name))
        except ImportError:  # an optional extra (ray, torchrl, ...) that is not installed
            continue
    return out


def _py(obj):
    """The Python function behind ``obj`` (numba dispatchers: ``py_func``), or None."""
    f = getattr(obj, "py_func", obj)
    if inspect.isfunction(f):
        return f
    if isinstance(obj, (staticmethod, classmethod)):
        return obj.__func__
    return None


def _functions():
    seen = {}
    for mod in _modules():
        for obj in list(vars(mod).values()):
            items = [obj]
            if isinstance(obj, tuple):  # e.g. the (parallel, serial) twins of a kernel
                items = list(obj)
            elif inspect.isclass(obj) and obj.__module__ == mod.__name__:
                items = [obj, *vars(obj).values()]
            for it in items:
                f = _py(it)
                if f is None or not f.__code__.co_filename.startswith(_PKG_DIR):
                    continue
                seen[(f.__module__, f.__qualname__, f.__code__.co_firstlineno)] = f
    return seen


def test_walk_finds_the_kernels():
    names = {q for (_, q, _) in _functions()}
    # the fused step (its twins), the control phase and the per-vehicle kernels are walked
    for q in (
        "step_parallel",
        "env_step_seq",
        "control_phase",
        "paper_control",
        "vehicle_observation",
        "vehicle_reward",
        "env_outputs",
        "BatchSim.__init__",
    ):
        assert q in names, q


@pytest.mark.parametrize("max_params", [MAX_PARAMS])
def test_no_function_takes_more_than_max_params(max_params):
    over = []
    for (mod, qual, line), f in sorted(_functions().items()):
        n = len(inspect.signature(f).parameters)
        if n > max_params:
            over.append(f"{mod}.{qual} (line {line}): {n} parameters")
    assert not over, "\n".join(over)
