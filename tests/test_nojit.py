"""The compiled kernels and the same code run as plain Python (``NUMBA_DISABLE_JIT=1``) agree.

``.ci/run`` also runs this file with ``NUMBA_DISABLE_JIT=1``; then the compiled-vs-Python
comparison is skipped (there is nothing compiled to compare with) and a short sanity check
of the uncompiled core runs instead.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np
import pytest

N_STEPS = 200
JIT_DISABLED = bool(numba.config.DISABLE_JIT)

# Runs paper_v0 for N_STEPS through the full fused step (residual actions, rewards,
# failures, observations) and saves the trajectory to the .npz path in argv[1].
_SCRIPT = f"""
import sys
import numba
import numpy as np
from uuv_marl.envs.batch import BatchEnv

env = BatchEnv("paper_v0", batch_size=2, mode="residual")
rng = np.random.default_rng(0)
obs0 = env.reset(rng).copy()
arng = np.random.default_rng(1)
rec = {{k: [] for k in ("eta", "nu", "tau", "obs", "reward", "failure")}}
for k in range({N_STEPS}):
    obs, rew, term, trunc, fail = env.step(rng, arng.uniform(-0.2, 0.2, (2, env.N, 3)))
    rec["eta"].append(env.sim.eta.copy())
    rec["nu"].append(env.sim.nu.copy())
    rec["tau"].append(env.sim.tau.copy())
    rec["obs"].append(obs.copy())
    rec["reward"].append(rew.copy())
    rec["failure"].append(fail.copy())
rec = {{k: np.array(v) for k, v in rec.items()}}
np.savez(sys.argv[1], obs0=obs0, jit_disabled=bool(numba.config.DISABLE_JIT), **rec)
"""


def _run(path, disable_jit: bool):
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    if disable_jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    subprocess.run([sys.executable, "-c", _SCRIPT, str(path)], check=True, env=env, timeout=600)
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.skipif(JIT_DISABLED, reason="already uncompiled: nothing compiled to compare with")
def test_compiled_matches_uncompiled(tmp_path, monkeypatch):
    # compiled, in this process
    monkeypatch.setattr(sys, "argv", ["nojit-script", str(tmp_path / "jit.npz")])
    exec(compile(_SCRIPT, "<nojit-script>", "exec"), {})
    with np.load(tmp_path / "jit.npz") as z:
        jit = {k: z[k] for k in z.files}
    nojit = _run(tmp_path / "nojit.npz", disable_jit=True)
    assert not jit.pop("jit_disabled") and nojit.pop("jit_disabled")
    assert set(jit) == set(nojit)
    assert jit["eta"].shape == (N_STEPS, 2, 5, 5)
    assert np.isfinite(jit["eta"]).all()
    for k in jit:
        np.testing.assert_allclose(nojit[k], jit[k], rtol=1e-9, atol=1e-9, err_msg=k)


@pytest.mark.skipif(not JIT_DISABLED, reason="sanity check of the uncompiled run only")
def test_uncompiled_core_sanity():
    from uuv_marl.dynamics import rk4_batch
    from uuv_marl.envs.batch import BatchEnv
    from uuv_marl.sim import run_closed_loop

    # the kernels really are plain Python here
    assert not hasattr(rk4_batch, "py_func")
    tr = run_closed_loop("paper_v0", t_end=1.0)
    assert not tr.aborted
    assert np.isfinite(tr.eta).all() and tr.eta.shape == (21, 5, 5)
    env = BatchEnv("paper_v0", batch_size=1, mode="residual")
    rng = np.random.default_rng(0)
    env.reset(rng)
    for _ in range(10):
        obs, rew, term, trunc, fail = env.step(rng, np.zeros((1, env.N, 3)))
    assert np.isfinite(obs).all() and (np.abs(obs) <= env.obs_clip).all()
    assert (rew <= 0).all() and not term.any() and not trunc.any() and not fail.any()
    # zero residual = the reference law, step by step
    assert np.array_equal(env.sim.eta[0], tr.eta[10])
