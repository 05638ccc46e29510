"""Per-step inference time of agents side by side (agents/generalist/README.md, "Round 19b").

Usage (from the repository root):

    python agents/generalist/scripts/policy_bench.py AGENT_DIR [AGENT_DIR ...] [--rows 40]
        [--calls 2000] [--repeats 5]

Records ``--rows`` raw observations per step from the first agent driving
``paper_disturbed_v0`` (tiled to the row count), then times ``policy(obs)`` (features,
network(s), gate and envelope) of every agent on the same observation sequence,
interleaved: ``--repeats`` rounds, each agent ``--calls`` calls per round. Prints the
median time per call and the ratio to the first agent. Torch uses one thread
(``torch.set_num_threads(1)``), as the suites' runs on a loaded machine effectively do.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("agents", nargs="+", help="agent directories")
    p.add_argument("--rows", type=int, default=40, help="observation rows per call (B·N)")
    p.add_argument("--calls", type=int, default=2000, help="calls per agent per round")
    p.add_argument("--repeats", type=int, default=5, help="rounds (the median is reported)")
    a = p.parse_args(argv)
    for name in ("rows", "calls", "repeats"):
        if getattr(a, name) < 1:
            p.error(f"--{name} must be >= 1, got {getattr(a, name)}")

    import torch as th

    from uuv_marl.envs.batch import BatchEnv
    from uuv_marl.rl.episodes import STEP_SALT
    from uuv_marl.rl.evaluate import load_agent
    from uuv_marl.rl.tune import gains_from_json
    from uuv_marl.scenario import load_scenario

    th.set_num_threads(1)
    pols = [load_agent(d) for d in a.agents]
    sc = load_scenario("paper_disturbed_v0")
    pol0, info0 = pols[0]
    env = BatchEnv(
        sc, batch_size=1, mode="residual", gains=gains_from_json(sc, info0["base_gains"])
    )
    env.reset(np.random.default_rng(0))
    rng = np.random.default_rng([0, STEP_SALT])
    pol0.reset(env.N)
    obs_seq = []
    for _ in range(a.calls):
        o = env.obs.reshape(env.N, -1).astype(np.float32)
        obs_seq.append(np.resize(o, (a.rows, o.shape[1])))
        env.step(rng, np.asarray(pol0(o), dtype=np.float64).reshape(1, env.N, 3))
    times = np.zeros((a.repeats, len(pols)))
    for r in range(a.repeats):
        for k, (pol, _) in enumerate(pols):
            pol.reset(a.rows)
            t0 = time.perf_counter()
            for o in obs_seq:
                pol(o)
            times[r, k] = (time.perf_counter() - t0) / a.calls
    med = np.median(times, axis=0)
    for d, (_, info), m in zip(a.agents, pols, med, strict=True):
        print(f"{d}: {info.get('kind')}, {1e6 * m:.0f} µs per call ({a.rows} rows), "
              f"{m / med[0]:.3f} × the first")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
