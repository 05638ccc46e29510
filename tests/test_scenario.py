import copy
import math

import pytest

from uuv_marl.scenario import (
    PATH_KINDS,
    PathSpec,
    Scenario,
    ScenarioError,
    dump_scenario,
    list_scenarios,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    toml_dumps,
)

BUNDLED = [
    "paper_v0",
    "paper_noise_v0",
    "paper_disturbed_v0",
    "helix3_v0",
    "lawnmower4_v0",
    "line8_v0",
]


def test_list_scenarios_contains_all_bundled():
    names = list_scenarios()
    for name in BUNDLED:
        assert name in names


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenarios_load_and_round_trip(name, tmp_path):
    sc = load_scenario(name)
    assert isinstance(sc, Scenario)
    assert sc.name == name
    hash(sc)  # frozen and hashable
    out = dump_scenario(sc, tmp_path / f"{name}.toml")
    again = load_scenario(out)
    assert again == sc
    assert scenario_from_dict(scenario_to_dict(sc)) == sc


def test_paper_values(paper_scenario):
    sc = paper_scenario
    assert sc.n_vehicles == 5
    assert sc.dt == 0.05 and sc.duration == 300.0 and sc.params == "completed"
    assert sc.n_steps == 6000
    A = (
        (0, 0, 0, 1, 1),
        (1, 0, 1, 0, 0),
        (0, 1, 0, 0, 1),
        (0, 1, 1, 0, 0),
        (1, 0, 0, 1, 0),
    )
    assert sc.coordination.adjacency == tuple(tuple(float(a) for a in r) for r in A)
    # paper: N1 = {5, 4}, N2 = {1, 3}, ... (1-based)
    assert sc.coordination.neighbours == ((3, 4), (0, 2), (1, 4), (1, 2), (0, 3))
    assert sc.coordination.K == (10.0, 8.0, 5.0, 9.0, 6.0)
    assert sc.coordination.v_D == 3.0
    assert [v.nu0[0] for v in sc.vehicles] == [4.0, 3.5, 2.5, 2.0, 3.0]
    yaws = [math.pi, 5 * math.pi / 6, -2 * math.pi / 3, 0.0, math.pi / 6]
    for v, psi in zip(sc.vehicles, yaws, strict=True):
        assert v.eta0[4] == pytest.approx(psi, abs=1e-15)
        assert v.eta0[3] == 0.0 and v.nu0[1:] == (0.0, 0.0, 0.0, 0.0) and v.s0 == 0.0
    assert [v.eta0[:3] for v in sc.vehicles] == [
        (-20.0, 10.0, 1.0),
        (-10.0, 10.0, 1.5),
        (-15.0, 8.0, 1.2),
        (-12.0, 9.0, 1.3),
        (0.0, 0.0, 0.0),
    ]
    offsets = [v.path.as_dict()["offset"] for v in sc.vehicles]
    assert offsets == [
        (0.0, 0.0, 0.0),
        (-7.0, -0.5, -0.2),
        (7.0, 0.5, 0.2),
        (-4.0, -0.8, -0.1),
        (4.0, 0.8, 0.1),
    ]
    p = sc.vehicles[0].path
    assert p.kind == "polynomial"
    cx, cy, cz = p["coeffs"]
    assert cx == pytest.approx((0.0, 0.866, -1 / 50, 1e-5, 1 / 1.5e6), rel=1e-15)
    assert cy == pytest.approx((0.0, 0.5, -1 / 5e4, 1e-5, 1e-7), rel=1e-15)
    assert cz == pytest.approx((0.0, 0.1, 0.0, 0.0, 0.0))
    c = sc.controller
    gains = (c.k1, c.k2, c.k3, c.k4, c.k5, c.k6, c.k7, c.k8, c.eps1, c.eps2)
    assert gains == (1, 1, 2, 2, 1, 2, 2, 5, 1, 1)
    assert c.rate_cap == 0.5 and c.tau_f == 0.1 and (c.v_min, c.v_max) == (1.5, 4.5)
    assert c.coord_sign == -1.0 and c.cross_terms is False
    d = sc.disturbances
    assert not (d.limits.enabled or d.noise.enabled or d.current.enabled)
    assert d.mismatch.p == 0.0 and d.comm.dropout == 0.0 and d.comm.delay == 0


def test_noise_and_disturbed_variants():
    noisy = load_scenario("paper_noise_v0")
    n = noisy.disturbances.noise
    assert n.enabled and (n.pos, n.ang, n.lin, n.rate) == (0.1, 0.01, 0.05, 0.01)
    assert noisy.vehicles == load_scenario("paper_v0").vehicles
    dist = load_scenario("paper_disturbed_v0")
    d = dist.disturbances
    assert dist.duration == 150.0
    assert d.limits.enabled and (d.limits.T_x, d.limits.M_y, d.limits.M_z) == (2000, 5000, 5000)
    assert d.noise.enabled
    assert d.current.enabled and d.current.speed == 0.3 and d.current.direction is None
    assert (d.current.gm_sigma, d.current.gm_tau) == (0.05, 60.0)
    assert d.mismatch.p == 0.2
    assert (d.comm.dropout, d.comm.delay) == (0.1, 2)
    assert (d.init.pos, d.init.heading_deg) == (5.0, 30.0)


def test_path_kinds_cover_bundled():
    assert set(PATH_KINDS) == {"polynomial", "line", "helix", "lawnmower", "spline"}
    for spec in PATH_KINDS.values():
        assert "required" in spec and "optional" in spec
    kinds = {v.path.kind for n in BUNDLED for v in load_scenario(n).vehicles}
    assert kinds == {"polynomial", "line", "helix", "lawnmower"}


# ---------------------------------------------------------------------------------------
# Bad inputs: each must raise ScenarioError naming the field.


@pytest.fixture
def paper_dict(paper_scenario):
    return scenario_to_dict(paper_scenario)


def _load_mutated(tmp_path, data):
    path = tmp_path / "bad.toml"
    path.write_text(toml_dumps(data), encoding="utf-8")
    return load_scenario(path)


def _spline_path():
    return {"kind": "spline", "waypoints": [[0, 0, 0], [10, 0, 1], [20, 5, 2], [30, 5, 2]]}


BAD_CASES = {
    "unknown_top_key": (lambda d: d.update(colour="red"), "colour", "allowed keys"),
    "unknown_nested_key": (lambda d: d["controller"].update(k9=1.0), "controller.k9", "k9"),
    "unknown_deep_key": (
        lambda d: d["disturbances"]["noise"].update(yaw=1.0),
        "disturbances.noise.yaw",
        "allowed keys",
    ),
    "unknown_path_key": (
        lambda d: d["vehicles"][1]["path"].update(radius=3.0),
        "vehicles[1].path.radius",
        "allowed keys",
    ),
    "eta0_len": (
        lambda d: d["vehicles"][2].update(eta0=[0.0, 0.0, 0.0, 0.0]),
        "vehicles[2].eta0",
        "exactly 5",
    ),
    "K_len": (
        lambda d: d["coordination"].update(K=[1.0, 2.0]),
        "coordination.K",
        "n_vehicles=5",
    ),
    "adjacency_shape": (
        lambda d: d["coordination"].update(adjacency=[[0, 1], [1, 0]]),
        "coordination.adjacency",
        "5x5",
    ),
    "adjacency_diag": (
        lambda d: d["coordination"]["adjacency"][0].__setitem__(0, 1.0),
        "coordination.adjacency[0][0]",
        "diagonal",
    ),
    "adjacency_value": (
        lambda d: d["coordination"]["adjacency"][0].__setitem__(1, 0.5),
        "coordination.adjacency[0][1]",
        "0 or 1",
    ),
    "dt_type": (lambda d: d["sim"].update(dt="fast"), "sim.dt", "expected a number"),
    "dt_negative": (lambda d: d["sim"].update(dt=-0.05), "sim.dt", "> 0"),
    "params_name": (lambda d: d["sim"].update(params="mine"), "sim.params", "completed"),
    "gain_nonpositive": (lambda d: d["controller"].update(k3=0.0), "controller.k3", "> 0"),
    "los_k1": (lambda d: d["controller"].update(k1=2.5), "controller.k1", "4*eps1"),
    "los_k2": (lambda d: d["controller"].update(k2=1.0, eps2=0.2), "controller.k2", "4*eps2"),
    "coord_sign": (lambda d: d["controller"].update(coord_sign=0.5), "controller.coord_sign", "-1"),
    "path_kind": (
        lambda d: d["vehicles"][0]["path"].update(kind="zigzag"),
        "vehicles[0].path.kind",
        "known kinds",
    ),
    "path_missing_key": (
        lambda d: d["vehicles"][3]["path"].pop("tau_max"),
        "vehicles[3].path.tau_max",
        "required",
    ),
    "helix_radius": (
        lambda d: d["vehicles"][2].update(
            path={"kind": "helix", "center": [0, 0, 0], "radius": -1.0, "pitch": 1, "turns": 2}
        ),
        "vehicles[2].path.radius",
        "> 0",
    ),
    "spline_points": (
        lambda d: d["vehicles"][4].update(
            path={**_spline_path(), "waypoints": _spline_path()["waypoints"][:3]}
        ),
        "vehicles[4].path.waypoints",
        "at least 4",
    ),
    "dropout_range": (
        lambda d: d["disturbances"]["comm"].update(dropout=1.0),
        "disturbances.comm.dropout",
        "[0, 1)",
    ),
    "mismatch_range": (
        lambda d: d["disturbances"]["mismatch"].update(p=-0.1),
        "disturbances.mismatch.p",
        "[0, 1)",
    ),
    "delay_type": (
        lambda d: d["disturbances"]["comm"].update(delay=1.5),
        "disturbances.comm.delay",
        "integer",
    ),
    "bool_type": (
        lambda d: d["disturbances"]["noise"].update(enabled="yes"),
        "disturbances.noise.enabled",
        "true or false",
    ),
    "no_vehicles": (
        lambda d: (d.update(vehicles=[]), d["coordination"].update(K=[], adjacency=[])),
        "vehicles",
        "at least 1",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_inputs_name_the_field(case, paper_dict, tmp_path):
    mutate, fld, fragment = BAD_CASES[case]
    data = copy.deepcopy(paper_dict)
    mutate(data)
    with pytest.raises(ScenarioError) as info:
        _load_mutated(tmp_path, data)
    err = info.value
    assert err.field == fld
    assert str(err).startswith(fld + ":")
    assert fragment in str(err)


def test_los_message_format(paper_dict, tmp_path):
    data = copy.deepcopy(paper_dict)
    data["controller"]["k1"] = 3.0
    with pytest.raises(ScenarioError, match=r"controller\.k1: k1²=9 must be <= 4\*eps1=4"):
        _load_mutated(tmp_path, data)


def test_neighbours_form_equals_adjacency(paper_dict, tmp_path):
    data = copy.deepcopy(paper_dict)
    del data["coordination"]["adjacency"]
    data["coordination"]["neighbours"] = [[4, 3], [0, 2], [4, 1], [1, 2], [0, 3]]
    assert _load_mutated(tmp_path, data) == scenario_from_dict(paper_dict)
    data["coordination"]["neighbours"][1] = [1]
    with pytest.raises(ScenarioError) as info:
        _load_mutated(tmp_path, data)
    assert info.value.field == "coordination.neighbours[1][0]"


def test_unknown_name_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="paper_v0"):
        load_scenario("no_such_scenario")
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "missing.toml")


def test_invalid_toml_syntax(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("name = \n", encoding="utf-8")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(p)


# ---------------------------------------------------------------------------------------
# replace()


def test_replace_dotted_overrides(paper_scenario):
    sc = paper_scenario
    new = sc.replace(**{"controller.k1": 0.5, "disturbances.noise.enabled": True})
    assert new.controller.k1 == 0.5
    assert new.disturbances.noise.enabled is True
    assert new.controller.k2 == sc.controller.k2
    assert sc.controller.k1 == 1.0  # original untouched
    assert new != sc

    assert sc.replace(dt=0.1).dt == 0.1
    assert sc.replace(**{"sim.duration": 10.0}).duration == 10.0
    assert sc.replace(controller__rate_cap=None).controller.rate_cap is None
    v = sc.replace(**{"vehicles[2].eta0": [1, 2, 3, 0, 0]}).vehicles[2]
    assert v.eta0 == (1.0, 2.0, 3.0, 0.0, 0.0)
    assert (
        sc.replace(**{"disturbances.current.direction": 1.0}).disturbances.current.direction == 1.0
    )

    helix = {"kind": "helix", "center": [0, 0, 0], "radius": 20, "pitch": 5, "turns": 2}
    h = sc.replace(**{"vehicles[0].path": helix})
    assert h.vehicles[0].path.kind == "helix"
    h2 = h.replace(**{"vehicles[0].path.radius": 25.0})
    assert h2.vehicles[0].path["radius"] == 25.0
    assert h2.vehicles[0].path["clockwise"] is False  # default filled in

    # dataclass values are accepted too
    two = sc.replace(
        vehicles=sc.vehicles[:2],
        **{"coordination.K": [1, 2], "coordination.neighbours": [[1], [0]]},
    )
    assert two.n_vehicles == 2 and two.coordination.adjacency == ((0.0, 1.0), (1.0, 0.0))
    assert isinstance(sc.vehicles[0].path, PathSpec)

    # None-valued fields survive a file round trip
    no_cap = sc.replace(**{"controller.rate_cap": None, "controller.v_max": None})
    assert scenario_from_dict(scenario_to_dict(no_cap)) == no_cap


def test_replace_revalidates(paper_scenario):
    with pytest.raises(ScenarioError) as info:
        paper_scenario.replace(**{"controller.k1": 5.0})
    assert info.value.field == "controller.k1"
    with pytest.raises(ScenarioError) as info:
        paper_scenario.replace(**{"controller.k9": 1.0})
    assert info.value.field == "controller.k9"
    with pytest.raises(ScenarioError) as info:
        paper_scenario.replace(**{"vehicles[7].s0": 1.0})
    assert info.value.field == "vehicles[7].s0"
    with pytest.raises(ScenarioError) as info:
        paper_scenario.replace(**{"disturbances.comm.dropout": 2.0})
    assert info.value.field == "disturbances.comm.dropout"
    with pytest.raises(ScenarioError) as info:
        paper_scenario.replace(vehicles=paper_scenario.vehicles[:2])
    assert info.value.field == "coordination.K"
