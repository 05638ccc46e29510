"""Figures mirroring the paper's Section 5 (Figs. 3-9), rendered off-screen with Agg.

Every function takes a Trajectory (see :class:`uuv_marl.sim.Trajectory`) and an output path,
writes the figure (format from the file extension, PNG by default) and returns the path as str.
Vehicles are labelled "UUV 1..N" (the paper's 1-based numbering).

- :func:`fig3_trajectories` — 3D trajectories, desired paths dashed (paper Fig. 3).
- :func:`fig4_path_errors` — true cross-track / vertical errors, along-track x1, |error| log.
- :func:`fig5_coordination` — γ_i − γ_j for neighbour pairs and the max spacing error.
- :func:`fig6_linear_velocities` — u, v, w.
- :func:`fig7_angular_velocities` — q, r.
- :func:`fig8_controls` — T_x, M_y, M_z.
- :func:`fig9_compare` — spacing error and path distance of two runs side by side.
- :func:`write_all_figures` — fig3..fig8 into a directory.

No pyplot and no global backend switch: figures are built with :class:`matplotlib.figure.Figure`
on an Agg canvas, so importing this module never touches a display.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .metrics import spacing_error, true_errors

__all__ = [
    "fig3_trajectories",
    "fig4_path_errors",
    "fig5_coordination",
    "fig6_linear_velocities",
    "fig7_angular_velocities",
    "fig8_controls",
    "fig9_compare",
    "write_all_figures",
    "FIGURES",
]

DPI = 110
_LOG_FLOOR = 1e-12


def _new_figure(nrows: int = 1, ncols: int = 1, size=(9.0, 6.0), **kw):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Figure, out: str | os.PathLike, dpi: int = DPI) -> str:
    out = os.fspath(out)
    parent = os.path.dirname(out)
    if parent:
        os.makedirs(parent, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


def _colors(n: int) -> list:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _label(i: int) -> str:
    return f"UUV {i + 1}"


def _title(traj: Any, text: str) -> str:
    sc = getattr(traj, "scenario", None)
    name = getattr(sc, "name", None)
    ctrl = getattr(traj, "controller", None)
    bits = [b for b in (name, ctrl) if b]
    s = text + (f" — {' / '.join(map(str, bits))}" if bits else "")
    if getattr(traj, "aborted", False):
        s += f" (ABORTED at {getattr(traj, 'abort_time', None)} s: {getattr(traj, 'abort_reason', '')})"
    return s


def _n(traj: Any) -> int:
    return int(np.asarray(traj.eta).shape[1])


def _time_panels(traj, out, series, ylabels, title, *, size=(9.0, 7.5), logy=()):
    """One panel per entry of ``series`` (each (T, N)), vehicles as lines."""
    t = np.asarray(traj.t, float)
    n = _n(traj)
    col = _colors(n)
    fig, axes = _new_figure(len(series), 1, size=size, sharex=True)
    for k, (y, lab) in enumerate(zip(series, ylabels, strict=True)):
        ax = axes[k, 0]
        y = np.asarray(y, float)
        for i in range(n):
            yi = np.maximum(np.abs(y[:, i]), _LOG_FLOOR) if k in logy else y[:, i]
            ax.plot(t, yi, color=col[i], lw=1.2, label=_label(i))
        if k in logy:
            ax.set_yscale("log")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", ncol=min(n, 5), fontsize="small")
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(_title(traj, title))
    return _save(fig, out)


# ---------------------------------------------------------------------------------------------
def fig3_trajectories(traj: Any, out: str | os.PathLike) -> str:
    """Paper Fig. 3: x-y-z plot of the vehicles' trajectories (solid) and desired paths
    (dashed), start positions marked. NED with the z axis inverted so that down is down."""
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)

    n = _n(traj)
    col = _colors(n)
    eta = np.asarray(traj.eta, float)
    path_tau = np.asarray(traj.path_tau, float)
    fig = Figure(figsize=(8.5, 7.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    for i in range(n):
        path = traj.paths[i]
        tau_hi = np.nanmax(path_tau[:, i]) if np.isfinite(path_tau[:, i]).any() else path.tau_max
        tau_hi = float(np.clip(tau_hi, 0.0, path.tau_max))
        if tau_hi <= 0.0:
            tau_hi = float(path.tau_max)
        tau = np.linspace(0.0, tau_hi, 600)
        pp = np.asarray(path.point(tau), float)
        ax.plot(pp[:, 0], pp[:, 1], pp[:, 2], "--", color=col[i], lw=1.0, alpha=0.8)
        ax.plot(
            eta[:, i, 0], eta[:, i, 1], eta[:, i, 2], "-", color=col[i], lw=1.5, label=_label(i)
        )
        ax.scatter(eta[0, i, 0], eta[0, i, 1], eta[0, i, 2], color=col[i], marker="o", s=25)
    ax.plot([], [], "k--", lw=1.0, label="desired paths")
    ax.scatter([], [], color="k", marker="o", s=25, label="start")
    ax.set_xlabel("x (m, north)")
    ax.set_ylabel("y (m, east)")
    ax.set_zlabel("z (m, down)")
    ax.invert_zaxis()
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title(_title(traj, "Fig. 3: trajectories"))
    return _save(fig, out)


def fig4_path_errors(traj: Any, out: str | os.PathLike) -> str:
    """Paper Fig. 4: path-following errors. True cross-track and vertical errors w.r.t. the
    closest point on the path (docs/controller.md), along-track error x1 w.r.t. the virtual target,
    and the true distance |p − p_path(τ*)| on a log scale."""
    te = true_errors(traj)
    x1 = np.asarray(traj.errors, float)[..., 0]
    return _time_panels(
        traj,
        out,
        [te["cross_track"], te["vertical"], x1, te["distance"]],
        [
            "cross-track y (m)",
            "vertical z (m)",
            "along-track x1 (m, vs target)",
            "|distance to path| (m)",
        ],
        "Fig. 4: path-following errors (true, closest point)",
        size=(9.0, 9.0),
        logy=(3,),
    )


def _neighbour_pairs(traj: Any) -> list[tuple[int, int]]:
    n = _n(traj)
    adj = None
    coord = getattr(getattr(traj, "scenario", None), "coordination", None)
    for name in ("adjacency", "A", "adj"):
        if coord is not None and hasattr(coord, name):
            adj = np.asarray(getattr(coord, name), float)
            break
    if adj is None or adj.shape != (n, n):
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            if adj[i, j] != 0 or adj[j, i] != 0:
                pairs.append((i, j))
    return pairs


def fig5_coordination(traj: Any, out: str | os.PathLike) -> str:
    """Paper Fig. 5: coordination errors γ_i − γ_j for every neighbour pair (A_ij ≠ 0 or
    A_ji ≠ 0, each unordered pair once) and the max spacing error max_ij |γ_i − γ_j|."""
    t = np.asarray(traj.t, float)
    g = np.asarray(traj.gamma, float)
    pairs = _neighbour_pairs(traj)
    sp = spacing_error(traj)
    fig, axes = _new_figure(2, 1, size=(9.0, 7.0), sharex=True)
    ax = axes[0, 0]
    col = _colors(len(pairs))
    for k, (i, j) in enumerate(pairs):
        ax.plot(t, g[:, i] - g[:, j], color=col[k], lw=1.2, label=f"γ{i + 1} − γ{j + 1}")
    ax.set_ylabel("γ_i − γ_j (m)")
    ax.grid(True, alpha=0.3)
    if pairs:
        ax.legend(loc="upper right", ncol=min(len(pairs), 4), fontsize="small")
    ax = axes[1, 0]
    ax.plot(t, np.maximum(sp, _LOG_FLOOR), "k", lw=1.2, label="max_ij |γ_i − γ_j|")
    ax.axhline(0.5, color="r", ls=":", lw=1.0, label="0.5 m")
    ax.set_yscale("log")
    ax.set_ylabel("spacing error (m)")
    ax.set_xlabel("t (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(_title(traj, "Fig. 5: coordination errors"))
    return _save(fig, out)


def fig6_linear_velocities(traj: Any, out: str | os.PathLike) -> str:
    """Paper Fig. 6: body linear velocities u, v, w."""
    nu = np.asarray(traj.nu, float)
    return _time_panels(
        traj,
        out,
        [nu[..., 0], nu[..., 1], nu[..., 2]],
        ["u (m/s)", "v (m/s)", "w (m/s)"],
        "Fig. 6: linear velocities",
    )


def fig7_angular_velocities(traj: Any, out: str | os.PathLike) -> str:
    """Paper Fig. 7: body angular velocities q (pitch rate) and r (yaw rate)."""
    nu = np.asarray(traj.nu, float)
    return _time_panels(
        traj,
        out,
        [nu[..., 3], nu[..., 4]],
        ["q (rad/s)", "r (rad/s)"],
        "Fig. 7: angular velocities",
        size=(9.0, 6.0),
    )


def fig8_controls(traj: Any, out: str | os.PathLike) -> str:
    """Paper Fig. 8: applied control signals T_x, M_y, M_z."""
    c = np.asarray(traj.control, float)
    return _time_panels(
        traj,
        out,
        [c[..., 0], c[..., 1], c[..., 2]],
        ["T_x (N)", "M_y (N·m)", "M_z (N·m)"],
        "Fig. 8: control signals",
    )


def fig9_compare(
    traj_a: Any,
    traj_b: Any,
    labels: Sequence[str] = ("paper", "PID"),
    out: str | os.PathLike = "fig9_compare.png",
) -> str:
    """Paper Fig. 9: comparison of two (typically noisy) runs side by side — one column per
    run: the spacing error max_ij |γ_i − γ_j| (top) and the true distance of each vehicle to
    its path (bottom), both on log scales with shared y axes per row."""
    runs = [traj_a, traj_b]
    labels = list(labels) if labels is not None else ["A", "B"]
    fig, axes = _new_figure(2, 2, size=(12.0, 7.5), sharey="row")
    for c, (traj, lab) in enumerate(zip(runs, labels, strict=True)):
        t = np.asarray(traj.t, float)
        sp = spacing_error(traj)
        dist = true_errors(traj)["distance"]
        n = dist.shape[1]
        col = _colors(n)
        ax = axes[0, c]
        ax.plot(t, np.maximum(sp, _LOG_FLOOR), "k", lw=1.1, label="max_ij |γ_i − γ_j|")
        ax.axhline(0.5, color="r", ls=":", lw=1.0, label="0.5 m")
        ax.set_yscale("log")
        ax.set_title(lab + (" (aborted)" if getattr(traj, "aborted", False) else ""))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        ax = axes[1, c]
        for i in range(n):
            ax.plot(t, np.maximum(dist[:, i], _LOG_FLOOR), color=col[i], lw=1.0, label=_label(i))
        ax.set_yscale("log")
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", ncol=min(n, 5), fontsize="small")
    axes[0, 0].set_ylabel("spacing error (m)")
    axes[1, 0].set_ylabel("distance to path (m)")
    name = getattr(getattr(traj_a, "scenario", None), "name", None)
    fig.suptitle("Fig. 9: comparison of coordination errors" + (f" — {name}" if name else ""))
    return _save(fig, out)


#: Name → function of the single-trajectory figures written by :func:`write_all_figures`.
FIGURES = {
    "fig3_trajectories": fig3_trajectories,
    "fig4_path_errors": fig4_path_errors,
    "fig5_coordination": fig5_coordination,
    "fig6_linear_velocities": fig6_linear_velocities,
    "fig7_angular_velocities": fig7_angular_velocities,
    "fig8_controls": fig8_controls,
}


def write_all_figures(traj: Any, outdir: str | os.PathLike, ext: str = "png") -> list[str]:
    """Write fig3..fig8 as ``outdir/<name>.<ext>``; returns the list of written paths."""
    outdir = os.fspath(outdir)
    os.makedirs(outdir, exist_ok=True)
    return [fn(traj, os.path.join(outdir, f"{name}.{ext}")) for name, fn in FIGURES.items()]
