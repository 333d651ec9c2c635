"""Directed follower graphs: the block triangular Sylvester solver, the exact
H2 cost against python-control's full error system, the Riccati recipe with
the coupling gain from min Re lambda, and the checks on directed input."""

import dataclasses
import json

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import h2lmi
from h2lmi import Graph, design, h2_cost
from h2lmi.cli import main
from h2lmi.errors import GraphError, H2LMIError, NumericalError, ParameterError
from h2lmi.evaluate.directed import directed_cost
from h2lmi.linalg.blocktri import kron_sum, solve_kron_sylvester

from .strategies import fd_gradient, homogeneous_problems, moderate_design, seeds


@st.composite
def triangular_systems(draw):
    """Random block triangular Sylvester equations, Hurwitz coefficients;
    some with a repeated eigenvalue in T (a defective Kronecker sum)."""
    rng = np.random.default_rng(draw(seeds))
    p, q = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    n, m = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    repeated = draw(st.booleans())

    def tri(k):
        T = np.triu(rng.normal(size=(k, k)) + 1j * rng.normal(size=(k, k)), 1)
        d = np.ones(k) if repeated else 0.5 + rng.random(k) + 0.3j * rng.normal(size=k)
        return T + np.diag(d)

    def hurwitz(k):
        return -2.0 * np.eye(k) + 0.3 * rng.normal(size=(k, k))
    A0, B0 = hurwitz(n), hurwitz(m)
    A1, B1 = -0.5 * np.eye(n) + 0.1 * rng.normal(size=(n, n)), \
        -0.5 * np.eye(m) + 0.1 * rng.normal(size=(m, m))
    C = rng.normal(size=(p * n, q * m)) + 1j * rng.normal(size=(p * n, q * m))
    return tri(p), A0, A1, tri(q), B0, B1, C, draw(st.sampled_from([None, 1, 2, 3]))


@settings(max_examples=40, deadline=None)
@given(triangular_systems())
def test_block_triangular_solver_matches_dense_bartels_stewart(system):
    """Against scipy's dense Bartels-Stewart on the assembled matrices."""
    T, A0, A1, S, B0, B1, C, block = system
    X = solve_kron_sylvester(T, A0, A1, S, B0, B1, C, block=block)
    Ad, Bd = kron_sum(T, A0, A1), kron_sum(S, B0, B1)
    ref = sla.solve_sylvester(Ad, Bd.conj().T, -C)
    assert np.abs(X - ref).max() <= 1e-10 * np.abs(ref).max()
    res = Ad @ X + X @ Bd.conj().T + C
    assert np.abs(res).max() <= 1e-12 * (np.abs(Ad).max() + np.abs(Bd).max()) \
        * np.abs(X).max() * max(X.shape)


def test_block_triangular_solver_refuses_a_singular_equation():
    T = np.array([[1.0 + 0j]])
    A0 = np.array([[1.0]])
    with pytest.raises(NumericalError, match="singular"):
        # (1 + 0) X + X (-1 + 0)^* = -C: eigenvalues 1 and -1 sum to zero
        solve_kron_sylvester(T, A0, np.zeros((1, 1)), T, -A0, np.zeros((1, 1)),
                             np.ones((1, 1)), block=1)


@st.composite
def directed_graphs(draw, max_followers=8):
    """A random arborescence from the leaders (every follower reachable) plus
    extra random arcs, random weights; sometimes a directed path with unit
    weights (L1 one Jordan block)."""
    rng = np.random.default_rng(draw(seeds))
    M = draw(st.integers(1, max_followers))
    K = draw(st.integers(1, 2))
    if draw(st.booleans()):
        edges = [[1, M + 1]] + [[i + 1, i] for i in range(1, M)]
        return Graph.from_edges(edges, M, K, directed=True) if K == 1 else \
            Graph.from_edges(edges + [[M, M + 2]], M, K, directed=True)
    edges = []
    for i in range(M):
        src = int(rng.integers(0, i + K))   # an earlier follower or a leader
        src = src + 1 if src < i else M + 1 + (src - i)
        edges.append([i + 1, src, float(rng.uniform(0.5, 2.0))])
    for _ in range(int(rng.integers(0, 2 * M + 1))):
        i, j = rng.integers(1, M + 1, size=2)
        if i != j and not any(e[0] == i and e[1] == j for e in edges):
            edges.append([int(i), int(j), float(rng.uniform(0.5, 2.0))])
    for k in range(K):                       # every leader talks to someone
        if not any(e[1] == M + 1 + k for e in edges):
            edges.append([int(rng.integers(1, M + 1)), M + 1 + k, 1.0])
    return Graph.from_edges(edges, M, K, directed=True)


@settings(max_examples=25, deadline=None)
@given(homogeneous_problems(max_followers=4), directed_graphs())
def test_directed_cost_matches_python_control(problem, graph):
    """The structured directed J against python-control's H2 norm of the
    full 2 M n-state error system (no Schur form, no cascade)."""
    p = dataclasses.replace(problem, graph=graph)
    r = moderate_design(p, limit=50, J_max=1e6, errors=H2LMIError)
    a = h2_cost(p, r.F, r.G)
    b = h2_cost(p, r.F, r.G, method="full")
    assert a.method == "directed" and a.stable and b.stable
    assert a.J == pytest.approx(b.J, rel=1e-9)
    # riccati's directed rule: c Re(lambda) >= 1/2 on every eigenvalue
    assert r.design.data.c * graph.complex_eigenvalues.real.min() == pytest.approx(0.5)
    assert r.status == "certified" and r.J <= r.gamma <= r.J * (1 + 1e-5)


def test_defective_L1_directed_path(hom):
    """A directed path with unit weights: L1 = I - shift, one Jordan block
    of the eigenvalue 1; checked against python-control."""
    M = 6
    g = Graph.from_edges([[1, M + 1]] + [[i + 1, i] for i in range(1, M)], M, 1,
                         directed=True)
    L1 = g.L1_dense()
    assert np.allclose(np.diag(L1), 1)
    assert np.linalg.matrix_rank(L1 - np.eye(M)) == M - 1
    p = dataclasses.replace(hom, graph=g)
    r = design(p, "riccati")
    a, b = h2_cost(p, r.F, r.G), h2_cost(p, r.F, r.G, method="full")
    assert a.J == pytest.approx(b.J, rel=1e-9)


@settings(max_examples=15, deadline=None)
@given(homogeneous_problems(max_followers=6))
def test_undirected_graph_declared_directed_gives_the_symmetric_cost(problem):
    """The same graph through the directed path (Schur, cascade) and the
    mode decomposition of the symmetric one."""
    r = moderate_design(problem, limit=50, J_max=1e6, errors=H2LMIError)
    g = problem.graph
    gd = Graph.from_blocks(g.L1, g.L2, directed=True)
    J = directed_cost(dataclasses.replace(problem, graph=gd), r.F, r.G).J
    assert J == pytest.approx(r.J, rel=1e-9)


def test_directed_graph_checks():
    with pytest.raises(GraphError, match="followers 3, 4 receive from no leader"):
        Graph.from_edges([[1, 5], [2, 1], [3, 4], [4, 3]], 4, 1, directed=True)
    with pytest.raises(GraphError, match="leader 3 receive"):
        Graph.from_edges([[3, 1], [1, 3], [2, 1]], 2, 1, directed=True)
    with pytest.raises(GraphError, match="directed must be true or false"):
        Graph.from_blocks(np.eye(2), directed="yes")
    with pytest.raises(GraphError, match="declare it directed"):
        Graph.from_blocks([[2.0, -1.0], [0.0, 1.0]])
    # not an M-matrix: a positive off-diagonal entry, or a row sum below zero
    with pytest.raises(GraphError, match="negative edge weight"):
        Graph.from_blocks([[2.0, 0.5], [-1.0, 1.0]], directed=True)
    with pytest.raises(GraphError, match="diagonal smaller than the neighbour"):
        Graph.from_blocks([[1.0, -2.0], [-1.0, 1.0]], directed=True)
    g = Graph.from_edges([[1, 4], [2, 1, 2.0], [3, 2], [1, 3]], 3, 1, directed=True)
    assert g.directed and not np.allclose(g.L1_dense(), g.L1_dense().T)
    with pytest.raises(ParameterError, match="undirected"):
        _ = g.eigenvalues
    w = g.complex_eigenvalues
    assert np.all(w.real > 0) and np.allclose(np.sort_complex(w),
                                              np.sort_complex(np.linalg.eigvals(g.L1_dense())))
    # -L1^{-1} L2: rows sum to one (containment of the leaders' hull)
    assert np.allclose(g.hull_weights().sum(axis=1), 1)
    with pytest.raises(GraphError, match="DiGraph export is not implemented"):
        g.to_networkx()
    back = Graph.from_edges(g.to_dict()["edges"], 3, 1, directed=True)
    assert np.array_equal(back.L1_dense(), g.L1_dense())
    assert np.array_equal(back.L2.toarray(), g.L2.toarray())


def test_directed_problems_refuse_what_needs_symmetry(hom, het):
    g = Graph.from_edges([[1, 5], [2, 1], [3, 2], [4, 3], [1, 4]], 4, 1, directed=True)
    p = dataclasses.replace(hom, graph=g)
    for method in ("lmi", "lmi-free", "certified", "li2017"):
        with pytest.raises(ParameterError, match="needs an undirected"):
            design(p, method)
    with pytest.raises(ParameterError, match="no lower bound"):
        h2lmi.lower_bound(p)
    with pytest.raises(GraphError, match="homogeneous problems only"):
        dataclasses.replace(het, graph=Graph.from_blocks(
            het.graph.L1, het.graph.L2, directed=True))
    c = h2lmi.compare(p)
    assert [r.method for r in c.rows] == ["riccati", "descent"]
    assert c.lower_bound is None


def _directed_file(tmp_path, hom, graph, name="directed.json"):
    d = hom.to_dict()
    d.pop("simulation", None)
    d["graph"] = graph
    path = tmp_path / name
    path.write_text(json.dumps(d))
    return str(path)


def test_directed_files_in_the_command_line(tmp_path, hom, capsys):
    ring = {"followers": 4, "leaders": 1, "directed": True,
            "edges": [[1, 5], [2, 1], [3, 2], [4, 3], [1, 4]]}
    good = _directed_file(tmp_path, hom, ring)
    assert main(["tune", good, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "certified" and out["J"] <= out["gamma"]
    for graph, needle in (
            ({"followers": 4, "leaders": 1, "directed": True,
              "edges": [[1, 5], [2, 1], [3, 4], [4, 3]]}, "receive from no leader"),
            ({"followers": 2, "leaders": 1, "directed": "yes",
              "edges": [[1, 3], [2, 1]]}, "'directed' must be true or false"),
            ({"followers": 2, "leaders": 1, "directed": True,
              "edges": [[3, 1], [2, 1]]}, "leader 3 receive")):
        bad = _directed_file(tmp_path, hom, graph, "bad.json")
        assert main(["tune", bad]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1
    assert main(["tune", good, "--method", "lmi"]) == 2
    assert "needs an undirected" in capsys.readouterr().err
    assert main(["check", good]) == 0
    assert "directed, eigenvalues of L1 with real parts" in capsys.readouterr().out


def test_builtin_directed_example_matches_the_directed_page():
    """The directed-graphs page (docs/guide/directed.md): riccati on
    paper-directed, gamma 1.47363 certified and J 1.47363; J against
    python-control's full system."""
    p = h2lmi.builtin_problem("paper-directed")
    assert p.graph.directed
    r = design(p, "riccati")
    assert r.status == "certified" and f"{r.gamma:.5f}" == "1.47363"
    assert f"{r.J:.5f}" == "1.47363"
    assert r.J == pytest.approx(h2_cost(p, r.F, r.G, method="full").J, rel=1e-9)
    assert r.J <= r.gamma


@settings(max_examples=8, deadline=None)
@given(homogeneous_problems(max_followers=3), directed_graphs(max_followers=5))
def test_directed_descent_gradient_and_result(problem, graph):
    """Its gradient against central finite differences (1e-6), its J
    against the structured directed J, never above the Riccati start, and
    a re-verified certificate."""
    from h2lmi.evaluate.gradient import full_cost_and_gradient
    p = dataclasses.replace(problem, graph=graph)
    r = moderate_design(p, errors=H2LMIError)
    F, G = np.array(r.F), np.array(r.G)
    J, dF, dG = full_cost_and_gradient(p, F, G)
    assert J == pytest.approx(r.J, rel=1e-9)
    an = np.concatenate([dF.ravel(), dG.ravel()])
    assume(np.linalg.norm(an) * max(np.linalg.norm(F), np.linalg.norm(G), 1) < 1e3 * J)
    num = fd_gradient(lambda F, G: full_cost_and_gradient(p, F, G)[0], F, G)
    assert np.linalg.norm(an - num) <= 1e-6 * np.linalg.norm(num) + 1e-9 * J
    try:
        d = design(p, "descent", maxiter=60)
    except H2LMIError:
        assume(False)
    assert d.J <= r.J * (1 + 1e-12)
    assert d.status == "certified" and d.design.certificate.passed and d.J <= d.gamma


def test_directed_descent_on_the_builtin_example():
    """The directed-graphs page: descent takes paper-directed from 1.47363
    (riccati) to 1.39057; J against the full error system in 40-digit
    arithmetic. Where the
    search stops depends on the machine's rounding (1.3905741 with
    OpenBLAS's Haswell kernels, 1.3905780 with its Prescott kernels), so
    J is held to 2e-5 of the page's digits, not to them."""
    from h2lmi.evaluate.reference import mp_full_cost
    p = h2lmi.builtin_problem("paper-directed")
    d = design(p, "descent")
    assert abs(d.J - 1.39057) <= 2e-5 and d.status == "certified"
    ref = mp_full_cost(p, d.F, d.G, dps=40)
    assert d.J == pytest.approx(ref, rel=1e-8) and ref <= d.gamma


def test_cancelling_high_gain_cost_is_refined_or_refused(hom):
    """At high gains the three structured parts of the directed J are huge
    and cancel (paper-directed, ||F|| ~ 1e4: 4e8 - 9e8 + 4e8): the cost is
    then recomputed on the full system in double-double (against 40
    digits), and a system too large for that raises instead of printing
    digits it cannot guarantee: already at 100 x the recipe's gains on a
    201-follower graph, whose parts' rounding could reach 7e-9."""
    from h2lmi.evaluate.reference import mp_full_cost
    from h2lmi.methods.riccati import directed_riccati_gains
    from h2lmi.model.generate import random_directed_graph
    p = h2lmi.builtin_problem("paper-directed")
    d = design(p, "descent", gain_cap=1e4)
    c = directed_cost(p, d.F, d.G)
    assert "refined" in c.detail and np.abs(c.contributions).max() > 1e7 * c.J
    assert c.J == pytest.approx(mp_full_cost(p, d.F, d.G, dps=40), rel=1e-10)
    big = dataclasses.replace(hom, graph=random_directed_graph(5, followers=201,
                                                               leaders=3))
    F, G = directed_riccati_gains(big)[:2]
    plain = directed_cost(big, F, G)
    assert plain.detail == "" and plain.rel_error <= 1e-9
    for scale in (100, 1e4):
        with pytest.raises(NumericalError, match="too large to refine"):
            directed_cost(big, scale * F, G)


@settings(max_examples=10, deadline=None)
@given(homogeneous_problems(max_followers=3), directed_graphs(max_followers=8))
def test_structured_directed_gradient_matches_the_dense_one(problem, graph):
    """The Schur-form gradient (observability Gramian by block-reversed
    solves, contractions with T) against the dense full-system Gramians."""
    from h2lmi.evaluate.directed import directed_cost_and_gradient
    from h2lmi.evaluate.gradient import full_cost_and_gradient
    p = dataclasses.replace(problem, graph=graph)
    r = moderate_design(p, errors=H2LMIError)
    a = directed_cost_and_gradient(p, r.F, r.G)
    b = full_cost_and_gradient(p, r.F, r.G)
    assert a[0] == pytest.approx(b[0], rel=1e-9)
    scale = np.linalg.norm(np.concatenate([b[1].ravel(), b[2].ravel()]))
    assert np.linalg.norm(a[1] - b[1]) <= 1e-8 * scale
    assert np.linalg.norm(a[2] - b[2]) <= 1e-8 * scale


def test_directed_descent_uses_the_structured_gradient_on_larger_graphs(hom,
                                                                       monkeypatch):
    """Above DENSE_STATES the structured gradient drives the descent (the
    dense one is made to fail): a directed ring of 25 followers (150
    states), never above its start."""
    import h2lmi.methods.descent_directed as dd
    from h2lmi.model.generate import random_directed_graph

    def dense(*_):
        raise AssertionError("the dense full-system gradient was used")
    import h2lmi.evaluate.gradient as engine
    monkeypatch.setattr(engine, "full_cost_and_gradient", dense)
    p = dataclasses.replace(hom, graph=random_directed_graph(4, followers=25, leaders=2,
                                                             family="ring"))
    assert 2 * 25 * hom.agent.n > dd.DENSE_STATES
    r = design(p, "riccati")
    d = design(p, "descent", maxiter=15)
    assert d.J <= r.J and d.status == "certified"
