"""One error hierarchy (uuv_marl.errors), and graphs validated when a scenario loads."""

from __future__ import annotations

import pickle

import pytest

from uuv_marl import errors
from uuv_marl.cli import main
from uuv_marl.graph import CommGraph
from uuv_marl.scenario import dump_scenario, load_scenario

DISCONNECTED = [[0, 1, 0, 0, 0], [1, 0, 0, 0, 0], [0, 0, 0, 1, 0], [0, 0, 0, 0, 1], [0, 0, 1, 0, 0]]


def test_hierarchy_and_old_names():
    from uuv_marl.cli import CLIError
    from uuv_marl.graph import GraphError
    from uuv_marl.paths import PathSpecError
    from uuv_marl.scenario import ScenarioError

    assert ScenarioError is errors.ScenarioError and issubclass(ScenarioError, ValueError)
    assert PathSpecError is errors.PathSpecError and GraphError is errors.GraphError
    assert issubclass(PathSpecError, ScenarioError) and issubclass(GraphError, ScenarioError)
    assert CLIError is errors.CLIError and issubclass(CLIError, errors.UUVMarlError)
    assert issubclass(ScenarioError, errors.UUVMarlError)
    e = GraphError("coordination.adjacency", "bad")
    assert (e.field, str(e)) == ("coordination.adjacency", "coordination.adjacency: bad")
    e2 = pickle.loads(pickle.dumps(e))
    assert (type(e2), e2.field, str(e2)) == (GraphError, e.field, str(e))


def test_errors_module_is_the_bottom_layer():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(errors))
    mods = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    mods += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not [m for m in mods if m and m.startswith("uuv_marl")]


def test_rl_modules_do_not_import_the_cli():
    import ast
    import pathlib

    import uuv_marl.rl

    for f in pathlib.Path(uuv_marl.rl.__file__).parent.glob("*.py"):
        tree = ast.parse(f.read_text())
        mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert "uuv_marl.cli" not in mods, f.name


def test_disconnected_graph_refused_at_load_with_the_env_message(tmp_path):
    sc = load_scenario("paper_v0")
    with pytest.raises(errors.GraphError) as at_load:
        sc.replace(**{"coordination.adjacency": DISCONNECTED})
    assert at_load.value.field == "coordination.adjacency"
    assert isinstance(at_load.value, errors.ScenarioError)
    with pytest.raises(errors.GraphError) as direct:
        CommGraph(DISCONNECTED)
    assert "not strongly connected" in at_load.value.detail
    assert at_load.value.detail == direct.value.detail  # the same message
    with pytest.raises(errors.GraphError) as nb:
        sc.replace(**{"coordination.neighbours": [[1], [0], [3], [4], [2]]})
    assert nb.value.field == "coordination.neighbours"
    assert nb.value.detail == direct.value.detail


def test_show_scenario_refuses_disconnected_graph(tmp_path, capsys):
    # write the file by hand (dump_scenario needs a valid Scenario)
    good = dump_scenario(load_scenario("paper_v0"), tmp_path / "good.toml")
    text = good.read_text()
    start = text.index("adjacency = ")
    end = text.index("\n", start)
    bad = tmp_path / "bad.toml"
    bad.write_text(text[:start] + f"adjacency = {DISCONNECTED}" + text[end:])
    assert main(["show-scenario", str(good)]) == 0
    capsys.readouterr()
    assert main(["show-scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "coordination.adjacency: graph is not strongly connected" in err
    assert "Traceback" not in err
