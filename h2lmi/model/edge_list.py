"""Edge lists and matrix sizes as the graph constructors read them: counts,
ragged and weighted edge lists, repeated edges."""

from __future__ import annotations

import numpy as np

from ..errors import GraphError

__all__ = ["MAX_NODES", "count", "n_followers_of", "distinct_edges", "edge_array"]


#: Most nodes a graph may have (sparse arrays of this size still fit in a
#: few GB).
MAX_NODES = 10**8


def count(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise GraphError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise GraphError(f"{name} must be >= {minimum}, got {value}")
    if value > MAX_NODES:
        raise GraphError(f"{name} = {value} is more than h2lmi handles "
                         f"({MAX_NODES:.0e} nodes)")
    return int(value)


def _ragged_edges(edges):
    """Rows mixing ``[i, j]`` and ``[i, j, w]`` (weight 1 where omitted)."""
    rows = []
    try:
        for row in edges:
            row = list(row)
            if len(row) not in (2, 3):
                raise ValueError
            rows.append([float(x) for x in row] + ([1.0] if len(row) == 2 else []))
    except (TypeError, ValueError):
        raise GraphError("edges must be a list of [i, j] or [i, j, weight] "
                         "rows") from None
    return np.array(rows).reshape(-1, 3)


def n_followers_of(L, n_followers, what):
    N = L.shape[0]
    if n_followers is not None:
        M = count("followers", n_followers, 1)
        if M > N:
            raise GraphError(f"{M} followers but the {what} has only {N} nodes")
        return M
    nnz_rows = np.diff(L.indptr)
    nonzero = np.flatnonzero(nnz_rows)
    M = int(nonzero[-1]) + 1 if nonzero.size else 0
    if M == 0:
        raise GraphError(f"the {what} is zero: no follower receives anything")
    return M


def distinct_edges(key, w, N, base):
    """Indices of the first occurrence of each edge ``key = a N + b``; an
    edge given twice with different weights is a :class:`GraphError`."""
    uniq, first = np.unique(key, return_index=True)
    if uniq.size < key.size:
        order = np.argsort(key, kind="stable")
        ks, ws = key[order], w[order]
        clash = np.flatnonzero((ks[1:] == ks[:-1]) & (ws[1:] != ws[:-1]))
        if clash.size:
            a, b = divmod(int(ks[clash[0]]), N)
            raise GraphError(f"edge ({a + base}, {b + base}) is given twice "
                             f"with different weights")
    return first


def edge_array(edges, M, N, base):
    """``(ij, w, violations)`` of an edge list: 0-based end points, weights
    (1 when not given) and the weight and self-loop violations; malformed
    lists raise :class:`GraphError`."""
    try:
        e = np.asarray(edges, dtype=float)
    except (TypeError, ValueError):
        e = _ragged_edges(edges)
    if e.size == 0:
        e = e.reshape(0, 2)
    if M > 10**6 and e.ndim == 2 and e.shape[0] < M:
        # every follower needs an edge on its path to a leader: refuse a
        # huge M before allocating anything of its size (small graphs get
        # the specific diagnosis below)
        raise GraphError(f"{M} followers need at least {M} edges to be "
                         f"connected to the leaders (Assumption 1); the "
                         f"edge list has {e.shape[0]}")
    if e.ndim != 2 or e.shape[1] not in (2, 3):
        raise GraphError(f"edges must have shape (E, 2) or (E, 3), got "
                         f"{e.shape}")
    if not np.all(np.isfinite(e)):
        raise GraphError("edges contain NaN or Inf")
    ij = e[:, :2]
    if np.any(ij != np.round(ij)):
        raise GraphError("edge end points must be integers")
    ij = ij.astype(np.int64) - int(base)
    w = e[:, 2] if e.shape[1] == 3 else np.ones(len(e))
    viol = []
    out = np.flatnonzero((ij < 0).any(axis=1) | (ij >= N).any(axis=1))
    if out.size:
        raise GraphError(f"edge {out[0] + 1} ({e[out[0], 0]:.0f}, "
                         f"{e[out[0], 1]:.0f}) names a node outside "
                         f"{base}..{N - 1 + base}")
    if np.any(w <= 0):
        k = int(np.flatnonzero(w <= 0)[0])
        viol.append(("negative-weight", f"edge {k + 1} has weight {w[k]:g} "
                                        f"(weights must be > 0)"))
    loops = np.flatnonzero(ij[:, 0] == ij[:, 1])
    if loops.size:
        viol.append(("self-loop",
                     f"edge {loops[0] + 1} is a self-loop at node "
                     f"{ij[loops[0], 0] + base}"))
    return ij, w, viol
