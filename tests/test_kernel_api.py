"""The fused step's public interface: BatchSim.step / reset with and without an outputs
stage (issue 11 §2)."""

import numpy as np
import pytest

from uuv_marl.envs.batch import BatchEnv
from uuv_marl.sim import BatchSim


@pytest.mark.parametrize("B", [3, 64])  # the serial and the parallel twin
def test_env_outputs_stage_leaves_the_simulation_unchanged(B):
    # BatchEnv runs the same fused step with its outputs stage bound; in reference mode
    # the simulator alone (outputs off) must follow the very same trajectory.
    env = BatchEnv("paper_disturbed_v0", B, mode="reference", **{"sim.duration": 2.0})
    sim = BatchSim(env.scenario, B)
    r1, r2 = np.random.default_rng(4), np.random.default_rng(4)
    env.reset(r1)
    sim.reset(r2)
    for _ in range(30):
        env.step(r1, np.full((B, env.N, 3), 0.7))
        sim.step(r2)
        for name in ("eta", "nu", "ctrl", "diag", "tau_ref", "tau", "ce", "recv", "t", "steps"):
            np.testing.assert_array_equal(getattr(env.sim, name), getattr(sim, name), name)
    assert (env.action == 0.0).all()  # an ignored action is observed as 0
    assert np.isfinite(env.reward).all() and (env.reward < 0).all()


def test_alpha_set_after_construction_is_used():
    a = BatchSim("paper_v0", 2, alpha=1.0)
    b = BatchSim("paper_v0", 2, alpha=0.3)
    a.alpha = 0.3
    act = np.full((2, a.N, 3), 0.5)
    for s in (a, b):
        s.reset(np.random.default_rng(0))
        for _ in range(5):
            s.step(np.random.default_rng(1), act, "residual")
    np.testing.assert_array_equal(a.eta, b.eta)
    assert a.alpha == 0.3
    c = BatchSim("paper_v0", 2, alpha=1.0)
    c.reset(np.random.default_rng(0))
    for _ in range(5):
        c.step(np.random.default_rng(1), act, "residual")
    assert not np.array_equal(c.eta, b.eta)
