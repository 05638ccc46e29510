"""``uuv-marl`` command-line interface.

Subcommands are kept in a small registry, :data:`COMMANDS`. Each entry names a *target*
``"module:function"``; the function has the signature ``add_parser(subparsers) ->
argparse.ArgumentParser``: it adds its sub-parser (named exactly like the registry entry) and
must call ``parser.set_defaults(handler=fn)`` where ``fn(args) -> int | None`` runs the
command. Only the selected command's module is imported, so ``uuv-marl --help`` stays fast and
optional dependencies (torch, SB3, ...) are only needed by the commands that use them. Heavy
imports (numpy-heavy simulator, matplotlib, torch) belong inside the handlers.

To add a command in another module::

    # uuv_marl/train.py
    def add_parser(subparsers):
        p = subparsers.add_parser("train", help="...", description="...")
        p.add_argument(...)
        p.set_defaults(handler=_run)
        return p

and register it in :data:`COMMANDS` (or call :func:`register_command` before :func:`main`)::

    Command("train", "train a residual RL agent", "uuv_marl.train:add_parser")

Handlers signal bad user input by raising :class:`CLIError` (or any other
:class:`uuv_marl.errors.UUVMarlError` such as ``ScenarioError``, or ``FileNotFoundError``): :func:`main`
prints a one-line ``uuv-marl: error: ...`` to stderr and returns exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from uuv_marl.cli_types import nonneg_float, nonneg_int, positive_float
from uuv_marl.errors import CLIError, UUVMarlError

__all__ = ["CLIError", "Command", "COMMANDS", "register_command", "build_parser", "main"]

PROG = "uuv-marl"


@dataclass(frozen=True)
class Command:
    """Registry entry: sub-command ``name``, one-line ``help`` for ``uuv-marl --help`` and the
    ``"module:function"`` target of its ``add_parser(subparsers)`` function."""

    name: str
    help: str
    target: str


#: The sub-commands, in ``--help`` order. Other modules add theirs here (see module docstring).
COMMANDS: list[Command] = [
    Command(
        "baseline",
        "run the analytic controller on a scenario; write metrics.json and Figs. 3-9",
        "uuv_marl.cli:add_baseline_parser",
    ),
    Command(
        "scenarios",
        "list the bundled scenarios, scenario distributions and evaluation suites",
        "uuv_marl.cli:add_scenarios_parser",
    ),
    Command(
        "generate",
        "draw a scenario from a scenario distribution (mixed_v0) and write it as TOML",
        "uuv_marl.distribution:add_parser",
    ),
    Command(
        "show-scenario",
        "print a scenario as resolved (validated, defaults filled in) TOML",
        "uuv_marl.cli:add_show_scenario_parser",
    ),
    Command(
        "train",
        "train a residual RL agent (SB3 PPO/SAC, or PPO on Ray RLlib with --backend rllib)",
        "uuv_marl.rl.train_cli:add_parser",
    ),
    Command(
        "evaluate",
        "compare the analytic law, its tuned variant and RL agents on the same seeds",
        "uuv_marl.rl.evaluate:add_parser",
    ),
    Command(
        "ensemble",
        "combine gated residual agents (train --distribution) into one averaged agent",
        "uuv_marl.rl.gated:add_parser",
    ),
    Command(
        "tune", "search the analytic law's gains on training seeds", "uuv_marl.rl.tune:add_parser"
    ),
    Command(
        "bench", "measure env throughput vs MPE2/VMAS; JSON report", "uuv_marl.bench:add_parser"
    ),
    Command(
        "render",
        "write a video (MP4/GIF) or a frame (PNG) of an episode",
        "uuv_marl.video:add_parser",
    ),
]


def register_command(name: str, help: str, target: str) -> None:
    """Add (or replace) a sub-command in :data:`COMMANDS`."""
    cmd = Command(name, help, target)
    for k, c in enumerate(COMMANDS):
        if c.name == name:
            COMMANDS[k] = cmd
            return
    COMMANDS.append(cmd)


def _is_user_error(exc: BaseException) -> bool:
    return isinstance(exc, (UUVMarlError, FileNotFoundError))


def _load_target(target: str) -> Callable[..., argparse.ArgumentParser]:
    mod_name, _, fn_name = target.partition(":")
    module = importlib.import_module(mod_name)
    return getattr(module, fn_name)


#: ``literal`` (reStructuredText) or `code` (Markdown) -> literal: module docstrings double
#: as --help text
_MARKUP = re.compile(r"``([^`]+)``|`([^`\n]+)`")


def _plain_text(text: str | None) -> str | None:
    """``text`` without reStructuredText / Markdown literal markup (``--help`` is plain
    text)."""
    return None if text is None else _MARKUP.sub(lambda m: m.group(1) or m.group(2), text)


def _selected(argv: Sequence[str]) -> str | None:
    """The first positional token (the sub-command name), if any."""
    for tok in argv:
        if tok == "--":
            return None
        if not tok.startswith("-"):
            return tok
    return None


def _version() -> str:
    try:
        from . import __version__

        return str(__version__)
    except Exception:  # pragma: no cover
        return "unknown"


_MAIN_EPILOG = """\
examples:
  uuv-marl scenarios
  uuv-marl show-scenario paper_v0
  uuv-marl baseline --scenario paper_v0
  uuv-marl baseline --scenario paper_v0 --noise --compare
  uuv-marl <command> --help
"""


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The top-level parser. Only the sub-command selected in ``argv`` gets its full parser
    (and its module imported); the others are listed with their one-line help."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Coordinated 3D path following of several underactuated UUVs: the corrected "
            "analytic controller of the paper, a batched simulator and multi-agent RL "
            "environments."
        ),
        epilog=_MAIN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    selected = _selected(argv)
    for cmd in COMMANDS:
        if cmd.name == selected:
            try:
                add = _load_target(cmd.target)
            except ImportError as exc:
                raise CLIError(
                    f"command {cmd.name!r} is unavailable: {exc} "
                    "(optional dependencies: pip install 'uuv-marl[rl]')"
                ) from exc
            cp = add(sub)
            cp = cp if isinstance(cp, argparse.ArgumentParser) else sub.choices.get(cmd.name)
            if cp is not None:  # no RST markup in --help (descriptions reuse docstrings)
                cp.description = _plain_text(cp.description)
                cp.epilog = _plain_text(cp.epilog)
        else:
            sub.add_parser(cmd.name, help=cmd.help, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uuv-marl``; returns the exit status (argparse may raise SystemExit
    for ``--help`` / usage errors)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        handler = getattr(args, "handler", None)
        if handler is None:
            parser.print_help()
            return 0 if not argv else 2
        rc = handler(args)
        return int(rc or 0)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `uuv-marl scenarios | head`
        sys.stderr.close()
        return 0
    except Exception as exc:
        if not _is_user_error(exc):
            raise
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2


# ---------------------------------------------------------------------------------------------
# scenarios / show-scenario
# ---------------------------------------------------------------------------------------------
def add_scenarios_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "scenarios",
        help="list the bundled scenarios, scenario distributions and evaluation suites",
        description=(
            "List what the bundled envs/ directory holds, in three sections with one-line "
            "descriptions: the scenarios (envs/*.toml: --scenario NAME of baseline, train, "
            "evaluate, tune, render), the scenario distributions (envs/*.toml with a "
            "[distribution] table: generate, train, tune --distribution NAME, evaluate "
            "--selection NAME) and the evaluation suites (envs/suites/*.toml: evaluate "
            "--suite NAME)."
        ),
        epilog="example:\n  uuv-marl scenarios\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(handler=_run_scenarios)
    return p


def _one_line(text: str, width: int = 100) -> str:
    text = " ".join(str(text or "").split())
    return text if len(text) <= width else text[: width - 1] + "…"


def _rows(names, describe) -> list[tuple[str, str]]:
    """(name, describe(name)) for each name; a file that fails to load is listed as
    invalid, so that a broken file does not hide the others."""
    rows = []
    for name in names:
        try:
            desc = describe(name)
        except Exception as exc:
            desc = f"(invalid: {_one_line(str(exc), 80)})"
        rows.append((name, desc))
    return rows


def _suite_rows() -> list[tuple[str, str]]:
    """(name, description) of the bundled evaluation suites (``envs/suites/*.toml``), read
    from their ``[suite]`` table (the suite loader lives in ``uuv_marl.rl.suite``)."""
    from .scenario import _scenario_dirs, tomllib

    files: dict[str, Any] = {}
    for d in _scenario_dirs():
        for f in sorted((d / "suites").glob("*.toml")):
            files.setdefault(f.stem, f)

    def describe(name: str) -> str:
        with open(files[name], "rb") as fh:
            return str(tomllib.load(fh)["suite"].get("description", ""))

    return _rows(sorted(files), describe)


def _scenario_rows() -> list[tuple[str, str]]:
    from .scenario import list_scenarios, load_scenario

    def describe(name: str) -> str:
        sc = load_scenario(name)
        return f"{sc.n_vehicles} UUVs, {sc.duration:g} s. {sc.description}"

    return _rows(list_scenarios(), describe)


def _distribution_rows() -> list[tuple[str, str]]:
    from .distribution import list_distributions, load_distribution

    def describe(name: str) -> str:
        dist = load_distribution(name)
        lo, hi = (int(x) for x in dist.ranges["n_vehicles"])
        return f"{lo}-{hi} UUVs per draw. {dist.description}"

    return _rows(list_distributions(), describe)


def _run_scenarios(args: argparse.Namespace) -> int:
    sections = [
        ("scenarios (--scenario NAME)", _scenario_rows()),
        (
            "scenario distributions (generate/train/tune --distribution NAME, "
            "evaluate --selection NAME)",
            _distribution_rows(),
        ),
        ("evaluation suites (evaluate --suite NAME)", _suite_rows()),
    ]
    if not any(rows for _, rows in sections):
        print("no bundled scenarios found")
        return 0
    w = max(len(n) for _, rows in sections for n, _ in rows)
    first = True
    for title, rows in sections:
        if not rows:
            continue
        if not first:
            print()
        first = False
        print(f"{title}:")
        for name, desc in rows:
            print(f"{name:<{w}}  {_one_line(desc)}")
    return 0


def add_show_scenario_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "show-scenario",
        help="print a scenario as resolved TOML",
        description=(
            "Load a scenario (bundled name or path to a .toml file), validate it and print the "
            "resolved TOML, with every default filled in."
        ),
        epilog=(
            "examples:\n"
            "  uuv-marl show-scenario paper_v0\n"
            "  uuv-marl show-scenario paper_v0 --noise > my_scenario.toml\n"
            "  uuv-marl show-scenario ./my_scenario.toml\n"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("name", metavar="NAME", help="bundled scenario name or path to a .toml file")
    p.add_argument(
        "--noise",
        action="store_true",
        help="enable sensor noise before printing; the name gets the suffix _noise "
        "(paper_v0 -> paper_v0_noise, the name baseline --noise gives its output "
        "directory), unless the scenario has noise on already",
    )
    p.set_defaults(handler=_run_show_scenario)
    return p


def _run_show_scenario(args: argparse.Namespace) -> int:
    from .scenario import load_scenario, scenario_to_dict, toml_dumps

    sc = load_scenario(args.name)
    if args.noise and not sc.disturbances.noise.enabled:
        # a modified scenario gets its own name: results/<name>_..., tuned/<name>.json and
        # the hyperparameter blocks are keyed by it
        sc = sc.replace(**{"disturbances.noise.enabled": True, "name": f"{sc.name}_noise"})
    sys.stdout.write(toml_dumps(scenario_to_dict(sc)))
    return 0


# ---------------------------------------------------------------------------------------------
# baseline
# ---------------------------------------------------------------------------------------------
_BASELINE_EPILOG = """\
outputs (in --out, default results/<scenario>[_noise]_<controller>):
  metrics.json                 headline numbers (uuv_marl.metrics.compute_metrics)
  fig3_trajectories.png ... fig8_controls.png   the paper's Figs. 3-8
  fig9_compare.png, compare_metrics.json         with --compare (noisy paper vs noisy PID)

exit status: 0 done; 1 the run was aborted (a vehicle diverged; the outputs are still
written and metrics.json records abort_time_s and abort_reason); 2 bad input

examples:
  uuv-marl baseline --scenario paper_v0
  uuv-marl baseline --scenario paper_v0 --noise
  uuv-marl baseline --scenario paper_v0 --controller pid --out results/pid
  uuv-marl baseline --scenario paper_v0 --compare          # also Fig. 9
  uuv-marl baseline --scenario ./my.toml --duration 60 --no-progress
"""


#: default start of the steady-state window of ``baseline``, s
DEFAULT_T_SS = 150.0


def add_baseline_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "baseline",
        help="run the analytic controller on a scenario; write metrics.json and Figs. 3-9",
        description=(
            "Run the closed loop with the reference controller (the paper's corrected law, or "
            "a PID baseline), then write the metrics and the paper's figures."
        ),
        epilog=_BASELINE_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--scenario",
        default="paper_v0",
        metavar="NAME",
        help="bundled scenario name or path to a .toml file (default: paper_v0)",
    )
    p.add_argument(
        "--noise",
        action="store_true",
        help="enable sensor noise (disturbances.noise.enabled = true)",
    )
    p.add_argument(
        "--controller",
        choices=("paper", "pid"),
        default="paper",
        help="reference controller (default: paper)",
    )
    p.add_argument(
        "--compare",
        action="store_true",
        help="also run the noisy paper and noisy PID controllers; write fig9_compare.png "
        "and compare_metrics.json",
    )
    p.add_argument("--out", metavar="DIR", default=None, help="output directory")
    p.add_argument(
        "--t-ss",
        type=nonneg_float,
        default=None,
        metavar="S",
        help=f"start of the steady-state window for the metrics, s, in [0, duration) "
        f"(default: {DEFAULT_T_SS:g}; a run of at most {DEFAULT_T_SS:g} s warns that its "
        "steady-state metrics are empty)",
    )
    p.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        metavar="S",
        help="override the scenario duration, s",
    )
    p.add_argument(
        "--seed", type=nonneg_int, default=0, help="random seed, an integer >= 0 (default: 0)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="write metrics only")
    p.set_defaults(handler=_run_baseline)
    return p


def _fmt(x: Any, spec: str = ".3g") -> str:
    return "—" if x is None else format(x, spec)


def format_summary(metrics: dict) -> str:
    """A short human-readable table of a metrics dict (per-vehicle convergence, rms errors)."""
    lines = []
    head = f"scenario {metrics.get('scenario')}  controller {metrics.get('controller')}"
    head += (
        f"  t_end {_fmt(metrics.get('t_end_s'), 'g')} s  t_ss {_fmt(metrics.get('t_ss_s'), 'g')} s"
    )
    lines.append(head)
    if metrics.get("aborted"):
        lines.append(
            f"ABORTED at {_fmt(metrics.get('abort_time_s'), 'g')} s: {metrics.get('abort_reason')}"
        )
    cols = ("UUV", "t_conv [s]", "rms y_ss [m]", "rms z_ss [m]", "max d_ss [m]", "peak T_x [N]")
    lines.append("  ".join(f"{c:>12}" for c in cols))
    for i, v in enumerate(metrics.get("vehicles", [])):
        row = (
            str(i + 1),
            _fmt(v.get("t_converge_s"), ".1f"),
            _fmt(v.get("rms_cross_track_ss_m")),
            _fmt(v.get("rms_vertical_ss_m")),
            _fmt(v.get("max_path_distance_ss_m")),
            _fmt(v.get("peak_thrust_N"), ".0f"),
        )
        lines.append("  ".join(f"{c:>12}" for c in row))
    c = metrics.get("coordination", {})
    lines.append(
        "spacing: peak {} m, < 0.5 m from {} s, max_ss {} m, rms_ss {} m".format(
            _fmt(c.get("peak_spacing_error_m")),
            _fmt(c.get("t_converge_0p5_s"), ".1f"),
            _fmt(c.get("max_spacing_error_ss_m")),
            _fmt(c.get("rms_spacing_error_ss_m")),
        )
    )
    return "\n".join(lines)


def _run_one(sc: Any, controller: str, args: argparse.Namespace) -> Any:
    from .sim import run_closed_loop

    return run_closed_loop(sc, controller=controller, seed=args.seed, progress=not args.no_progress)


def _run_baseline(args: argparse.Namespace) -> int:
    from .metrics import compute_metrics, write_metrics
    from .scenario import load_scenario

    base = load_scenario(args.scenario)
    if args.duration is not None:
        base = base.replace(**{"sim.duration": float(args.duration)})
    noisy = base.replace(**{"disturbances.noise.enabled": True})
    sc = noisy if args.noise else base
    noise_tag = "_noise" if args.noise and not base.disturbances.noise.enabled else ""
    t_ss = _check_t_ss(args.t_ss, sc)

    out = args.out or os.path.join("results", f"{sc.name}{noise_tag}_{args.controller}")
    os.makedirs(out, exist_ok=True)

    print(
        f"running {sc.name} ({sc.n_vehicles} UUVs, {sc.duration:g} s, controller "
        f"{args.controller}{', noise' if sc.disturbances.noise.enabled else ''}) ...",
        file=sys.stderr,
    )
    traj = _run_one(sc, args.controller, args)
    m = compute_metrics(traj, t_ss=t_ss)
    m["noise"] = bool(sc.disturbances.noise.enabled)
    m["seed"] = int(args.seed)
    written = [write_metrics(m, os.path.join(out, "metrics.json"))]
    if not args.no_figures:
        from .plots import write_all_figures

        written += write_all_figures(traj, out)

    if args.compare:
        from .plots import fig9_compare

        runs = {}
        for ctrl in ("paper", "pid"):
            if sc.disturbances.noise.enabled and ctrl == args.controller:
                runs[ctrl] = traj
            else:
                print(f"running {noisy.name} with noise, controller {ctrl} ...", file=sys.stderr)
                runs[ctrl] = _run_one(noisy, ctrl, args)
        cmp = {}
        for ctrl, tr in runs.items():
            cm = compute_metrics(tr, t_ss=t_ss)
            cm["noise"] = True
            cm["seed"] = int(args.seed)
            cmp[ctrl] = cm
        written.append(write_metrics(cmp, os.path.join(out, "compare_metrics.json")))
        if not args.no_figures:
            written.append(
                fig9_compare(
                    runs["paper"],
                    runs["pid"],
                    ["paper (corrected), noisy", "PID, noisy"],
                    os.path.join(out, "fig9_compare.png"),
                )
            )

    print(format_summary(m))
    if args.compare:
        for ctrl, cm in cmp.items():
            s = cm["summary"]
            print(
                f"compare [{ctrl:>5}, noisy]: t_conv {_fmt(s.get('t_converge_s'), '.1f')} s, "
                f"rms d_ss {_fmt(s.get('rms_path_distance_ss_m'))} m, "
                f"max spacing_ss {_fmt(s.get('max_spacing_error_ss_m'))} m"
                + ("  (aborted)" if cm.get("aborted") else "")
            )
    print(f"wrote {len(written)} files to {out}")
    if m.get("aborted"):
        print(
            f"{PROG}: run aborted at t = {_fmt(m.get('abort_time_s'), 'g')} s: "
            f"{m.get('abort_reason')} (outputs written to {out}; exit status 1)",
            file=sys.stderr,
        )
        return 1
    return 0


def _check_t_ss(t_ss: float | None, sc: Any) -> float:
    """The steady-state start of ``baseline``: ``--t-ss`` must lie in [0, duration) of the
    run (else CLIError naming the range); the default (:data:`DEFAULT_T_SS`) on a shorter
    run only warns, since ``--duration 60`` is a valid quick look."""
    dur = float(sc.duration)
    if t_ss is None:
        if DEFAULT_T_SS >= dur:
            print(
                f"{PROG}: warning: the run ends at {dur:g} s, not after the start of the "
                f"steady-state window (default --t-ss {DEFAULT_T_SS:g} s): its steady-state "
                f"metrics are empty (or the last sample only); give --t-ss S with "
                f"0 <= S < {dur:g}",
                file=sys.stderr,
            )
        return DEFAULT_T_SS
    if not t_ss < dur:
        raise CLIError(
            f"--t-ss must be in [0, {dur:g}) s for {sc.name} (the run's duration), got {t_ss:g}"
        )
    return float(t_ss)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
