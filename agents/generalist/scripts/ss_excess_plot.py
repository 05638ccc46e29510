"""The steady-state excess over the tuned law per disturbed heldout_v2 scenario (round 16).

Usage (from the repository root):

    python agents/generalist/scripts/ss_excess_plot.py OUT.png LABEL=SUITE.json [LABEL=...]

For each suite report (``uuv-marl evaluate --suite heldout_v2 --json``) and each disturbed
scenario, the residual's steady-state excess over ``analytic_tuned``: the larger over the
two axes of ss_abs (mean |y1| or |z1| over t >= 60 s) minus the tuned law's, the quantity
whose maximum is the summary's ``max_disturbed_ss_excess_m`` (target <= 0).  Horizontal
bars on a symmetric-log axis (linear within +-0.01 mm), scenarios ordered by the first
report's value; the largest excess of each report is printed.
"""

from __future__ import annotations

import json
import sys

import numpy as np

LINTHRESH_MM = 0.01


def excess_mm(report: dict) -> dict[str, float]:
    out = {}
    for name, sc in report["scenarios"].items():
        if sc["kind"] != "disturbed":
            continue
        r, t = sc["policies"]["residual"], sc["policies"]["analytic_tuned"]
        out[name] = 1000 * max(
            r["ss_abs_cross_track_m"] - t["ss_abs_cross_track_m"],
            r["ss_abs_vertical_m"] - t["ss_abs_vertical_m"],
        )
    return out


def plot(out: str, reports: dict[str, dict]) -> str:
    return plot_excess(out, {k: excess_mm(v) for k, v in reports.items()})


def plot_excess(
    out: str,
    ex: dict[str, dict[str, float]],
    title: str = "heldout_v2, disturbed scenarios: residual ss_abs - tuned ss_abs (larger axis)",
) -> str:
    """Bars of ``ex`` = {label: {scenario: excess mm}}, ordered by the first label's."""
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
        ax.barh(y + (i - (len(ex) - 1) / 2) * h, [e[n] for n in names], h, label=label)
    ax.set_xscale("symlog", linthresh=LINTHRESH_MM)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, names, fontsize=7)
    ax.set_xlabel("steady-state excess over the tuned law, mm (symlog; target <= 0)")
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
        e = excess_mm(rep)
        worst = max(e, key=e.get)
        lines.append(
            f"{label}: largest {e[worst]:+.4f} mm ({worst}); {sum(v > 0 for v in e.values())} of {len(e)} > 0"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 else 2)
    print(main(sys.argv[1:]))
