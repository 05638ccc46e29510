"""The shared numeric flag converters (uuv_marl.cli_types) and their use in every command."""

import argparse

import pytest

from uuv_marl import cli_types as T
from uuv_marl.cli import main


def test_converters_accept_in_range_values():
    assert T.positive_int("1") == 1 and T.positive_int("1_000") == 1000
    assert T.nonneg_int("0") == 0
    assert T.positive_float("1e-3") == 1e-3 and T.nonneg_float("0") == 0.0
    f = T.float_range(gt=0.0, le=60.0)
    assert f("60") == 60.0 and isinstance(f("5"), float)
    assert T.float_range(ge=-1.0, lt=1.0)("-1") == -1.0


@pytest.mark.parametrize(
    "conv, text, msg",
    [
        (T.positive_int, "0", "must be an integer >= 1, got '0'"),
        (T.positive_int, "1.5", "must be an integer >= 1, got '1.5'"),
        (T.positive_int, "x", "must be an integer >= 1, got 'x'"),
        (T.nonneg_int, "-1", "must be an integer >= 0, got '-1'"),
        (T.positive_float, "0", "must be a finite number > 0, got '0'"),
        (T.positive_float, "inf", "must be a finite number > 0, got 'inf'"),
        (T.nonneg_float, "nan", "must be a finite number >= 0, got 'nan'"),
        (T.nonneg_float, "-0.5", "must be a finite number >= 0, got '-0.5'"),
        (T.float_range(gt=0.0, lt=90.0), "90", "must be a finite number in (0, 90), got '90'"),
        (T.float_range(gt=0.0, le=1.0), "1.01", "must be a finite number in (0, 1], got '1.01'"),
        (T.float_range(ge=0.0, le=1.0), "abc", "must be a finite number in [0, 1], got 'abc'"),
    ],
)
def test_converters_reject_with_the_range(conv, text, msg):
    with pytest.raises(argparse.ArgumentTypeError) as e:
        conv(text)
    assert str(e.value) == msg


def test_converter_error_is_an_argparse_usage_error_naming_the_flag(capsys):
    p = argparse.ArgumentParser(prog="x")
    p.add_argument("--n", type=T.positive_int)
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--n", "0"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert (
        err.strip().splitlines()[-1] == "x: error: argument --n: must be an integer >= 1, got '0'"
    )


# every numeric flag checked by a shared converter: command, flag, bad value, allowed range
FLAGS = [
    ("baseline", "--duration", "0", "> 0"),
    ("baseline", "--t-ss", "-1", ">= 0"),
    ("generate", "--seed", "-1", "an integer >= 0"),
    ("train", "--timesteps", "0", "an integer >= 1"),
    ("train", "--n-envs", "0", "an integer >= 1"),
    ("train", "--duration", "-2", "> 0"),
    ("train", "--eval-freq", "-1", "an integer >= 0"),
    ("train", "--eval-episodes", "0", "an integer >= 1"),
    ("train", "--trials", "0", "an integer >= 1"),
    ("train", "--num-env-runners", "-1", "an integer >= 0"),
    ("evaluate", "--episodes", "0", "an integer >= 1"),
    ("evaluate", "--duration", "nan", "> 0"),
    ("tune", "--budget", "0", "an integer >= 1"),
    ("tune", "--episodes", "0", "an integer >= 1"),
    ("tune", "--batches", "0", "an integer >= 1"),
    ("tune", "--scenarios", "0", "an integer >= 1"),
    ("tune", "--failure-weight", "-1", ">= 0"),
    ("tune", "--pitch-guard", "95", "in (0, 90)"),
    ("tune", "--timeout", "0", "> 0"),
    ("tune", "--duration", "0", "> 0"),
    ("render", "--seconds", "0", "> 0"),
    ("render", "--fps", "61", "in (0, 60]"),
    ("render", "--trail", "-1", ">= 0"),
    ("bench", "--repeats", "0", "an integer >= 1"),
]


@pytest.mark.parametrize("cmd, flag, bad, rng", FLAGS)
def test_bad_numeric_flag_exits_2_naming_flag_and_range(cmd, flag, bad, rng, capsys):
    argv = [cmd, flag, bad]
    if cmd in ("train", "render"):
        argv += ["--out", "unused.gif"]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    kind = "" if rng.startswith("an integer") else "a finite number "
    assert last == f"uuv-marl {cmd}: error: argument {flag}: must be {kind}{rng}, got '{bad}'"


def test_parse_sets_nests_and_parses_yaml():
    from uuv_marl.errors import CLIError

    got = T.parse_sets(["a.b=1", "a.c=0.5", "d=[1, 2]", "e=true", "f=abc"])
    assert got == {"a": {"b": 1, "c": 0.5}, "d": [1, 2], "e": True, "f": "abc"}
    assert T.parse_sets([]) == {}
    # exponent notation without a dot is a string to YAML 1.1; the flag reads it as a number
    got = T.parse_sets(["lr=1e-4", "x=-2E3", "y=1.0e-3", "name=e5", "tag=1e"])
    assert got == {"lr": 1e-4, "x": -2000.0, "y": 1e-3, "name": "e5", "tag": "1e"}
    for bad in ("novalue", "=3", "k="):
        with pytest.raises(CLIError, match=r"--gate: expected KEY=VALUE"):
            T.parse_sets([bad], "--gate")
    with pytest.raises(CLIError, match="--set: cannot parse"):
        T.parse_sets(["k=[1, 2"])


def test_single_scenario_sb3_train_refuses_set(tmp_path, capsys):
    rc = main(["train", "--scenario", "paper_v0", "--set", "lr=1e-4", "--out", str(tmp_path)])
    assert rc == 2
    assert "--hyperparams FILE" in capsys.readouterr().err
