"""PettingZoo extras of the parallel env: ``max_cycles`` and flat numeric info keys."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import max_cycles_test

import uuv_marl
from uuv_marl import formation_v0
from uuv_marl.envs.parallel import FLAT_INFO_KEYS, INFO_TERM_NAMES
from uuv_marl.sim import FAILURES


def test_pettingzoo_max_cycles_test():
    max_cycles_test(formation_v0)


def test_max_cycles_truncates_and_validates():
    env = uuv_marl.parallel_env("paper_v0", max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, _ = env.step({a: np.zeros(3) for a in env.agents})
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    for bad in (0, -1, 2.5, "3", True):
        with pytest.raises(ValueError, match="max_cycles"):
            uuv_marl.parallel_env("paper_v0", max_cycles=bad)


def test_flat_info_keys_in_reset_and_step():
    env = uuv_marl.parallel_env("paper_v0", mode="direct")
    _, infos = env.reset(seed=3)
    tau_ref0 = env.batch.sim.tau_ref[0].copy()
    for i, a in enumerate(env.agents):
        assert set(infos[a]) == set(FLAT_INFO_KEYS)
        assert all(isinstance(v, (int, float)) for v in infos[a].values())
        assert [infos[a][f"tau_ref_{j}"] for j in range(3)] == tau_ref0[i].tolist()
        assert infos[a]["failure_code"] == 0 and infos[a]["tau_0"] == 0.0
    rng = np.random.default_rng(0)
    while env.agents:
        _, rew, _, _, infos = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
        for info in infos.values():
            assert set(FLAT_INFO_KEYS) <= set(info)
            for t in INFO_TERM_NAMES:
                assert info[f"reward_{t}"] == info["reward_terms"][t]
            assert [info[f"tau_{j}"] for j in range(3)] == info["tau"].tolist()
            assert [info[f"tau_ref_{j}"] for j in range(3)] == info["tau_ref"].tolist()
            code = info["failure_code"]
            assert isinstance(code, int)
            assert FAILURES[code] == info["failure"].split(" (")[0]
    assert any(info["failure_code"] > 0 for info in infos.values())


def test_flat_info_option_keeps_only_flat_keys():
    """``flat_info=True`` (for TorchRL's PettingZooWrapper): same episode, only the flat keys."""
    full = uuv_marl.parallel_env("paper_v0", mode="direct")
    flat = uuv_marl.parallel_env("paper_v0", mode="direct", flat_info=True)
    _, fi = full.reset(seed=3)
    _, gi = flat.reset(seed=3)
    assert fi == gi
    rng = np.random.default_rng(0)
    while full.agents:
        act = {a: rng.uniform(-1, 1, 3) for a in full.agents}
        o1, r1, t1, u1, fi = full.step(act)
        o2, r2, t2, u2, gi = flat.step(act)
        assert (r1, t1, u1) == (r2, t2, u2)
        assert all(np.array_equal(o1[a], o2[a]) for a in o1)
        for a in fi:
            assert list(gi[a]) == list(FLAT_INFO_KEYS)
            assert gi[a] == {k: fi[a][k] for k in FLAT_INFO_KEYS}
            assert all(isinstance(v, (int, float)) for v in gi[a].values())
    assert flat.agents == []
    for bad in ("yes", 1, None):
        with pytest.raises(ValueError, match="flat_info"):
            uuv_marl.parallel_env("paper_v0", flat_info=bad)
