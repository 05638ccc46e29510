"""Scenario distribution mixed_v0: determinism, coverage of the ranges, validity, generate."""

from __future__ import annotations

import functools
import math
import os

import numpy as np
import pytest

from uuv_marl.cli import main
from uuv_marl.distribution import (
    GRAPH_KINDS,
    SEED_RANGES,
    DistributionError,
    check_seeds,
    distribution_from_dict,
    list_distributions,
    load_distribution,
    make_adjacency,
)
from uuv_marl.graph import CommGraph
from uuv_marl.paths import make_path
from uuv_marl.scenario import (
    PATH_KINDS,
    ScenarioError,
    list_scenarios,
    load_scenario,
    tomllib,
)

N_DRAWS = 60


@pytest.fixture(scope="module")
def dist():
    return load_distribution("mixed_v0")


@pytest.fixture(scope="module")
def draws(dist):
    return dist.sample_many(range(N_DRAWS))


def _graph_kind(A: np.ndarray) -> str:
    """Classify an adjacency matrix into the graph families (first match)."""
    n = len(A)
    ring_d = np.zeros((n, n))
    ring_u = np.zeros((n, n))
    line = np.zeros((n, n))
    for i in range(n):
        ring_d[i, (i - 1) % n] = 1
        ring_u[i, (i - 1) % n] = ring_u[i, (i + 1) % n] = 1
    for i in range(n - 1):
        line[i, i + 1] = line[i + 1, i] = 1
    np.fill_diagonal(ring_u, 0)
    full = 1 - np.eye(n)
    for name, M in (("complete", full), ("undirected_ring", ring_u), ("directed_ring", ring_d),
                    ("line", line)):  # fmt: skip
        if np.array_equal(A, M):
            return name
    return "random_strongly_connected"


def test_same_seed_same_scenario_independent_of_global_rng(dist):
    np.random.seed(1)
    a = dist.sample(123)
    np.random.seed(2)
    np.random.random(10)
    b = load_distribution("mixed_v0").sample(123)
    assert a == b
    assert a.name == "mixed_v0_s123"
    assert dist.sample(124) != a
    assert dist.sample_many([123, 124]) == [a, dist.sample(124)]


def test_forced_vehicle_count(dist):
    for n in (2, 5, 8):
        sc = dist.sample(7, n_vehicles=n)
        assert sc.n_vehicles == n
        assert len(sc.coordination.K) == n
    assert dist.sample(7, n_vehicles=3) == dist.sample(7, n_vehicles=3)
    with pytest.raises(DistributionError, match=r"n_vehicles.*\[2, 8\]"):
        dist.sample(7, n_vehicles=9)
    with pytest.raises(DistributionError, match="seed"):
        dist.sample(-1)


@pytest.mark.jit_only
def test_ranges_are_covered(draws, dist):
    kinds = {sc.vehicles[0].path.kind for sc in draws}
    assert kinds == set(PATH_KINDS)
    ns = [sc.n_vehicles for sc in draws]
    assert min(ns) == 2 and max(ns) == 8
    graphs = {
        _graph_kind(np.asarray(sc.coordination.adjacency)) for sc in draws if sc.n_vehicles > 3
    }
    assert graphs == set(GRAPH_KINDS)
    durations = [sc.duration for sc in draws]
    assert min(durations) >= 90.0 and max(durations) <= 200.0
    assert max(durations) - min(durations) > 60.0
    ref = load_scenario("paper_disturbed_v0").disturbances
    n_clean = 0
    offsets, headings, speeds = [], [], []
    for sc in draws:
        assert all(v.path.kind == sc.vehicles[0].path.kind for v in sc.vehicles)
        d = sc.disturbances
        assert 0.0 <= d.current.speed <= ref.current.speed
        assert 0.0 <= d.noise.pos <= ref.noise.pos and 0.0 <= d.noise.rate <= ref.noise.rate
        assert 0.0 <= d.mismatch.p <= ref.mismatch.p
        assert 0.0 <= d.comm.dropout <= ref.comm.dropout and 0 <= d.comm.delay <= ref.comm.delay
        assert 0.0 <= d.init.pos <= ref.init.pos
        assert 0.0 <= d.init.heading_deg <= ref.init.heading_deg
        if d.limits.enabled:
            assert d.limits.T_x >= ref.limits.T_x and d.limits.M_y >= ref.limits.M_y
        clean = not (d.limits.enabled or d.noise.enabled or d.current.enabled) and (
            d.mismatch.p == 0 and d.comm.dropout == 0 and d.comm.delay == 0 and d.init.pos == 0
        )
        n_clean += clean
        assert 1.5 <= sc.coordination.v_D <= 4.5
        for v in sc.vehicles:
            p = make_path(v.path.as_dict() | {"kind": v.path.kind})
            off = np.asarray(v.eta0[:3]) - p.point(0.0)
            offsets.append(float(np.linalg.norm(off)))
            psi_f = float(p.angles(0.0)[0])
            headings.append(abs((v.eta0[4] - psi_f + math.pi) % (2 * math.pi) - math.pi))
            speeds.append(v.nu0[0])
    assert 0 < n_clean < len(draws)
    assert max(offsets) <= 20.0 + 1e-9 and max(offsets) > 15.0
    assert max(headings) <= math.pi + 1e-9 and max(headings) > math.radians(150)
    assert min(speeds) >= 1.5 and max(speeds) <= 4.5 and max(speeds) - min(speeds) > 2.0
    currents = [sc.disturbances.current.speed for sc in draws]
    assert max(currents) > 0.2  # magnitudes reach up to the reference, not just "on/off"


@pytest.mark.jit_only
def test_every_draw_is_valid_and_followable(draws, dist):
    for sc in draws:
        CommGraph(np.asarray(sc.coordination.adjacency))  # strongly connected
        for v in sc.vehicles:
            p = make_path(v.path.as_dict() | {"kind": v.path.kind})
            tau = np.linspace(0.0, p.tau_max, 2001)
            c1, c2 = p.curvature(tau)
            assert max(np.abs(c1).max(), np.abs(c2).max()) <= dist.max_curvature * (1 + 1e-6)
            # long enough for the episode at the desired speed
            assert p.length >= 1.3 * sc.coordination.v_D * sc.duration


def test_graph_families_are_strongly_connected():
    rng = np.random.default_rng(0)
    for kind in GRAPH_KINDS:
        for n in range(2, 9):
            A = make_adjacency(kind, n, rng)
            CommGraph(A)
            assert _graph_kind(A) == kind or kind == "random_strongly_connected" or n <= 3


def test_generate_round_trip(tmp_path, dist, capsys):
    out = tmp_path / "s.toml"
    assert (
        main(["generate", "--distribution", "mixed_v0", "--seed", "900003", "--out", str(out)]) == 0
    )
    again = load_scenario(out)
    assert again == dist.sample(900003)
    assert "wrote" in capsys.readouterr().out
    assert main(["generate", "--seed", "5", "--n-vehicles", "3"]) == 0
    text = capsys.readouterr().out
    assert tomllib.loads(text)["name"] == "mixed_v0_s5_n3"  # the forced N is in the name
    assert main(["generate", "--seed", "5", "--n-vehicles", "12"]) == 2
    assert "n_vehicles" in capsys.readouterr().err


def test_distribution_files_are_not_scenarios():
    assert "mixed_v0" not in list_scenarios()
    assert "mixed_v0" in list_distributions()
    with pytest.raises(ScenarioError, match="distribution"):
        load_scenario("mixed_v0")
    with pytest.raises(DistributionError, match="unknown distribution"):
        load_distribution("paper_v1")


def test_bad_distribution_names_the_field(dist):
    with open(dist.source, "rb") as fh:
        good = tomllib.load(fh)

    def broken(path: tuple[str, ...], value):
        import copy

        d = copy.deepcopy(good)
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        return d

    cases = [
        (("ranges", "n_vehicles"), [8, 2], "ranges.n_vehicles"),
        (("ranges", "duration_s"), [30.0, 200.0], r"ranges.duration_s\[0\].*\[90, 3600\]"),
        (("ranges", "heading_offset_deg"), [0.0, 200.0], r"ranges.heading_offset_deg\[1\]"),
        (("paths", "kinds"), ["circle"], "paths.kinds.*unknown kind 'circle'"),
        (("graph", "kinds"), ["star"], "graph.kinds"),
        (("disturbances", "p_off"), 1.5, "disturbances.p_off"),
        (("paths", "lawnmower", "spacing_m"), [10.0, 80.0], "paths.lawnmower.spacing_m"),
        (("paths", "helix", "radius_m"), [5.0, 60.0], r"paths.helix.radius_m.*1/max_curvature"),
        (("paths", "helix", "pitch_m"), [0.0, 200.0], r"paths.helix.pitch_m\[1\].*\[-100, 100\]"),
        (("paths", "spline", "bend"), [0.0, 1.0], "paths.spline.bend.*unknown key"),
        (("ranges", "bogus"), 1.0, "ranges.bogus.*unknown key"),
    ]
    for path, value, pattern in cases:
        with pytest.raises(DistributionError, match=pattern):
            distribution_from_dict(broken(path, value))


def test_seed_ranges_are_disjoint_and_checked():
    spans = sorted(SEED_RANGES.values())
    for (a0, a1), (b0, _) in zip(spans, spans[1:], strict=False):
        assert a0 <= a1 < b0
    assert check_seeds([900_000, 900_999], "heldout") == [900_000, 900_999]
    with pytest.raises(ValueError, match="tune scenario seeds"):
        check_seeds([100_000, 900_000], "tune")
    with pytest.raises(ValueError, match="train"):
        check_seeds([100_000], "train")


# The draws as computed before the path families moved into the path-kind registry (every
# random number is drawn in the same order, so the draws are the same): each group's
# scenario_to_dict(draw) in seed order, in tests/data/pinned_draws.json.gz.  They were
# bit-identical to these on the machine that made them (sha256 of the JSON per group:
# mixed_v0 train 418110567e02…, heldout 2c9920a186f2…, select_n3 4ad72f2ed39b…; mixed_v1
# d56dbe4c1fcf…, c47f1147bbb6…, c7cb0533fdd0…).  On another CPU the last bits of some floats
# differ: NumPy's small matrix products go through OpenBLAS, whose kernel is chosen per CPU
# (OPENBLAS_CORETYPE=SkylakeX reproduces the digests on an AMD Zen machine, whose default
# Haswell kernel does not).  So floats are compared to 1e-12 relative, everything else
# exactly.
PINNED_FILE = os.path.join(os.path.dirname(__file__), "data", "pinned_draws.json.gz")
PINNED_GROUPS = [
    (d, g) for d in ("mixed_v0", "mixed_v1") for g in ("train", "heldout", "select_n3")
]
DRAW_GROUPS = {
    "train": (range(0, 51), None),
    "heldout": (range(900_000, 900_024), None),
    "select_n3": (range(200_000, 200_006), 3),  # forced N
}


def _same(a, b, where: str) -> None:
    """a == b, floats to 1e-12 relative (bool/int/str/None/structure exactly)."""
    if isinstance(a, float) or isinstance(b, float):
        ok = isinstance(a, (int, float)) and isinstance(b, (int, float))
        assert ok and not isinstance(a, bool) and not isinstance(b, bool), where
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12), f"{where}: {a!r} vs {b!r}"
    elif isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), f"{where}: keys differ"
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{where}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} vs {b!r}"


@functools.cache
def _pinned() -> dict:
    import gzip
    import json

    with gzip.open(PINNED_FILE, "rt") as f:
        return json.load(f)


@pytest.mark.jit_only
@pytest.mark.parametrize("name, group", PINNED_GROUPS)
def test_draws_are_pinned(name, group):
    import json

    from uuv_marl.scenario import scenario_to_dict

    seeds, n = DRAW_GROUPS[group]
    d = load_distribution(name)
    want = _pinned()[f"{name}/{group}"]
    assert len(want) == len(seeds)
    kinds = set()
    for s, ref in zip(seeds, want, strict=True):
        sc = d.sample(s, n_vehicles=n)
        kinds.add(sc.vehicles[0].path.kind)
        got = json.loads(json.dumps(scenario_to_dict(sc)))  # tuples -> lists, as stored
        _same(got, ref, f"{name} seed {s}")
    if group == "train":
        assert kinds == set(PATH_KINDS)  # every family's sampler is exercised


def test_pinned_draw_comparison_can_fail():
    """The comparison tells a changed draw from last-bit noise."""
    ref = _pinned()["mixed_v0/heldout"][0]
    _same(ref, json_copy(ref), "same")
    v = json_copy(ref)
    v["coordination"]["v_D"] *= 1 + 1e-15  # last bits: accepted
    _same(v, ref, "ulp")
    for change in (
        lambda x: x["coordination"].__setitem__("v_D", x["coordination"]["v_D"] * (1 + 1e-9)),
        lambda x: x["vehicles"][0]["path"].__setitem__("kind", "line"),
        lambda x: x["vehicles"].pop(),
        lambda x: x["disturbances"]["comm"].__setitem__("delay", 1),
    ):
        v = json_copy(ref)
        change(v)
        with pytest.raises(AssertionError):
            _same(v, ref, "changed")


def json_copy(x):
    import json

    return json.loads(json.dumps(x))


@pytest.mark.jit_only
def test_p_full_puts_draws_at_the_reference_magnitudes():
    """mixed_v2 = mixed_v1 + p_full 0.3: about 0.8 x 0.3 of its draws have every disturbance
    at level 1 (the description lists the levels), and the rest of each draw is mixed_v1's
    where the levels are not involved; a distribution without the key keeps its draws."""
    v1, v2 = load_distribution("mixed_v1"), load_distribution("mixed_v2")
    assert (v1.p_full, v2.p_full) == (0.0, 0.3)
    full_text = ", ".join(f"{k} 1.00" for k in ("limits", "noise", "current", "mismatch",
                                                  "comm", "init"))  # fmt: skip
    n, n_full = 40, 0  # 40 draws: ~2 min without numba's JIT (the CI's nojit stage)
    for s in range(n):
        d = v2.sample(s)
        if full_text in d.description:
            n_full += 1
            dist = d.disturbances
            ref = v2.reference.disturbances
            assert dist.current.speed == ref.current.speed
            assert dist.comm.dropout == ref.comm.dropout and dist.comm.delay == ref.comm.delay
            assert dist.limits.T_x == ref.limits.T_x
    # binomial(40, 0.24): mean 9.6, sd 2.7; p_full ignored gives 0, p_full = 1 about 32
    assert 3 <= n_full <= 17, n_full
    with pytest.raises(DistributionError, match=r"disturbances.p_full"):
        with open(v2.source, "rb") as fh:
            data = tomllib.load(fh)
        data["disturbances"]["p_full"] = 2.0
        distribution_from_dict(data)


def test_mixed_v1_full_draws_every_disturbance_at_the_reference():
    """The stress-test distribution: mixed_v1's ranges (its own draws: the generator is
    seeded with the distribution's name), every disturbance at the reference magnitudes."""
    from uuv_marl.scenario import scenario_to_dict

    full = load_distribution("mixed_v1_full")
    ref = scenario_to_dict(full.reference)["disturbances"]
    v1 = load_distribution("mixed_v1")
    assert (full.ranges, full.families, full.climb) == (v1.ranges, v1.families, v1.climb)
    for s in (200_000, 200_004, 200_010):
        b = scenario_to_dict(full.sample(s))
        for comp in ("current", "noise", "comm", "mismatch", "init", "limits"):
            assert b["disturbances"][comp] == ref[comp], (s, comp)


def test_mixed_v1_turns_is_mixed_v1_on_turning_paths_always_disturbed():
    """The turns selection set: mixed_v1's ranges and disturbance levels, helix and lawnmower
    paths only, no clean draw."""
    from uuv_marl.distribution import is_clean

    turns = load_distribution("mixed_v1_turns")
    v1 = load_distribution("mixed_v1")
    assert turns.path_kinds == ("helix", "lawnmower")
    assert (turns.ranges, turns.climb, turns.graph_kinds) == (v1.ranges, v1.climb, v1.graph_kinds)
    assert {k: turns.families[k] for k in turns.path_kinds} == {
        k: v1.families[k] for k in turns.path_kinds
    }
    assert (turns.p_clean, turns.p_off, turns.p_full) == (0.0, v1.p_off, 0.0)
    kinds = set()
    for s in range(200_000, 200_040):
        sc = turns.sample(s)
        assert not is_clean(sc), s
        kinds.add(sc.description.split(" paths,")[0].rsplit(" ", 1)[1])
    assert kinds == {"helix", "lawnmower"}
