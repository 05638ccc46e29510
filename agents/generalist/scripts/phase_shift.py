"""How much of the agent's steady-state excess is a shift along the path (agents/generalist/README.md, "Round 19").

Usage (from the repository root; 4.5 min on 2 cores with --jobs 2 for all 25 disturbed
scenarios):

    python agents/generalist/scripts/phase_shift.py [--agent DIR] [--suite heldout_v2]
        [--tuned FILE] [--scenarios A,B,...] [--jobs N] [--json OUT] [--plot PNG]
        [--from-json JSON]

The suite's ``max_disturbed_ss_excess_m`` compares the mean |y1|, |z1| over the *same
time window* (t >= 60 s) of the agent and the tuned law.  A faster approach leaves the
agent's formation ahead along its paths (a lead in the path parameter γ that no later
control removes: the coordination law only equalises the γ of the vehicles), so the
window then covers another stretch of the path, where model mismatch and curvature leave
another steady error, under the same time-indexed sensor noise.

For each disturbed scenario of the suite (same scenarios and episode seeds as
``uuv-marl evaluate --suite``) this prints:

- ``lead``: the agent's mean γ minus the tuned law's at t = 60 s (m);
- ``res on``: the share of vehicle-steps in t >= 60 s where the agent's applied residual
  is not exactly zero (the holds closed = the agent *is* its base law there);
- ``excess``: the suite's steady-state excess per axis (agent − tuned law, mm);
- ``shift only``: the tuned law alone, moved ahead (or back) along the path by the same
  lead with a blind surge pulse (T_x = ±τ_max for the first ``d`` seconds, d found by
  :func:`match_lead`; no policy, no integrator), against the tuned law (mm): what the
  lead alone does to the window's mean (a row says so if no pulse reached the lead
  within 3 % without a failure);
- ``at equal lead``: excess − shift only, the agent against the tuned law shifted to the
  same place along the path.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

LEAD_RTOL = 0.03  # the search stops when the pulse's lead is within 3 % of the agent's
LEAD_MIN_M = 0.01  # below this lead the shift is not modelled (shift only = 0)
PULSE_GRID = (2.5, 5.0, 10.0, 20.0, 35.0, 50.0)  # pulse lengths tried in turn (s; window at 60 s)
MAX_ITER = 10


class SurgePulse:
    """A residual policy: T_x = ``amp`` (±1 = ±τ_max) for the first ``duration`` s, else 0."""

    def __init__(self, amp: float, duration: float, dt: float):
        self.amp, self.n_on = float(amp), int(round(duration / dt))
        self.k = 0

    def reset(self, n_rows: int) -> None:
        self.k = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = np.zeros((obs.shape[0], 3))
        if self.k < self.n_on:
            a[:, 0] = self.amp
        self.k += 1
        return a


def _ss(res: dict) -> np.ndarray:
    from uuv_marl.rl.episodes import SS_KEYS

    return np.array([np.nan if res[k] is None else res[k] for k in SS_KEYS])


def _lead_at(res: dict, ref: dict) -> float:
    from uuv_marl.rl.episodes import SS_T0

    t = np.asarray(res["trace_t"])
    k = int(np.argmax(t >= SS_T0 - 1e-9))
    return float(res["trace_gamma"][k] - ref["trace_gamma"][k])


def match_lead(sc, seeds, gains, ref: dict, lead: float) -> tuple[float, float, dict | None, bool]:
    """The pulse length that gives the tuned law the lead ``lead``: the pulse lengths of
    ``PULSE_GRID`` in turn until the lead is bracketed, then regula falsi (Illinois
    variant) inside the bracket.  A pulse whose run has more failures than the law's own
    is not used (its steady-state window would average other episodes).  Returns
    (duration s, the lead reached, the pulsed run, matched: within LEAD_RTOL); without a
    bracket, the closest usable pulse (or none: (0, 0, None, False))."""
    from uuv_marl.rl.episodes import run_episodes

    amp = 1.0 if lead > 0 else -1.0

    def run(d):
        r = run_episodes(sc, seeds, SurgePulse(amp, d, sc.dt), gains=gains, traces=True)
        if r["failure_rate"] > ref["failure_rate"]:
            return float("nan"), r
        return _lead_at(r, ref) - lead, r

    best: tuple | None = None

    def keep(d, f, r):
        nonlocal best
        if np.isfinite(f) and (best is None or abs(f) < abs(best[1])):
            best = (d, f, r)

    a, fa = 0.0, -lead
    bracket = None
    for b in PULSE_GRID:
        fb, rb = run(b)
        if not np.isfinite(fb):
            break
        keep(b, fb, rb)
        if abs(fb) <= LEAD_RTOL * abs(lead):
            return b, fb + lead, rb, True
        if fb * fa < 0:
            bracket = (a, fa, b, fb)
            break
        a, fa = b, fb
    if bracket is not None:
        a, fa, b, fb = bracket
        side = 0
        for _ in range(MAX_ITER):
            c = (a * fb - b * fa) / (fb - fa)
            fc, rc = run(c)
            if not np.isfinite(fc):
                break
            keep(c, fc, rc)
            if abs(fc) <= LEAD_RTOL * abs(lead):
                break
            if fc * fb > 0:
                b, fb = c, fc
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = c, fc
                if side == 1:
                    fb *= 0.5
                side = 1
    if best is None:
        return 0.0, 0.0, None, False
    d, f, r = best
    return d, f + lead, r, bool(abs(f) <= LEAD_RTOL * abs(lead))


def scenario_row(sc, seeds, pol, info, tuned: dict) -> dict:
    """One row of the table (module doc) for scenario ``sc`` on episode ``seeds``."""
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import gains_from_json

    g_t = gains_from_json(sc, tuned)
    g_b = None if info["base_gains"] is None else gains_from_json(sc, info["base_gains"])
    ref = run_episodes(sc, seeds, None, gains=g_t, traces=True)
    on = _ResidualShare(pol, sc.dt)
    res = run_episodes(sc, seeds, on, mode=info["mode"], alpha=info["alpha"], gains=g_b,
                       traces=True)  # fmt: skip
    lead = _lead_at(res, ref)
    excess = 1e3 * (_ss(res) - _ss(ref))
    d, reached, matched = 0.0, 0.0, True
    shift = np.zeros(2)
    if abs(lead) >= LEAD_MIN_M:
        d, reached, shifted, matched = match_lead(sc, seeds, g_t, ref, lead)
        if shifted is not None:
            shift = 1e3 * (_ss(shifted) - _ss(ref))
    return {
        "scenario": sc.name,
        "episodes": len(seeds),
        "lead_m": lead,
        "residual_on_share_ss": on.share(),
        "pulse_s": d,
        "pulse_lead_m": reached,
        "lead_matched": matched,
        "failure_rate": {"tuned": ref["failure_rate"], "agent": res["failure_rate"]},
        "excess_mm": excess.tolist(),
        "shift_only_mm": shift.tolist(),
        "at_equal_lead_mm": (excess - shift).tolist(),
    }


_W: dict = {}


def _init_worker(agent: str, tuned: dict) -> None:
    from uuv_marl.rl.evaluate import load_agent

    _W["pol"], _W["info"] = load_agent(agent)
    _W["tuned"] = tuned


def _worker(job) -> dict:
    sc, seeds = job
    return scenario_row(sc, seeds, _W["pol"], _W["info"], _W["tuned"])


def _print_row(r: dict) -> None:
    ex, sh, eq = r["excess_mm"], r["shift_only_mm"], r["at_equal_lead_mm"]
    print(
        f"{r['scenario']:26s} {r['episodes']:3d} {r['lead_m']:+7.3f} "
        f"{r['residual_on_share_ss']:6.3f} {r['pulse_s']:7.2f} "
        f"{ex[0]:+8.4f} {ex[1]:+8.4f} {sh[0]:+8.4f} {sh[1]:+8.4f} {eq[0]:+9.4f} {eq[1]:+9.4f}"
        + ("" if r["lead_matched"] else f"  (lead not matched: {r['pulse_lead_m']:+.3f} m)"),
        flush=True,
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        epilog="Prints one row per disturbed suite scenario and the largest excess before "
        "and after the shift; --json writes the rows.",
    )
    p.add_argument("--agent", default="agents/generalist", help="agent directory")
    p.add_argument("--suite", default="heldout_v2", help="suite name (default heldout_v2)")
    p.add_argument("--tuned", default=None, help="tuned gains JSON (default: the suite's)")
    p.add_argument("--scenarios", default=None, help="comma-separated subset of the suite")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--json", default=None, metavar="OUT", help="write the rows as JSON")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="bar chart per scenario: the excess in the time window and at equal lead")  # fmt: skip
    p.add_argument("--from-json", default=None, metavar="JSON",
                   help="do not run: read the rows of an earlier --json (for --plot)")  # fmt: skip
    a = p.parse_args(argv)
    if a.jobs < 1:
        p.error(f"--jobs must be >= 1, got {a.jobs}")

    if a.from_json:
        with open(a.from_json) as f:
            rows = json.load(f)["rows"]
        for r in rows:
            _print_row(r)
        _summary(rows, a)
        return 0

    from uuv_marl.rl.suite import load_suite

    suite = load_suite(a.suite)
    tuned_path = a.tuned or suite.tuned_path()
    with open(tuned_path) as f:
        tuned = json.load(f)
    entries = [e for e in suite.entries() if e.kind == "disturbed"]
    if a.scenarios:
        want = a.scenarios.split(",")
        bad = sorted(set(want) - {e.scenario.name for e in entries})
        if bad:
            p.error(f"--scenarios: not disturbed scenarios of {suite.name}: {bad}")
        entries = [e for e in entries if e.scenario.name in want]
    jobs = [(e.scenario, list(e.seeds)) for e in entries]
    print(f"{a.agent} on {suite.name} (disturbed scenarios), against {tuned_path}")
    print(
        f"{'scenario':26s} {'eps':>3s} {'lead m':>7s} {'res on':>6s} {'pulse s':>7s} "
        f"{'excess y / z mm':>17s} {'shift only y / z':>17s} {'at equal lead y / z':>19s}"
    )
    if a.jobs == 1:
        _init_worker(a.agent, tuned)
        rows = []
        for j in jobs:
            rows.append(_worker(j))
            _print_row(rows[-1])
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(a.jobs, initializer=_init_worker, initargs=(a.agent, tuned)) as ex:
            rows = list(ex.map(_worker, jobs))
        for r in rows:
            _print_row(r)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"agent": a.agent, "suite": suite.name, "tuned_file": tuned_path,
                       "rows": rows}, f, indent=1)  # fmt: skip
        print(f"wrote {a.json}")
    _summary(rows, a)
    return 0


def _summary(rows: list[dict], a) -> None:
    mx = max(max(r["excess_mm"]) for r in rows)
    mq = max(max(r["at_equal_lead_mm"]) for r in rows)
    npos = sum(max(r["excess_mm"]) > 0 for r in rows)
    nq = sum(max(r["at_equal_lead_mm"]) > 0 for r in rows)
    print(f"largest excess {mx:+.4f} mm ({npos} of {len(rows)} scenarios > 0); "
          f"at equal lead {mq:+.4f} mm ({nq} > 0)")  # fmt: skip
    if a.plot:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from ss_excess_plot import plot_excess

        ex = {
            "in the window t >= 60 s (the suite's metric)": {
                r["scenario"]: max(r["excess_mm"]) for r in rows
            },
            "at equal lead (tuned law shifted along the path)": {
                r["scenario"]: max(r["at_equal_lead_mm"]) for r in rows
            },
        }
        plot_excess(a.plot, ex, title="steady-state excess over the tuned law (larger axis), "
                    "disturbed scenarios")  # fmt: skip
        print(f"wrote {a.plot}")


class _ResidualShare:
    """Wraps a residual policy and counts, in t >= 60 s, the vehicle-steps whose applied
    residual is not exactly zero."""

    def __init__(self, policy, dt: float):
        from uuv_marl.rl.episodes import SS_T0

        self.policy, self.dt, self.t0 = policy, dt, SS_T0
        self.k, self.on, self.n = 0, 0, 0

    def reset(self, n_rows: int) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset(n_rows)
        self.k, self.on, self.n = 0, 0, 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = np.asarray(self.policy(obs))
        self.k += 1
        if self.k * self.dt >= self.t0 - 1e-9:
            self.on += int(np.count_nonzero(np.any(a != 0.0, axis=1)))
            self.n += a.shape[0]
        return a

    def share(self) -> float:
        return self.on / self.n if self.n else float("nan")


if __name__ == "__main__":
    sys.exit(main())
