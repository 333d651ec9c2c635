"""networkx interop of :class:`~h2lmi.model.graph.Graph`: the node order,
the edge list of a :class:`networkx.Graph` and the export (needs the
optional ``networkx``: ``pip install 'h2lmi[graphs]'``)."""

from __future__ import annotations

import numbers

import numpy as np
import scipy.sparse as sp

from ..errors import GraphError

__all__ = ["networkx_order", "networkx_edges", "to_networkx"]


def _networkx():
    """The networkx module, or an ImportError that says how to install it."""
    try:
        import networkx
    except ImportError:
        raise ImportError("networkx graphs need the optional networkx: pip "
                          "install 'h2lmi[graphs]'") from None
    return networkx


def networkx_order(G, leaders):
    """``(followers, leaders)``: the nodes of ``G`` in the order
    :meth:`Graph.from_networkx <h2lmi.model.graph.Graph.from_networkx>`
    numbers them (lists of node labels).

    Raises
    ------
    GraphError
        ``G`` is not an undirected simple networkx graph, or a leader is not
        a node of ``G`` or is listed twice.
    """
    nx = _networkx()
    if not isinstance(G, nx.Graph):
        raise GraphError(f"from_networkx needs a networkx.Graph, got "
                         f"{type(G).__name__}")
    if G.is_directed():
        raise GraphError("the networkx graph is directed; h2lmi's follower "
                         "graphs are undirected (use nx.Graph, or "
                         "G.to_undirected() if every arc has its reverse)")
    if G.is_multigraph():
        raise GraphError("the networkx graph is a multigraph; merge parallel "
                         "edges into one weighted edge first")
    if isinstance(leaders, (str, bytes)) or not hasattr(leaders, "__iter__"):
        leaders = [leaders]
    leaders = list(leaders)
    missing = [v for v in leaders if v not in G]
    if missing:
        raise GraphError(f"leader(s) {', '.join(map(repr, missing[:3]))} are "
                         f"not nodes of the graph")
    if len(set(leaders)) != len(leaders):
        raise GraphError("a leader is listed twice")
    lead = set(leaders)
    return [v for v in G.nodes if v not in lead], leaders


def networkx_edges(G, leaders, weight="weight"):
    """``(edges, M, K)`` of ``G``: 0-based ``[i, j, w]`` rows in the numbering
    of :func:`networkx_order`, the follower and leader counts (for
    :meth:`Graph.from_edges <h2lmi.model.graph.Graph.from_edges>` with
    ``base=0``).

    Raises
    ------
    GraphError
        A self-loop, an edge between two leaders, a weight that is not a
        number, or any refusal of :func:`networkx_order`.
    """
    followers, leaders = networkx_order(G, leaders)
    index = {v: k for k, v in enumerate(followers + leaders)}
    lead = set(leaders)
    rows = []
    for u, v, data in G.edges(data=True):
        if u == v:
            raise GraphError(f"node {u!r} has a self-loop")
        if u in lead and v in lead:
            raise GraphError(f"edge ({u!r}, {v!r}) joins two leaders (leaders "
                             f"receive no information)")
        w = 1.0 if weight is None else data.get(weight, 1.0)
        if isinstance(w, (bool, np.bool_)) or not isinstance(w, numbers.Real):
            raise GraphError(f"edge ({u!r}, {v!r}): weight {w!r} is not a "
                             f"number")
        w = float(w)
        rows.append((index[u], index[v], w))
    edges = np.array(rows, dtype=float).reshape(-1, 3)
    return edges, len(followers), len(leaders)


def to_networkx(L1, L2, labels=None):
    """An undirected :class:`networkx.Graph` with the blocks ``L1``, ``L2``:
    nodes ``0 .. N-1`` (followers first) or ``labels``, node attribute
    ``role`` and edge attribute ``weight``.

    Raises
    ------
    GraphError
        ``labels`` of the wrong number or not distinct.
    """
    nx = _networkx()
    M, K = L1.shape[0], L2.shape[1]
    labels = list(range(M + K)) if labels is None else list(labels)
    if len(labels) != M + K or len(set(labels)) != M + K:
        raise GraphError(f"labels must be {M + K} distinct node names")
    G = nx.Graph()
    G.add_nodes_from(labels[:M], role="follower")
    G.add_nodes_from(labels[M:], role="leader")
    up = sp.triu(-L1, k=1).tocoo()
    G.add_weighted_edges_from((labels[i], labels[j], float(w)) for i, j, w in
                              zip(up.row, up.col, up.data))
    lf = (-L2).tocoo()
    G.add_weighted_edges_from((labels[M + j], labels[i], float(w)) for i, j, w in
                              zip(lf.row, lf.col, lf.data))
    return G
