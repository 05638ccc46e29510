"""``uuv-marl evaluate``: the analytic law, its tuned variant and RL agents on the same seeds.

The episodes and every metric (``mean_cost``, RMS errors, ``ss_abs_cross_track_m`` /
``ss_abs_vertical_m`` = mean true |y1|, |z1| over t >= 60 s of the surviving episodes, ...)
are defined in :mod:`uuv_marl.rl.episodes` (``run_episodes`` is re-exported here).  Each
policy runs one batch of episodes, episode ``k`` seeded by ``seeds[k]``, so every policy
sees identical episodes.

Single scenario: ``--scenario S`` (analytic, ``analytic_tuned`` from
``agents/tuned/<S>.json`` or ``--tuned FILE``, the agents).  Suite: ``--suite NAME`` runs
every scenario of an evaluation suite (:mod:`uuv_marl.rl.suite`) and adds a ``summary``
against the targets.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from uuv_marl.cli_types import nonneg_int, positive_float, positive_int
from uuv_marl.rl.episodes import (  # noqa: F401  (re-exported)
    METRIC_KEYS,
    SAT_TOL,
    SS_KEYS,
    SS_T0,
    STEP_SALT,
    PolicyFn,
    analytic_cost,
    run_episodes,
)

__all__ = [
    "run_episodes",
    "load_agent",
    "load_tuned_gains",
    "analytic_cost",
    "add_parser",
    "METRIC_KEYS",
]


# ---------------------------------------------------------------------------------------
# agents
# ---------------------------------------------------------------------------------------
def _algo_class(name: str):
    from stable_baselines3 import PPO, SAC

    algos = {"ppo": PPO, "sac": SAC}
    if name not in algos:
        raise ValueError(f"algo: unknown {name!r}; allowed: {sorted(algos)}")
    return algos[name]


def load_agent(path: str) -> tuple[PolicyFn, dict]:
    """Load an agent directory (or model zip) → (deterministic policy fn, its config).

    The directory holds ``best_model.zip`` or ``model.zip``, ``vecnormalize.pkl`` (optional;
    used in eval mode) and ``config.json`` (algo, alpha, mode).  A directory whose
    ``config.json`` has ``"agent_kind": "rllib"`` is an RLlib agent (``uuv-marl train
    --backend rllib``), loaded by :func:`uuv_marl.rl.rllib.load_agent`; one with
    ``"kind": "ensemble"`` an ensemble of gated agents (:func:`uuv_marl.rl.gated.
    load_ensemble_agent`)."""

    from uuv_marl.rl import agent_files as AF

    rllib_cfg = os.path.join(path, AF.CONFIG)
    if os.path.isdir(path) and os.path.exists(rllib_cfg):
        with open(rllib_cfg) as f:
            c = json.load(f)
        if c.get("agent_kind") == "rllib":  # RLlib checkpoints (uuv_marl.rl.rllib)
            from uuv_marl.rl.rllib import load_agent as load_rllib_agent

            return load_rllib_agent(path, c)
        if c.get("kind") == "ensemble":  # gated agents averaged (uuv_marl.rl.gated)
            from uuv_marl.rl.gated import load_ensemble_agent

            return load_ensemble_agent(path, c)

    if os.path.isdir(path):
        d = path
        zpath = AF.model_zip(d)
    else:
        if not os.path.exists(path):
            raise FileNotFoundError(f"agent not found: {path}")
        zpath, d = path, os.path.dirname(path)
    cfg: dict = {}
    if os.path.exists(os.path.join(d, AF.CONFIG)):
        with open(os.path.join(d, AF.CONFIG)) as f:
            cfg = json.load(f)
    if (cfg.get("agent") or {}).get("kind") == "gated_residual":  # train --distribution
        from uuv_marl.rl.gated import load_gated_agent

        return load_gated_agent(d, cfg, zpath)
    algo = cfg.get("algo") or ("sac" if "sac" in os.path.basename(d).lower() else "ppo")
    model = _algo_class(algo).load(zpath, device="cpu")
    vn = AF.load_vecnormalize(zpath, d)

    def policy(obs: np.ndarray) -> np.ndarray:
        o = vn.normalize_obs(obs) if vn is not None else obs
        a, _ = model.predict(o, deterministic=True)
        return a

    gains_data = None
    if cfg.get("base_gains"):
        with open(os.path.join(d, cfg["base_gains"])) as f:
            gains_data = json.load(f)
    info = {
        "algo": algo,
        "base_gains": gains_data,
        "alpha": float(cfg.get("alpha", 1.0)),
        "mode": cfg.get("mode", "residual"),
        "model": zpath,
        "vecnormalize": vn is not None,
    }
    return policy, info


def load_tuned_gains(scenario, path: str) -> np.ndarray:
    """Packed gains G for ``scenario`` from a ``uuv-marl tune`` JSON file."""
    from uuv_marl.rl.tune import gains_from_json

    with open(path) as f:
        data = json.load(f)
    return gains_from_json(scenario, data)


# ---------------------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------------------
def format_table(policies: dict[str, dict]) -> str:
    cols = (
        ("policy", None, "{}"),
        ("cost", "mean_cost", None),
        ("rms y1 [m]", "rms_cross_track_m", "{:.3f}"),
        ("rms z1 [m]", "rms_vertical_m", "{:.3f}"),
        ("rms spacing [m]", "rms_spacing_m", "{:.3f}"),
        ("energy [J]", "energy_J", "{:.3g}"),
        ("saturated", "saturation_frac", "{:.3f}"),
        ("failures", "failure_rate", "{:.2f}"),
    )
    rows = [[c[0] for c in cols]]
    for name, m in policies.items():
        row = [name]
        for _, key, fmt in cols[1:]:
            if key == "mean_cost":
                row.append(f"{m['mean_cost']:.4g} ± {m['std_cost']:.3g}")
            else:
                row.append(fmt.format(m[key]))
        rows.append(row)
    w = [max(len(r[j]) for r in rows) for j in range(len(cols))]
    lines = [
        "  ".join(c.rjust(w[j]) if j else c.ljust(w[j]) for j, c in enumerate(r)) for r in rows
    ]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def write_plots(policies: dict[str, dict], out_prefix: str, title: str) -> list[str]:
    """Error traces and cost distributions (matplotlib Agg); returns the files written."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    written = []
    fig = Figure(figsize=(9, 6))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for name, m in policies.items():
        if "trace_t" not in m:
            continue
        t = np.asarray(m["trace_t"])
        ax1.plot(t, np.asarray(m["trace_cross_track"], dtype=float), label=name, lw=1)
        ax2.plot(t, np.asarray(m["trace_vertical"], dtype=float), label=name, lw=1)
    ax1.set_ylabel("mean |y1| [m]")
    ax2.set_ylabel("mean |z1| [m]")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    ax1.legend()
    ax1.set_title(f"{title}: true path errors (mean over live episodes and vehicles)")
    fig.tight_layout()
    p = out_prefix + "_error_traces.png"
    fig.savefig(p, dpi=110)
    written.append(p)

    fig = Figure(figsize=(7, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    names = list(policies)
    data = [np.asarray(policies[k]["costs"]) for k in names]
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(names) + 1), names)
    for j, d in enumerate(data, start=1):
        ax.scatter(np.full(len(d), j) + np.linspace(-0.12, 0.12, len(d)), d, s=8, alpha=0.6)
    ax.set_yscale("log")
    ax.set_ylabel("episode cost (log)")
    ax.set_title(f"{title}: episode cost per policy")
    ax.grid(True, alpha=0.3, axis="y")
    fig.tight_layout()
    p = out_prefix + "_costs.png"
    fig.savefig(p, dpi=110)
    written.append(p)
    return written


def write_suite_plot(reports: Mapping[str, Mapping[str, Any]], out: str | os.PathLike) -> str:
    """One bar per suite scenario: the residual's mean cost against ``analytic_tuned``
    (cost ratio − 1; the issue's target is ≤ 0 on every disturbed scenario), for one or
    more suite reports ``{label: report}`` (the JSON of ``evaluate --suite``) side by side.
    Scenarios are ordered by the first report's value; the x axis is linear in [−1, 1] and
    logarithmic beyond, so a single large loss does not flatten the rest.  Returns ``out``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    from uuv_marl.rl.suite import cost_ratio

    if not reports:
        raise ValueError("write_suite_plot: no reports given")
    ratios: dict[str, dict[str, float]] = {}
    kinds: dict[str, str] = {}
    for label, rep in reports.items():
        ratios[label] = {}
        for name, sc in rep["scenarios"].items():
            pol = sc["policies"]
            if "residual" not in pol or "analytic_tuned" not in pol:
                raise ValueError(
                    f"write_suite_plot: report {label!r}, scenario {name}: needs the "
                    "'residual' and 'analytic_tuned' policies (evaluate --agent ... --suite)"
                )
            ratios[label][name] = cost_ratio(
                pol["residual"]["mean_cost"], pol["analytic_tuned"]["mean_cost"]
            )
            kinds[name] = sc["kind"]
    first = next(iter(ratios.values()))
    names = sorted(first, key=lambda n: first[n])
    n_rep = len(ratios)
    h = 0.8 / n_rep
    fig = Figure(figsize=(8.0, 1.6 + 0.22 * len(names) * max(1.0, 0.6 * n_rep)))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    y = np.arange(len(names), dtype=float)
    for k, (label, r) in enumerate(ratios.items()):
        vals = [r.get(n, np.nan) for n in names]
        ax.barh(y + (k - (n_rep - 1) / 2) * h, vals, height=h, label=label)
    ax.set_yticks(y, [f"{n} (clean)" if kinds[n] == "clean" else n for n in names], fontsize=7)
    ax.axvline(0.0, color="k", lw=1)
    ax.set_xscale("symlog", linthresh=1.0)
    finite = [v for r in ratios.values() for v in r.values() if np.isfinite(v)] or [0.0]
    lo, hi = min(min(finite), -0.05) * 1.08, max(max(finite), 0.05) * 1.15
    ax.set_xlim(lo, hi)
    steps = (-1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
    ax.set_xticks([t for t in steps if lo <= t <= hi])
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{100 * v:+.0f} %"))
    ax.set_xlabel("residual cost against analytic_tuned (target ≤ 0 on disturbed scenarios)")
    ax.grid(True, axis="x", alpha=0.3)
    suite = next(iter(reports.values())).get("suite", "suite")
    ax.set_title(f"{suite}: cost against the tuned law, per scenario")
    if n_rep > 1:
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return str(out)


# ---------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------
_EPILOG = """\
examples:
  uuv-marl evaluate --agent agents/paper_disturbed_ppo --scenario paper_disturbed_v0 \\
      --episodes 20 --seed0 1000 --json agents/paper_disturbed_ppo/eval_paper_disturbed_v0.json
  uuv-marl evaluate --scenario paper_v0 --episodes 5 --json /tmp/analytic.json   # analytic only
  uuv-marl evaluate --agent agents/paper_disturbed_ppo --suite heldout_v0 --json /tmp/suite.json
  uuv-marl evaluate --agent agents/generalist --selection mixed_v1 --json /tmp/select.json

suite mode (--suite NAME|FILE, see envs/suites/heldout_v0.toml): every scenario of the suite,
the suite's episodes per stochastic scenario (1 per deterministic one), analytic_tuned = the
suite's tuned file (or --tuned) for every scenario; the JSON holds scenarios[name] (the
single-scenario report) and a summary with the targets; with --agent, OUT_vs_tuned.png
shows each scenario's residual cost against analytic_tuned (--no-plots skips it).
"""


def evaluate_scenario(
    sc,
    seeds: list[int],
    agents: dict[str, tuple[Any, dict, str]],
    tuned: dict | None = None,
    traces: bool = True,
) -> tuple[dict[str, dict], dict[str, Any]]:
    """Run the analytic law, ``analytic_tuned`` (``tuned`` = a tune JSON dict, if given)
    and the ``agents`` ({name: (policy fn, load_agent info, mode)}) on ``seeds``.

    Returns (policies with traces, the JSON report without traces)."""
    from uuv_marl.rl.tune import gains_from_json

    t0 = time.time()
    policies: dict[str, dict] = {"analytic": run_episodes(sc, seeds, None, traces=traces)}
    if tuned is not None:
        policies["analytic_tuned"] = run_episodes(
            sc, seeds, None, gains=gains_from_json(sc, tuned), traces=traces
        )
    meta: dict[str, Any] = {}
    for name, (fn, info, mode) in agents.items():
        m = info["mode"] if name == "residual" else mode
        g = None
        if info["base_gains"] is not None and m == "residual":
            g = gains_from_json(sc, info["base_gains"])
        policies[name] = run_episodes(
            sc, seeds, fn, mode=m, alpha=info["alpha"], gains=g, traces=traces
        )
        meta[f"{name}_agent"] = {k: v for k, v in info.items() if k != "base_gains"}
        if info["base_gains"] is not None:
            meta[f"{name}_agent"]["base_gains"] = info["base_gains"].get("gains")
    result = {
        "scenario": sc.name,
        "duration_s": sc.duration,
        "seeds": list(seeds),
        "episodes": len(seeds),
        "cost_definition": "negative per-vehicle return incl. failure penalty, mean over vehicles",
        "wall_time_s": time.time() - t0,
        **meta,
        "policies": {
            k: {kk: vv for kk, vv in v.items() if not kk.startswith("trace_")}
            for k, v in policies.items()
        },
    }
    base = policies["analytic"]["mean_cost"]
    for v in result["policies"].values():
        v["cost_vs_analytic"] = v["mean_cost"] / base - 1.0 if base else None
    if "analytic_tuned" in policies:
        bt = policies["analytic_tuned"]["mean_cost"]
        for v in result["policies"].values():
            v["cost_vs_analytic_tuned"] = v["mean_cost"] / bt - 1.0 if bt else None
    return policies, result


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "evaluate",
        help="compare the analytic law, its tuned variant and RL agents on the same seeds",
        description=(
            "Run the paper-gain analytic law, analytic_tuned (if agents/tuned/<scenario>.json "
            "or --tuned exists), the residual agent and optionally a direct agent on the same "
            "seeds seed0 … seed0+episodes−1; print a table, write JSON and plots. With "
            "--suite: the same for every scenario of an evaluation suite, plus a summary."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--agent", metavar="DIR", default=None, help="residual agent directory")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--scenario", default=None, metavar="NAME",
                     help="one scenario (default: paper_disturbed_v0)")  # fmt: skip
    src.add_argument("--suite", default=None, metavar="NAME|FILE",
                     help="an evaluation suite, e.g. heldout_v0 (envs/suites/)")  # fmt: skip
    src.add_argument("--selection", default=None, metavar="DIST",
                     help="score --agent on the model-selection draws of distribution DIST "
                     "(e.g. mixed_v1) as training does: mean cost / base-law cost - 1 over "
                     "--draws draws, episode seeds 10000, 10001 (--seed0, --episodes)")  # fmt: skip
    p.add_argument("--draws", type=positive_int, default=None,
                   help="--selection: number of selection draws (default 40)")  # fmt: skip
    p.add_argument("--episodes", type=positive_int, default=None,
                   help="episodes (default 20; suite: the suite's value, per stochastic "
                   "scenario)")  # fmt: skip
    p.add_argument("--seed0", type=nonneg_int, default=None,
                   help="first episode seed, an integer >= 0 (default 1000; suite: the suite's "
                   "value; --selection: 10000)")  # fmt: skip
    p.add_argument("--json", metavar="OUT", default=None, help="output JSON path")
    p.add_argument("--direct-agent", metavar="PATH", default=None, help="direct-mode agent")
    p.add_argument("--tuned", metavar="FILE", default=None,
                   help="tuned gains JSON (default: agents/tuned/<scenario>.json; suite: "
                   "the suite's file; --selection: the law the score compares with, "
                   "default the agent's own base gains)")  # fmt: skip
    p.add_argument("--duration", type=positive_float, default=None, help="override duration, s")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots beside --json")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (--suite: per scenario; --selection: per draw)")  # fmt: skip
    p.set_defaults(handler=_run)
    return p


def _load_agents(args) -> dict[str, tuple[Any, dict, str]]:
    from uuv_marl.errors import CLIError

    agents = {}
    for name, path, mode in (
        ("residual", args.agent, "residual"),
        ("direct", args.direct_agent, "direct"),
    ):
        if path is None:
            continue
        if not os.path.exists(path):
            raise CLIError(f"agent not found: {path}")
        fn, info = load_agent(path)
        agents[name] = (fn, info, mode)
    return agents


def _check_args(args) -> None:
    from uuv_marl.errors import CLIError

    if args.tuned and not os.path.exists(args.tuned):
        raise CLIError(f"--tuned: file not found: {args.tuned}")


def _write_json(path: str, result: dict) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    print(f"wrote {path}")


def _run(args: argparse.Namespace) -> int:
    from uuv_marl.scenario import load_scenario

    _check_args(args)
    if args.draws is not None and args.selection is None:
        from uuv_marl.errors import CLIError

        raise CLIError("--draws belongs to --selection")
    if args.suite is not None:
        return _run_suite(args)
    if args.selection is not None:
        return _run_selection(args)
    sc = load_scenario(args.scenario or "paper_disturbed_v0")
    if args.duration is not None:
        sc = sc.replace(**{"sim.duration": float(args.duration)})
    seed0 = 1000 if args.seed0 is None else args.seed0
    seeds = list(range(seed0, seed0 + (args.episodes or 20)))
    from uuv_marl.rl.agent_files import tuned_gains_file

    # --tuned, else the file the agent directory records, else the bundled one (never cwd)
    tuned_file = tuned_gains_file(sc.name, args.tuned, args.agent)
    tuned_path = None if tuned_file is None else str(tuned_file)
    tuned = None
    if tuned_path is not None:
        with open(tuned_path) as f:
            tuned = json.load(f)
    agents = _load_agents(args)
    print(f"{sc.name}: {len(seeds)} episodes, seeds {seeds[0]}…{seeds[-1]}", file=sys.stderr)
    policies, result = evaluate_scenario(sc, seeds, agents, tuned)
    if tuned is not None:
        result = {**result, "tuned_file": tuned_path}
    print(format_table(policies))
    if args.json:
        _write_json(args.json, result)
        if not args.no_plots:
            prefix = os.path.splitext(args.json)[0]
            for p in write_plots(policies, prefix, sc.name):
                print(f"wrote {p}")
    return 0


def _run_selection(args: argparse.Namespace) -> int:
    from uuv_marl.errors import CLIError
    from uuv_marl.rl import selection as S

    if args.agent is None:
        raise CLIError("--selection needs --agent DIR")
    for flag in ("direct_agent", "duration"):
        if getattr(args, flag) is not None:
            raise CLIError(f"--{flag.replace('_', '-')} is not supported with --selection")
    fn, info, _ = _load_agents(args)["residual"]
    reference = None
    if args.tuned is not None:
        with open(args.tuned) as f:
            reference = json.load(f)
    seed0 = S.DEFAULT_EPISODE_SEEDS[0] if args.seed0 is None else int(args.seed0)
    n_ep = len(S.DEFAULT_EPISODE_SEEDS) if args.episodes is None else int(args.episodes)
    try:
        rec = S.score_agent(
            (fn, info),
            args.selection,
            n_draws=args.draws or S.DEFAULT_DRAWS,
            episode_seeds=tuple(range(seed0, seed0 + n_ep)),
            reference=reference,
            progress=not args.no_progress,
        )
    except ValueError as exc:
        raise CLIError(str(exc)) from exc
    rec = {"agent": args.agent, **rec}
    if args.tuned is not None:
        rec["reference_file"] = args.tuned
    print(S.format_score(rec))
    if args.json:
        _write_json(args.json, rec)
    return 0


def _run_suite(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from uuv_marl.errors import CLIError
    from uuv_marl.rl.suite import format_summary, load_suite, summarize

    suite = load_suite(args.suite)
    if args.seed0 is not None:
        suite = dataclasses.replace(suite, episode_seed0=int(args.seed0))
    tuned_path = args.tuned or suite.tuned_path()
    if not os.path.exists(tuned_path):
        raise CLIError(f"suite {suite.name}: tuned gains file not found: {tuned_path}")
    with open(tuned_path) as f:
        tuned = json.load(f)
    agents = _load_agents(args)
    entries = suite.entries(args.episodes)
    t0, c0 = time.time(), time.process_time()
    scenarios: dict[str, dict] = {}
    bar = tqdm(entries, desc=f"suite {suite.name}", unit="scenario", disable=args.no_progress)
    for e in bar:
        sc = e.scenario
        bar.set_postfix_str(sc.name)
        if args.duration is not None:
            sc = sc.replace(**{"sim.duration": float(args.duration)})
        _, rep = evaluate_scenario(sc, list(e.seeds), agents, tuned, traces=False)
        rep.update(kind=e.kind, deterministic=e.deterministic, source=e.source)
        rep["description"] = sc.description
        scenarios[sc.name] = rep
    bar.close()
    result: dict[str, Any] = {
        "suite": suite.name,
        "suite_version": suite.version,
        "suite_file": suite.source,
        "tuned_file": tuned_path,
        "tuned_gains": tuned.get("gains"),
        "episodes_per_stochastic_scenario": args.episodes or suite.episodes,
        "episodes_per_deterministic_scenario": 1,
        "episode_seed0": suite.episode_seed0,
        "duration_override_s": args.duration,
        "wall_time_s": None,
        "cpu_time_s": None,
        "agents": {
            k: {
                **{kk: vv for kk, vv in v[1].items() if kk != "base_gains"},
                "base_gains": (v[1].get("base_gains") or {}).get("gains"),
            }
            for k, v in agents.items()
        },
        "scenarios": scenarios,
    }
    if "residual" in agents:
        result["summary"] = summarize(scenarios)
    result["wall_time_s"] = time.time() - t0
    result["cpu_time_s"] = time.process_time() - c0
    _print_suite(scenarios)
    if "summary" in result:
        print()
        print(format_summary(result["summary"]))
    print(
        f"suite {suite.name}: {len(scenarios)} scenarios in {result['wall_time_s']:.0f} s "
        f"wall ({result['cpu_time_s']:.0f} s CPU)"
    )
    if args.json:
        _write_json(args.json, result)
        if not args.no_plots and "summary" in result:
            png = write_suite_plot(
                {"residual": result}, os.path.splitext(args.json)[0] + "_vs_tuned.png"
            )
            print(f"wrote {png}")
    return 0


def _print_suite(scenarios: dict[str, dict]) -> None:
    names = list(scenarios)
    w = max(len(n) for n in names)
    pols = [
        p
        for p in ("analytic", "analytic_tuned", "residual")
        if p in scenarios[names[0]]["policies"]
    ]
    print(f"{'scenario':<{w}}  kind       eps  " + "  ".join(f"{p + ' cost':>20}" for p in pols)
          + "  residual ss |y1|,|z1| [m]  fail a/t/r")  # fmt: skip
    for n in names:
        r = scenarios[n]
        P = r["policies"]
        costs = "  ".join(f"{P[p]['mean_cost']:>20.4g}" for p in pols)
        ss = "n/a"
        if "residual" in P:
            y, z = P["residual"]["ss_abs_cross_track_m"], P["residual"]["ss_abs_vertical_m"]
            ss = "n/a" if y is None or z is None else f"{y:.3g}, {z:.3g}"
        fails = "/".join(f"{P[p]['failure_rate']:.2f}" for p in pols)
        print(f"{n:<{w}}  {r['kind']:<9}  {r['episodes']:>3}  {costs}  {ss:>26}  {fails}")
