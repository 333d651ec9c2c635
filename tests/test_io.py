"""Problem files: one schema in JSON and TOML, built-ins, schema errors."""

import json
from importlib import resources

import numpy as np
import pytest

from h2lmi import builtin_problem, load_problem, save_problem
from h2lmi.errors import (
    GraphError,
    ProblemFileError,
    RegulatorEquationError,
    ShapeError,
)
from h2lmi.model.io import BUILTIN_PROBLEMS, problem_from_dict

DATA = resources.files("h2lmi.data")


def equal_problems(a, b):
    assert a.kind == b.kind
    assert abs(a.graph.L1 - b.graph.L1).max() == 0
    assert abs(a.graph.L2 - b.graph.L2).max() == 0
    agents_a = [a.agent] if a.kind == "homogeneous" else list(a.followers)
    agents_b = [b.agent] if b.kind == "homogeneous" else list(b.followers)
    assert len(agents_a) == len(agents_b)
    for x, y in zip(agents_a, agents_b):
        for k in ("A", "B", "E", "C1", "D1", "C2", "D2"):
            np.testing.assert_array_equal(getattr(x, k), getattr(y, k))
    if a.kind == "heterogeneous":
        np.testing.assert_array_equal(a.leader.S, b.leader.S)
        np.testing.assert_array_equal(a.leader.R, b.leader.R)


@pytest.mark.parametrize("name", ["paper_homogeneous", "paper_heterogeneous"])
def test_json_and_toml_files_define_the_same_problem(name):
    a = load_problem(str(DATA / f"{name}.json"))
    b = load_problem(str(DATA / f"{name}.toml"))
    equal_problems(a, b)
    equal_problems(a, builtin_problem(name.replace("_", "-")))


def test_builtin_names_resolve(hom, het):
    assert set(BUILTIN_PROBLEMS) == {"paper-homogeneous", "paper-heterogeneous",
                                     "paper-directed"}
    assert hom.name == "paper-homogeneous" and het.name == "paper-heterogeneous"
    with pytest.raises(ProblemFileError, match="unknown built-in"):
        builtin_problem("paper")


@pytest.mark.parametrize("name", list(BUILTIN_PROBLEMS))
def test_save_and_reload_round_trip(tmp_path, name):
    p = builtin_problem(name)
    path = tmp_path / "p.json"
    save_problem(p, path)
    equal_problems(p, load_problem(path))
    assert json.loads(path.read_text())["graph"]["edges"]


def test_graph_forms_in_files(hom):
    d = hom.to_dict()
    for graph in (
        {"L1": hom.graph.L1_dense().tolist()},
        {"followers": 6, "leaders": 3, "edges": d["graph"]["edges"]},
        {"laplacian": hom.graph.laplacian().toarray().tolist()},
    ):
        p = problem_from_dict({**d, "graph": graph})
        assert abs(p.graph.L1 - hom.graph.L1).max() == 0


def hom_dict():
    return json.loads((DATA / "paper_homogeneous.json").read_text())


@pytest.mark.parametrize("mutate,exc,fragment", [
    (lambda d: d.update(kind="mixed"), ProblemFileError, "'kind' must be"),
    (lambda d: d.pop("graph"), ProblemFileError, "missing key"),
    (lambda d: d.update(agnt={}), ProblemFileError, "unknown key.*agnt"),
    (lambda d: d["agent"].pop("D2"), ProblemFileError, "missing key.*D2"),
    (lambda d: d["graph"].update(L1=[[1]]), ProblemFileError, "exactly one of"),
    (lambda d: d.update(graph={"edges": [[1, 2]], "followers": 2}),
     ProblemFileError, "missing key.*leaders"),
    (lambda d: d["agent"].update(B=[[1], [2]]), ShapeError, "B must have 3 rows"),
    (lambda d: d.update(graph={"edges": [[1, 2]], "followers": 2, "leaders": 1}),
     GraphError, "leader 3 talks to no follower"),
])
def test_schema_errors(mutate, exc, fragment):
    d = hom_dict()
    mutate(d)
    with pytest.raises(exc, match=fragment):
        problem_from_dict(d)


def test_file_errors(tmp_path):
    with pytest.raises(ProblemFileError, match="cannot read"):
        load_problem(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"kind": "homogeneous",, }')
    with pytest.raises(ProblemFileError, match="invalid JSON at line 1"):
        load_problem(bad)
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "homogeneous"\n[agent\n')
    with pytest.raises(ProblemFileError, match="invalid TOML"):
        load_problem(bad)
    with pytest.raises(ProblemFileError, match="unknown problem file type"):
        load_problem(tmp_path / "p.yaml")


def test_heterogeneous_follower_count_mismatch_and_regulation():
    d = json.loads((DATA / "paper_heterogeneous.json").read_text())
    d2 = json.loads(json.dumps(d))
    d2["graph"]["followers"] = 5
    with pytest.raises(ProblemFileError, match="5 but the problem has 6"):
        problem_from_dict(d2)
    d3 = json.loads(json.dumps(d))
    d3["followers"][2]["B"] = [[0], [0], [1]]  # b_3 != f_3
    with pytest.raises(RegulatorEquationError, match="follower 3"):
        problem_from_dict(d3)


def test_large_edge_file_loads_without_dense_matrices(tmp_path):
    M = 20_000
    i = np.arange(1, M)
    d = hom_dict()
    d["graph"] = {"followers": M, "leaders": 1,
                  "edges": np.column_stack([i, i + 1]).tolist() + [[M + 1, 1]]}
    path = tmp_path / "big.json"
    path.write_text(json.dumps(d))
    p = load_problem(path)
    assert p.graph.L1.nnz == 3 * M - 2
