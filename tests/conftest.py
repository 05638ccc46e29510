import numpy as np
import pytest

from uuv_marl.scenario import load_scenario


class ConstantModel:
    """A stand-in for an SB3 model: ``predict`` returns one constant 3-d action for every
    row and records the inputs it was given (``inputs``), for tests of the gated policy."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)
        self.inputs = []

    def predict(self, o, deterministic=True):
        self.inputs.append(np.array(o))
        return np.broadcast_to(self.action, (o.shape[0], 3)).copy(), None


@pytest.fixture
def paper_scenario():
    """The paper's Section 5 scenario (envs/paper_v0.toml)."""
    return load_scenario("paper_v0")


#: The CPU of the machine that wrote the committed agent reports: vendor and torch's CPU
#: capability (Intel, AVX-512).  Both count: MKL chooses its code path by vendor as well as
#: by instruction set, so an AMD EPYC with AVX-512 (Zen 4/5; torch reports "AVX512") gives
#: the AMD figures below, not the Intel ones (measured 2026-12-20 on such a machine:
#: paper_disturbed_v0 73 879.7 again, the AVX2 EPYC's number).
REPORT_CPU_VENDOR = "GenuineIntel"
REPORT_CPU_CAPABILITY = "AVX512"
#: How closely a learned policy's committed report reproduces on a CPU whose MKL takes
#: another code path.  The networks run in float32 through torch's MKL sgemm, and MKL picks
#: its kernels per instruction set; closed-loop episodes then amplify the last-bit
#: differences.  Measured on an AMD EPYC (AVX2) machine against the committed reports:
#: `agents/paper_disturbed_ppo` on paper_disturbed_v0, mean cost 73 879.7 vs 73 839.4
#: (5.5e-4 relative; 73 916.9, 1.0e-3, with MKL_CBWR=COMPATIBLE on the same machine), on
#: paper_v0 5e-9; `agents/generalist` on heldout_v2, at most 1.9e-3 in a mean cost and
#: 9.3e-3 in a steady-state error (helix3_disturbed_v0, 0.0693 vs 0.0700 m), its summary
#: keys within 6e-5.  The analytic law (numba, no torch) reproduces to 1e-9 everywhere
#: (absolute 1e-9 m for steady-state errors of ~1e-14 m, which are round-off).
OTHER_CPU_REL = 2e-2
#: Absolute floor of the comparisons (steady-state errors at round-off level, ~1e-14 m).
ABS_FLOOR = 1e-9


@pytest.fixture(scope="session")
def learned_policy_rel() -> float:
    """Relative tolerance for re-measured learned-policy numbers: 1e-9 on a CPU like the one
    that wrote the reports, :data:`OTHER_CPU_REL` on others (see there)."""
    return report_rel((REPORT_CPU_VENDOR, REPORT_CPU_CAPABILITY))


def report_rel(written_on: tuple[str, str]) -> float:
    """Relative tolerance for re-measuring a learned policy's report written on the CPU
    ``written_on`` = (vendor, torch CPU capability): 1e-9 on that CPU type, else
    :data:`OTHER_CPU_REL`."""
    import torch

    same = (cpu_vendor(), torch.backends.cpu.get_cpu_capability()) == tuple(written_on)
    return 1e-9 if same else OTHER_CPU_REL


#: the issue-12 summary keys with a target (uuv_marl.rl.suite.TARGETS), in report order
SUITE_TARGET_KEYS = (
    "disturbed_cost_vs_analytic",
    "disturbed_cost_vs_tuned",
    "worst_disturbed_cost_vs_tuned",
    "max_clean_ss_abs_m",
    "max_clean_cost_vs_analytic",
    "max_failure_rate_excess",
    "max_disturbed_ss_excess_m",
)


def suite_target_params(committed: dict | None) -> list:
    """``SUITE_TARGET_KEYS`` as pytest params: the keys whose target the committed suite
    report misses are strict xfails, so a README that says "missed" fails loudly once the
    agent meets it."""
    met = {k for k, v in (committed or {}).get("summary", {}).get("met", {}).items() if v}
    xfail = pytest.mark.xfail(strict=True, reason="missed")
    return [k if k in met else pytest.param(k, marks=xfail) for k in SUITE_TARGET_KEYS]


def rerun_suite(agent, out_dir, suite: str = "heldout_v2") -> dict:
    """``uuv-marl evaluate --agent AGENT --suite SUITE --json`` into ``out_dir``; the report."""
    import json

    from uuv_marl.cli import main

    path = out_dir / f"eval_{suite}.json"
    args = ["evaluate", "--agent", str(agent), "--suite", suite, "--json", str(path)]
    assert main([*args, "--no-progress"]) == 0
    return json.loads(path.read_text())


def assert_suite_report_reproduces(fresh: dict, committed: dict, written_on: tuple[str, str]):
    """A re-run ``uuv-marl evaluate --suite`` report against the committed one: every
    scenario's and policy's cost, failure rate and steady-state errors, the learned policy
    at :func:`report_rel` of the CPU that wrote the report, the analytic laws at 1e-9; the
    summary's float keys at 1e-9 on that CPU (else 1e-3: it mixes both kinds)."""
    rel_learned = report_rel(written_on)
    assert set(fresh["scenarios"]) == set(committed["scenarios"])
    keys = ("mean_cost", "failure_rate", "ss_abs_cross_track_m", "ss_abs_vertical_m")
    for name, rep in committed["scenarios"].items():
        for pol, m in rep["policies"].items():
            for key in keys:
                want, got = m[key], fresh["scenarios"][name]["policies"][pol][key]
                if want is None:
                    assert got is None, (name, pol, key)
                else:
                    rel = rel_learned if pol == "residual" else 1e-9
                    assert got == pytest.approx(want, rel=rel, abs=ABS_FLOOR), (name, pol, key)
    tol = 1e-9 if rel_learned <= 1e-9 else 1e-3
    for key, want in committed["summary"].items():
        if isinstance(want, float):
            assert abs(fresh["summary"][key] - want) <= tol, ("summary", key)


def cpu_vendor() -> str | None:
    """The CPU vendor string (``GenuineIntel``, ``AuthenticAMD``), or None where /proc/cpuinfo
    is not available (then the cross-CPU tolerance applies)."""
    from uuv_marl.bench import cpuinfo_field

    return cpuinfo_field("vendor_id")


def scenario_reference_tree():
    """The docutils tree that the docs' ``uuv-scenario-reference`` directive
    (``docs/_ext/uuv_docs.py``) renders, built without Sphinx."""
    import sys
    from pathlib import Path

    pytest.importorskip("docutils")
    ext = str(Path(__file__).resolve().parents[1] / "docs" / "_ext")
    sys.path.insert(0, ext)
    try:
        import uuv_docs
    finally:
        sys.path.remove(ext)
    from docutils import nodes

    machine = type("StateMachine", (), {"reporter": None})()
    out = uuv_docs.ScenarioReference("uuv-scenario-reference", [], {}, [], 0, 0, "", None, machine)
    tree = nodes.container()
    tree.extend(out.run())
    return tree


def load_script(path):
    """Import a repository script (not a package module, e.g. under agents/*/scripts/) by
    its file path."""
    import importlib.util
    from pathlib import Path

    path = Path(path)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def pytest_collection_modifyitems(config, items):
    """``@pytest.mark.jit_only`` tests are skipped when numba's JIT is disabled.

    Uncompiled, the kernels run as plain Python, ~5x slower; the CI runs the default suite
    a second time that way to check the plain-Python kernels.  Tests marked ``jit_only``
    exercise logic outside the kernels (scenario draws, suite files, searches, training
    bookkeeping) on many draws or full-length episodes: uncompiled they would re-check the
    same Python at 1-4 min each, so they run in the compiled stage only.
    """
    import numba

    if not numba.config.DISABLE_JIT:
        return
    skip = pytest.mark.skip(reason="jit_only: runs in the compiled stage (numba JIT disabled)")
    for item in items:
        if item.get_closest_marker("jit_only") is not None:
            item.add_marker(skip)
