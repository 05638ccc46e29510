"""The steady-state excess over the tuned law per disturbed heldout_v2 scenario (round 16).

Usage (from the repository root):

    python agents/generalist/scripts/ss_excess_plot.py OUT.png LABEL=SUITE.json [LABEL=...]

For each suite report (``uuv-marl evaluate --suite heldout_v2 --json``) and each disturbed
scenario, the residual's steady-state excess over ``analytic_tuned``: the larger over the
two axes of ss_abs (mean |y1| or |z1| over t >= 60 s) minus the tuned law's, the quantity
whose maximum is the summary's ``max_disturbed_ss_excess_m`` (target <= 0).  Horizontal
bars on a symmetric-log axis (linear within +-0.01 mm), scenarios ordered by the first
report's value; the largest excess of each report is printed.

Error bars: ± one standard error of the paired per-episode difference (the suite runs the
residual and the tuned law on the same episode seeds, so the per-seed ss_abs values pair
up), on the axis that gives the bar.  The printout adds, for each report's largest excess,
that standard error and how many of the surviving episodes are above the tuned law; a
difference several standard errors from zero is systematic, not the luck of 20 episodes.
"""

from __future__ import annotations

import json
import sys

import numpy as np

LINTHRESH_MM = 0.01


AXES = ("cross_track", "vertical")


def _disturbed(report: dict):
    for name, sc in report["scenarios"].items():
        if sc["kind"] == "disturbed":
            yield name, sc["policies"]["residual"], sc["policies"]["analytic_tuned"]


def _axis(r: dict, t: dict) -> str:
    """The axis whose excess is the larger (the one the summary key takes)."""
    return max(AXES, key=lambda ax: r[f"ss_abs_{ax}_m"] - t[f"ss_abs_{ax}_m"])


def excess_mm(report: dict) -> dict[str, float]:
    out = {}
    for name, r, t in _disturbed(report):
        ax = _axis(r, t)
        out[name] = 1000 * (r[f"ss_abs_{ax}_m"] - t[f"ss_abs_{ax}_m"])
    return out


def paired_mm(report: dict) -> dict[str, tuple[float, int, int, int]]:
    """Per disturbed scenario, on the larger axis: (standard error of the paired per-seed
    difference, mm; episodes with a positive difference; episodes paired; the axis index).

    Pairs are the seeds where both policies survived; fewer than two pairs give NaN."""
    out = {}
    for name, r, t in _disturbed(report):
        ax = _axis(r, t)
        a, b = r[f"ss_abs_{ax}_per_seed"], t[f"ss_abs_{ax}_per_seed"]
        d = np.array([x - y for x, y in zip(a, b, strict=True) if x is not None and y is not None])
        se = d.std(ddof=1) / np.sqrt(d.size) if d.size > 1 else float("nan")
        out[name] = (1000 * se, int((d > 0).sum()), int(d.size), AXES.index(ax))
    return out


def plot(out: str, reports: dict[str, dict]) -> str:
    return plot_excess(
        out,
        {k: excess_mm(v) for k, v in reports.items()},
        err={k: {n: p[0] for n, p in paired_mm(v).items()} for k, v in reports.items()},
    )


def plot_excess(
    out: str,
    ex: dict[str, dict[str, float]],
    title: str = "heldout_v2, disturbed scenarios: residual ss_abs - tuned ss_abs (larger axis)",
    err: dict[str, dict[str, float]] | None = None,
) -> str:
    """Bars of ``ex`` = {label: {scenario: excess mm}}, ordered by the first label's;
    ``err`` (same keys, mm) draws error bars."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    first = next(iter(ex.values()))
    names = sorted(first, key=first.get)
    fig = Figure(figsize=(9.0, 0.28 * len(names) + 1.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    h = 0.8 / len(ex)
    y = np.arange(len(names))
    for i, (label, e) in enumerate(ex.items()):
        xerr = None if err is None else [err[label][n] for n in names]
        ax.barh(
            y + (i - (len(ex) - 1) / 2) * h,
            [e[n] for n in names],
            h,
            label=label,
            xerr=xerr,
            error_kw={"elinewidth": 0.7, "capsize": 1.5},
        )
    ax.set_xscale("symlog", linthresh=LINTHRESH_MM)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, names, fontsize=7)
    ax.set_xlabel(
        "steady-state excess over the tuned law, mm (symlog; target <= 0)"
        + ("; whiskers ± 1 s.e., paired episodes" if err else "")
    )
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return out


def main(argv: list[str]) -> str:
    out, pairs = argv[0], [a.split("=", 1) for a in argv[1:]]
    reports = {}
    for label, path in pairs:
        with open(path) as f:
            reports[label] = json.load(f)
    plot(out, reports)
    lines = [f"wrote {out}"]
    for label, rep in reports.items():
        e, pr = excess_mm(rep), paired_mm(rep)
        worst = max(e, key=e.get)
        se, pos, n, ax = pr[worst]
        lines.append(
            f"{label}: largest {e[worst]:+.4f} ± {se:.4f} mm ({worst} {AXES[ax]}, "
            f"{pos} of {n} episodes above the tuned law); {sum(v > 0 for v in e.values())} "
            f"of {len(e)} > 0"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
