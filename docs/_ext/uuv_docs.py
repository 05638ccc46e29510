"""Sphinx directives that generate reference tables from the code at build time.

- ``.. uuv-obs-table::`` — the observation table, from
  :data:`uuv_marl.envs.observation.OBS_LAYOUT`;
- ``.. uuv-scenario-reference::`` — every table and key of a scenario file, from the
  validation specs of :mod:`uuv_marl.scenario` (the table specs) and the path-kind registry
  (:func:`uuv_marl.paths.registry.path_kinds`: each kind's spec, docs line and minimal
  example); the "allowed" column is the message the validator gives for a bad value;
- ``.. uuv-cli-reference::`` — ``--help`` of every ``uuv-marl`` sub-command, from the
  argparse parsers of :mod:`uuv_marl.cli` (including commands registered in other modules).

If the code these read changes shape, the build fails (``-W``) instead of showing stale text.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import re
from contextlib import redirect_stderr, redirect_stdout
from typing import Any

from docutils import nodes
from docutils.parsers.rst import Directive, directives

# ------------------------------------------------------------------------------ helpers

#: An inline literal ``...`` of a docstring.
_LITERAL = re.compile(r"(``.*?``)")


def _row(cells: list[str]):
    row = nodes.row()
    for c in cells:
        entry = nodes.entry()
        entry += nodes.paragraph(text=c)
        row += entry
    return row


def _inline(para, text: str) -> None:
    """``text`` into ``para``, its ``...`` parts as inline literals."""
    for k, part in enumerate(_LITERAL.split(text)):
        if k % 2:
            para += nodes.literal(text=part[2:-2])
        elif part:
            para += nodes.Text(part)


def _literal_row(cells: list[tuple[str, Any]]):
    """One row; per cell (text, True) is a literal, (text, "inline") text with ``...``
    literals, (text, False) plain text."""
    row = nodes.row()
    for text, literal in cells:
        entry = nodes.entry()
        para = nodes.paragraph()
        if literal == "inline":
            _inline(para, text)
        else:
            para += nodes.literal(text=text) if literal else nodes.Text(text)
        entry += para
        row += entry
    return row


def _mixed_table(headers: list[str], rows: list[list[tuple[str, bool]]], widths: list[int]):
    table = nodes.table()
    tgroup = nodes.tgroup(cols=len(headers))
    table += tgroup
    for w in widths:
        tgroup += nodes.colspec(colwidth=w)
    thead = nodes.thead()
    tgroup += thead
    thead += _row(headers)
    tbody = nodes.tbody()
    tgroup += tbody
    for r in rows:
        tbody += _literal_row(r)
    return table


# ------------------------------------------------------------------------ observation


class ObsTable(Directive):
    """The observation of one vehicle, one row per :data:`OBS_LAYOUT` entry."""

    has_content = False

    def run(self):
        from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM, obs_rows

        rows = [
            [(i, False), (names, True), (sym, False), (defn, False), (unit, False), (sc, False)]
            for i, names, sym, defn, unit, sc in obs_rows()
        ]
        table = _mixed_table(
            ["index", "names (OBS_NAMES)", "symbol", "definition", "unit", "scale"],
            rows,
            [6, 22, 16, 40, 8, 8],
        )
        note = nodes.paragraph(
            text=(
                f"{OBS_DIM} entries, float32.  Each entry is multiplied by its scale and "
                f"clipped to [−{OBS_CLIP:g}, {OBS_CLIP:g}]; non-finite values become 0."
            )
        )
        return [table, note]


# --------------------------------------------------------------------------- scenario

_PROBES: tuple[Any, ...] = ("\0?", -1e300, -1, [], [[]], [0.0, 0.0, 0.0], 0.5, True)


def _allowed(parse, fld: str) -> str:
    """What a validator accepts, in its own words: the distinct messages it raises for a
    set of bad probe values (an unconstrained number accepts every numeric probe)."""
    from uuv_marl.scenario import ScenarioError

    msgs: list[str] = []
    for probe in _PROBES:
        try:
            parse(probe, fld)
        except ScenarioError as exc:
            m = str(exc)
            m = m.split(": ", 1)[1] if m.startswith(fld + ":") else m
            m = m.split(", got", 1)[0].strip()
            if m not in msgs:
                msgs.append(m)
    return "; ".join(msgs) if msgs else "any value"


def _fmt_default(d: Any) -> str:
    from uuv_marl import scenario as S

    if d is S._REQUIRED:
        return "required"
    if d is None:
        return "false (= none)"
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, float):
        return f"{d:g}"
    if isinstance(d, tuple):
        return "[" + ", ".join(_fmt_default(x) for x in d) + "]"
    return repr(d)


def _field_docs(cls: type | None) -> dict[str, str]:
    """``#:`` comments of a dataclass's fields (what autodoc reads), by field name, and the
    docstrings of its properties (``Coordination.neighbours``)."""
    if cls is None or not dataclasses.is_dataclass(cls):
        return {}
    from sphinx.pycode import ModuleAnalyzer

    out = {}
    try:
        an = ModuleAnalyzer.for_module(cls.__module__)
        docs = an.find_attr_docs()
    except Exception:  # pragma: no cover - source not available
        docs = {}
    for (scope, name), lines in docs.items():
        if scope == cls.__qualname__:
            out[name] = " ".join(x.strip() for x in lines if x.strip())
    for name, attr in vars(cls).items():
        if isinstance(attr, property) and attr.__doc__:
            out.setdefault(name, " ".join(attr.__doc__.split()))
    return out


def _spec_table(
    spec: dict,
    prefix: str,
    cls: type | None = None,
    docs: dict[str, str] | None = None,
    missing: list[str] | None = None,
):
    """key / default / allowed / meaning.  The meaning of a key is its entry in ``docs``,
    else the ``#:`` comment of the field of ``cls``; keys without one are appended to
    ``missing`` (the directive then fails the build)."""
    docs = {**_field_docs(cls), **(docs or {})}
    rows = []
    for key, (parse, default) in spec.items():
        fld = f"{prefix}.{key}" if prefix else key
        meaning = docs.get(key, "")
        if not meaning and missing is not None:
            missing.append(fld)
        rows.append(
            [
                (key, True),
                (_fmt_default(default), False),
                (_allowed(parse, fld), False),
                (meaning, "inline"),
            ]
        )
    return _mixed_table(["key", "default", "allowed", "meaning"], rows, [14, 10, 26, 40])


def _key_table(keys, defaults: dict[str, str], docs: dict[str, str], prefix: str, missing):
    """key / default / meaning, for the tables without a validation spec (their checks
    are spelled out in the text next to them)."""
    rows = []
    for key in keys:
        meaning = docs.get(key, "")
        if not meaning:
            missing.append(f"{prefix}.{key}" if prefix else key)
        rows.append([(key, True), (defaults.get(key, "required"), False), (meaning, "inline")])
    return _mixed_table(["key", "default", "meaning"], rows, [14, 16, 50])


def _dataclass_defaults(cls) -> dict[str, str]:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = _fmt_default(f.default)
    return out


def _section(title: str, ident: str, *body):
    sec = nodes.section(ids=[ident])
    sec += nodes.title(text=title)
    for b in body:
        if b is not None:
            sec += b
    return sec


def _doc_para(obj) -> nodes.paragraph | None:
    """The first paragraph of ``obj``'s docstring, with inline literals kept."""
    doc = (getattr(obj, "__doc__", None) or "").strip()
    if not doc or doc.startswith(obj.__name__ + "("):  # dataclass default repr doc
        return None
    para = nodes.paragraph()
    _inline(para, " ".join(doc.split("\n\n")[0].split()))
    return para


class ScenarioReference(Directive):
    """Every table and key of a scenario TOML file, from the validation specs."""

    has_content = False
    option_spec = {"level": directives.unchanged}

    def run(self):
        from uuv_marl import scenario as S
        from uuv_marl.paths.registry import path_kinds
        from uuv_marl.scenario import schema
        from uuv_marl.scenario.toml_writer import _toml_value

        missing: list[str] = []  # keys without a meaning: the build fails
        scenario_docs = _field_docs(S.Scenario)
        out = []
        top = nodes.paragraph()
        top += nodes.Text("Top-level keys: ")
        for k, key in enumerate(S._TOP_KEYS):
            if k:
                top += nodes.Text(", ")
            top += nodes.literal(text=key)
        top += nodes.Text(".  Any other key is an error naming the key and the allowed ones.")
        out.append(top)
        out.append(
            _key_table(
                ["name", "version", "description"],
                {"name": "the file name", "version": "0", "description": '""'},
                scenario_docs,
                "",
                missing,
            )
        )

        out.append(
            _section(
                "[sim]",
                "scenario-sim",
                nodes.paragraph(text="Integration step, episode duration and parameter set."),
                _spec_table(S._SIM_SPEC, "sim", S.Scenario, missing=missing),
            )
        )
        out.append(
            _section(
                "[controller]",
                "scenario-controller",
                _doc_para(S.ControllerGains),
                _spec_table(S._CONTROLLER_SPEC, "controller", S.ControllerGains, missing=missing),
            )
        )
        out.append(
            _section(
                "[coordination]",
                "scenario-coordination",
                _doc_para(S.Coordination),
                _key_table(
                    schema._COORDINATION_KEYS,
                    {"adjacency": "one of the two", "neighbours": "one of the two"},
                    _field_docs(S.Coordination),
                    "coordination",
                    missing,
                ),
                nodes.paragraph(
                    text=(
                        "The graph is given either as adjacency (n × n of 0/1, zero diagonal) "
                        "or as neighbours (one list of 0-based vehicle indices per vehicle); "
                        "K has one positive entry per vehicle.  Graphs that are not strongly "
                        "connected are rejected."
                    )
                ),
            )
        )
        dist = []
        for key, (cls, spec) in S._DISTURBANCE_SPECS.items():
            dist.append(
                _section(
                    f"[disturbances.{key}]",
                    f"scenario-disturbances-{key}",
                    _doc_para(cls),
                    _spec_table(spec, f"disturbances.{key}", cls, missing=missing),
                )
            )
        out.append(_section("[disturbances]", "scenario-disturbances", *dist))
        out.append(
            _section(
                "[reward]",
                "scenario-reward",
                _doc_para(S.RewardWeights),
                _spec_table(S._REWARD_SPEC, "reward", S.RewardWeights, missing=missing),
            )
        )
        out.append(
            _section(
                "[episode]",
                "scenario-episode",
                _doc_para(S.EpisodeSpec),
                _spec_table(S._EPISODE_SPEC, "episode", S.EpisodeSpec, missing=missing),
            )
        )
        kinds = []
        for kind in path_kinds().values():  # spec, class and docs line of each kind's module
            example = nodes.paragraph()
            example += nodes.Text("Minimal example: ")
            example += nodes.literal(
                text="path = " + _toml_value({"kind": kind.name, **kind.example})
            )
            key_docs = getattr(kind, "key_docs", None) or schema._PATH_KEY_DOCS.get(kind.name, {})
            kinds.append(
                _section(
                    f'path kind "{kind.name}"',
                    f"path-kind-{kind.name}",
                    nodes.paragraph(text=kind.doc.replace("`", "")),
                    _spec_table(
                        kind.spec,
                        f"vehicles[i].path.{kind.name}",
                        docs=dict(key_docs),
                        missing=missing,
                    ),
                    example,
                )
            )
        out.append(
            _section(
                "[[vehicles]]",
                "scenario-vehicles",
                _doc_para(S.VehicleSpec),
                _key_table(
                    S._VEHICLE_KEYS,
                    _dataclass_defaults(S.VehicleSpec),
                    _field_docs(S.VehicleSpec),
                    "vehicles[i]",
                    missing,
                ),
                nodes.paragraph(
                    text=(
                        "path is an inline table with kind = one of "
                        + ", ".join(path_kinds())
                        + " and that kind's keys:"
                    )
                ),
                *kinds,
            )
        )
        if missing:
            raise self.error(
                "scenario keys without a meaning (add a #: comment to the field in "
                "uuv_marl/scenario/types.py or core.py, or an entry to "
                "uuv_marl.scenario.schema._PATH_KEY_DOCS): " + ", ".join(missing)
            )
        return out


# -------------------------------------------------------------------------------- CLI


def _subparser(name: str) -> argparse.ArgumentParser:
    from uuv_marl.cli import build_parser

    parser = build_parser([name])
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[name]
    raise RuntimeError("uuv_marl.cli.build_parser has no sub-commands")


def _help(parser: argparse.ArgumentParser) -> str:
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "88"
    try:
        buf = io.StringIO()
        with redirect_stdout(buf), redirect_stderr(io.StringIO()):
            parser.print_help()
        return buf.getvalue()
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


class CliReference(Directive):
    """``uuv-marl --help`` and ``uuv-marl COMMAND --help`` for every registered command."""

    has_content = False

    def run(self):
        from uuv_marl.cli import COMMANDS, build_parser

        out = [
            _section(
                "uuv-marl",
                "cli-main",
                nodes.literal_block(text=_help(build_parser([])), language="text"),
            )
        ]
        for cmd in COMMANDS:
            out.append(
                _section(
                    f"uuv-marl {cmd.name}",
                    f"cli-{cmd.name}",
                    nodes.paragraph(text=cmd.help[:1].upper() + cmd.help[1:] + "."),
                    nodes.literal_block(text=_help(_subparser(cmd.name)), language="text"),
                )
            )
        return out


# ------------------------------------------------------------------------ parameters


class ParamTable(Directive):
    """Every field of :class:`uuv_marl.params.VehicleParams` in each named parameter set,
    with the entries that differ from the default set marked."""

    has_content = False

    def run(self):
        from uuv_marl.params import PARAM_SETS, VehicleParams

        names = list(PARAM_SETS)
        base = PARAM_SETS[names[0]]
        rows = []
        for f in dataclasses.fields(VehicleParams):
            vals = [getattr(PARAM_SETS[n], f.name) for n in names]
            differs = any(v != getattr(base, f.name) for v in vals)
            rows.append(
                [(f.name, True)]
                + [(f"{v:g}", False) for v in vals]
                + [("differs" if differs else "", False)]
            )
        return [
            _mixed_table(
                ["field", *(f'"{n}"' for n in names), ""], rows, [12] + [12] * len(names) + [8]
            )
        ]


class RewardTable(Directive):
    """The reward terms (``TERM_NAMES``) with their default weights (``RewardWeights``)."""

    has_content = False

    def run(self):
        from uuv_marl.envs.reward import TERM_NAMES
        from uuv_marl.scenario import RewardWeights

        w = RewardWeights()
        rows = [
            [(t, True), (f"reward.{t}", True), (f"{getattr(w, t):g}", False)] for t in TERM_NAMES
        ]
        return [_mixed_table(["term", "weight key", "default weight"], rows, [14, 20, 12])]


# ----------------------------------------------------------------------- performance


#: (label, getter, format, target) rows of the performance table; the getters read the
#: JSON report that ``uuv-marl bench --json`` writes.
def _g(*keys):
    def get(d):
        for k in keys:
            if not isinstance(d, dict) or k not in d or d[k] is None:
                return None
            d = d[k]
        return d

    return get


_SIZES = ("1", "64", "1024", "4096")


def _many(prefix, scale, fmt, sizes=_SIZES):
    def get(d):
        if sizes is None:
            v = _g(prefix)(d)
            return None if v is None else fmt.format(v * scale)
        vals = [_g(prefix, k)(d) for k in sizes]
        if all(v is None for v in vals):
            return None
        return " / ".join("—" if v is None else fmt.format(v * scale) for v in vals)

    return get


_BENCH_ROWS = (
    ("PettingZoo parallel env, paper_v0, residual, dict API (B = 1), env-steps/s",
     _g("parallel_env_steps_per_s"), "{:,.0f}", ""),
    ("MPE2 simple_spread_v3, N = 5, env-steps/s", _g("mpe2_env_steps_per_s"), "{:,.0f}", ""),
    ("ratio vs MPE2", _g("ratio_vs_mpe2"), "{:.1f}×", "≥ 20×"),
    ("SB3 VecEnv, 1 / 64 / 1024 / 4096 envs × 5 vehicles, M agent-steps/s",
     _many("batched_agent_steps_per_s", 1e-6, "{:.2f}"), None, ""),
    ("VMAS simple_spread, 5 agents, 4096 envs, CPU, M agent-steps/s",
     _many("vmas_agent_steps_per_s", 1e-6, "{:.2f}", sizes=None), None, ""),
    ("ratio vs VMAS at 4096 envs", _g("ratio_vs_vmas"), "{:.1f}×", "≥ 2×"),
    ("bare RK4 (dynamics.rk4_batch), 1 / 64 / 1024 / 4096 × 5, M vehicle-steps/s",
     _many("rk4_ceiling_vehicle_steps_per_s", 1e-6, "{:.2f}"), None, ""),
    ("VecEnv / RK4 ceiling, 1 / 64 / 1024 / 4096", _many("ratio_vs_rk4_ceiling", 1.0, "{:.2f}"),
     None, "≥ 0.30 at 4096"),
    ("SB3 PPO on paper_disturbed_v0: share of learn() time in the env", _g("ppo_env_share"),
     "{:.1%}", "≤ 5 %"),
    ("import → first reset() in a fresh process (warm numba cache), s", _g("first_reset_s"),
     "{:.2f}", "≤ 3 s"),
)  # fmt: skip


class BenchTable(Directive):
    """The recorded ``uuv-marl bench`` reports (``baselines/bench/*.json``), one column each."""

    has_content = False

    def run(self):
        import json
        from pathlib import Path

        root = Path(__file__).resolve().parents[2]
        files = sorted((root / "baselines" / "bench").glob("*.json"))
        if not files:
            raise self.error("no bench reports in baselines/bench/")
        reports = [json.loads(f.read_text()) for f in files]
        rows = []
        for label, get, fmt, target in _BENCH_ROWS:
            cells = []
            for r in reports:
                v = get(r)
                if v is None:
                    cells.append(("—", False))
                elif fmt is None:
                    cells.append((str(v), False))
                elif isinstance(v, float) and "," in fmt:
                    cells.append((fmt.format(v).replace(",", " "), False))
                else:
                    cells.append((fmt.format(v), False))
            rows.append([(label, False), *cells, (target, False)])
        machine = reports[-1].get("machine", {})
        desc = ", ".join(
            f"{k} {machine[k]}"
            for k in ("cpu", "cores", "python", "numba", "numpy", "torch", "stable-baselines3")
            if k in machine
        )
        note = nodes.paragraph(text=f"Machine of the last report: {desc}." if desc else "")
        table = _mixed_table(
            ["measurement", *(f.stem for f in files), "target"],
            rows,
            [40] + [16] * len(files) + [10],
        )
        return [table, note]


# ------------------------------------------------------------------------ docstrings


def _escape_bars(app, what, name, obj, options, lines):
    """The code's docstrings write absolute values as |x|, which reST reads as a
    substitution reference; escape every bar outside inline literals and tables."""
    for k, line in enumerate(lines):
        if line.lstrip().startswith(("|", "+")) or "|" not in line:
            continue
        parts = _LITERAL.split(line)
        lines[k] = "".join(p if p.startswith("``") else p.replace("|", r"\|") for p in parts)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
    app.add_directive("uuv-bench-table", BenchTable)
    app.add_directive("uuv-param-table", ParamTable)
    app.add_directive("uuv-reward-table", RewardTable)
    app.add_directive("uuv-obs-table", ObsTable)
    app.add_directive("uuv-scenario-reference", ScenarioReference)
    app.add_directive("uuv-cli-reference", CliReference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
