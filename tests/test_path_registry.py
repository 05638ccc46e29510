"""The path-kind registry (uuv_marl.paths.registry), the scenario parser, make_path and the
docs' scenario-file reference agree: each reads the one PathKind per kind."""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import textwrap
from pathlib import Path as FsPath

import numpy as np
import pytest

import uuv_marl.paths.kinds as kinds_pkg
from uuv_marl.errors import PathSpecError, ScenarioError
from uuv_marl.paths import Path, make_path
from uuv_marl.paths import registry as R
from uuv_marl.scenario import (
    _PATH_SPECS,
    PATH_KINDS,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    tomllib,
)
from uuv_marl.validators import _REQUIRED, _pos, _vec3

ROOT = FsPath(__file__).resolve().parents[1]
KINDS = list(R.path_kinds())


def _paper_with_path(path: dict, vehicle: int = 0) -> dict:
    d = scenario_to_dict(load_scenario("paper_v0"))
    d["vehicles"][vehicle]["path"] = path
    return d


def test_registry_order_and_the_scenario_views():
    # the order of the docs, the error messages and the kinds a distribution file may list
    assert KINDS == ["polynomial", "line", "helix", "lawnmower", "spline"]
    assert list(PATH_KINDS) == KINDS and list(_PATH_SPECS) == KINDS
    for name, kind in R.path_kinds().items():
        assert kind.cls.kind == name and issubclass(kind.cls, Path)
        assert PATH_KINDS[name]["description"] == kind.doc
        assert PATH_KINDS[name]["required"] == kind.required
        assert PATH_KINDS[name]["optional"] == kind.optional
        assert dict(_PATH_SPECS[name]) == dict(kind.spec)
        assert set(kind.example) == set(kind.required)  # minimal: the required keys only


@pytest.mark.parametrize("name", KINDS)
def test_class_signature_is_the_spec(name):
    kind = R.path_kinds()[name]
    params = list(inspect.signature(kind.cls.__init__).parameters.values())[1:]
    assert {p.name for p in params} == set(kind.spec)
    for p in params:
        default = kind.spec[p.name][1]
        assert p.default == (inspect.Parameter.empty if default is _REQUIRED else default)


@pytest.mark.parametrize("name", KINDS)
def test_minimal_example_parses_and_builds_its_class(name):
    kind = R.path_kinds()[name]
    sc = scenario_from_dict(_paper_with_path({"kind": name, **kind.example}))
    ps = sc.vehicles[0].path
    assert ps.kind == name and set(ps.as_dict()) == set(kind.spec)
    for key, default in kind.optional.items():
        assert ps[key] == default
    built = make_path({"kind": name, **ps.as_dict()}, "vehicles[0].path")
    assert type(built) is kind.cls
    assert built.tau_max > 0 and built.length > 0
    assert np.isfinite(built.eval(np.linspace(0.0, built.tau_max, 9))[0]).all()
    # the raw example, the validated params and the class called directly build one path
    for other in (make_path({"kind": name, **kind.example}), kind.cls(**ps.as_dict())):
        np.testing.assert_array_equal(other.breaks, built.breaks)
        np.testing.assert_array_equal(other.coef, built.coef)


@pytest.mark.parametrize("name", KINDS)
def test_each_required_key_is_required_everywhere(name):
    kind = R.path_kinds()[name]
    for key in kind.required:
        table = {"kind": name, **{k: v for k, v in kind.example.items() if k != key}}
        with pytest.raises(ScenarioError) as exc:
            scenario_from_dict(_paper_with_path(table, vehicle=2))
        assert exc.value.field == f"vehicles[2].path.{key}"
        assert f"required for path kind {name!r}" in exc.value.detail
        with pytest.raises(PathSpecError) as exc:
            make_path(table)
        assert exc.value.field == f"path.{key}"


def test_unknown_or_missing_kind_lists_every_registered_kind():
    listed = ", ".join(KINDS)
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(_paper_with_path({"kind": "spiral"}, vehicle=1))
    assert exc.value.field == "vehicles[1].path.kind"
    assert exc.value.detail == f"unknown path kind 'spiral'; known kinds: {listed}"
    with pytest.raises(PathSpecError) as exc:
        make_path({"kind": "spiral"}, "vehicles[3].path")
    assert exc.value.field == "vehicles[3].path.kind"
    assert exc.value.detail == f"unknown path kind 'spiral'; known kinds: {listed}"
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(_paper_with_path({"radius": 3.0}))
    assert exc.value.field == "vehicles[0].path.kind"
    assert exc.value.detail == f"required; one of {listed}"


class _Segment(Path):
    kind = "segment_test"

    def __init__(self, start, end, speed=1.0):
        a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        c = np.zeros((1, 3, 5))
        c[0, :, 0] = a
        c[0, :, 1] = (b - a) / np.linalg.norm(b - a) * speed
        super().__init__([0.0, np.linalg.norm(b - a) / speed], [0], c, {"kind": self.kind})


def _kind(**kw):
    args = dict(
        name="segment_test",
        cls=_Segment,
        spec={"start": (_vec3, _REQUIRED), "end": (_vec3, _REQUIRED), "speed": (_pos, 1.0)},
        doc="test",
        example={"start": [0.0, 0.0, 0.0], "end": [10.0, 0.0, 0.0]},
        order=1000,
    )
    args.update(kw)
    return R.PathKind(**args)


def test_register_rejects_a_kind_whose_class_and_spec_disagree():
    with pytest.raises(ValueError, match="keyword arguments"):
        R.register(_kind(spec={"start": (_vec3, _REQUIRED), "end": (_vec3, _REQUIRED)}))
    with pytest.raises(ValueError, match="default"):
        R.register(
            _kind(spec={"start": (_vec3, _REQUIRED), "end": (_vec3, _REQUIRED), "speed": (_pos, 2)})
        )
    with pytest.raises(ValueError, match="order 0 is taken by 'polynomial'"):
        R.register(_kind(order=0))
    with pytest.raises(ValueError, match="kind must be"):
        R.register(_kind(name="other_test"))
    with pytest.raises(ValueError, match="registered twice"):
        R.register(_kind(name="line", order=1))
    assert "segment_test" not in R.path_kinds()


def test_a_new_kind_module_is_all_it_takes(tmp_path, monkeypatch):
    """A module dropped into uuv_marl.paths.kinds is found, parsed, built and listed."""
    pkg_dir = tmp_path / "kinds"
    pkg_dir.mkdir()
    (pkg_dir / "arc_test.py").write_text(
        textwrap.dedent(
            """
            from uuv_marl.paths.kinds.helix import HelixPath
            from uuv_marl.paths.registry import PathKind, register
            from uuv_marl.validators import _REQUIRED, _pos, _vec3


            class ArcPath(HelixPath):
                kind = "arc_test"

                def __init__(self, center, radius, turns=0.5):
                    super().__init__(center, radius, 0.0, turns)


            KIND = register(
                PathKind(
                    name="arc_test",
                    cls=ArcPath,
                    spec={"center": (_vec3, _REQUIRED), "radius": (_pos, _REQUIRED),
                          "turns": (_pos, 0.5)},
                    doc="a level arc",
                    example={"center": [0.0, 0.0, 5.0], "radius": 20.0},
                    order=999,
                )
            )
            """
        )
    )
    monkeypatch.setattr(kinds_pkg, "__path__", [*kinds_pkg.__path__, str(pkg_dir)])
    monkeypatch.setattr(R, "_discovered", False)
    monkeypatch.setattr(R, "_REGISTRY", dict(R._REGISTRY))
    monkeypatch.delitem(sys.modules, "uuv_marl.paths.kinds.arc_test", raising=False)
    try:
        assert list(R.path_kinds()) == [*KINDS, "arc_test"]
        sc = scenario_from_dict(
            _paper_with_path({"kind": "arc_test", "center": [0, 0, 5], "radius": 20})
        )
        assert sc.vehicles[0].path.as_dict() == {
            "center": (0.0, 0.0, 5.0),
            "radius": 20.0,
            "turns": 0.5,
        }
        p = make_path({"kind": "arc_test", **sc.vehicles[0].path.as_dict()})
        assert p.length == pytest.approx(np.pi * 20.0, rel=1e-9)
        with pytest.raises(ScenarioError, match="known kinds: .*spline, arc_test$"):
            scenario_from_dict(_paper_with_path({"kind": "spiral"}))
    finally:
        sys.modules.pop("uuv_marl.paths.kinds.arc_test", None)


def test_docs_reference_lists_each_kind_from_the_registry():
    from conftest import scenario_reference_tree
    from docutils import nodes

    tree = scenario_reference_tree()
    sections = {
        s["ids"][0][len("path-kind-") :]: s
        for s in tree.findall(nodes.section)
        if s["ids"][0].startswith("path-kind-")
    }
    assert list(sections) == KINDS
    for name, sec in sections.items():
        kind = R.path_kinds()[name]
        rows = list(sec.findall(nodes.row))[1:]  # header row first
        keys = [r.children[0].astext() for r in rows]
        defaults = [r.children[1].astext() for r in rows]
        assert keys == list(kind.spec)
        assert [k for k, d in zip(keys, defaults, strict=True) if d == "required"] == list(
            kind.required
        )
        example = [
            lit.astext() for lit in sec.findall(nodes.literal) if lit.astext().startswith("path =")
        ]
        assert len(example) == 1
        table = tomllib.loads(example[0])["path"]
        assert type(make_path(table)) is kind.cls


def test_loading_a_scenario_does_not_import_numba():
    code = (
        "import sys\n"
        "from uuv_marl.scenario import load_scenario\n"
        "load_scenario('paper_disturbed_v0')\n"
        "print('NUMBA=' + str('numba' in sys.modules))\n"
    )
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert "NUMBA=False" in res.stdout


# ---------------------------------------------------------------------------------------
# The random family of each kind (PathKind.sampler), drawn by the scenario distributions
# ---------------------------------------------------------------------------------------
def _inner_intervals(ranges):
    """For each key, an interval strictly inside its allowed bounds."""
    return {k: (lo + 0.25 * (hi - lo), lo + 0.5 * (hi - lo)) for k, (lo, hi) in ranges.items()}


@pytest.mark.parametrize("name", KINDS)
def test_sampler_draws_its_kind_from_the_seeded_generator(name):
    from uuv_marl.paths.sampling import FamilySampler

    s = R.path_kinds()[name].sampler
    assert isinstance(s, FamilySampler)
    fam = _inner_intervals(s.ranges)
    kw = dict(length=300.0, origin=(1.0, 2.0, 30.0), psi=0.3, climb=0.05, climb_range=(-0.05, 0.05))
    spec = s.draw(np.random.default_rng(7), fam, **kw)
    assert spec == s.draw(np.random.default_rng(7), fam, **kw)  # a function of the generator
    assert spec["kind"] == name
    p = make_path(spec)
    assert type(p) is R.path_kinds()[name].cls
    assert p.length >= 300.0 * (1.0 - 1e-6)
    np.testing.assert_allclose(p.point(0.0), [1.0, 2.0, 30.0], atol=1e-9)
    copies = s.copies(spec, 3, 10.0, 0.3)
    assert len(copies) == 3 and all(c["kind"] == name for c in copies)
    starts = np.array(
        [make_path(c, f"vehicles[{i}].path").point(0.0) for i, c in enumerate(copies)]
    )
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1)[np.triu_indices(3, 1)]
    assert gaps.min() > 1.0  # one path per vehicle, apart


def _segment_sampler():
    from uuv_marl.paths.sampling import FamilySampler, side_copies

    def draw(rng, fam, *, length, origin, psi, climb, climb_range):
        a = np.asarray(origin, dtype=float)
        d = np.array([np.cos(psi), np.sin(psi), climb])
        return {"kind": "segment_test", "start": a.tolist(), "end": (a + length * d).tolist()}

    return FamilySampler(
        ranges={}, draw=draw, copies=lambda spec, n, sp, psi: side_copies(spec, n, sp, psi, "start")
    )


def test_distributions_draw_exactly_the_kinds_with_a_sampler(monkeypatch):
    from uuv_marl.distribution import DistributionError, distribution_from_dict, load_distribution

    with open(load_distribution("mixed_v0").source, "rb") as fh:
        raw = tomllib.load(fh)
    raw["paths"]["kinds"] = ["segment_test"]
    monkeypatch.setattr(R, "_REGISTRY", dict(R._REGISTRY))
    R.register(_kind())  # no sampler: not a family a distribution may list
    with pytest.raises(DistributionError, match="unknown kind 'segment_test'; allowed: polynomial"):
        distribution_from_dict(raw)
    monkeypatch.setattr(R, "_REGISTRY", dict(R._REGISTRY))
    R._REGISTRY.pop("segment_test")
    R.register(_kind(sampler=_segment_sampler()))  # its module's sampler is all it takes
    sc = distribution_from_dict(raw).sample(3)
    assert {v.path.kind for v in sc.vehicles} == {"segment_test"}
    assert "segment_test paths" in sc.description
