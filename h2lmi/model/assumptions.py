"""Assumption 1 on the Laplacian blocks of a graph, each violation named:
leaders receive nothing and talk to some follower, nonnegative weights,
Laplacian rows, a connected (undirected) or leader-reachable (directed)
follower graph."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

__all__ = ["block_violations", "leader_row_violations"]


def leader_row_violations(rows, M):
    out = []
    coo = rows.tocoo()
    if coo.nnz:
        k = int(np.argmin(coo.row))
        out.append(("leader-receives",
                    f"leader {coo.row[k] + M + 1} receives information from "
                    f"node {coo.col[k] + 1}"))
    return out


def _unreachable(off, leader_links, scale):
    """Followers with no directed path from a leader (information flows from
    j to i where ``L1[i, j] < 0``)."""
    M = off.shape[0]
    rooted = leader_links > 1e-12 * scale
    flow = sp.csr_array(sp.block_array(
        [[sp.csr_array((1, 1)), sp.csr_array(rooted[None, :].astype(float))],
         [sp.csr_array((M, 1)), sp.csr_array((off.T != 0).astype(float))]]))
    seen = csgraph.breadth_first_order(flow, 0, directed=True,
                                       return_predecessors=False)
    reached = np.zeros(M + 1, bool)
    reached[seen] = True
    return np.flatnonzero(~reached[1:])


def block_violations(L1, L2, directed=False):
    M = L1.shape[0]
    viol = []
    scale = max(1.0, float(abs(L1).max()) if L1.nnz else 1.0)
    asym = (L1 - L1.T).tocoo()
    big = np.flatnonzero(np.abs(asym.data) > 1e-12 * scale)
    if big.size and not directed:
        i, j = asym.row[big[0]], asym.col[big[0]]
        viol.append(("follower-directed",
                     f"the follower graph is directed: a_{{{i + 1},{j + 1}}} != "
                     f"a_{{{j + 1},{i + 1}}} (follower {i + 1} and follower "
                     f"{j + 1}); declare it directed (directed=True, "
                     f"\"directed\": true in a problem file) if it is"))
    off = sp.csr_array(L1 - sp.diags_array(L1.diagonal()))
    off.eliminate_zeros()
    coo = off.tocoo()
    pos = np.flatnonzero(coo.data > 0)
    if pos.size:
        viol.append(("negative-weight",
                     f"L1 entry ({coo.row[pos[0]] + 1}, {coo.col[pos[0]] + 1}) "
                     f"is positive (a negative edge weight)"))
    leader_links = np.asarray(L1.sum(axis=1)).ravel()
    neg = np.flatnonzero(leader_links < -1e-12 * scale * M)
    if neg.size:
        viol.append(("not-laplacian",
                     f"row {neg[0] + 1} of L1 sums to {leader_links[neg[0]]:g} < 0 "
                     f"(diagonal smaller than the neighbour weights)"))
    if directed:
        lost = _unreachable(off, leader_links, scale)
        if lost.size and np.any(leader_links > 1e-12 * scale):
            viol.append(("follower-unreachable",
                         "follower" + ("s " if lost.size > 1 else " ")
                         + ", ".join(str(k + 1) for k in lost[:5])
                         + (" ..." if lost.size > 5 else "")
                         + (" receive" if lost.size > 1 else " receives")
                         + " from no leader, directly or through other followers "
                           "(a directed path from a leader to every follower is "
                           "needed: otherwise L1 is singular)"))
    elif M > 1:
        ncomp, _ = csgraph.connected_components(off, directed=False)
        if ncomp > 1:
            viol.append(("follower-disconnected",
                         f"the follower graph is disconnected ({ncomp} "
                         f"components)"))
    if L2 is not None:
        viol += _leaderblock_violations(L2, leader_links, scale, M)
    if not viol and not np.any(leader_links > 1e-12 * scale):
        viol.append(("no-leader-link",
                     "no follower receives from a leader, so L1 is singular"))
    return viol


def _leaderblock_violations(L2, leader_links, scale, M):
    """Assumption 1 on the leader block ``L2``: nonnegative weights, rows of
    ``[L1 L2]`` summing to zero, every leader talking to some follower."""
    viol = []
    coo2 = L2.tocoo()
    pos2 = np.flatnonzero(coo2.data > 0)
    if pos2.size:
        viol.append(("negative-weight",
                     f"L2 entry ({coo2.row[pos2[0]] + 1}, "
                     f"{coo2.col[pos2[0]] + 1}) is positive (a negative "
                     f"edge weight)"))
    mism = np.abs(leader_links + np.asarray(L2.sum(axis=1)).ravel())
    badrow = np.flatnonzero(mism > 1e-12 * scale * max(M, 1))
    if badrow.size:
        viol.append(("not-laplacian",
                     f"row {badrow[0] + 1} of [L1 L2] does not sum to zero"))
    talks = np.diff(sp.csc_array(L2).indptr)
    silent = np.flatnonzero(talks == 0)
    if silent.size:
        viol.append(("leader-isolated",
                     "leader" + ("s " if silent.size > 1 else " ")
                     + ", ".join(str(M + k + 1) for k in silent[:5])
                     + (" ..." if silent.size > 5 else "")
                     + " talk" + ("" if silent.size > 1 else "s")
                     + " to no follower"))
    if L2.shape[1] == 0:
        viol.append(("no-leader-link", "the graph has no leaders"))
    return viol

