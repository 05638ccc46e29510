"""Evaluation suites (``envs/suites/<name>.toml``) and their summary against the targets.

A suite lists bundled scenarios and draws of a scenario distribution (from the ``heldout``
seed range), the number of episodes per stochastic scenario and the ``analytic_tuned``
gains file used for every scenario.  ``uuv-marl evaluate --suite NAME`` runs it
(:mod:`uuv_marl.rl.evaluate`); this module holds the data side and the arithmetic:

- :func:`load_suite` → :class:`Suite`; :meth:`Suite.entries` → the scenarios with their
  episode seeds (1 episode for deterministic scenarios) and clean/disturbed class;
- :func:`summarize` → the ``summary`` dict of the suite JSON (keys :data:`SUMMARY_KEYS`,
  targets :data:`TARGETS`); :func:`format_summary` prints values next to the targets.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uuv_marl.scenario import Scenario, ScenarioError, _scenario_dirs, load_scenario, tomllib

__all__ = [
    "Suite",
    "SuiteEntry",
    "load_suite",
    "list_suites",
    "summarize",
    "format_summary",
    "SUMMARY_KEYS",
    "TARGETS",
]

#: summary key -> target upper bound (every target is "value <= bound")
TARGETS: dict[str, float] = {
    "disturbed_cost_vs_analytic": -0.70,
    "disturbed_cost_vs_tuned": -0.30,
    "worst_disturbed_cost_vs_tuned": 0.0,
    "max_clean_ss_abs_m": 0.05,
    "max_clean_cost_vs_analytic": 0.05,
    "max_failure_rate_excess": 0.0,
    "max_disturbed_ss_excess_m": 0.0,
}
SUMMARY_KEYS = tuple(TARGETS)
_SUMMARY_DOC = {
    "disturbed_cost_vs_analytic": "mean over disturbed scenarios of residual/analytic cost - 1",
    "disturbed_cost_vs_tuned": "mean over disturbed scenarios of residual/analytic_tuned cost - 1",
    "worst_disturbed_cost_vs_tuned": "max over disturbed scenarios of residual/tuned cost - 1",
    "max_clean_ss_abs_m": "max over clean scenarios of the residual's larger ss_abs (y1, z1)",
    "max_clean_cost_vs_analytic": "max over clean scenarios of residual/analytic cost - 1",
    "max_failure_rate_excess": "max over scenarios of residual - analytic_tuned failure rate",
    "max_disturbed_ss_excess_m": "max over disturbed scenarios, both axes, residual - tuned ss_abs",
}
_SS = ("ss_abs_cross_track_m", "ss_abs_vertical_m")


class SuiteError(ScenarioError):
    """Invalid suite file; ``field`` is the dotted key."""


@dataclass(frozen=True)
class SuiteEntry:
    scenario: Scenario
    seeds: tuple[int, ...]
    kind: str  # "clean" | "disturbed"
    deterministic: bool
    source: str  # "bundled" | "<distribution> draw <seed>"


@dataclass(frozen=True)
class Suite:
    name: str
    version: int
    description: str
    tuned: str
    episodes: int
    episode_seed0: int
    bundled: tuple[str, ...]
    distribution: str | None
    draw_seeds: tuple[int, ...]
    source: str = ""

    def entries(self, episodes: int | None = None) -> list[SuiteEntry]:
        """The suite's scenarios in order (bundled first), with seeds and class."""
        from uuv_marl.distribution import is_clean, is_deterministic, load_distribution

        n_ep = self.episodes if episodes is None else int(episodes)
        out: list[SuiteEntry] = []
        scs: list[tuple[Scenario, str]] = [(load_scenario(n), "bundled") for n in self.bundled]
        if self.distribution is not None:
            dist = load_distribution(self.distribution)
            scs += [(dist.sample(s), f"{dist.name} draw {s}") for s in self.draw_seeds]
        for sc, src in scs:
            det = is_deterministic(sc)
            k = 1 if det else n_ep
            out.append(
                SuiteEntry(
                    scenario=sc,
                    seeds=tuple(range(self.episode_seed0, self.episode_seed0 + k)),
                    kind="clean" if is_clean(sc) else "disturbed",
                    deterministic=det,
                    source=src,
                )
            )
        return out

    def tuned_path(self) -> str:
        """The tuned-gains file, never resolved against the cwd: an absolute path as given;
        ``agents/tuned/<name>.json`` through the bundled agent data
        (:func:`uuv_marl.rl.agent_files.bundled_tuned_file`); any other relative path
        against the repository root (the directory above the package)."""
        from uuv_marl.rl.agent_files import bundled_tuned_file

        if os.path.isabs(self.tuned):
            return self.tuned
        parts = Path(self.tuned).parts
        if len(parts) == 3 and parts[:2] == ("agents", "tuned"):
            return str(bundled_tuned_file(Path(parts[2]).stem))
        return str(Path(__file__).resolve().parents[2] / self.tuned)


def _suite_dirs() -> list[Path]:
    return [d / "suites" for d in _scenario_dirs() if (d / "suites").is_dir()]


def list_suites() -> list[str]:
    """Names of the bundled suites (``envs/suites/*.toml``)."""
    return sorted({p.stem for d in _suite_dirs() for p in d.glob("*.toml")})


def load_suite(name_or_path: str | os.PathLike[str]) -> Suite:
    """Load a bundled suite by name (``"heldout_v0"``) or a ``.toml`` file by path."""
    s = os.fspath(name_or_path)
    if s.endswith(".toml") or os.sep in s:
        path = Path(s)
        if not path.is_file():
            raise FileNotFoundError(f"suite file not found: {s}")
    else:
        cands = [d / f"{s}.toml" for d in _suite_dirs() if (d / f"{s}.toml").is_file()]
        if not cands:
            raise SuiteError(
                "suite", f"unknown suite {s!r}; bundled suites: {', '.join(list_suites())}"
            )
        path = cands[0]
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise SuiteError("", f"{path}: invalid TOML: {exc}") from exc
    return suite_from_dict(data, source=str(path))


def suite_from_dict(data: Mapping[str, Any], source: str = "") -> Suite:
    """Validate a TOML-shaped mapping (see ``envs/suites/heldout_v0.toml``) → :class:`Suite`."""
    from uuv_marl.distribution import check_seeds

    if not isinstance(data.get("suite"), Mapping):
        raise SuiteError("suite", "required table [suite] is missing")
    d = data["suite"]
    allowed = ("name", "version", "description", "tuned", "episodes", "episode_seed0",
               "bundled", "generated")  # fmt: skip
    for k in d:
        if k not in allowed:
            raise SuiteError(f"suite.{k}", f"unknown key {k!r}; allowed keys: {', '.join(allowed)}")
    for k in ("name", "tuned", "episodes"):
        if k not in d:
            raise SuiteError(f"suite.{k}", "required key is missing")

    def _int(key: str, lo: int) -> int:
        v = d.get(key, 0)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise SuiteError(f"suite.{key}", f"must be an integer >= {lo}, got {v!r}")
        return v

    bundled = d.get("bundled", [])
    if not isinstance(bundled, list) or not all(isinstance(x, str) for x in bundled):
        raise SuiteError("suite.bundled", f"expected a list of scenario names, got {bundled!r}")
    dist, seeds = None, ()
    if "generated" in d:
        g = d["generated"]
        for k in ("distribution", "seed0", "count"):
            if k not in g:
                raise SuiteError(f"suite.generated.{k}", "required key is missing")
        dist = str(g["distribution"])
        s0, cnt = g["seed0"], g["count"]
        if isinstance(cnt, bool) or not isinstance(cnt, int) or cnt < 1:
            raise SuiteError("suite.generated.count", f"must be an integer >= 1, got {cnt!r}")
        try:
            seeds = tuple(check_seeds(range(int(s0), int(s0) + cnt), "heldout"))
        except ValueError as exc:
            raise SuiteError("suite.generated.seed0", str(exc)) from exc
    return Suite(
        name=str(d["name"]),
        version=_int("version", 0),
        description=str(d.get("description", "")),
        tuned=str(d["tuned"]),
        episodes=_int("episodes", 1),
        episode_seed0=_int("episode_seed0", 0),
        bundled=tuple(bundled),
        distribution=dist,
        draw_seeds=seeds,
        source=source,
    )


# --------------------------------------------------------------------------------------
# Summary
# --------------------------------------------------------------------------------------


def cost_ratio(a: float, b: float) -> float:
    """a / b − 1, the relative cost the summary keys use (NaN for b = 0)."""
    return a / b - 1.0 if b else math.nan


def _max(xs: Sequence[float]) -> float | None:
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    return max(xs) if xs else None


def _mean(xs: Sequence[float]) -> float | None:
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    return sum(xs) / len(xs) if xs else None


def summarize(scenarios: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The suite summary from per-scenario reports ``{name: {"kind": "clean"|"disturbed",
    "policies": {"analytic": m, "analytic_tuned": m, "residual": m}}}`` (m: metrics with
    ``mean_cost``, ``failure_rate``, ``ss_abs_cross_track_m``, ``ss_abs_vertical_m``).

    Returns the :data:`SUMMARY_KEYS` (None when no scenario qualifies), the counts, and
    ``ss_missing``: scenarios where a steady-state value is None (no episode survived past
    60 s) and which the ss keys therefore skip."""
    dist_an, dist_tu, clean_ss, clean_an, fail_ex, dist_ss = [], [], [], [], [], []
    missing: list[str] = []
    n_clean = n_dist = 0
    for name, rep in scenarios.items():
        pol = rep["policies"]
        res, an = pol["residual"], pol["analytic"]
        tu = pol.get("analytic_tuned")
        if tu is None:
            raise ValueError(f"scenario {name}: no analytic_tuned policy in the report")
        fail_ex.append(res["failure_rate"] - tu["failure_rate"])
        ss_r = [res.get(k) for k in _SS]
        ss_t = [tu.get(k) for k in _SS]
        if rep["kind"] == "clean":
            n_clean += 1
            clean_an.append(cost_ratio(res["mean_cost"], an["mean_cost"]))
            if None in ss_r:
                missing.append(name)
            else:
                clean_ss.append(max(ss_r))
        elif rep["kind"] == "disturbed":
            n_dist += 1
            dist_an.append(cost_ratio(res["mean_cost"], an["mean_cost"]))
            dist_tu.append(cost_ratio(res["mean_cost"], tu["mean_cost"]))
            if None in ss_r or None in ss_t:
                missing.append(name)
            else:
                dist_ss.extend(r - t for r, t in zip(ss_r, ss_t, strict=True))
        else:
            raise ValueError(f"scenario {name}: kind must be 'clean' or 'disturbed'")
    vals = {
        "disturbed_cost_vs_analytic": _mean(dist_an),
        "disturbed_cost_vs_tuned": _mean(dist_tu),
        "worst_disturbed_cost_vs_tuned": _max(dist_tu),
        "max_clean_ss_abs_m": _max(clean_ss),
        "max_clean_cost_vs_analytic": _max(clean_an),
        "max_failure_rate_excess": _max(fail_ex),
        "max_disturbed_ss_excess_m": _max(dist_ss),
    }
    return {
        **vals,
        "n_clean": n_clean,
        "n_disturbed": n_dist,
        "ss_missing": missing,
        "targets": {k: f"<= {v:g}" for k, v in TARGETS.items()},
        "met": {k: None if v is None else bool(v <= TARGETS[k]) for k, v in vals.items()},
    }


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary keys, values and targets as a text table."""
    rows = [("key", "value", "target", "met", "definition")]
    for k in SUMMARY_KEYS:
        v = summary.get(k)
        met = summary.get("met", {}).get(k)
        rows.append(
            (
                k,
                "n/a" if v is None else f"{v:+.4g}",
                f"<= {TARGETS[k]:+g}",
                "n/a" if met is None else ("yes" if met else "NO"),
                _SUMMARY_DOC[k],
            )
        )
    w = [max(len(r[j]) for r in rows) for j in range(4)]
    lines = ["  ".join([*(r[j].ljust(w[j]) for j in range(4)), r[4]]) for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)
