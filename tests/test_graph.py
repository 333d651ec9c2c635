"""Graph forms, Assumption 1 (each violation named) and spectral data."""


import numpy as np
import pytest
import scipy.sparse as sp

from h2lmi import Graph
from h2lmi.errors import GraphError
from h2lmi.model.graph import DENSE_EIG_LIMIT

L1_PAPER = np.array([[4, -1, -1, 0, -1, -1], [-1, 3, -1, 0, 0, 0],
                     [-1, -1, 4, -1, 0, 0], [0, 0, -1, 4, -1, 0],
                     [-1, 0, 0, -1, 3, -1], [-1, 0, 0, 0, -1, 3]], float)
L2_PAPER = np.array([[0, 0, 0], [-1, 0, 0], [0, -1, 0], [0, -1, -1],
                     [0, 0, 0], [0, 0, -1]], float)
EDGES_PAPER = [[1, 2], [1, 3], [1, 5], [1, 6], [2, 3], [3, 4], [4, 5], [5, 6],
               [7, 2], [8, 3], [8, 4], [9, 4], [9, 6]]


def full_laplacian():
    L = np.zeros((9, 9))
    L[:6, :6], L[:6, 6:] = L1_PAPER, L2_PAPER
    return L


def same(g, h):
    assert abs(g.L1 - h.L1).max() == 0
    assert (g.L2 is None) == (h.L2 is None)
    if g.L2 is not None:
        assert g.L2.shape == h.L2.shape and abs(g.L2 - h.L2).max() == 0


def test_four_forms_agree():
    g = Graph.from_blocks(L1_PAPER, L2_PAPER)
    same(g, Graph.from_laplacian(full_laplacian(), n_followers=6))
    same(g, Graph.from_laplacian(full_laplacian()))  # leaders inferred
    adj = -full_laplacian()
    np.fill_diagonal(adj, 0)
    same(g, Graph.from_adjacency(adj, n_followers=6))
    same(g, Graph.from_edges(EDGES_PAPER, 6, 3))
    same(g, Graph.from_edges(np.array(EDGES_PAPER) - 1, 6, 3, base=0))
    # round trip through the schema form
    d = g.to_dict()
    same(g, Graph.from_edges(d["edges"], d["followers"], d["leaders"]))


def test_edge_orientation_and_duplicates():
    ref = Graph.from_edges(EDGES_PAPER, 6, 3)
    # leader-follower edges written either way round; follower edges both ways
    flipped = [[j, i] for i, j in EDGES_PAPER] + [[2, 1], [1, 2]]
    same(ref, Graph.from_edges(flipped, 6, 3))
    with pytest.raises(GraphError, match="twice with different weights"):
        Graph.from_edges([[1, 2, 1.0], [2, 1, 2.0], [3, 1]], 2, 1)


def test_spectral_quantities():
    g = Graph.from_blocks(L1_PAPER)
    lam = np.linalg.eigvalsh(L1_PAPER)
    np.testing.assert_allclose(g.eigenvalues, lam, rtol=1e-14)
    assert g.lambda_min == pytest.approx(0.6855868325, rel=1e-9)
    assert g.lambda_max == pytest.approx(5.8245465970, rel=1e-9)
    assert g.trace_L1_squared == pytest.approx(np.sum(lam**2), rel=1e-13)
    assert g.trace_L1_fourth == pytest.approx(np.sum(lam**4), rel=1e-13)
    np.testing.assert_allclose(g.diag_L1_squared, np.diag(L1_PAPER @ L1_PAPER))
    assert g.n_leaders is None
    with pytest.raises(GraphError, match="needs L2"):
        g.hull_weights()
    W = Graph.from_blocks(L1_PAPER, L2_PAPER).hull_weights()
    np.testing.assert_allclose(W.sum(axis=1), 1, rtol=1e-13)  # Lemma 8
    assert np.all(W >= -1e-14)


@pytest.mark.parametrize("edges,M,K,code,fragment", [
    ([[1, 2], [4, 5]], 3, 2, "leader-receives", "joins two leaders"),
    ([[1, 1], [1, 2], [1, 4]], 3, 1, "self-loop", "self-loop at node 1"),
    ([[1, 2], [3, 4]], 3, 1, "follower-disconnected", "2 components"),
    ([[1, 2], [2, 3], [1, 4]], 3, 2, "leader-isolated", "leader 5 talks to no"),
    ([[1, 2, -1.0], [1, 3]], 2, 1, "negative-weight", "weight -1"),
])
def test_edge_violations_are_named(edges, M, K, code, fragment):
    with pytest.raises(GraphError, match=fragment) as info:
        Graph.from_edges(edges, M, K)
    assert code in info.value.codes


def test_laplacian_violations_are_named():
    L = full_laplacian()
    L[7, 0], L[7, 7] = -1, 1  # leader 8 receives from follower 1
    with pytest.raises(GraphError, match="leader 8 receives") as info:
        Graph.from_laplacian(L, n_followers=6)
    assert "leader-receives" in info.value.codes
    L = full_laplacian()
    L[0, 1] = 0
    L[0, 0] = 3  # follower 1 no longer listens to 2, but 2 listens to 1
    with pytest.raises(GraphError, match="directed") as info:
        Graph.from_laplacian(L, n_followers=6)
    assert "follower-directed" in info.value.codes
    L = full_laplacian()
    L[0, 0] = 5
    with pytest.raises(GraphError, match="does not sum to zero"):
        Graph.from_laplacian(L, n_followers=6)


def test_adjacency_self_loop_and_multiple_violations():
    adj = -full_laplacian()
    np.fill_diagonal(adj, 0)
    adj[2, 2] = 1
    adj[8, 0] = 1
    with pytest.raises(GraphError) as info:
        Graph.from_adjacency(adj, n_followers=6)
    assert {"self-loop", "leader-receives"} <= set(info.value.codes)


def test_no_leader_link_and_malformed():
    with pytest.raises(GraphError, match="singular"):
        Graph.from_blocks([[1, -1], [-1, 1]])
    with pytest.raises(GraphError, match="malformed"):
        Graph.from_blocks([[1, np.nan], [0, 1]])
    with pytest.raises(GraphError, match="outside"):
        Graph.from_edges([[1, 9]], 2, 1)
    with pytest.raises(GraphError, match="rows"):
        Graph.from_blocks(L1_PAPER, L2_PAPER[:3])


def test_large_sparse_edge_list_stays_sparse():
    """A path of M followers with leaders at both ends: L1 is the Dirichlet
    Laplacian, eigenvalues 2 - 2 cos(k pi / (M + 1))."""
    M = 30_000
    i = np.arange(1, M)
    edges = np.column_stack([i, i + 1]).tolist() + [[M + 1, 1], [M + 2, M]]
    g = Graph.from_edges(edges, M, 2)
    assert sp.issparse(g.L1) and g.L1.nnz == 3 * M - 2
    assert M > DENSE_EIG_LIMIT  # so the sparse eigensolver path is used
    k = np.array([1, M])
    exact = 2 - 2 * np.cos(k * np.pi / (M + 1))
    assert g.lambda_min == pytest.approx(exact[0], rel=1e-6)
    assert g.lambda_max == pytest.approx(exact[1], rel=1e-9)
    assert g.trace_L1_squared == 4 * M + 2 * (M - 1)  # diagonal 2, M - 1 edges


def test_trace_L1_fourth_in_row_blocks(monkeypatch):
    """Blocks of a few rows give the same trace as one product."""
    import h2lmi.model.graph as graph_module
    from h2lmi.model.generate import random_graph

    for family in ("tree", "star", "grid"):
        g = random_graph(4, followers=300, family=family)
        lam = np.linalg.eigvalsh(g.L1.toarray())
        one = g.trace_L1_fourth
        monkeypatch.setattr(graph_module, "TRACE_BLOCK_NNZ", 50)
        blocks = random_graph(4, followers=300, family=family).trace_L1_fourth
        monkeypatch.undo()
        assert one == blocks == pytest.approx(np.sum(lam**4), rel=1e-12)
