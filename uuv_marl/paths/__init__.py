"""Parametric 3D paths p(τ) and their Serret-Frenet-like path frame (docs/model.md, Path frame).

Every path is stored as piecewise segments so that one numba kernel evaluates all kinds:

* kind 0 — polynomial of degree ≤ 4 per coordinate in the local variable t = τ − τ_k
  (paper polynomials, straight lines, cubic splines, lawnmower legs);
* kind 1 — helical arc (center, radius R, angular rate ω, phase φ0, depth rate):
  p = (c_x + R cos(φ0 + ω t), c_y + R sin(φ0 + ω t), c_z + ż t)  (helix, lawnmower turns).

τ is *not* arc length in general; ds/dτ = |p′(τ)|.  The path frame is
R_F = R_z(ψ_F) R_y(θ_F) with ψ_F = atan2(y′, x′), θ_F = −atan2(z′, h), h = √(x′² + y′²).
Beyond [0, τ_max] the first/last segment is extrapolated smoothly.

Modules: :mod:`~uuv_marl.paths.layout` (segment kinds), :mod:`~uuv_marl.paths.kernels`
(compiled), :mod:`~uuv_marl.paths.base` (:class:`Path`, :class:`PathBank`),
:mod:`uuv_marl.paths.kinds` (one module per path kind), :mod:`~uuv_marl.paths.sampling`
(the random family of a kind, for scenario distributions) and
:mod:`~uuv_marl.paths.registry` (:func:`make_path`).  Every name is re-exported here, imported on first use (so the
package imports without numba or scipy).
"""

from __future__ import annotations

from uuv_marl._lazy import lazy_exports

_WHERE = {
    "KIND_POLY": "layout",
    "KIND_ARC": "layout",
    "MAX_DEG": "layout",
    "find_segment": "kernels",
    "path_eval": "kernels",
    "path_geometry": "kernels",
    "path_curvature": "kernels",
    "closest_tau": "kernels",
    "_eval_many": "kernels",
    "_geometry_many": "kernels",
    "_closest_many": "kernels",
    "Path": "base",
    "PathBank": "base",
    "PolynomialPath": "uuv_marl.paths.kinds.polynomial",
    "LinePath": "uuv_marl.paths.kinds.line",
    "HelixPath": "uuv_marl.paths.kinds.helix",
    "LawnmowerPath": "uuv_marl.paths.kinds.lawnmower",
    "SplinePath": "uuv_marl.paths.kinds.spline",
    "PATH_CLASSES": "registry",
    "make_path": "registry",
    "build_paths": "registry",
    "PathSpecError": "uuv_marl.errors",  # its old home
}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
