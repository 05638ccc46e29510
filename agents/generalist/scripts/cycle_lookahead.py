"""Round 22b: a look-ahead that grows while the rate commands sit at their cap, on the tune draws.

Usage (from the repository root; ~1 min on 2 cores):

    python agents/generalist/scripts/cycle_lookahead.py [--json rows.json]

On the first ``--draws`` draws of mixed_v1's tune range (episode seeds 0, 1) this runs
round 16's law (``agents/tuned/mixed_v1_zone4.json``) and the pre-registered grid
T_s x s0 x f on it (both ε x 1 + (f − 1) w, w rising from 0 to 1 as the share of the last
T_s seconds with a rate command at the cap goes from s0 to 2 s0;
``uuv_marl.control.paper.cycle_weight``), each against the tuned law (``mixed_v1_guards.json``), and prints the table and the verdict
of the grid rule of agents/generalist/README.md, "Round 22b" (the lowest mean cost among the
eligible variants wins).
"""

from __future__ import annotations

from law_grid import cli, zone4

FILTERS_S = (10.0, 30.0)
SHARES = (0.2, 0.35)
FACTORS = (1.5, 2.0)
REF = "round 16 (mixed_v1_zone4)"


def variants() -> dict[str, dict]:
    z4 = zone4()
    out = {REF: z4}
    for t in FILTERS_S:
        for s0 in SHARES:
            for f in FACTORS:
                out[f"T_s = {t:g} s, s0 = {s0:g}, f = {f:g}"] = dict(
                    z4, cycle_filter_s=t, cycle_share=s0, cycle_eps_factor=f
                )
    return out


def main(argv=None) -> str:
    return cli(__doc__, variants, REF, "mean", argv)


if __name__ == "__main__":
    print(main())
