"""TorchRL's own ``PettingZooWrapper`` around ``uuv_marl.parallel_env`` (``.[torchrl]``)."""

import re
from pathlib import Path

import numpy as np
import pytest

torchrl = pytest.importorskip("torchrl")
torch = pytest.importorskip("torch")

from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import uuv_marl  # noqa: E402
from uuv_marl.envs.parallel import FLAT_INFO_KEYS  # noqa: E402

STEPS = 200
SEED = 0


def make_env():
    # the README snippet ("Scaling out")
    return PettingZooWrapper(
        uuv_marl.parallel_env("paper_v0", mode="residual", flat_info=True),
        categorical_actions=False,
        seed=SEED,
    )


@pytest.fixture(scope="module")
def env():
    e = make_env()
    yield e
    e.close()


def zero_policy(td):
    return td.set(("uuv", "action"), torch.zeros(5, 3))


def test_specs_pass_check_env_specs(env):
    assert env.group_map == {"uuv": [f"uuv_{i}" for i in range(5)]}
    info_keys = set(env.observation_spec["uuv", "info"].keys())
    assert info_keys == set(FLAT_INFO_KEYS)
    check_env_specs(env, seed=SEED)


def test_rollout_matches_raw_env(env):
    td = env.rollout(STEPS, policy=zero_policy, auto_reset=False, tensordict=env.reset(seed=SEED))
    assert td.batch_size == (STEPS,)

    raw = uuv_marl.parallel_env("paper_v0", mode="residual")
    obs, _ = raw.reset(seed=SEED)
    names = raw.possible_agents
    zero = {a: np.zeros(3, np.float32) for a in names}
    rows = []
    obs_rows = []
    for _ in range(STEPS):
        obs, rew, term, trunc, infos = raw.step(zero)
        assert not any(term.values()) and not any(trunc.values())
        rows.append([[infos[a][k] for k in FLAT_INFO_KEYS] + [rew[a]] for a in names])
        obs_rows.append([obs[a] for a in names])
    want = np.array(rows)  # (STEPS, 5, keys + reward)
    info = td["next", "uuv", "info"]
    for j, k in enumerate(FLAT_INFO_KEYS):
        got = info[k].numpy()
        assert got.shape == (STEPS, 5), k
        assert np.isfinite(got).all(), k
        np.testing.assert_array_equal(got, want[:, :, j].astype(np.float32), err_msg=k)
    # not all zero: the terms and controls really come through
    for k in ("reward_cross_track", "reward_energy", "tau_0", "tau_ref_2"):
        assert np.abs(info[k].numpy()).max() > 0.0, k
    assert (info["failure_code"].numpy() == 0).all()
    reward = td["next", "uuv", "reward"].numpy()[..., 0]
    np.testing.assert_array_equal(reward, want[:, :, -1].astype(np.float32))
    np.testing.assert_array_equal(td["next", "uuv", "observation"].numpy(), np.array(obs_rows))
    assert not td["next", "done"].any()


def test_full_info_is_what_the_wrapper_cannot_take():
    # why flat_info exists: the default (nested) step infos hold a dict and a string
    e = PettingZooWrapper(uuv_marl.parallel_env("paper_v0"), categorical_actions=False, seed=0)
    with pytest.raises((RuntimeError, TypeError, KeyError)):
        e.rollout(2, policy=zero_policy)


def test_flat_info_validated():
    with pytest.raises(ValueError, match="flat_info"):
        uuv_marl.parallel_env("paper_v0", flat_info="yes")


def test_readme_snippet_runs():
    """The README's TorchRL snippet ("Scaling out"), run as written."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    m = re.search(r"\*\*TorchRL\.\*\*.*?```python\n(.*?)```", readme, re.S)
    assert m, "README: no TorchRL snippet"
    ns = {}
    exec(m.group(1), ns)
    td = ns["td"]
    assert td.batch_size == (STEPS,)
    for k in FLAT_INFO_KEYS:
        v = td["next", "uuv", "info", k].numpy()
        assert v.shape == (STEPS, 5) and np.isfinite(v).all(), k
    assert not td["next", "done"].any()
