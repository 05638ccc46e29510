"""``uuv-marl bench --quick --json`` writes every key of the report (no timing assertions:
speed is measured by the bench itself, not by the tests)."""

from __future__ import annotations

import json
import sys

import pytest

from uuv_marl import bench
from uuv_marl.cli import main

TOP_KEYS = (
    "parallel_env_steps_per_s",
    "batched_agent_steps_per_s",
    "rk4_ceiling_vehicle_steps_per_s",
    "ratio_vs_rk4_ceiling",
    "ppo_env_share",
    "first_reset_s",
    "mpe2_env_steps_per_s",
    "vmas_agent_steps_per_s",
    "ratio_vs_mpe2",
    "ratio_vs_vmas",
    "rllib_naive_agent_steps_per_s",
    "rllib_batched_agent_steps_per_s",
    "ratio_rllib_batched_vs_naive",
    "machine",
    "config",
    "spread",
    "targets",
)


def test_bench_quick_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--repeats", "1", "--json", str(out)]) in (0, None)
    rep = json.loads(out.read_text())
    for k in TOP_KEYS:
        assert k in rep, k
    sizes = [str(b) for b in rep["config"]["sizes"]]
    for k in ("batched_agent_steps_per_s", "rk4_ceiling_vehicle_steps_per_s"):
        assert list(rep[k]) == sizes
        assert all(v > 0 for v in rep[k].values())
    assert list(rep["ratio_vs_rk4_ceiling"]) == sizes
    # the ratio is the median of per-pair ratios of alternating VecEnv / RK4 repeats
    for b in sizes:
        q = rep["spread"]["ratio_vs_rk4_ceiling"][b]
        assert q["min"] <= rep["ratio_vs_rk4_ceiling"][b] == q["median"] <= q["max"]
        assert q["n"] == rep["config"]["repeats"]
    assert rep["parallel_env_steps_per_s"] > 0
    assert 0.0 < rep["ppo_env_share"] < 1.0
    assert rep["first_reset_s"] > 0
    for k in ("cpu", "cores", "python", "numba"):
        assert rep["machine"][k]
    # the baselines are measured when the bench extra is installed, else null and said so
    for theirs, ratio, pkg in (
        ("mpe2_env_steps_per_s", "ratio_vs_mpe2", "mpe2"),
        ("vmas_agent_steps_per_s", "ratio_vs_vmas", "vmas"),
    ):
        if bench._installed(pkg):
            assert rep[theirs] > 0 and rep[ratio] > 0, pkg
        else:
            assert rep[theirs] is None and rep[ratio] is None and pkg in rep["note"]
    if bench._installed("mpe2"):
        assert rep["config"]["mpe2_env"] in bench.MPE2_SPREAD
    # RLlib sampling (rllib extra): measured side by side, else null and said so
    if rep["ratio_rllib_batched_vs_naive"] is None:
        assert rep["rllib_naive_agent_steps_per_s"] is None
        assert rep["rllib_batched_agent_steps_per_s"] is None
        assert "ray[rllib] not installed" in rep["note"]
    else:
        naive, batched = (
            rep["rllib_naive_agent_steps_per_s"],
            rep["rllib_batched_agent_steps_per_s"],
        )
        assert naive > 0 and batched > 0
        q = rep["spread"]["ratio_rllib_batched_vs_naive"]
        assert q["min"] <= rep["ratio_rllib_batched_vs_naive"] <= q["max"]
        assert q["n"] == rep["config"]["repeats"]
    assert "rllib_batched_vs_naive" in rep["targets"]
    s = rep["spread"]["parallel_env_steps_per_s"]
    assert s["min"] <= s["median"] <= s["max"]
    assert "parallel env" in capsys.readouterr().out


needs_mpe2 = pytest.mark.skipif(not bench._installed("mpe2"), reason="mpe2 not installed")


@needs_mpe2
def test_mpe2_spread_v4_and_v3_names(monkeypatch):
    env, name = bench.mpe2_spread_env()
    assert name in bench.MPE2_SPREAD and len(env.possible_agents) == bench.N_AGENTS
    import importlib

    real = importlib.import_module(f"mpe2.{name}")
    # an mpe2 that only has the old name
    monkeypatch.setitem(sys.modules, "mpe2.simple_spread_v4", None)
    monkeypatch.setitem(sys.modules, "mpe2.simple_spread_v3", real)
    assert bench.mpe2_spread_env()[1] == "simple_spread_v3"


@needs_mpe2
def test_bench_fails_loudly_when_installed_extra_cannot_run(monkeypatch, capsys):
    for name in bench.MPE2_SPREAD:
        monkeypatch.setitem(sys.modules, f"mpe2.{name}", None)
    with pytest.raises(bench.BenchError, match="has none of simple_spread_v4"):
        bench.mpe2_spread_env()
    assert main(["bench", "--quick", "--repeats", "1"]) == 2
    err = capsys.readouterr().err
    assert "mpe2" in err and "simple_spread_v4" in err and "Traceback" not in err


def test_missing_extra_is_null_not_error(monkeypatch):
    monkeypatch.setattr(bench, "_installed", lambda pkg: False)
    assert bench.mpe2_spread_env() is None
    assert bench.vmas_spread_env(2) is None
