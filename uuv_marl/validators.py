"""Primitive value validators shared by the scenario tables and the path-kind specs.

Each takes ``(value, field)`` (some take bounds as keywords), returns the normalised value
(``float``, ``int``, tuples of floats) and raises :class:`~uuv_marl.errors.ScenarioError`
naming ``field`` and the allowed range or type.  A *spec* (:data:`_Spec`) maps each key of a
table to ``(validator, default)``; ``_REQUIRED`` as the default marks a required key.

The names are underscored: they are the package's internal vocabulary, not a public API.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from uuv_marl.errors import ScenarioError


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    return repr(x)


def _describe(v: Any) -> str:
    return f"{type(v).__name__} {v!r}"


def _is_real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not _is_bool(v)


def _is_bool(v: Any) -> bool:
    return isinstance(v, bool) or type(v).__name__ == "bool_"


def _num(
    v: Any,
    fld: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    if not _is_real(v):
        raise ScenarioError(fld, f"expected a number, got {_describe(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(fld, f"must be finite, got {x}")
    bad = (
        (gt is not None and not x > gt)
        or (ge is not None and not x >= ge)
        or (lt is not None and not x < lt)
        or (le is not None and not x <= le)
    )
    if bad:
        raise ScenarioError(
            fld, f"must be {_range_text(gt=gt, ge=ge, lt=lt, le=le)}, got {_fmt(x)}"
        )
    return x


def _range_text(
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> str:
    """The allowed range as the error messages word it: ``> 0``, ``>= 0``, ``in (0, 90)``."""
    if lt is None and le is None and gt is not None:
        return f"> {_fmt(gt)}"
    if lt is None and le is None and ge is not None:
        return f">= {_fmt(ge)}"
    lo = f"({_fmt(gt)}" if gt is not None else (f"[{_fmt(ge)}" if ge is not None else "(-inf")
    hi = f"{_fmt(lt)})" if lt is not None else (f"{_fmt(le)}]" if le is not None else "inf)")
    return f"in {lo}, {hi}"


def _arg_num(v: Any, fld: str, what: str, **bounds: float) -> float:
    """A numeric constructor argument (not a scenario key): like :func:`_num`, but every
    refusal states the whole rule, ``alpha: the residual scale α must be a finite number
    in [0, 10], got nan``."""
    rule = f"{what} must be a finite number {_range_text(**bounds)}"
    if _is_0d(v):
        v = v.item()
    if not _is_real(v):
        raise ScenarioError(fld, f"{rule}, got {_describe(v)}")
    x = float(v)
    try:
        _num(x, fld, **bounds)
    except ScenarioError:
        raise ScenarioError(fld, f"{rule}, got {_fmt(x)}") from None
    return x


def _arg_vec(v: Any, fld: str, n: int, what: str, **bounds: float) -> tuple[float, ...]:
    """``n`` numbers as a constructor argument: a sequence or array of shape (n,), each
    entry finite and within ``bounds``; a scalar is refused (no silent broadcasting)."""
    rule = f"{what} must be {n} finite numbers, each {_range_text(**bounds)}"
    if _is_real(v) or _is_0d(v):
        x = _fmt(v.item() if _is_0d(v) else v)
        raise ScenarioError(
            fld, f"{rule}, got the scalar {_describe(v)} (pass ({', '.join([x] * n)}) for the "
            "same value on every entry)"
        )  # fmt: skip
    try:
        items = _seq(v, fld)
    except ScenarioError:
        raise ScenarioError(fld, f"{rule}, got {_describe(v)}") from None
    if len(items) != n:
        raise ScenarioError(fld, f"{rule}, got {_entries(len(items))}: {items!r}")
    out = []
    for i, x in enumerate(items):
        try:
            out.append(_num(x, f"{fld}[{i}]", **bounds))
        except ScenarioError:
            raise ScenarioError(fld, f"{rule}; entry {i} is {_fmt(x)} in {items!r}") from None
    return tuple(out)


def _entries(k: int) -> str:
    return f"{k} entry" if k == 1 else f"{k} entries"


def _is_0d(v: Any) -> bool:
    """A 0-d array (``np.array(0.5)``), without importing numpy here."""
    return getattr(v, "ndim", None) == 0 and hasattr(v, "item")


def _opt_num(v: Any, fld: str, **kw: float) -> float | None:
    """Nullable number: ``None`` or ``false`` mean None."""
    if v is None or (_is_bool(v) and not v):
        return None
    if _is_bool(v):
        raise ScenarioError(fld, "expected a number or false (= none), got true")
    return _num(v, fld, **kw)


def _int(v: Any, fld: str, *, ge: int | None = None) -> int:
    if _is_bool(v) or not isinstance(v, numbers.Integral):
        raise ScenarioError(fld, f"expected an integer, got {_describe(v)}")
    i = int(v)
    if ge is not None and i < ge:
        raise ScenarioError(fld, f"must be an integer >= {ge}, got {i}")
    return i


def _bool(v: Any, fld: str) -> bool:
    if not _is_bool(v):
        raise ScenarioError(fld, f"expected true or false, got {_describe(v)}")
    return bool(v)


def _str(v: Any, fld: str, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise ScenarioError(fld, f"expected a string, got {_describe(v)}")
    if choices is not None and v not in choices:
        raise ScenarioError(fld, f"must be one of {', '.join(map(repr, choices))}, got {v!r}")
    return v


def _seq(v: Any, fld: str) -> list[Any]:
    if hasattr(v, "tolist") and not _is_real(v):
        v = v.tolist()
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Sequence):
        raise ScenarioError(fld, f"expected an array, got {_describe(v)}")
    return list(v)


def _vec(
    v: Any,
    fld: str,
    n: int | None = None,
    *,
    min_len: int | None = None,
    max_len: int | None = None,
    **kw: float,
) -> tuple[float, ...]:
    items = _seq(v, fld)
    if n is not None and len(items) != n:
        raise ScenarioError(fld, f"must have exactly {n} entries, got {len(items)}")
    if min_len is not None and len(items) < min_len:
        raise ScenarioError(fld, f"must have at least {min_len} entries, got {len(items)}")
    if max_len is not None and len(items) > max_len:
        raise ScenarioError(fld, f"must have at most {max_len} entries, got {len(items)}")
    return tuple(_num(x, f"{fld}[{i}]", **kw) for i, x in enumerate(items))


def _table(v: Any, fld: str) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise ScenarioError(fld, f"expected a table, got {_describe(v)}")
    return v


def _check_keys(d: Mapping[str, Any], allowed: Sequence[str], prefix: str) -> None:
    for key in d:
        if key not in allowed:
            raise ScenarioError(
                _join(prefix, str(key)),
                f"unknown key {key!r}; allowed keys: {', '.join(allowed)}",
            )


def _pos(v: Any, fld: str) -> float:
    return _num(v, fld, gt=0.0)


def _nonneg(v: Any, fld: str) -> float:
    return _num(v, fld, ge=0.0)


def _prob(v: Any, fld: str) -> float:
    return _num(v, fld, ge=0.0, lt=1.0)


def _vec3(v: Any, fld: str) -> tuple[float, ...]:
    return _vec(v, fld, 3)


def _nonzero_vec3(v: Any, fld: str) -> tuple[float, ...]:
    vec = _vec(v, fld, 3)
    if not any(vec):
        raise ScenarioError(fld, "must be a nonzero vector")
    return vec


def _coeffs(v: Any, fld: str) -> tuple[tuple[float, ...], ...]:
    rows = _seq(v, fld)
    if len(rows) != 3:
        raise ScenarioError(
            fld, f"must have exactly 3 coefficient lists (x, y, z), got {len(rows)}"
        )
    return tuple(_vec(r, f"{fld}[{i}]", min_len=1, max_len=5) for i, r in enumerate(rows))


def _waypoints(v: Any, fld: str) -> tuple[tuple[float, ...], ...]:
    pts = _seq(v, fld)
    if len(pts) < 4:
        raise ScenarioError(fld, f"must have at least 4 points, got {len(pts)}")
    return tuple(_vec(p, f"{fld}[{i}]", 3) for i, p in enumerate(pts))


_REQUIRED = object()
_Spec = dict[str, tuple[Callable[[Any, str], Any], Any]]


def _parse_simple(cls: type, raw: Any, fld: str, spec: _Spec) -> Any:
    d = {} if raw is None else _table(raw, fld)
    _check_keys(d, list(spec), fld)
    kwargs = {}
    for key, (parse, default) in spec.items():
        if key in d:
            kwargs[key] = parse(d[key], _join(fld, key))
        elif default is _REQUIRED:
            raise ScenarioError(_join(fld, key), "required key is missing")
        else:
            kwargs[key] = default
    return cls(**kwargs)
