"""A tiny TOML writer for plain tables, arrays, numbers, strings and bools."""

from __future__ import annotations

import json
import math
import numbers
import re
from collections.abc import Mapping
from typing import Any

from uuv_marl.validators import _is_bool, _join


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if v is None:
        return "false"  # nullable fields: false = none
    if _is_bool(v):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        if not math.isfinite(x):
            return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if hasattr(v, "tolist"):
        return _toml_value(v.tolist())
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _write_table(lines: list[str], d: Mapping[str, Any], prefix: str) -> None:
    for k, v in d.items():
        if not isinstance(v, Mapping) and not _is_table_array(v):
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, Mapping):
            name = _join(prefix, _toml_key(k))
            has_scalars = any(
                not isinstance(x, Mapping) and not _is_table_array(x) for x in v.values()
            )
            if has_scalars or not v:  # a table holding only sub-tables needs no header
                lines.extend(["", f"[{name}]"])
            _write_table(lines, v, name)
    for k, v in d.items():
        if _is_table_array(v):
            name = _join(prefix, _toml_key(k))
            for item in v:
                lines.extend(["", f"[[{name}]]"])
                _write_table(lines, item, name)


def toml_dumps(data: Mapping[str, Any]) -> str:
    """Write plain tables / arrays / numbers / strings / bools as TOML text.
    ``None`` is written as ``false`` (the scenario files' spelling of "none")."""
    lines: list[str] = []
    _write_table(lines, data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
