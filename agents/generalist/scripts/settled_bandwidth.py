"""Round 21: a settled bandwidth in the base law, on the tune draws (no candidate came of it).

Usage (from the repository root, in a checkout of the commit that
agents/generalist/experiments/BASES.json names for the patch; ~6 min on 2 cores):

    git apply agents/generalist/experiments/round21_settled_bandwidth.patch
    python agents/generalist/scripts/settled_bandwidth.py --json /tmp/round21_grid.json
    git apply -R agents/generalist/experiments/round21_settled_bandwidth.patch

The patch adds, per axis, a weight w that is 1 where the 10 s filtered error e_f is small
next to the error's own fluctuation σ̂ (|e_f| <= c σ̂ and |e_f| <= b) and multiplies the
axis's LOS ε by 1 + (f_ε − 1) w and its inner-loop gain (k3 or k4) by 1 + (f_k − 1) w.
On the first ``--draws`` draws of mixed_v1's tune range (episode seeds 0, 1) this script
runs round 16's law (``agents/tuned/mixed_v1_zone4.json``) and the pre-registered grid
c x b x (f_ε, f_k) on it, each against the tuned law (``mixed_v1_guards.json``), and prints
the table and the verdict of the grid rule of agents/generalist/README.md, "Round 21".
"""

from __future__ import annotations

from law_grid import cli, zone4

RATIOS = (0.25, 0.5)
BANDS_M = (0.01, 0.03)
FACTORS = ((1.0, 0.8), (1.25, 0.8), (1.5, 1.0))
REF = "round 16 (mixed_v1_zone4)"


def variants() -> dict[str, dict]:
    z4 = zone4()
    out = {REF: z4}
    for c in RATIOS:
        for b in BANDS_M:
            for fe, fk in FACTORS:
                out[f"c = {c:g}, b = {1e3 * b:g} mm, f_ε = {fe:g}, f_k = {fk:g}"] = dict(
                    z4,
                    settled_ratio=c,
                    settled_band_m=b,
                    settled_eps_factor=fe,
                    settled_k_factor=fk,
                )
    return out


def main(argv=None) -> str:
    return cli(__doc__, variants, REF, "noisy", argv, patch="round21_settled_bandwidth.patch")


if __name__ == "__main__":
    print(main())
