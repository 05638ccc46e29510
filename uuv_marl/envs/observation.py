"""Per-vehicle observation assembly (compiled), shared by every environment API.

Each vehicle sees only local and neighbour information, as the paper assumes: its own
*measured* state (with sensor noise when enabled), its path-frame errors at its virtual
target, the path ahead, the coordination error built from the γ it has received, the
reference controller's τ_ref and its own previous action.

The observation is declared once, in :data:`OBS_LAYOUT`: every row gives the entry names,
the symbol, the definition, the unit and the scale applied before clipping.  From it come
:data:`OBS_NAMES`, :data:`OBS_DIM`, the index constants :data:`IX` and the scale factors
:data:`SCALE` the kernel uses (``o[IX.x1] = x1 * SCALE.x1``), the table below, the env
docstrings and the table of the documentation.  Adding an entry means one row here plus the
line of :func:`vehicle_observation` that computes it.

{OBS_TABLE}

Every entry is clipped to [−10, 10]; non-finite values are replaced by 0, so observations
are never NaN even when the plant blows up (the episode then terminates).
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import NamedTuple

from numba import njit

from uuv_marl.control import layout as L
from uuv_marl.control.law import measure
from uuv_marl.coordination import relative_progress
from uuv_marl.paths import path_curvature, path_eval

__all__ = [
    "OBS_LAYOUT",
    "OBS_NAMES",
    "OBS_DIM",
    "OBS_CLIP",
    "PREVIEW_M",
    "IX",
    "SCALE",
    "ObsEntry",
    "obs_table",
    "vehicle_observation",
]

OBS_CLIP = 10.0
#: Look-ahead distances (m) of the curvature preview.
PREVIEW_M = (0.0, 10.0, 30.0)


class ObsEntry(NamedTuple):
    """One row of the observation layout (one or more consecutive entries)."""

    names: tuple[str, ...]  #: one Python identifier per entry, in order
    symbol: str  #: mathematical symbol(s)
    definition: str
    unit: str  #: physical unit before scaling ("" if dimensionless)
    #: factor applied before clipping, or a text naming a per-component runtime factor
    scale: float | str


def _preview_names() -> tuple[str, ...]:
    return tuple(f"{c}_ahead_{int(d)}m" for d in PREVIEW_M for c in ("c1", "c2"))


#: The observation of one vehicle, in order.
OBS_LAYOUT: tuple[ObsEntry, ...] = (
    ObsEntry(("x1", "y1", "z1"), "x₁, y₁, z₁", "path-frame position error at the virtual target", "m", 0.1),
    ObsEntry(("sin_psi_e", "cos_psi_e"), "sin ψ_e, cos ψ_e", "heading error", "", 1.0),
    ObsEntry(("sin_theta_e", "cos_theta_e"), "sin θ_e, cos θ_e", "flight-path (pitch) error", "", 1.0),
    ObsEntry(("u_minus_vD",), "u − v_D", "measured surge minus the formation speed", "m/s", 1.0),
    ObsEntry(("v", "w"), "v, w", "measured sway and heave speed", "m/s", 2.0),
    ObsEntry(("q", "r"), "q, r", "measured pitch and yaw rate", "rad/s", 5.0),
    ObsEntry(("speed_error",), "v̄ − v̄_d", "measured total speed minus the coordinated speed command", "m/s", 1.0),
    ObsEntry(_preview_names(), "c₁, c₂ at +0, +10, +30 m", "path-angle rates dψ_F/ds, dθ_F/ds ahead of the target (c₁, c₂ per distance)", "1/m", 20.0),
    ObsEntry(("coord_error",), "(D⁻¹Lγ)_i", "coordination error from the received γ", "m", 0.1),
    ObsEntry(("rel_progress_min", "rel_progress_max"), "min_j, max_j (γ_i − γ_j)", "progress relative to the neighbours (0 without neighbours)", "m", 0.1),
    ObsEntry(("tau_ref_Tx", "tau_ref_My", "tau_ref_Mz"), "τ_ref", "reference control of the analytic law", "N, N·m", "1/τ_max"),
    ObsEntry(("prev_a_Tx", "prev_a_My", "prev_a_Mz"), "a_prev", "previous (clipped) action", "", 1.0),
    ObsEntry(("time",), "t / T", "episode time fraction", "", 1.0),
)  # fmt: skip

#: Flat entry names, ``OBS_NAMES[k]`` is entry ``k`` of the observation.
OBS_NAMES: tuple[str, ...] = tuple(n for e in OBS_LAYOUT for n in e.names)
OBS_DIM = len(OBS_NAMES)
#: Index of every entry by name (a namedtuple: numba folds ``IX.x1`` to a constant).
IX = namedtuple("ObsIndex", OBS_NAMES)(*range(OBS_DIM))
#: Scale of every entry by name (runtime-scaled entries hold 1.0 here).
SCALE = namedtuple("ObsScale", OBS_NAMES)(
    *(e.scale if isinstance(e.scale, float) else 1.0 for e in OBS_LAYOUT for _ in e.names)
)


def _check_layout() -> None:
    if len(set(OBS_NAMES)) != OBS_DIM:
        raise ValueError("OBS_LAYOUT: duplicate entry names")
    # The kernel writes the preview as c1, c2 per distance from IX.c1_ahead_0m on.
    for m, d in enumerate(PREVIEW_M):
        if IX._fields[IX.c1_ahead_0m + 2 * m] != f"c1_ahead_{int(d)}m":
            raise ValueError("OBS_LAYOUT: the preview entries must be c1, c2 per distance")
    for first in ("tau_ref_Tx", "prev_a_Tx"):
        k = OBS_NAMES.index(first)
        if OBS_NAMES[k : k + 3] != (first, first[:-2] + "My", first[:-2] + "Mz"):
            raise ValueError(f"OBS_LAYOUT: {first[:-3]} must be three consecutive entries")


_check_layout()


def _scale_text(scale: float | str) -> str:
    if isinstance(scale, str):
        return f"× {scale}"
    if scale == 1.0:
        return "—"
    return f"× {scale:g}"


def _index_text(start: int, n: int) -> str:
    return str(start) if n == 1 else f"{start}-{start + n - 1}"


def obs_rows() -> list[tuple[str, str, str, str, str, str]]:
    """The layout as table rows: (index, names, symbol, definition, unit, scale)."""
    rows = []
    k = 0
    for e in OBS_LAYOUT:
        rows.append(
            (
                _index_text(k, len(e.names)),
                ", ".join(e.names),
                e.symbol,
                e.definition,
                e.unit or "—",
                _scale_text(e.scale),
            )
        )
        k += len(e.names)
    return rows


def obs_table(indent: str = "") -> str:
    """The layout as a reStructuredText simple table (index, symbol, definition,
    unit, scale); the names are in :data:`OBS_NAMES`."""
    head = ("index", "symbol", "definition", "unit", "scale")
    rows = [(r[0], r[2], r[3], r[4], r[5]) for r in obs_rows()]
    w = [max(len(h), *(len(r[c]) for r in rows)) for c, h in enumerate(head)]
    rule = "  ".join("=" * x for x in w)

    def line(cells):
        return "  ".join(c.ljust(x) for c, x in zip(cells, w, strict=True)).rstrip()

    out = [rule, line(head), rule, *(line(r) for r in rows), rule]
    return "\n".join(indent + ln for ln in out)


if __doc__:  # None under python -OO
    __doc__ = __doc__.replace("{OBS_TABLE}", obs_table())


@njit(cache=True, inline="always")
def _put(o, k, x):
    """o[k] = x clipped to ±OBS_CLIP, non-finite → 0 (one well-predicted test per entry;
    min/max plus isfinite cost ~20 ns per vehicle-step)."""
    if not (-OBS_CLIP <= x <= OBS_CLIP):  # also catches NaN
        if not math.isfinite(x):
            x = 0.0
        elif x > 0.0:
            x = OBS_CLIP
        else:
            x = -OBS_CLIP
    o[k] = x


@njit(cache=True, inline="always")
def vehicle_observation(
    b, i, eta, nu, sensor, D, G, ce, gam, recv, use_recv, A, bank, tau_ref, inv_tau_max,
    prev_act, tfrac_b, out,
):  # fmt: skip
    """Fill ``out[b, i]`` (OBS_DIM,) for vehicle ``i`` of environment ``b``: the entries of
    :data:`OBS_LAYOUT`, each times its :data:`SCALE` (τ_ref times ``inv_tau_max``).
    ``sensor`` = (noise, sigma, use_noise) (:func:`uuv_marl.control.law.measure`), ``gam``
    (B, N) the exact γ_j, ``bank`` = (breaks, kinds, coef, nseg)."""
    noise, sigma, use_noise = sensor
    br, kd, cf, ns = bank
    o = out[b, i]
    d = D[b, i]
    _, _, _, _, _, mu, mv, mw, mq, mr = measure(eta[b, i], nu[b, i], noise[b, i], sigma, use_noise)
    _put(o, IX.x1, d[L.D_X1] * SCALE.x1)
    _put(o, IX.y1, d[L.D_Y1] * SCALE.y1)
    _put(o, IX.z1, d[L.D_Z1] * SCALE.z1)
    _put(o, IX.sin_psi_e, d[L.D_SPSIE] * SCALE.sin_psi_e)
    _put(o, IX.cos_psi_e, d[L.D_CPSIE] * SCALE.cos_psi_e)
    _put(o, IX.sin_theta_e, d[L.D_STHE] * SCALE.sin_theta_e)
    _put(o, IX.cos_theta_e, d[L.D_CTHE] * SCALE.cos_theta_e)
    _put(o, IX.u_minus_vD, (mu - G[i, L.V_D]) * SCALE.u_minus_vD)
    _put(o, IX.v, mv * SCALE.v)
    _put(o, IX.w, mw * SCALE.w)
    _put(o, IX.q, mq * SCALE.q)
    _put(o, IX.r, mr * SCALE.r)
    vbar = math.sqrt(mu * mu + mv * mv + mw * mw)
    _put(o, IX.speed_error, (vbar - d[L.D_VBARD]) * SCALE.speed_error)
    tau0 = d[L.D_TAU]
    sp = max(d[L.D_SP], 1e-9)
    for m in range(len(PREVIEW_M)):
        if m == 0:  # at the target: the controller's path geometry of this sample
            c1, c2 = d[L.D_C1], d[L.D_C2]
        else:
            pa = path_eval(br[i], kd[i], cf[i], ns[i], tau0 + PREVIEW_M[m] / sp)
            ga = path_curvature(pa[3], pa[4], pa[5], pa[6], pa[7], pa[8])
            c1, c2 = ga[0], ga[1]
        _put(o, IX.c1_ahead_0m + 2 * m, c1 * SCALE.c1_ahead_0m)
        _put(o, IX.c2_ahead_0m + 2 * m, c2 * SCALE.c2_ahead_0m)
    _put(o, IX.coord_error, ce[b, i] * SCALE.coord_error)
    g = gam[b]
    lo, hi = relative_progress(i, g[i], recv[b, i] if use_recv else g, A)
    _put(o, IX.rel_progress_min, lo * SCALE.rel_progress_min)
    _put(o, IX.rel_progress_max, hi * SCALE.rel_progress_max)
    for j in range(3):
        _put(o, IX.tau_ref_Tx + j, tau_ref[b, i, j] * inv_tau_max[j])
        _put(o, IX.prev_a_Tx + j, prev_act[b, i, j] * SCALE.prev_a_Tx)
    _put(o, IX.time, tfrac_b * SCALE.time)
