"""Ensembles of gated residual agents (uuv_marl.rl.gated.EnsemblePolicy, uuv-marl ensemble)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

from uuv_marl.cli import main  # noqa: E402
from uuv_marl.envs.batch import BatchEnv  # noqa: E402
from uuv_marl.rl.evaluate import load_agent  # noqa: E402
from uuv_marl.rl.gated import (  # noqa: E402
    EnsemblePolicy,
    FeatureState,
    applied_residual,
    write_ensemble,
)

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "agents" / "generalist"


def _member() -> Path:
    """A gated agent directory shipped with the repo (the generalist or its first member)."""
    m = GEN / "member0"
    return m if m.is_dir() else GEN


def _obs(n=12, seed=0):
    env = BatchEnv("paper_disturbed_v0", 4, mode="residual", **{"sim.duration": 3.0})
    env.reset(np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    out = []
    for _ in range(n):
        env.step(rng, rng.uniform(-1, 1, (4, env.N, 3)))
        out.append(env.obs.reshape(-1, env.obs.shape[-1]).astype(np.float32).copy())
    return out


def _obs_reset(*policies):
    """The observations of :func:`_obs` and their row count, with ``policies`` reset for it."""
    obs_seq = _obs()
    n = obs_seq[0].shape[0]
    for p in policies:
        p.reset(n)
    return obs_seq, n


def _shifted_copy(src: Path, dst: Path, shift: float) -> Path:
    """A copy of agent ``src`` whose action head bias is shifted (another, different member)."""
    shutil.copytree(src, dst)
    pol, info = load_agent(str(dst))
    with torch.no_grad():
        pol.model.policy.action_net.bias += shift
    pol.model.save(info["model"])
    return dst


def test_one_member_is_the_member_and_two_average(tmp_path):
    m0 = _member()
    m1 = _shifted_copy(m0, tmp_path / "m1", 0.3)
    write_ensemble(str(tmp_path / "e1"), [str(m0)])
    write_ensemble(str(tmp_path / "e2"), [str(m0), str(m1)])
    p0, _ = load_agent(str(m0))
    p1, _ = load_agent(str(m1))
    e1, info1 = load_agent(str(tmp_path / "e1"))
    e2, info2 = load_agent(str(tmp_path / "e2"))
    assert isinstance(e2, EnsemblePolicy) and info2["kind"] == "ensemble"
    assert info2["members"] == ["member0", "member1"] and info2["base_gains"] is not None
    obs_seq, n = _obs_reset(p0, p1, e1, e2)
    differs = False
    for obs in obs_seq:
        a0, a1 = p0(obs), p1(obs)
        np.testing.assert_array_equal(e1(obs), a0)  # exactly the member
        st = FeatureState(n, e2.cfg)
        st.f[...] = e2.state.f
        st.err_f[...] = e2.state.err_f  # the settle hold's filters (round 7's members)
        got = e2(obs)
        feat, g = st.transform(obs)
        raw = [np.clip(m.raw_action(feat), -1, 1).astype(np.float64) for m in e2.members]
        scale = np.asarray(e2.cfg.axis_scale)
        want = applied_residual(obs, (raw[0] + raw[1]) / 2, g, e2.cfg, scale, st.settle)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        differs |= not np.allclose(a0, a1)
    assert differs  # the shifted member acts differently, so the average is a real test


def _edited_copy(src: Path, dst: Path, name: str, edit) -> Path:
    """A copy of agent ``src`` with ``edit(d)`` applied to its JSON file ``name``."""
    shutil.copytree(src, dst)
    d = json.loads((dst / name).read_text())
    edit(d)
    (dst / name).write_text(json.dumps(d))
    return dst


@pytest.mark.parametrize(
    "name, edit, msg",
    [("config.json", lambda c: c["agent"].update(e0_m=3.0), "another gate configuration"),
     ("base_gains.json", lambda g: g["gains"].update(k1=1.0), "other base gains")],
)  # fmt: skip
def test_mismatched_members_are_refused(tmp_path, name, edit, msg):
    m0 = _member()
    bad = _edited_copy(m0, tmp_path / "bad", name, edit)
    with pytest.raises(ValueError, match=msg):
        write_ensemble(str(tmp_path / "e"), [str(m0), str(bad)])


def test_cli_writes_an_ensemble_that_evaluate_loads(tmp_path, capsys):
    out = tmp_path / "ens"
    assert main(["ensemble", "--out", str(out), str(_member()), str(_member())]) == 0
    js = tmp_path / "r.json"
    args = ["evaluate", "--agent", str(out), "--scenario", "paper_disturbed_v0", "--episodes", "2"]
    assert main([*args, "--duration", "5", "--json", str(js)]) == 0
    rep = json.loads(js.read_text())
    assert rep["residual_agent"]["kind"] == "ensemble"
    assert np.isfinite(rep["policies"]["residual"]["mean_cost"])
    capsys.readouterr()
    assert main(["ensemble", "--out", str(tmp_path / "x"), str(tmp_path)]) == 2
    assert "not an agent directory" in capsys.readouterr().err


def test_base_gains_replace_every_members_law(tmp_path, capsys):
    """``ensemble --base-gains FILE``: the same policies on another analytic law (round 12)."""
    zone = ROOT / "agents" / "tuned" / "mixed_v1_zone.json"
    out = tmp_path / "z"
    src_gains = (_member() / "base_gains.json").read_text()
    m1 = _shifted_copy(_member(), tmp_path / "m1", 0.3)
    args = ["ensemble", "--out", str(out), str(_member()), str(m1), "--base-gains", str(zone)]
    assert main(args) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["base_gains_override"] == str(zone)
    _, info = load_agent(str(out))
    assert info["base_gains"] == json.loads(zone.read_text())
    assert info["base_gains"]["gains"]["ilos_band_m"] == 0.5
    assert (_member() / "base_gains.json").read_text() == src_gains  # the source is untouched
    _, own = load_agent(str(_member()))
    assert own["base_gains"] != info["base_gains"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"gains": {"ilos_band_m": -1.0}}))
    capsys.readouterr()
    assert main(["ensemble", "--out", str(tmp_path / "b"), str(_member()), "--base-gains",
                 str(bad)]) == 2  # fmt: skip
    assert "ilos_band_m" in capsys.readouterr().err
    assert main(["ensemble", "--out", str(tmp_path / "c"), str(_member()), "--base-gains",
                 str(tmp_path / "none.json")]) == 2  # fmt: skip
    assert "--base-gains: file not found" in capsys.readouterr().err


def test_output_stage_gate_settings_only(tmp_path, capsys):
    out = tmp_path / "e"
    cfg = write_ensemble(str(out), [str(_member())], {"hold_start": 0.3, "hold_stop": 0.5})
    assert cfg["gate_overrides"] == {"hold_start": 0.3, "hold_stop": 0.5}
    pol, _ = load_agent(str(out))
    assert (pol.cfg.hold_start, pol.cfg.hold_stop) == (0.3, 0.5)
    base, _ = load_agent(str(_member()))
    assert pol.cfg.e0_m == base.cfg.e0_m and pol.cfg.du_stop_mps == base.cfg.du_stop_mps
    with pytest.raises(ValueError, match="cannot be changed after training"):
        write_ensemble(str(tmp_path / "x"), [str(_member())], {"e0_m": 3.0})
    with pytest.raises(ValueError, match="hold_stop must be >"):
        write_ensemble(str(tmp_path / "y"), [str(_member())], {"hold_start": 0.5, "hold_stop": 0.3})
    args = ["ensemble", "--out", str(tmp_path / "z"), str(_member())]
    assert main([*args, "--gate", "hold_stop"]) == 2
    assert "--gate: expected KEY=VALUE" in capsys.readouterr().err
    assert main([*args, "--gate", "hold_stop=abc"]) == 2
    assert "hold_stop must be a number" in capsys.readouterr().err
    assert main([*args, "--gate", "power=3"]) == 2
    assert "cannot be changed after training" in capsys.readouterr().err


def test_axis_scale_after_training_scales_only_the_applied_residual(tmp_path):
    """axis_scale is an output-stage setting: the policy's input (its own clipped action,
    not the scaled residual, is fed back) and its action are unchanged; the applied residual
    scales per axis."""
    full = load_agent(str(_member()))[0]
    out = tmp_path / "e"
    sc = [0.5, 0.25, 1.0]
    cfg = write_ensemble(str(out), [str(_member())], {"axis_scale": sc})
    assert cfg["gate_overrides"] == {"axis_scale": sc}
    half = load_agent(str(out))[0]
    assert half.cfg.axis_scale == (0.5, 0.25, 1.0)
    ratio = np.asarray(sc) / np.asarray(full.cfg.axis_scale)
    obs, _ = _obs_reset(full, half)
    for o in obs:
        a, b = full(o), half(o)
        np.testing.assert_allclose(b, a * ratio, rtol=1e-12, atol=1e-15)
    assert np.abs(a).max() > 0  # the comparison is not between zeros
    args = ["ensemble", "--out", str(tmp_path / "z"), str(_member())]
    assert main([*args, "--gate", "axis_scale=[0.5, 0.25, 1]"]) == 0
    assert load_agent(str(tmp_path / "z"))[0].cfg.axis_scale == (0.5, 0.25, 1.0)


def test_disagreement_falls_back_towards_the_base_law(tmp_path, capsys):
    """disagree_scale σ: the mean action times 1 / (1 + s²/σ²), s the members' RMS spread;
    members that agree (two copies) are not scaled; σ is saved, loaded and checked."""
    m0 = _member()
    m1 = _shifted_copy(m0, tmp_path / "m1", 0.3)
    same = write_ensemble(str(tmp_path / "same"), [str(m0), str(m0)], disagree_scale=0.2)
    write_ensemble(str(tmp_path / "plain"), [str(m0), str(m1)])
    cfg = write_ensemble(str(tmp_path / "d"), [str(m0), str(m1)], disagree_scale=0.2)
    assert cfg["disagree_scale"] == same["disagree_scale"] == 0.2 and "spread" in cfg["combine"]
    p0, _ = load_agent(str(m0))
    e_same, _ = load_agent(str(tmp_path / "same"))
    plain, _ = load_agent(str(tmp_path / "plain"))
    ens, info = load_agent(str(tmp_path / "d"))
    assert info["disagree_scale"] == 0.2 and plain.disagree_scale is None
    obs_seq, n = _obs_reset(p0, e_same, plain, ens)
    shrunk = False
    for obs in obs_seq:
        np.testing.assert_allclose(e_same(obs), p0(obs), rtol=0, atol=1e-12)
        st = FeatureState(n, ens.cfg)
        st.f[...] = ens.state.f
        st.err_f[...] = ens.state.err_f
        got, a_plain = ens(obs), plain(obs)
        feat, g = st.transform(obs)
        raw = np.stack([np.clip(m.raw_action(feat), -1, 1) for m in ens.members]).astype(float)
        s2 = ((raw - raw.mean(0)) ** 2).mean(axis=(0, 2))
        w = 1.0 / (1.0 + s2 / 0.04)
        want = applied_residual(obs, raw.mean(0) * w[:, None], g, ens.cfg,
                                np.asarray(ens.cfg.axis_scale), st.settle)  # fmt: skip
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        shrunk |= bool((np.abs(got) < np.abs(a_plain) - 1e-9).any())
        assert (np.abs(got) <= np.abs(a_plain) + 1e-12).all()
    assert shrunk
    for bad in (0.0, -1.0, float("nan"), "0.2", True):
        with pytest.raises(ValueError, match="disagree_scale must be a finite number > 0"):
            write_ensemble(str(tmp_path / "bad"), [str(m0)], disagree_scale=bad)
    assert not (tmp_path / "bad").exists()  # refused before anything is written
    args = ["ensemble", "--out", str(tmp_path / "cli"), str(m0), "--disagree-scale", "0"]
    assert main(args) == 2
    assert "disagree_scale must be a finite number > 0" in capsys.readouterr().err
