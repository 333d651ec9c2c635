"""Interoperability: python-control systems, networkx graphs, MATLAB files.

Expected values come from outside the code under test: python-control's
H2 norm of the exported systems against h2lmi's structured J (two
independent computations), networkx's own Laplacian against h2lmi's, and
scipy.io's reader / writer for the .mat files.
"""

import csv

import control
import networkx as nx
import numpy as np
import pytest
import scipy.io
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import h2lmi
from h2lmi import Agent, Graph
from h2lmi.errors import GraphError, ProblemFileError, ShapeError
from h2lmi.methods.result import load_gains
from h2lmi.model.generate import GRAPH_FAMILIES, random_graph
from h2lmi.model.io import load_problem, save_problem

from .strategies import homogeneous_problems, moderate, seeds


def h2_squared(sys):
    """python-control's H2 norm (its Lyapunov route, not h2lmi's)."""
    return control.norm(sys, 2, method="scipy") ** 2


# ------------------------------------------------------------ python-control
@pytest.mark.parametrize("source,method", [
    ("paper-homogeneous", "riccati"), ("paper-homogeneous", "certified"),
    ("paper-homogeneous", "li2017"), ("paper-heterogeneous", "riccati"),
    ("paper-heterogeneous", "qin2018")])
def test_closed_loop_h2_norm_is_J(source, method):
    res = h2lmi.design(h2lmi.load_problem(source), method)
    sys = res.closed_loop()
    assert isinstance(sys, control.StateSpace)
    assert h2_squared(sys) == pytest.approx(res.J, rel=1e-9)
    M = res.problem.n_followers
    assert sys.input_labels[0] == "d_1[1]" and sys.output_labels[-1].startswith(
        f"eps_{M}[")


@settings(max_examples=8)
@given(homogeneous_problems(max_followers=5))
def test_closed_loop_h2_norm_is_J_random(problem):
    res = h2lmi.design(problem, "riccati")
    if not moderate(res.F, res.G):
        return
    assert h2_squared(res.closed_loop()) == pytest.approx(res.J, rel=1e-8)


def _interconnect_homogeneous(problem, ctrls):
    """The followers and their controllers wired through the graph (leaders
    at rest: they receive nothing and no disturbance reaches them), from the
    exported matrices only: x' = A x + B u + E d, y = C1 x + D1 d,
    zeta = (L1 (x) I) y, psi = (L1 (x) I) w, u = C_c w. Output (L1 (x) I) z."""
    a, L1 = problem.agent, problem.graph.L1_dense()
    M, n, r = problem.n_followers, a.n, a.r
    k = ctrls[0]
    nw = k.nstates
    Bz, Bp = k.B[:, :r], k.B[:, r:]
    I = np.eye(M)
    Ax = np.kron(I, a.A)
    A = np.block([
        [Ax, np.kron(I, a.B @ k.C)],
        [np.kron(L1, Bz @ a.C1), np.kron(I, k.A) + np.kron(L1, Bp)]])
    E = np.vstack([np.kron(I, a.E), np.kron(L1, Bz @ a.D1)])
    C = np.kron(L1, np.eye(a.p)) @ np.hstack([np.kron(I, a.C2),
                                               np.kron(I, a.D2 @ k.C)])
    assert A.shape == (M * (n + nw),) * 2
    return control.ss(A, E, C, 0)


@pytest.mark.parametrize("method", ["riccati", "li2017", "certified"])
def test_controllers_wired_through_the_graph_give_J(hom, method):
    res = h2lmi.design(hom, method)
    ctrls = res.controllers()
    assert len(ctrls) == hom.n_followers
    a = hom.agent
    assert all(c.ninputs == a.r + a.n and c.noutputs == a.m for c in ctrls)
    assert ctrls[0].input_labels[0] == "zeta[1]"
    assert h2_squared(_interconnect_homogeneous(hom, ctrls)) == pytest.approx(
        res.J, rel=1e-9)


def test_heterogeneous_controllers_wired_through_the_graph(het):
    res = h2lmi.design(het, "riccati")
    ctrls = res.controllers()
    fol, g = het.followers, het.graph
    L1, L2 = g.L1_dense(), g.L2.toarray()
    S = het.leader.S
    nl, M, K = S.shape[0], g.n_followers, g.n_leaders
    # blocks: x_f, controller states (w_i, v_i) per follower, x_l
    nxs = [f.n for f in fol]
    nx_, nc = sum(nxs), sum(c.nstates for c in ctrls)
    bd = sla.block_diag
    A_x, B_x = bd(*[f.A for f in fol]), bd(*[f.B for f in fol])
    C1 = bd(*[f.C1 for f in fol])
    Ac, Cc = bd(*[c.A for c in ctrls]), bd(*[c.C for c in ctrls])
    # controller inputs: y_i and rho = -(L1 (x) I) v - (L2 (x) I) x_l
    By = bd(*[c.B[:, :f.r] for c, f in zip(ctrls, fol)])
    Brho = bd(*[c.B[:, f.r:] for c, f in zip(ctrls, fol)])
    # v_i is the last nl states of each controller
    sel_v = np.zeros((M * nl, nc))
    off = 0
    for i, c in enumerate(ctrls):
        sel_v[i * nl:(i + 1) * nl, off + c.nstates - nl:off + c.nstates] = np.eye(nl)
        off += c.nstates
    IS = np.eye(nl)
    A = np.block([
        [A_x, B_x @ Cc, np.zeros((nx_, K * nl))],
        [By @ C1, Ac - Brho @ np.kron(L1, IS) @ sel_v, -Brho @ np.kron(L2, IS)],
        [np.zeros((K * nl, nx_ + nc)), np.kron(np.eye(K), S)]])
    # the same dynamics as the protocol's closed loop (states reordered)
    from h2lmi.studies.simulate import closed_loop
    loop = closed_loop(het, res.F, res.G)
    order = []   # h2lmi's loop: (x_f, w_f, v_f, x_l) -> ours: x_f, (w_i, v_i)_i, x_l
    w0, v0, off_w, off_v = nx_, 2 * nx_, 0, 0
    order += list(range(nx_))
    for f in fol:
        order += list(range(w0 + off_w, w0 + off_w + f.n))
        order += list(range(v0 + off_v, v0 + off_v + nl))
        off_w += f.n
        off_v += nl
    order += list(range(2 * nx_ + M * nl, loop.A.shape[0]))
    assert np.allclose(loop.A[np.ix_(order, order)], A, atol=1e-12)
    # disturbances to eps = (L1 (x) I) z_f with leaders and references at rest
    p = het.leader.R.shape[0]
    E = np.vstack([bd(*[f.E for f in fol]), By @ bd(*[f.D1 for f in fol])])
    C2, D2 = bd(*[f.C2 for f in fol]), bd(*[f.D2 for f in fol])
    C = np.kron(L1, np.eye(p)) @ np.hstack([C2, D2 @ Cc])
    # the references v_i are unreachable from d (they start and stay at 0):
    # keep x_f and the w_i (python-control's norm returns inf for a
    # singular Gramian when rounding makes an eigenvalue negative)
    is_v = np.zeros(nx_ + nc, bool)
    is_v[nx_:] = sel_v.any(axis=0)
    keep = np.flatnonzero(~is_v)
    sys = control.ss(A[np.ix_(keep, keep)], E[keep], C[:, keep], 0)
    assert h2_squared(sys) == pytest.approx(res.J, rel=1e-9)


def test_agent_from_statespace_round_trip(hom):
    a = hom.agent
    sys = control.ss(a.A, a.B, a.C1, np.zeros((a.r, a.m)))
    b = Agent.from_statespace(sys, E=a.E, D1=a.D1, C2=a.C2, D2=a.D2)
    for k in ("A", "B", "E", "C1", "D1", "C2", "D2"):
        assert np.array_equal(getattr(a, k), getattr(b, k))
    plant = a.to_statespace()
    assert plant.input_labels == ["u[1]"] + [f"d[{i + 1}]" for i in range(a.q)]
    # u -> y of the exported plant is the system it came from
    assert np.allclose(plant.C[:a.r], a.C1) and np.allclose(plant.B[:, :a.m], a.B)
    assert np.allclose(plant.D[:a.r, a.m:], a.D1)


def test_agent_from_statespace_refuses_what_does_not_fit(hom):
    a = hom.agent
    kw = dict(E=a.E, D1=a.D1, C2=a.C2, D2=a.D2)
    with pytest.raises(ShapeError, match="control.StateSpace"):
        Agent.from_statespace(control.tf([1], [1, 1]), **kw)
    with pytest.raises(ShapeError, match="discrete-time"):
        Agent.from_statespace(control.ss(a.A, a.B, a.C1, 0, 0.1), **kw)
    with pytest.raises(ShapeError, match="feedthrough"):
        Agent.from_statespace(control.ss(a.A, a.B, a.C1, np.ones((a.r, a.m))), **kw)
    with pytest.raises(ShapeError, match="from_statespace"):
        Agent.from_statespace((a.A, a.B), **kw)


# ------------------------------------------------------------------ networkx
@settings(max_examples=15)
@given(seeds, st.integers(1, 12), st.integers(1, 3),
       st.sampled_from(GRAPH_FAMILIES), st.booleans())
def test_networkx_round_trip_and_laplacian(seed, M, K, family, weighted):
    g = random_graph(seed, followers=M, leaders=K, family=family,
                     weights=(0.1, 5.0) if weighted else None)
    G = g.to_networkx()
    assert [r for _, r in G.nodes(data="role")] == ["follower"] * M + ["leader"] * K
    # networkx's own Laplacian (undirected: leader rows are not zero there,
    # but the follower rows are the paper's [L1, L2])
    Lnx = nx.laplacian_matrix(G, nodelist=range(M + K), weight="weight").toarray()
    assert np.allclose(Lnx[:M, :M], g.L1_dense())
    assert np.allclose(Lnx[:M, M:], g.L2.toarray())
    leaders = [v for v, r in G.nodes(data="role") if r == "leader"]
    back = Graph.from_networkx(G, leaders=leaders)
    assert np.array_equal(back.L1_dense(), g.L1_dense())
    assert np.array_equal(back.L2.toarray(), g.L2.toarray())


def test_networkx_labels_and_order():
    G = nx.Graph()
    G.add_nodes_from(["L1", "b", "a"])
    G.add_edge("a", "b", weight=2.0)
    G.add_edge("L1", "a", weight=0.5)
    followers, leaders = Graph.networkx_order(G, ["L1"])
    assert followers == ["b", "a"] and leaders == ["L1"]
    g = Graph.from_networkx(G, leaders=["L1"])
    assert np.array_equal(g.L1_dense(), [[2.0, -2.0], [-2.0, 2.5]])
    assert np.array_equal(g.L2.toarray(), [[0.0], [-0.5]])
    unweighted = Graph.from_networkx(G, leaders="L1", weight=None)
    assert np.array_equal(unweighted.L1_dense(), [[1.0, -1.0], [-1.0, 2.0]])
    H = g.to_networkx(labels=["b", "a", "L1"])
    assert H["a"]["L1"]["weight"] == 0.5 and H.nodes["L1"]["role"] == "leader"


@pytest.mark.parametrize("build,match", [
    (lambda: (nx.DiGraph([(0, 1)]), [1]), "directed"),
    (lambda: (nx.MultiGraph([(0, 1), (0, 1)]), [1]), "multigraph"),
    (lambda: (nx.path_graph(3), [7]), "not nodes"),
    (lambda: (nx.path_graph(3), [2, 2]), "twice"),
    (lambda: (nx.path_graph(4), [2, 3]), "two leaders"),
    (lambda: (nx.Graph([(0, 1, {"weight": "x"})]), [1]), "not a number"),
    (lambda: (nx.Graph([(0, 1, {"weight": -1.0})]), [1]), "weight"),
    (lambda: (nx.Graph([(0, 1), (2, 3)]), [1]), "Assumption 1|connected|reach"),
    (lambda: ([[0, 1]], [1]), "networkx.Graph"),
])
def test_networkx_bad_graphs(build, match):
    G, leaders = build()
    with pytest.raises(GraphError, match=match):
        Graph.from_networkx(G, leaders=leaders)


# -------------------------------------------------------------- MATLAB files
@pytest.mark.parametrize("source", ["paper-homogeneous", "paper-heterogeneous"])
def test_problem_mat_round_trip(source, tmp_path):
    pr = h2lmi.load_problem(source)
    path = tmp_path / "p.mat"
    save_problem(pr, path)
    raw = scipy.io.loadmat(path, simplify_cells=True)   # what MATLAB sees
    assert raw["kind"] == pr.kind
    back = load_problem(path)
    assert back.to_dict() == pr.to_dict()


def test_problem_mat_written_the_matlab_way(hom, tmp_path):
    """As a MATLAB user writes it: structs and a struct array of followers
    (numpy record arrays are what scipy.io writes as MATLAB structs)."""
    a = hom.agent
    keys = ("A", "B", "E", "C1", "D1", "C2", "D2")
    agent = np.empty((1, 1), dtype=[(k, object) for k in keys])
    for k in keys:
        agent[0, 0][k] = getattr(a, k)
    d = hom.graph.to_dict()
    graph = {"followers": float(d["followers"]), "leaders": float(d["leaders"]),
             "edges": np.array(d["edges"], float)}
    path = tmp_path / "hand.mat"
    scipy.io.savemat(path, {"kind": "homogeneous", "name": "hand", "agent": agent,
                            "graph": graph})
    back = load_problem(path)
    assert np.array_equal(back.graph.L1_dense(), hom.graph.L1_dense())
    assert np.array_equal(back.agent.A, a.A) and back.name == "hand"


def test_heterogeneous_followers_as_struct_array(het, tmp_path):
    keys = ("A", "B", "E", "C1", "D1", "C2", "D2")
    arr = np.empty((1, het.n_followers), dtype=[(k, object) for k in keys])
    for i, f in enumerate(het.followers):
        for k in keys:
            arr[0, i][k] = getattr(f, k)
    d = het.to_dict()
    path = tmp_path / "het.mat"
    scipy.io.savemat(path, {"kind": "heterogeneous", "followers": arr,
                            "leader": d["leader"],
                            "graph": {"followers": 6.0,
                                      "leaders": float(d["graph"]["leaders"]),
                                      "edges": np.array(d["graph"]["edges"], float)}})
    back = load_problem(path)
    assert [f.n for f in back.followers] == [f.n for f in het.followers]
    assert all(np.array_equal(f.A, g.A) for f, g in zip(back.followers, het.followers))


def test_bad_mat_files(tmp_path):
    junk = tmp_path / "junk.mat"
    junk.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(ProblemFileError, match="junk.mat"):
        load_problem(junk)
    bad = tmp_path / "bad.mat"
    scipy.io.savemat(bad, {"kind": 3.0})
    with pytest.raises(ProblemFileError, match="kind"):
        load_problem(bad)


@pytest.mark.parametrize("source,method", [
    ("paper-homogeneous", "certified"), ("paper-homogeneous", "li2017"),
    ("paper-heterogeneous", "lmi")])
@pytest.mark.parametrize("suffix", [".mat", ".json"])
def test_design_file_round_trip(source, method, suffix, tmp_path):
    res = h2lmi.design(h2lmi.load_problem(source), method)
    path = tmp_path / f"gains{suffix}"
    res.save(path)
    g = load_gains(path, res.problem)
    assert g.protocol == res.design.protocol and g.method == method
    Fs = g.F if isinstance(g.F, tuple) else (g.F,)
    for a, b in zip(Fs, res.F if isinstance(res.F, tuple) else (res.F,)):
        assert np.array_equal(a, b)
    assert h2lmi.h2_cost(res.problem, g.F, g.G, protocol=g.protocol).J == res.J
    if suffix == ".mat":
        raw = scipy.io.loadmat(path, simplify_cells=True)
        assert raw["gamma"] == res.gamma and raw["status"] == res.status
        assert {"F", "G", "J", "checks", "details"} <= set(raw)
        if method == "certified":
            assert "P" in raw and "Q" in raw


def test_comparison_files_and_frame(hom, tmp_path):
    comp = h2lmi.compare(hom, ["riccati", "li2017"])
    comp.save(tmp_path / "t.mat")
    raw = scipy.io.loadmat(tmp_path / "t.mat", simplify_cells=True)
    assert list(raw["table"]["method"]) == ["riccati", "li2017"]
    assert np.allclose(raw["table"]["J"], [r.result.J for r in comp.rows], rtol=0)
    assert raw["lower_bound"] == comp.lower_bound
    comp.save(tmp_path / "t.csv")
    with open(tmp_path / "t.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["J"]) for r in rows] == [r.result.J for r in comp.rows]
    with pytest.raises(ProblemFileError, match="json, .csv or .mat"):
        comp.save(tmp_path / "t.xlsx")
    df = comp.to_frame()
    assert df.loc["riccati", "lower_bound"] == comp.lower_bound
    assert df.loc["li2017", "J_over_lower_bound"] == pytest.approx(
        comp["li2017"].J / comp.lower_bound)
    assert np.array_equal(df.loc["riccati", "F"], comp["riccati"].F)
    assert str(df.dtypes["J"]) == "float64" and str(df.dtypes["stable"]) == "boolean"
    assert str(df.dtypes["status"]) == "string"
    assert np.isnan(df.loc["li2017", "a_priori_gamma"])   # not the paper's protocol


@settings(max_examples=40)
@given(data=st.data())
def test_corrupt_mat_files_are_one_error(data, tmp_path_factory):
    """Bytes of a real problem / design file, corrupted: always a specific
    h2lmi error or a valid load, never another exception (scipy's reader
    raises zlib, struct and value errors on damaged files)."""
    from h2lmi.errors import H2LMIError
    tmp = tmp_path_factory.mktemp("mat")
    het = h2lmi.load_problem("paper-heterogeneous")
    save_problem(het, tmp / "p.mat")
    base = bytearray((tmp / "p.mat").read_bytes())
    for _ in range(data.draw(st.integers(1, 6))):
        base[data.draw(st.integers(0, len(base) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(1, len(base)))
    (tmp / "bad.mat").write_bytes(bytes(base[:cut]))
    for reader in (load_problem, lambda p: load_gains(p, het)):
        try:
            reader(tmp / "bad.mat")
        except H2LMIError:
            pass


def test_results_tables_load_into_pandas_typed(tmp_path):
    """A sweep table reads into pandas with the same dtype per column from CSV
    and Parquet, however empty a text column is (pandas' own read_csv infers
    float64 for an all-empty 'error' column)."""
    from pathlib import Path

    from h2lmi.batch.results import COLUMNS, read_frame, read_rows, write_rows
    checked_in = (Path(__file__).resolve().parents[1] / "benchmarks" / "results"
                  / "sweep_families.parquet")
    rows = read_rows(checked_in)[:12]
    write_rows(tmp_path / "r.csv", rows)
    a, b = read_frame(checked_in), read_frame(tmp_path / "r.csv")
    assert list(a.columns) == list(COLUMNS) and dict(a.dtypes) == dict(b.dtypes)
    assert str(b.dtypes["error"]) == "string" and str(b.dtypes["J"]) == "float64"
    assert str(b.dtypes["stable"]) == "bool" and str(b.dtypes["instance"]) == "int64"
    assert b["J"].tolist() == [r["J"] for r in rows]


_WRONG = [3.0, "text", np.array([[1.0, 2.0]]), {"x": 1.0},
          np.array([[np.nan]]), np.empty((1, 2), dtype=object)]


@settings(max_examples=40)
@given(target=st.sampled_from(["kind", "name", "agent", "agent.A", "graph",
                               "graph.followers", "graph.edges", "graph.leaders",
                               "simulation", "simulation.t_final",
                               "simulation.followers", "simulation.E", "F", "G",
                               "protocol", "method"]),
       wrong=st.sampled_from(range(len(_WRONG))))
def test_mat_variables_of_the_wrong_type_are_one_error(target, wrong, hom,
                                                       tmp_path_factory):
    """A .mat problem or design file whose variable has the wrong MATLAB type
    (number, string, matrix, struct, NaN, cell) is a specific h2lmi error or
    a valid load, never a raw exception."""
    from h2lmi.errors import H2LMIError
    tmp = tmp_path_factory.mktemp("wrong")
    value = _WRONG[wrong]
    if isinstance(value, np.ndarray) and value.dtype == object:   # a 1 x 2 cell
        value[0, 0], value[0, 1] = np.ones((2, 2)), "x"
    if target in ("F", "G", "protocol", "method"):
        doc = h2lmi.design(hom).to_dict(checks=True)
        doc[target] = value
        scipy.io.savemat(tmp / "g.mat", {k: v for k, v in doc.items()
                                         if v is not None})
        calls = [lambda: load_gains(tmp / "g.mat", hom)]
    else:
        doc = hom.to_dict()
        doc["simulation"] = {"t_final": 5.0, "followers": [[0.0] * 3] * 6}
        head, _, tail = target.partition(".")
        if tail:
            doc[head][tail] = value
        else:
            doc[head] = value
        scipy.io.savemat(tmp / "p.mat", doc)
        calls = [lambda: load_problem(tmp / "p.mat")]
    for call in calls:
        try:
            call()
        except H2LMIError:
            pass
