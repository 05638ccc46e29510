"""Performance metrics of closed-loop runs (paper Section 5, docs/controller.md and docs/reproduction.md).

All path-following metrics here use the **true** errors: the offset of the vehicle from the
closest point on its own path, found by a local search seeded with the virtual target's
parameter τ_i (docs/controller.md, "True errors for metrics"). They are *not* the errors w.r.t. the
virtual target (``Trajectory.errors``), which can lag or lead the vehicle.

Public API
----------
- :func:`true_errors` — cross-track / vertical / distance to the closest path point, (T, N).
- :func:`spacing_error` — coordination error max_ij |γ_i − γ_j|, (T,).
- :func:`compute_metrics` — JSON-serialisable dict of the headline numbers of one run.
- :func:`write_metrics` / :func:`read_metrics` — stable JSON files (sorted keys, 12 sig. digits).
- :func:`compare_metrics` — list of key paths whose values differ (regression tests).

The functions only rely on the attributes of :class:`uuv_marl.sim.Trajectory` (``t``, ``eta``,
``nu``, ``control``, ``path_tau``, ``gamma``, ``vbar_d``, ``errors``, ``los_arg``, ``paths``,
``scenario``, ``controller``, ``aborted``, ``abort_reason``, ``abort_time``), so any object with
these attributes (e.g. a synthetic trajectory in a test) works.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CONVERGENCE_THRESHOLD_M",
    "true_errors",
    "spacing_error",
    "time_to_stay_below",
    "compute_metrics",
    "write_metrics",
    "read_metrics",
    "compare_metrics",
    "round_floats",
]

#: Distance to the path below which a vehicle counts as converged (docs/reproduction.md).
CONVERGENCE_THRESHOLD_M = 0.5
#: Spacing error below which the formation counts as converged (docs/reproduction.md).
SPACING_THRESHOLD = 0.5


# ---------------------------------------------------------------------------------------------
# Small helpers
# ---------------------------------------------------------------------------------------------
def _attr(obj: Any, *names: str, default: Any = None) -> Any:
    """First attribute (or mapping key) of ``obj`` among ``names``; dotted names are followed."""
    for name in names:
        cur = obj
        ok = True
        for part in name.split("."):
            if cur is None:
                ok = False
                break
            if isinstance(cur, Mapping):
                if part in cur:
                    cur = cur[part]
                else:
                    ok = False
                    break
            elif hasattr(cur, part):
                cur = getattr(cur, part)
            else:
                ok = False
                break
        if ok:
            return cur
    return default


def _f(x: Any) -> float | None:
    """Python float, or None for None / NaN / inf (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return x


def _max(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return _f(a.max()) if a.size else None


def _min(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return _f(a.min()) if a.size else None


def _rms(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    if a.size == 0 or not np.all(np.isfinite(a)):
        return None
    return _f(np.sqrt(np.mean(a**2)))


def _worst(values: Sequence[float | None], *, none_is_worst: bool = True) -> float | None:
    """Largest value; if ``none_is_worst`` any None makes the result None."""
    if none_is_worst and any(v is None for v in values):
        return None
    vals = [v for v in values if v is not None]
    return max(vals) if vals else None


def time_to_stay_below(t: np.ndarray, x: np.ndarray, threshold: float) -> float | None:
    """First time after which ``x < threshold`` holds until the end of the record.

    Returns ``t[0]`` if ``x`` is below the threshold throughout, and None if it is not below the
    threshold at the last sample (or the record is empty). Non-finite samples count as above.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.size == 0:
        return None
    above = ~(x < threshold)  # NaN counts as above
    if not above.any():
        return _f(t[0])
    last = int(np.nonzero(above)[0][-1])
    if last >= t.size - 1:
        return None
    return _f(t[last + 1])


# ---------------------------------------------------------------------------------------------
# Error signals
# ---------------------------------------------------------------------------------------------
def true_errors(traj: Any) -> dict[str, np.ndarray]:
    """True path-following errors w.r.t. the closest point on each vehicle's own path.

    For vehicle i at sample k, τ* = ``paths[i].closest_point(p, tau_guess=path_tau[k, i])``
    (local search around the virtual target, docs/controller.md) and

        [e_x, e_y, e_z] = R_F(τ*)ᵀ (p − p_path(τ*)),

    where R_F's columns are the path tangent, normal (starboard) and binormal (down-ish).

    Returns a dict of (T, N) arrays: ``cross_track`` (e_y), ``vertical`` (e_z), ``along_track``
    (e_x, ≈0 at a true closest point), ``distance`` (|p − p_path(τ*)|) and ``tau_star``.
    """
    eta = np.asarray(traj.eta, dtype=float)
    T, N = eta.shape[:2]
    path_tau = np.asarray(traj.path_tau, dtype=float)
    out = {
        k: np.full((T, N), np.nan)
        for k in ("cross_track", "vertical", "along_track", "distance", "tau_star")
    }
    for i in range(N):
        path = traj.paths[i]
        p = eta[:, i, :3]
        guess = path_tau[:, i]
        finite = np.all(np.isfinite(p), axis=-1) & np.isfinite(guess)
        if not finite.any():
            continue
        p_f = p[finite]
        tau_star = np.asarray(path.closest_point(p_f, guess[finite]), dtype=float).reshape(-1)
        d = p_f - np.asarray(path.point(tau_star), dtype=float)
        R = np.asarray(path.frame(tau_star), dtype=float)
        e = np.einsum("kji,kj->ki", R, d)  # R_Fᵀ d
        out["tau_star"][finite, i] = tau_star
        out["along_track"][finite, i] = e[:, 0]
        out["cross_track"][finite, i] = e[:, 1]
        out["vertical"][finite, i] = e[:, 2]
        out["distance"][finite, i] = np.linalg.norm(d, axis=-1)
    return out


def spacing_error(traj: Any) -> np.ndarray:
    """Coordination (spacing) error max_ij |γ_i − γ_j| per sample, shape (T,).

    γ_i = s_i / ℓ_i is the scaled arc length of virtual target i (docs/controller.md, eq. (40)); for
    the paper's translated copies ℓ_i = 1 so this is in metres.
    """
    gamma = np.asarray(traj.gamma, dtype=float)
    if gamma.ndim != 2 or gamma.shape[1] == 0:
        return np.zeros(gamma.shape[:1])
    return gamma.max(axis=1) - gamma.min(axis=1)


# ---------------------------------------------------------------------------------------------
# Metrics
# ---------------------------------------------------------------------------------------------
def _v_D(traj: Any) -> float:
    sc = getattr(traj, "scenario", None)
    v = _attr(sc, "coordination.v_D", "coordination.v_d", "coordination.vD", default=None)
    return float(v) if v is not None else 3.0


def compute_metrics(traj: Any, t_ss: float = 150.0) -> dict[str, Any]:
    """Headline numbers of one closed-loop run (docs/reproduction.md), JSON-serialisable.

    Keys: ``scenario``, ``controller``, ``aborted``, ``abort_reason``, ``abort_time_s``,
    ``t_end_s``, ``t_ss_s``, ``n_vehicles``, ``vehicles`` (list, one dict per vehicle, 0-based
    list index = UUV i+1), ``coordination`` and ``summary`` (worst case over vehicles).

    Steady-state quantities (``*_ss_*``) use the samples with t ≥ ``t_ss`` and are None when the
    run ended before ``t_ss``; likewise ``*_after50_*`` / ``*_after100_*`` use t ≥ 50 s / 100 s.
    ``t_converge_s`` is the first time after which the true distance to the path stays below
    0.5 m for the rest of the run (None if never). Undefined values are None, never NaN.
    """
    t = np.asarray(traj.t, dtype=float)
    eta = np.asarray(traj.eta, dtype=float)
    nu = np.asarray(traj.nu, dtype=float)
    ctrl = np.asarray(traj.control, dtype=float)
    vbar_d = np.asarray(traj.vbar_d, dtype=float)
    los = np.asarray(traj.los_arg, dtype=float)
    N = eta.shape[1]
    v_D = _v_D(traj)

    te = true_errors(traj)
    ss = t >= t_ss
    a50 = t >= 50.0
    a100 = t >= 100.0
    speed = np.sqrt(np.sum(nu[..., :3] ** 2, axis=-1))  # (T, N)

    vehicles = []
    for i in range(N):
        dist = te["distance"][:, i]
        v = {
            "t_converge_s": time_to_stay_below(t, dist, CONVERGENCE_THRESHOLD_M),
            "rms_cross_track_ss_m": _rms(te["cross_track"][ss, i]),
            "rms_vertical_ss_m": _rms(te["vertical"][ss, i]),
            "rms_path_distance_ss_m": _rms(dist[ss]),
            "max_path_distance_ss_m": _max(dist[ss]),
            "max_path_distance_m": _max(dist),
            "final_path_distance_m": _f(dist[-1]) if dist.size else None,
            "peak_thrust_N": _max(np.abs(ctrl[:, i, 0])),
            "peak_pitch_moment_Nm": _max(np.abs(ctrl[:, i, 1])),
            "peak_yaw_moment_Nm": _max(np.abs(ctrl[:, i, 2])),
            "max_thrust_after50_N": _max(ctrl[a50, i, 0]),
            "min_thrust_after50_N": _min(ctrl[a50, i, 0]),
            "max_abs_pitch_moment_after50_Nm": _max(np.abs(ctrl[a50, i, 1])),
            "max_abs_yaw_moment_after50_Nm": _max(np.abs(ctrl[a50, i, 2])),
            "final_speed_mps": _f(speed[-1, i]) if speed.size else None,
            "min_surge_mps": _min(nu[:, i, 0]),
            "max_abs_pitch_deg": _max(np.degrees(np.abs(eta[:, i, 3]))),
            "max_abs_los_arg": _max(np.abs(los[:, i, :])),
            "max_speed_error_after100_mps": _max(np.abs(speed[a100, i] - v_D)),
            "max_desired_speed_error_after100_mps": _max(np.abs(vbar_d[a100, i] - v_D)),
            "max_abs_q_after100": _max(np.abs(nu[a100, i, 3])),
            "max_abs_r_after100": _max(np.abs(nu[a100, i, 4])),
        }
        vehicles.append(v)

    sp = spacing_error(traj)
    coordination = {
        "peak_spacing_error_m": _max(sp),
        "t_converge_0p5_s": time_to_stay_below(t, sp, SPACING_THRESHOLD),
        "max_spacing_error_ss_m": _max(sp[ss]),
        "rms_spacing_error_ss_m": _rms(sp[ss]),
        "max_spacing_error_after100_m": _max(sp[a100]),
        "final_spacing_error_m": _f(sp[-1]) if sp.size else None,
    }

    def worst(key: str, none_is_worst: bool = True) -> float | None:
        return _worst([v[key] for v in vehicles], none_is_worst=none_is_worst)

    summary = {
        "t_converge_s": worst("t_converge_s"),
        "rms_cross_track_ss_m": worst("rms_cross_track_ss_m"),
        "rms_vertical_ss_m": worst("rms_vertical_ss_m"),
        "rms_path_distance_ss_m": worst("rms_path_distance_ss_m"),
        "max_path_distance_ss_m": worst("max_path_distance_ss_m"),
        "peak_thrust_N": worst("peak_thrust_N", False),
        "peak_pitch_moment_Nm": worst("peak_pitch_moment_Nm", False),
        "peak_yaw_moment_Nm": worst("peak_yaw_moment_Nm", False),
        "max_thrust_after50_N": worst("max_thrust_after50_N", False),
        "min_thrust_after50_N": _min(
            np.array(
                [
                    v["min_thrust_after50_N"]
                    for v in vehicles
                    if v["min_thrust_after50_N"] is not None
                ]
            )
        ),
        "max_abs_pitch_moment_after50_Nm": worst("max_abs_pitch_moment_after50_Nm", False),
        "max_abs_yaw_moment_after50_Nm": worst("max_abs_yaw_moment_after50_Nm", False),
        "min_surge_mps": _min(
            np.array([v["min_surge_mps"] for v in vehicles if v["min_surge_mps"] is not None])
        ),
        "max_abs_pitch_deg": worst("max_abs_pitch_deg", False),
        "max_abs_los_arg": worst("max_abs_los_arg", False),
        "max_speed_error_after100_mps": worst("max_speed_error_after100_mps", False),
        "peak_spacing_error_m": coordination["peak_spacing_error_m"],
        "t_converge_spacing_0p5_s": coordination["t_converge_0p5_s"],
        "max_spacing_error_ss_m": coordination["max_spacing_error_ss_m"],
        "rms_spacing_error_ss_m": coordination["rms_spacing_error_ss_m"],
    }

    sc = getattr(traj, "scenario", None)
    name = _attr(sc, "name", default=None)
    aborted = bool(getattr(traj, "aborted", False))
    reason = getattr(traj, "abort_reason", None)
    return {
        "scenario": str(name) if name is not None else None,
        "controller": str(getattr(traj, "controller", "")) or None,
        "aborted": aborted,
        "abort_reason": str(reason) if reason is not None else None,
        "abort_time_s": _f(getattr(traj, "abort_time", None)),
        "t_end_s": _f(t[-1]) if t.size else None,
        "t_ss_s": float(t_ss),
        "n_vehicles": int(N),
        "n_samples": int(t.size),
        "vehicles": vehicles,
        "coordination": coordination,
        "summary": summary,
    }


# ---------------------------------------------------------------------------------------------
# JSON I/O and comparison
# ---------------------------------------------------------------------------------------------
def round_floats(obj: Any, digits: int = 12) -> Any:
    """Recursively convert numpy scalars/arrays to Python types and round floats to ``digits``
    significant digits (``float(f"{x:.12g}")``) so files are stable. NaN/inf become None."""
    if isinstance(obj, Mapping):
        return {str(k): round_floats(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [round_floats(v, digits) for v in obj]
    if isinstance(obj, np.ndarray):
        return [round_floats(v, digits) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if not math.isfinite(x):
            return None
        return float(f"{x:.{digits}g}")
    return obj


def write_metrics(metrics: Mapping[str, Any], path: str | os.PathLike) -> str:
    """Write ``metrics`` as JSON (indent=2, sorted keys, floats rounded to 12 significant
    digits, trailing newline). Parent directories are created. Returns the path as str."""
    path = os.fspath(path)
    parent = os.path.dirname(path)
    if parent:
        os.makedirs(parent, exist_ok=True)
    text = json.dumps(round_floats(metrics), indent=2, sort_keys=True, allow_nan=False)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    return path


def read_metrics(path: str | os.PathLike) -> dict[str, Any]:
    """Read a metrics JSON file written by :func:`write_metrics`."""
    with open(os.fspath(path), encoding="utf-8") as fh:
        return json.load(fh)


def compare_metrics(
    a: Any,
    b: Any,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    ignore: Sequence[str] = (),
    _prefix: str = "",
) -> list[str]:
    """Key paths where ``a`` and ``b`` differ, e.g. ``["vehicles[2].t_converge_s"]``.

    Numbers match when |a − b| ≤ atol + rtol·|b| (``math.isclose``-like, relative to ``b``, the
    reference); bools, strings and None must be equal; a key present on one side only is a
    mismatch. Keys whose *name* or full path is in ``ignore`` are skipped. Empty list = match.
    """
    out: list[str] = []
    a = a.tolist() if isinstance(a, np.ndarray) else a
    b = b.tolist() if isinstance(b, np.ndarray) else b
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b), key=str):
            p = f"{_prefix}.{k}" if _prefix else str(k)
            if k in ignore or p in ignore:
                continue
            if k not in a or k not in b:
                out.append(p)
                continue
            out.extend(compare_metrics(a[k], b[k], rtol, atol, ignore, p))
        return out
    seq = (list, tuple)
    if isinstance(a, seq) and isinstance(b, seq):
        if len(a) != len(b):
            return [_prefix or "<root>"]
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            out.extend(compare_metrics(x, y, rtol, atol, ignore, f"{_prefix}[{j}]"))
        return out
    is_num = (int, float, np.integer, np.floating)
    if (
        isinstance(a, is_num)
        and isinstance(b, is_num)
        and not isinstance(a, (bool, np.bool_))
        and not isinstance(b, (bool, np.bool_))
    ):
        x, y = float(a), float(b)
        if math.isnan(x) and math.isnan(y):
            return out
        if not abs(x - y) <= atol + rtol * abs(y):
            out.append(_prefix or "<root>")
        return out
    if isinstance(a, (bool, np.bool_)) != isinstance(b, (bool, np.bool_)) or a != b:
        out.append(_prefix or "<root>")
    return out
