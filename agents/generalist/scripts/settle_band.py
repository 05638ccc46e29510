"""Measure the settle hold's σ under the tuned law alone (agents/generalist/README.md, "Round 7").

Usage (from the repository root):

    python agents/generalist/scripts/settle_band.py [--distribution mixed_v1] [--draws 30]
        [--json OUT]

Runs the base law of the shipped generalist (``agents/tuned/mixed_v1_guards.json``, no
residual) on the first ``--draws`` disturbed draws (noise or current on) of the
distribution's training seed range, episode seeds 0 and 1, and reports the percentiles of σ
(``uuv_marl.rl.gated.settle_sigma``, filter 200 steps, gate e0 = 2 m, φ0 = 0.5 rad) and of
the gate's ρ over the steps with t ≥ 60 s of the surviving episodes, and the σ bands
(two significant digits) ``p90_p99``, ``p99_2p99`` and ``2p99_4p99``: on ``mixed_v1`` the
first two are round 7's S1 and S2, on ``mixed_v1_turns`` the last two round 8's S3 and S4.
It also reports the percentiles of the law's |(D⁻¹Lγ)_i| (the observation's coordination
error, m) over the same steps and the bands ``coord_p90_p99`` and ``coord_p99_2p99``:
round 9's C1 and C2 on ``mixed_v1``.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def _sig2(x: float) -> float:
    return float(f"{x:.2g}")


def measure(n_draws: int = 30, episode_seeds=(0, 1), distribution: str = "mixed_v1") -> dict:
    from tqdm import tqdm

    from uuv_marl.distribution import SEED_RANGES, load_distribution
    from uuv_marl.envs.observation import IX, SCALE
    from uuv_marl.rl.episodes import SS_T0, seeded_batch
    from uuv_marl.rl.gated import FeatureState, GateConfig, _rho, settle_sigma
    from uuv_marl.rl.tune import gains_from_json

    with open("agents/tuned/mixed_v1_guards.json") as f:
        tuned = json.load(f)
    cfg = GateConfig(settle_start=0.0, settle_stop=1.0)  # the shipped gate, filter 200 steps
    dist = load_distribution(distribution)
    lo, hi = SEED_RANGES["train"]
    sig, rho, coord, used = [], [], [], []
    seed = lo
    bar = tqdm(total=n_draws, desc="disturbed draws", unit="draw")
    while len(used) < n_draws and seed <= hi:
        sc = dist.sample(seed)
        d = sc.disturbances
        if d.noise.enabled or d.current.enabled:
            seeds = list(episode_seeds)
            B = len(seeds)
            env, rng = seeded_batch(sc, seeds, gains=gains_from_json(sc, tuned))
            st = FeatureState(B * env.N, cfg)
            alive = np.ones(B, dtype=bool)
            for t in range(env.n_steps):
                obs = env.obs.reshape(B * env.N, -1).astype(np.float64)
                s_t = settle_sigma(obs, st.err_f, cfg)
                st.update_settle(obs)
                r_t = _rho(obs, cfg)
                _, _, term, trunc, _ = env.step(rng, None)
                if (t + 1) * sc.dt >= SS_T0 - 1e-9:
                    rows = np.repeat(alive & ~term, env.N)
                    sig.append(s_t[rows])
                    rho.append(r_t[rows])
                    coord.append(np.abs(obs[rows, IX.coord_error]) / SCALE.coord_error)
                alive &= ~(term | trunc)
                if not alive.any():
                    break
            used.append(seed)
            bar.update(1)
        seed += 1
    bar.close()
    sig_a, rho_a = np.concatenate(sig), np.concatenate(rho)
    q = [50, 90, 99]
    ps, pr = np.percentile(sig_a, q), np.percentile(rho_a, q)
    pc = np.percentile(np.concatenate(coord), q)
    return {
        "distribution": distribution,
        "draws": used,
        "episode_seeds": list(episode_seeds),
        "steps": int(sig_a.size),
        "sigma_percentiles": dict(zip(map(str, q), map(float, ps), strict=True)),
        "rho_percentiles": dict(zip(map(str, q), map(float, pr), strict=True)),
        "coord_abs_m_percentiles": dict(zip(map(str, q), map(float, pc), strict=True)),
        "p90_p99": [_sig2(ps[1]), _sig2(ps[2])],
        "p99_2p99": [_sig2(ps[2]), _sig2(2 * ps[2])],
        "2p99_4p99": [_sig2(2 * ps[2]), _sig2(4 * ps[2])],
        "coord_p90_p99": [_sig2(pc[1]), _sig2(pc[2])],
        "coord_p99_2p99": [_sig2(pc[2]), _sig2(2 * pc[2])],
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--distribution", default="mixed_v1", help="distribution name (default mixed_v1)"
    )
    p.add_argument("--draws", type=int, default=30, help="disturbed draws (default 30)")
    p.add_argument("--json", default=None, metavar="OUT", help="also write the result here")
    a = p.parse_args(argv)
    res = measure(a.draws, distribution=a.distribution)
    print(json.dumps({k: v for k, v in res.items() if k != "draws"}, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
