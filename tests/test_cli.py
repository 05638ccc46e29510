"""The ``uuv-marl`` command line: help, scenario listing, error handling, baseline outputs."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest

from uuv_marl import cli

FIGS = [
    "fig3_trajectories.png",
    "fig4_path_errors.png",
    "fig5_coordination.png",
    "fig6_linear_velocities.png",
    "fig7_angular_velocities.png",
    "fig8_controls.png",
]


def test_help_exits_zero(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in ("baseline", "scenarios", "show-scenario"):
        assert name in out


def test_subcommand_help_exits_zero(capsys):
    for name in ("baseline", "scenarios", "show-scenario"):
        with pytest.raises(SystemExit) as exc:
            cli.main([name, "--help"])
        assert exc.value.code == 0
    assert "examples" in capsys.readouterr().out


def test_help_is_light():
    """``uuv-marl --help`` must not import matplotlib / torch / the simulator."""
    code = (
        "import sys\n"
        "from uuv_marl import cli\n"
        "try:\n    cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('matplotlib', 'torch', 'uuv_marl.sim') if m in sys.modules]\n"
        "print('HEAVY=' + ','.join(heavy))\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(cli.__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert "HEAVY=\n" in res.stdout


def test_scenarios_lists_paper_v0(capsys):
    assert cli.main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "paper_v0" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("paper_v0 "))
    assert "5 UUVs" in line


def test_show_scenario_prints_toml(capsys):
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    assert cli.main(["show-scenario", "paper_v0"]) == 0
    data = tomllib.loads(capsys.readouterr().out)
    assert data["name"] == "paper_v0" and len(data["vehicles"]) == 5
    assert cli.main(["show-scenario", "paper_v0", "--noise"]) == 0
    assert tomllib.loads(capsys.readouterr().out)["disturbances"]["noise"]["enabled"] is True


@pytest.mark.parametrize(
    "argv",
    [
        ["show-scenario", "no_such_scenario"],
        ["baseline", "--scenario", "no_such_scenario", "--no-progress"],
        ["show-scenario", "missing/file.toml"],
    ],
)
def test_unknown_scenario_exits_2(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("uuv-marl: error:")
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_command_is_usage_error():
    with pytest.raises(SystemExit) as exc:
        cli.main(["no-such-command"])
    assert exc.value.code == 2


def test_unavailable_plugin_command(monkeypatch, capsys):
    monkeypatch.setattr(cli, "COMMANDS", list(cli.COMMANDS))
    cli.register_command("ghost", "a command whose module is missing", "uuv_marl._nope:add_parser")
    assert cli.main(["ghost"]) == 2
    assert "unavailable" in capsys.readouterr().err


def test_baseline_plumbing_with_fake_run(monkeypatch, tmp_path, capsys):
    """The baseline command's outputs, with the simulator replaced by a synthetic run."""
    from test_metrics import make_traj

    calls = []

    def fake_run(sc, controller, args):
        calls.append((controller, bool(sc.disturbances.noise.enabled)))
        tr = make_traj(t_end=40.0)
        tr.controller = controller
        return tr

    monkeypatch.setattr(cli, "_run_one", fake_run)
    out = tmp_path / "run"
    rc = cli.main(
        ["baseline", "--scenario", "paper_v0", "--compare", "--out", str(out), "--no-progress"]
    )
    assert rc == 0
    assert calls == [("paper", False), ("paper", True), ("pid", True)]
    m = json.loads((out / "metrics.json").read_text())
    assert {"scenario", "controller", "vehicles", "coordination", "summary"} <= set(m)
    for f in [*FIGS, "fig9_compare.png"]:
        assert (out / f).stat().st_size > 1000, f
    cmp = json.loads((out / "compare_metrics.json").read_text())
    assert set(cmp) == {"paper", "pid"} and cmp["pid"]["controller"] == "pid"
    text = capsys.readouterr().out
    assert "t_conv" in text and "spacing" in text


def test_baseline_default_out_dir(monkeypatch, tmp_path):
    from test_metrics import make_traj

    monkeypatch.setattr(cli, "_run_one", lambda sc, c, a: make_traj(t_end=10.0))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["baseline", "--noise", "--controller", "pid", "--no-figures"]) == 0
    assert (tmp_path / "results" / "paper_v0_noise_pid" / "metrics.json").exists()


@pytest.mark.skipif(
    importlib.util.find_spec("uuv_marl.sim") is None, reason="simulator not available yet"
)
def test_baseline_cli_short_real_run(tmp_path):
    out = tmp_path / "tmp"
    rc = cli.main(
        [
            "baseline",
            "--scenario",
            "paper_v0",
            "--duration",
            "5",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == "paper_v0" and m["controller"] == "paper"
    assert len(m["vehicles"]) == 5
    assert m["t_end_s"] == pytest.approx(5.0) or m["aborted"]
    assert m["vehicles"][0]["rms_cross_track_ss_m"] is None  # run ends before t_ss
    for f in FIGS:
        assert os.path.getsize(out / f) > 1000, f
