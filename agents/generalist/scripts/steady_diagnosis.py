"""Where in time a residual agent gains or loses against its base law (agents/generalist/README.md, "Round 7").

Usage (from the repository root):

    python agents/generalist/scripts/steady_diagnosis.py SCENARIO [--agent DIR] [--bin 20]
        [--terms]

SCENARIO is a bundled or suite scenario name (episode seeds 1000-1019, as the suites) or
``DISTRIBUTION:SEED`` for one draw (episode seeds 10000-10001, as the selection score).
The agent (default ``agents/generalist``) and its base law (the agent's base gains, no
residual) are stepped side by side on the same seeds; printed are the cumulative cost
difference (agent − base law, mean over episodes) at a few times and, per ``--bin``
seconds, the cost difference, the share of vehicle-steps where the holds let any residual
through, the mean hold factor (ρ hold × settle hold) and the change of mean |y1| (mm).
With ``--terms`` a second table splits each bin's cost difference by reward term
(cross-track, vertical, ..., coordination, energy; agent − law, so > 0 is a loss) and
gives the agent's mean |applied residual| per axis (round 9's diagnosis).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _scenario(name: str):
    if ":" in name:
        from uuv_marl.distribution import load_distribution

        dist, seed = name.split(":")
        return load_distribution(dist).sample(int(seed)), [10_000, 10_001]
    from uuv_marl.scenario import load_scenario

    return load_scenario(name), list(range(1000, 1020))


def rollout(sc, seeds, policy, gains) -> dict:
    """Per-step mean reward (T, B), y1 (T, B, N), the hold factor (T, B, N), the cost per
    term (T, N_TERMS, mean over episodes and vehicles) and the mean |residual| (T, 3)."""
    from uuv_marl.rl import gated as G
    from uuv_marl.rl.episodes import seeded_batch

    B = len(seeds)
    env, rng = seeded_batch(sc, seeds, policy, gains=gains)
    N, T = env.N, env.n_steps
    R, Y, H = np.zeros((T, B)), np.zeros((T, B, N)), np.zeros((T, B, N))
    C, A = np.zeros((T, env.terms.shape[-1])), np.zeros((T, 3))
    for t in range(T):
        obs = env.obs.reshape(B * N, -1).astype(np.float32)
        act = None
        if policy is not None:
            act = np.asarray(policy(obs), dtype=np.float64).reshape(B, N, 3)
            H[t] = (G.hold_factor(obs, policy.cfg) * policy.state.settle).reshape(B, N)
            A[t] = np.abs(act).mean(axis=(0, 1))
        _, rew, _, _, _ = env.step(rng, act)
        R[t] = rew.mean(axis=1)
        Y[t] = env.extra[:, :, 3]
        C[t] = -env.terms.mean(axis=(0, 1))  # terms are the (negative) weighted costs
    return {"R": R, "Y": Y, "H": H, "C": C, "A": A}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scenario", help="scenario name, or DISTRIBUTION:SEED for one draw")
    p.add_argument("--agent", default="agents/generalist", help="agent directory")
    p.add_argument("--bin", type=float, default=20.0, help="bin width in seconds (default 20)")
    p.add_argument(
        "--terms", action="store_true", help="also split each bin's cost difference by term"
    )
    a = p.parse_args(argv)

    from uuv_marl.rl.evaluate import load_agent
    from uuv_marl.rl.tune import gains_from_json

    sc, seeds = _scenario(a.scenario)
    pol, info = load_agent(a.agent)
    if not info.get("base_gains"):
        p.error(f"{a.agent}: not a gated residual agent with base gains")
    g = gains_from_json(sc, info["base_gains"])
    base = rollout(sc, seeds, None, g)
    res = rollout(sc, seeds, pol, g)
    T = base["R"].shape[0]
    t = np.arange(1, T + 1) * sc.dt
    diff = -(res["R"] - base["R"]).mean(axis=1)
    cum = np.cumsum(diff)
    print(f"{sc.name}: {len(seeds)} episodes, agent {a.agent}")
    for ts in (2, 5, 10, 20, 60, 100, 200, 300):
        if ts <= sc.duration + 1e-9:
            print(
                f"  t = {ts:3d} s: cumulative cost difference {cum[min(int(ts / sc.dt), T) - 1]:+9.1f}"
            )
    print(f"  {'bin (s)':>9} {'cost diff':>10} {'hold open':>10} {'mean hold':>10} {'d|y1| mm':>9}")
    dy = np.abs(res["Y"]) - np.abs(base["Y"])
    for lo in np.arange(0.0, sc.duration, a.bin):
        m = (t > lo) & (t <= lo + a.bin)
        print(f"  {lo:4.0f}-{lo + a.bin:<4.0f} {diff[m].sum():+10.1f} {(res['H'][m] > 0).mean():10.2f}"
              f" {res['H'][m].mean():10.3f} {1000 * dy[m].mean():+9.1f}")  # fmt: skip
    if a.terms:
        from uuv_marl.envs.reward import TERM_NAMES

        short = [n[:9] for n in TERM_NAMES]
        print("  cost difference per term (agent - law, > 0 = loss) and mean |residual|")
        print(f"  {'bin (s)':>9} " + " ".join(f"{n:>9}" for n in short) + "   |a| x/My/Mz")
        dc = res["C"] - base["C"]
        for lo in np.arange(0.0, sc.duration, a.bin):
            m = (t > lo) & (t <= lo + a.bin)
            cells = " ".join(f"{x:+9.1f}" for x in dc[m].sum(axis=0))
            am = " ".join(f"{x:.3f}" for x in res["A"][m].mean(axis=0))
            print(f"  {lo:4.0f}-{lo + a.bin:<4.0f} {cells}   {am}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
