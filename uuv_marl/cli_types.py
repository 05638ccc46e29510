"""argparse ``type=`` converters for numeric command-line flags, shared by every CLI.

A converter turns the flag's text into an ``int`` or ``float`` and checks its range with the
scenario validators (:mod:`uuv_marl.validators`), so a flag and a scenario field with the same
range give the same wording.  A bad value is an argparse usage error: exit status 2 and one
line that names the flag and the allowed range::

    uuv-marl train: error: argument --timesteps: must be an integer >= 1, got '0'
    uuv-marl tune: error: argument --pitch-guard: must be a finite number in (0, 90), got '95'

Use the ready-made ones (``type=positive_int``) or build one for another range
(``type=float_range(gt=0.0, lt=90.0)``).  Floats are always finite (``nan``, ``inf`` are
refused).  Checks that depend on other flags or on the scenario (``render --seconds`` at most
the scenario duration) stay in the command's handler.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable

from uuv_marl.errors import ScenarioError
from uuv_marl.validators import _int, _num, _range_text

__all__ = [
    "int_range",
    "float_range",
    "positive_int",
    "nonneg_int",
    "positive_float",
    "nonneg_float",
    "parse_sets",
]


def int_range(*, ge: int) -> Callable[[str], int]:
    """A converter for an integer flag ``>= ge``."""

    def convert(text: str) -> int:
        try:
            return _int(int(text), "", ge=ge)
        except (ValueError, ScenarioError):  # not an integer, or out of range
            raise argparse.ArgumentTypeError(f"must be an integer >= {ge}, got {text!r}") from None

    convert.__name__ = f"int_ge_{ge}"
    return convert


def float_range(
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Callable[[str], float]:
    """A converter for a finite number flag with the given bounds (``gt``/``ge`` below,
    ``lt``/``le`` above; any may be omitted)."""
    bounds = {k: v for k, v in (("gt", gt), ("ge", ge), ("lt", lt), ("le", le)) if v is not None}
    allowed = _range_text(**bounds)

    def convert(text: str) -> float:
        try:
            return _num(float(text), "", **bounds)
        except (ValueError, ScenarioError):  # not a number, not finite, or out of range
            raise argparse.ArgumentTypeError(
                f"must be a finite number {allowed}, got {text!r}"
            ) from None

    convert.__name__ = "float_" + "_".join(f"{k}_{v:g}" for k, v in bounds.items())
    return convert


#: An integer >= 1 (counts: timesteps, episodes, trials, environments, threads).
positive_int = int_range(ge=1)
#: An integer >= 0 (seeds, optional worker counts).
nonneg_int = int_range(ge=0)
#: A finite number > 0 (durations, rates).
positive_float = float_range(gt=0.0)
#: A finite number >= 0 (weights, trail lengths).
nonneg_float = float_range(ge=0.0)


def parse_sets(items: list[str], flag: str = "--set") -> dict:
    """Repeated ``KEY=VALUE`` flags (``--set``, ``--gate``) → a dict; values are parsed as
    YAML (``3`` → 3, ``0.5`` → 0.5, ``true`` → True, ``[1, 2]`` → a list; ``1e-4``, a
    string to YAML 1.1, is read as the number 0.0001) and dotted keys
    nest (``--set a.b=1`` → ``{"a": {"b": 1}}``).  A malformed item raises
    :class:`~uuv_marl.errors.CLIError` naming ``flag``; which keys and values are allowed is
    the caller's check."""
    import yaml

    from uuv_marl.errors import CLIError

    out: dict = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or not key.strip() or not val.strip():
            raise CLIError(f"{flag}: expected KEY=VALUE, got {item!r}")
        d = out
        parts = key.strip().split(".")
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        try:
            v = yaml.safe_load(val)
        except yaml.YAMLError as exc:
            raise CLIError(f"{flag}: cannot parse the value of {item!r}: {exc}") from None
        if isinstance(v, str) and _FLOAT_LITERAL.fullmatch(v.strip()):
            v = float(v)  # PyYAML (YAML 1.1) wants a dot in the mantissa: 1.0e-4
        d[parts[-1]] = v
    return out


#: a decimal number with an exponent, e.g. 1e-4 or -3E5
_FLOAT_LITERAL = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")
