"""Round 22: a speed-scheduled LOS look-ahead in the base law, on the tune draws.

Usage (from the repository root; ~1 min on 2 cores):

    python agents/generalist/scripts/speed_lookahead.py [--json rows.json]

On the first ``--draws`` draws of mixed_v1's tune range (episode seeds 0, 1) this runs
round 16's law (``agents/tuned/mixed_v1_zone4.json``) and the pre-registered grid
v_ref x p on it (ε1, ε2 x max(1, v_D / v_ref)^p, ``uuv_marl.rl.tune.los_speed_factor``),
each against the tuned law (``mixed_v1_guards.json``), and prints the table and the verdict
of the grid rule of agents/generalist/README.md, "Round 22" (the lowest mean cost among the
eligible variants wins).
"""

from __future__ import annotations

from law_grid import cli, zone4

V_REFS = (2.0, 2.5, 3.0)
POWERS = (1.0, 2.0)
REF = "round 16 (mixed_v1_zone4)"


def variants() -> dict[str, dict]:
    z4 = zone4()
    out = {REF: z4}
    for v in V_REFS:
        for p in POWERS:
            out[f"v_ref = {v:g} m/s, p = {p:g}"] = dict(z4, los_speed_ref_mps=v, los_speed_power=p)
    return out


def main(argv=None) -> str:
    return cli(__doc__, variants, REF, "mean", argv)


if __name__ == "__main__":
    print(main())
