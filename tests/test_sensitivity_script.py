"""``agents/generalist/scripts/sensitivity.py`` (agents/generalist/README.md, "Round 20"):
the agent it evaluates is the loaded one with its action scaled by 1 + ε."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script():
    from conftest import load_script

    return load_script(ROOT / "agents/generalist/scripts/sensitivity.py")


def test_scaled_loader_multiplies_the_action_and_records_the_scale():
    from uuv_marl.rl.evaluate import load_agent

    sens = _script()
    agent = str(ROOT / "agents/generalist")
    ref, _ = load_agent(agent)
    pol, info = sens.scaled(load_agent, 1e-3)(agent)
    feat = np.random.default_rng(0).normal(0.0, 0.3, (16, 32)).astype(np.float32)
    np.testing.assert_allclose(pol._action(feat), ref._action(feat) * 1.001, rtol=1e-12)
    assert info["action_scale"] == 1.001
    # the policy call goes through the scaled action: the applied residual differs
    obs = np.zeros((4, 29))
    obs[:, 0] = 3.0  # 3 m along-track error: gate and holds open
    pol.reset(4)
    ref.reset(4)
    assert not np.array_equal(pol(obs), ref(obs))


def test_bad_eps_is_refused(capsys):
    sens = _script()
    with pytest.raises(SystemExit):
        sens.main(["--eps", "nan", "--", "--agent", "x"])
    assert "--eps" in capsys.readouterr().err
    assert sens.main(["--eps", "1e-4"]) == 2  # no evaluate arguments
