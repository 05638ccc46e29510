"""User errors of the command line found by a new-user audit: each gives one line naming the
flag or key and what is allowed (exit status 2) before anything is written, and nothing
writes over the bundled files.  No simulation runs here: the simulator, the tuner and the
episode runner are replaced by stand-ins where a command would run one."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from uuv_marl import cli
from uuv_marl.cli import main

ROOT = Path(__file__).resolve().parent.parent
GEN_MEMBER = ROOT / "agents" / "generalist" / "member0"


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("uuv-marl")]
    assert "Traceback" not in err
    assert len(lines) == 1, err
    return lines[0]


def _usage_error(argv, capsys) -> str:
    """The last stderr line of an argparse usage error (exit status 2)."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


# ---------------------------------------------------------------------------- 1. tune --out
def _fake_tune(calls):
    def fake(units, budget, **kw):
        calls.append(kw)
        return {
            "name": "analytic_tuned",
            "gains": {"k1": 1.0},
            "cost": 1.0,
            "paper_cost": 1.0,
            "improvement": 0.0,
            "cost_ratio": 1.0,
            "failure_rate": 0.0,
            "paper_failure_rate": 0.0,
            "budget": budget,
            "n_pruned": 0,
        }

    return fake


@pytest.fixture
def fake_tune(monkeypatch):
    """``uuv_marl.rl.tune.tune`` replaced by a stand-in (no simulation); its calls' kwargs."""
    from uuv_marl.rl import tune as T

    calls: list[dict] = []
    monkeypatch.setattr(T, "tune", _fake_tune(calls))
    return calls


@pytest.fixture
def bundled_tuned(tmp_path, monkeypatch):
    """The bundled agents/tuned/ directory moved to tmp_path/bundled/tuned, with one file."""
    from uuv_marl.rl import agent_files as AF

    d = tmp_path / "bundled" / "tuned"
    d.mkdir(parents=True)
    (d / "paper_v0.json").write_text('{"shipped": true}')
    monkeypatch.setattr(AF, "bundled_tuned_file", lambda name: d / f"{name}.json")
    return d


def test_tune_default_out_is_cwd_not_the_bundled_file(
    tmp_path, monkeypatch, bundled_tuned, fake_tune
):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["tune", "--scenario", "paper_v0", "--budget", "1", "--no-progress"]) == 0
    assert json.loads((work / "tuned" / "paper_v0.json").read_text())["name"] == "analytic_tuned"
    assert fake_tune[0]["storage"] == "sqlite:///" + str(Path("tuned") / "paper_v0.optuna.db")
    assert (bundled_tuned / "paper_v0.json").read_text() == '{"shipped": true}'
    assert sorted(p.name for p in bundled_tuned.iterdir()) == ["paper_v0.json"]


def test_tune_refuses_a_bundled_out_without_overwrite_bundled(bundled_tuned, fake_tune, capsys):
    shipped = bundled_tuned / "paper_v0.json"
    args = ["tune", "--scenario", "paper_v0", "--budget", "1", "--no-progress"]
    for out in (shipped, bundled_tuned / "new.json", bundled_tuned / ".." / "tuned" / "x.json"):
        assert main([*args, "--out", str(out)]) == 2
        err = _one_line_error(capsys)
        assert "--out" in err and "--overwrite-bundled" in err and "bundled" in err
    assert shipped.read_text() == '{"shipped": true}'
    assert not (bundled_tuned / "new.json").exists()
    # maintainers regenerate a shipped file explicitly
    assert main([*args, "--out", str(shipped), "--overwrite-bundled"]) == 0
    assert json.loads(shipped.read_text())["name"] == "analytic_tuned"


def test_tune_help_names_the_default_out_and_evaluate_tuned(capsys):
    with pytest.raises(SystemExit):
        main(["tune", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "tuned/<name>.json in the working directory" in out
    assert "--tuned FILE" in out and "--overwrite-bundled" in out


# ---------------------------------------------------------------------------- 2. seeds
SEED_FLAGS = [
    (["baseline"], "--seed"),
    (["evaluate"], "--seed0"),
    (["render", "--out", "x.png"], "--seed"),
    (["tune"], "--seed0"),
    (["tune"], "--search-seed"),
    (["tune", "--distribution", "mixed_v0"], "--scenario-seed0"),
    (["train", "--out", "x"], "--seed"),
]  # generate --seed was checked already (tests/test_cli_types.py)


@pytest.mark.parametrize("argv, flag", SEED_FLAGS)
def test_negative_seed_is_a_usage_error(argv, flag, capsys):
    last = _usage_error([*argv, flag, "-1"], capsys)
    cmd = argv[0]
    assert last == f"uuv-marl {cmd}: error: argument {flag}: must be an integer >= 0, got '-1'"


# ---------------------------------------------------------------------------- 3. train --set
def test_train_set_unknown_key_is_refused_before_writing(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    base = ["train", "--distribution", "mixed_v0", "--timesteps", "10", "--out", str(out)]
    assert main([*base, "--set", "foo=1"]) == 2
    err = _one_line_error(capsys)
    assert "'foo'" in err and "allowed keys" in err
    for key in ("gate", "n_steps", "slot_vehicles", "learning_rate"):
        assert key in err
    assert not out.exists()  # nothing written (base_gains.json was, before the fix)
    # the same for the hyperparameter search
    assert main([*base, "--optimize", "--set", "foo=1"]) == 2
    assert "'foo'" in _one_line_error(capsys)
    assert not out.exists()


@pytest.mark.parametrize(
    "item, words",
    [("gate.e0_m=-1", ("e0_m", "> 0")), ("gate.foo=1", ("foo", "hold_start")),
     ("prioritized={replay: 1}", ("prioritized", "replay")),
     # a value must be of the kind of the one it replaces (the block's, else PPO's default);
     # before that check, n_steps=abc reached PPO(...) after the output was written
     ("n_steps=abc", ("--set n_steps: expected an integer", "128", "'abc'")),
     ("n_steps=12.5", ("expected an integer", "12.5")),
     ("slot_vehicles=3", ("--set slot_vehicles: expected a list", "[2, 3")),
     ("learning_rate=fast", ("expected a number or lin_<number>", "'fast'")),
     ("normalize=3", ("--set normalize: expected a table", "norm_obs")),
     ("zero_init=1", ("expected true or false",)),
     ("gamma=high", ("--set gamma: expected a number", "0.99"))],
)  # fmt: skip
def test_train_set_bad_value_is_a_one_line_error_before_writing(item, words, tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    argv = ["train", "--distribution", "mixed_v0", "--timesteps", "10", "--out", str(out)]
    assert main([*argv, "--set", item]) == 2
    err = _one_line_error(capsys)
    assert all(w in err for w in words), err
    assert not out.exists()


def test_set_values_of_the_right_kind_pass_the_check():
    pytest.importorskip("stable_baselines3")
    from uuv_marl.rl.train_mixed import check_override_types

    base = {
        "n_steps": 128,
        "gamma": 0.99,
        "slot_vehicles": [2, 3],
        "max_wall_s": 2900,
        "normalize": {"norm_obs": True},
    }
    check_override_types(
        base,
        {"n_steps": 256, "gamma": 1, "slot_vehicles": [4], "normalize": False,
         "learning_rate": "lin_3e-4", "clip_range": 0.1, "target_kl": 0.02, "init_from": "x",
         "max_wall_s": 1800.5, "eval_freq": 1e6, "seed_unknown_to_ppo": "x"},
    )  # fmt: skip


def test_config_error_is_a_user_error_and_a_value_error():
    from uuv_marl import errors

    assert issubclass(errors.ConfigError, errors.UUVMarlError)
    assert issubclass(errors.ConfigError, ValueError)
    assert cli._is_user_error(errors.ConfigError("x"))


# ---------------------------------------------------------------------------- 4. tune --storage
@pytest.mark.parametrize("storage", ["foo://bar", "not a url://x"])
def test_tune_bad_storage_url(storage, tmp_path, fake_tune, capsys):
    pytest.importorskip("sqlalchemy")
    out = tmp_path / "t" / "t.json"
    argv = ["tune", "--scenario", "paper_v0", "--budget", "1", "--out", str(out)]
    assert main([*argv, "--storage", storage]) == 2
    err = _one_line_error(capsys)
    assert "--storage" in err and "sqlite:///" in err and "'none'" in err
    assert not out.parent.exists()


def test_tune_storage_in_a_missing_directory(tmp_path, fake_tune, capsys):
    out = tmp_path / "t.json"
    argv = ["tune", "--scenario", "paper_v0", "--budget", "1", "--out", str(out)]
    assert main([*argv, "--storage", str(tmp_path / "nowhere" / "s.db")]) == 2
    err = _one_line_error(capsys)
    assert "--storage" in err and "does not exist" in err


# ---------------------------------------------------------------------------- 5. baseline
def _fake_run(monkeypatch, **attrs):
    from test_metrics import make_traj

    def fake(sc, controller, args):
        tr = make_traj(t_end=10.0)
        for k, v in attrs.items():
            setattr(tr, k, v)
        return tr

    monkeypatch.setattr(cli, "_run_one", fake)


def test_baseline_t_ss_beyond_the_run_is_refused(tmp_path, monkeypatch, capsys):
    _fake_run(monkeypatch)
    out = tmp_path / "b"
    argv = ["baseline", "--scenario", "paper_v0", "--no-figures", "--out", str(out)]
    assert main([*argv, "--t-ss", "1000"]) == 2
    err = _one_line_error(capsys)
    assert "--t-ss" in err and "[0, 300)" in err and "1000" in err
    assert main([*argv, "--duration", "60", "--t-ss", "60"]) == 2
    assert "[0, 60)" in _one_line_error(capsys)
    assert not out.exists()
    # the default on a short run: a warning, the run still goes
    assert main([*argv, "--duration", "60"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "--t-ss" in err and "< 60" in err
    assert json.loads((out / "metrics.json").read_text())["t_ss_s"] == 150.0


def test_aborted_baseline_exits_1_after_writing(tmp_path, monkeypatch, capsys):
    _fake_run(monkeypatch, aborted=True, abort_reason="diverged", abort_time=4.5)
    out = tmp_path / "b"
    argv = ["baseline", "--scenario", "paper_v0", "--no-figures", "--out", str(out)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "aborted" in err and "4.5" in err and "diverged" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["aborted"] is True and m["abort_reason"] == "diverged"


# ---------------------------------------------------------------------------- 6. show-scenario
def test_show_scenario_noise_renames_and_baseline_gets_its_own_dir(tmp_path, monkeypatch, capsys):
    from uuv_marl.scenario import load_scenario

    assert main(["show-scenario", "paper_v0", "--noise"]) == 0
    f = tmp_path / "my.toml"
    f.write_text(capsys.readouterr().out)
    sc = load_scenario(f)
    assert sc.name == "paper_v0_noise" and sc.disturbances.noise.enabled
    # a scenario with noise on already keeps its name
    assert main(["show-scenario", "paper_noise_v0", "--noise"]) == 0
    assert 'name = "paper_noise_v0"' in capsys.readouterr().out
    # baseline on the saved file: the directory of `baseline --noise`, not the clean run's
    _fake_run(monkeypatch)
    monkeypatch.chdir(tmp_path)
    assert main(["baseline", "--scenario", str(f), "--no-figures", "--no-progress"]) == 0
    assert (tmp_path / "results" / "paper_v0_noise_paper" / "metrics.json").exists()
    assert not (tmp_path / "results" / "paper_v0_paper").exists()


# ---------------------------------------------------------------------------- 7. selection bar
def _fake_selection(monkeypatch, tmp_path):
    from uuv_marl.rl import episodes as E
    from uuv_marl.rl import evaluate as EV

    def run_episodes(sc, seeds, policy, **kw):
        return {"mean_cost": 1.0, "failure_rate": 0.0, "ss_abs_cross_track_m": 0.01,
                "ss_abs_vertical_m": 0.01}  # fmt: skip

    monkeypatch.setattr(E, "run_episodes", run_episodes)
    info = {"base_gains": {"gains": {}}, "alpha": 1.0, "mode": "residual"}
    monkeypatch.setattr(EV, "load_agent", lambda path: (lambda obs: None, info))
    agent = tmp_path / "agent"
    agent.mkdir()
    return ["evaluate", "--agent", str(agent), "--selection", "mixed_v1", "--draws", "2"]


def test_evaluate_selection_shows_progress_unless_no_progress(tmp_path, monkeypatch, capsys):
    argv = _fake_selection(monkeypatch, tmp_path)
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "selection mixed_v1: base laws" in err and "selection mixed_v1: agent" in err
    assert "2/2" in err
    assert main([*argv, "--no-progress"]) == 0
    assert "selection mixed_v1" not in capsys.readouterr().err


# ---------------------------------------------------------------------------- 8. --help
def _parser(cmd: str):
    return cli.build_parser([cmd])._subparsers._group_actions[0].choices[cmd]


def test_train_help_documents_every_option_and_its_default(capsys):
    p = _parser("train")
    assert "``" not in (p.description or "") and "rllib" in p.description.lower()
    helps = {a.option_strings[0]: a.help or "" for a in p._actions if a.option_strings}
    for flag in ("--scenario", "--algo", "--out", "--seed", "--mode", "--hyperparams",
                 "--no-progress", "--timesteps", "--n-envs", "--alpha", "--eval-freq",
                 "--eval-episodes", "--trials", "--backend"):  # fmt: skip
        assert helps[flag], flag
    for flag in ("--scenario", "--algo", "--seed", "--timesteps", "--n-envs", "--alpha",
                 "--mode", "--eval-freq", "--eval-episodes", "--hyperparams", "--trials"):  # fmt: skip
        assert "default" in helps[flag], flag
    assert "agent steps" in helps["--eval-freq"] and "episodes" in helps["--eval-episodes"]
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = capsys.readouterr().out
    assert "(default: paper_disturbed_v0)" in text and "(default: ppo)" in text


def test_tune_and_bench_help_show_defaults_without_rst(capsys):
    with pytest.raises(SystemExit):
        main(["tune", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "``" not in text
    for flag, default in (("--budget N", "32"), ("--episodes E", "4"), ("--batches M", "4"),
                          ("--scenarios K", "32"), ("--seed0 S", "0"),
                          ("--search-seed S", "0")):  # fmt: skip
        seg = text.split(flag + " ", 2)[-1][:200]
        assert f"(default: {default})" in seg, (flag, seg)
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    assert "``" not in capsys.readouterr().out


def test_no_markup_in_any_command_description():
    for cmd in cli.COMMANDS:
        p = _parser(cmd.name)
        text = (p.description or "") + (p.epilog or "")
        assert "`" not in text, cmd.name


def test_top_level_help_mentions_rllib(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "RLlib" in capsys.readouterr().out


def test_scenarios_lists_distributions_and_suites(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    heads = [ln for ln in out.splitlines() if ln.endswith(":") and not ln.startswith(" ")]
    assert [h.split(" (")[0] for h in heads] == [
        "scenarios",
        "scenario distributions",
        "evaluation suites",
    ]
    names = {ln.split()[0] for ln in out.splitlines() if ln and not ln.endswith(":")}
    assert {"paper_v0", "mixed_v0", "mixed_v1", "heldout_v0"} <= names
    dist_part = out.split("scenario distributions")[1].split("evaluation suites")[0]
    assert "mixed_v0" in dist_part and "paper_v0 " not in dist_part


# ---------------------------------------------------------------------------- 9. wrong mode
@pytest.mark.parametrize(
    "argv, words",
    [(["tune", "--scenario", "paper_v0", "--scenarios", "3"], ("--scenarios", "--distribution")),
     (["tune", "--scenario-seed0", "100000"], ("--scenario-seed0", "--distribution")),
     (["tune", "--distribution", "mixed_v0", "--batches", "3"], ("--batches", "--scenario")),
     (["train", "--out", "x", "--trials", "3"], ("--trials", "--optimize")),
     (["train", "--out", "x", "--num-env-runners", "2"], ("--num-env-runners", "rllib")),
     (["train", "--out", "x", "--per-agent-policies"], ("--per-agent-policies", "rllib"))],
)  # fmt: skip
def test_option_of_another_mode_is_refused(argv, words, tmp_path, monkeypatch, fake_tune, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--budget", "1"] if argv[0] == "tune" else argv) == 2
    err = _one_line_error(capsys)
    assert all(w in err for w in words), err
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------- 10. generate
def test_generate_from_a_scenario_says_it_is_a_scenario(capsys):
    assert main(["generate", "--distribution", "paper_v0", "--seed", "3"]) == 2
    err = _one_line_error(capsys)
    assert "paper_v0 is a scenario, not a scenario distribution" in err
    assert "mixed_v0" in err  # the bundled distributions


# ---------------------------------------------------------------------------- 11. ensemble
def _ensemble_member(tmp_path) -> Path:
    if not (GEN_MEMBER / "config.json").is_file():
        pytest.skip("agents/generalist/member0 not shipped")
    return GEN_MEMBER


def test_ensemble_unknown_gate_key_is_not_a_fixed_one(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "e"
    argv = ["ensemble", "--out", str(out), str(_ensemble_member(tmp_path))]
    assert main([*argv, "--gate", "foo=1"]) == 2
    err = _one_line_error(capsys)
    assert "unknown gate setting 'foo'" in err and "cannot be changed" not in err
    assert "hold_start" in err and "settle_steps" in err  # the allowed keys
    # a real key of the policy's input keeps its message
    assert main([*argv, "--gate", "power=3"]) == 2
    err = _one_line_error(capsys)
    assert "power" in err and "cannot be changed after training" in err and "hold_start" in err
    assert not out.exists()


def test_failed_ensemble_leaves_no_partial_output(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    src = _ensemble_member(tmp_path)
    # a gated member without its model: write_ensemble copies it, then fails to load it
    m = tmp_path / "nomodel"
    m.mkdir()
    for f in ("config.json", "base_gains.json"):
        shutil.copy2(src / f, m / f)
    out = tmp_path / "new" / "e"
    assert main(["ensemble", "--out", str(out), str(m)]) == 2
    assert "best_model.zip" in _one_line_error(capsys)
    assert not (tmp_path / "new").exists()
    # a directory that existed keeps what it held, loses what the run added
    old = tmp_path / "old"
    (old / "keep").mkdir(parents=True)
    (old / "notes.txt").write_text("mine")
    assert main(["ensemble", "--out", str(old), str(m)]) == 2
    capsys.readouterr()
    assert sorted(p.name for p in old.iterdir()) == ["keep", "notes.txt"]


# ---------------------------------------------------------------------------- 12. generate -n
def test_generate_forced_n_vehicles_changes_the_name(tmp_path, capsys):
    from uuv_marl.scenario import load_scenario

    base = ["generate", "--distribution", "mixed_v0", "--seed", "900000"]
    assert main([*base, "--n-vehicles", "3", "--out", str(tmp_path / "n3.toml")]) == 0
    assert main([*base, "--out", str(tmp_path / "free.toml")]) == 0
    forced = load_scenario(tmp_path / "n3.toml")
    free = load_scenario(tmp_path / "free.toml")
    assert forced.name == "mixed_v0_s900000_n3" and forced.n_vehicles == 3
    assert free.name == "mixed_v0_s900000"  # unforced names key committed reports
