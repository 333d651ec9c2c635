"""Communication graphs: Laplacian forms, Assumption 1 and spectral data.

Nodes are numbered with the ``M`` followers first and the ``K`` leaders
after them, as in the paper. The Laplacian is partitioned as
``L = [[L1, L2], [0, 0]]`` with ``L1`` of size ``M x M``; only ``L1`` enters
the H2 quantities, ``L2`` is needed for simulations and for the leader part
of Assumption 1.

``L1`` and ``L2`` are stored as :mod:`scipy.sparse` arrays so that graphs
with tens of thousands of followers load without dense ``M x M`` matrices;
dense copies are made only where an algorithm needs them (all eigenvalues).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._validation import as_matrix, frozen
from ..errors import GraphError, ParameterError
from ..linalg.spectrum import all_eigenvalues, extreme_eigenvalue
from .assumptions import block_violations, leader_row_violations
from .edge_list import count, distinct_edges, edge_array, n_followers_of
from .networkx_io import networkx_edges, networkx_order, to_networkx

__all__ = ["Graph"]

#: Above this many followers, extreme eigenvalues are computed by sparse
#: iterative eigensolvers instead of a dense symmetric eigendecomposition.
DENSE_EIG_LIMIT = 2000
#: Bound on the nonzeros of one row block of ``L1^2`` in ``trace_L1_fourth``.
TRACE_BLOCK_NNZ = 2e7


def _as_csr(name, value):
    if sp.issparse(value):
        # a private copy: the caller's matrix (possibly another graph's
        # read-only blocks) is never written, and later writes to it cannot
        # reach this graph
        arr = sp.csr_array(value, dtype=float, copy=True)
        if arr.ndim != 2:
            raise GraphError(f"{name} must be a 2-D matrix")
        if arr.nnz and not np.all(np.isfinite(arr.data)):
            raise GraphError(f"{name} contains NaN or Inf")
        arr.sum_duplicates()
        arr.eliminate_zeros()
        return arr
    try:
        dense = as_matrix(name, value)
    except Exception as exc:  # ShapeError / NonFiniteError -> graph context
        raise GraphError(str(exc)) from None
    arr = sp.csr_array(dense)
    arr.eliminate_zeros()
    return arr


@dataclass(frozen=True, eq=False)
class Graph:
    """A leader-follower communication graph satisfying Assumption 1.

    Build one with :meth:`from_laplacian`, :meth:`from_adjacency`,
    :meth:`from_edges` or :meth:`from_blocks`; all of them check
    Assumption 1 and raise :class:`~h2lmi.errors.GraphError` naming every
    violation found.

    Attributes
    ----------
    L1 : scipy.sparse.csr_array, shape (M, M)
        Follower block of the Laplacian (symmetric positive definite).
    L2 : scipy.sparse.csr_array, shape (M, K), or None
        Leader block (entries ``-a_ij``); ``None`` when only ``L1`` is known.
    directed : bool
        The follower graph may be directed (``a_ij != a_ji``; ``a_ij > 0``
        when follower i receives from follower j). Then every follower must
        be reachable from a leader along a directed path (docs/theory.md
        section 11), which makes ``L1`` a nonsingular M-matrix whose
        eigenvalues (:attr:`complex_eigenvalues`) have positive real parts;
        the symmetric-only properties (:attr:`eigenvalues` and the bounds
        and moments built on them) raise :class:`~h2lmi.errors.ParameterError`.
    """

    L1: sp.csr_array
    L2: sp.csr_array | None = None
    directed: bool = False

    def __post_init__(self):
        L1 = _as_csr("L1", self.L1)
        if L1.shape[0] != L1.shape[1] or L1.shape[0] == 0:
            raise GraphError(f"L1 must be a non-empty square matrix, got shape "
                             f"{L1.shape}")
        L2 = None
        if self.L2 is not None:
            L2 = _as_csr("L2", self.L2)
            if L2.shape[0] != L1.shape[0]:
                raise GraphError(f"L2 must have {L1.shape[0]} rows (one per "
                                 f"follower), got shape {L2.shape}")
        if not isinstance(self.directed, (bool, np.bool_)):
            raise GraphError(f"directed must be true or false, got "
                             f"{self.directed!r}")
        object.__setattr__(self, "directed", bool(self.directed))
        object.__setattr__(self, "L1", L1)
        object.__setattr__(self, "L2", L2)
        violations = block_violations(L1, L2, self.directed)
        if violations:
            raise GraphError(violations)
        _freeze_csr(L1)
        if L2 is not None:
            _freeze_csr(L2)

    # ---------------------------------------------------------------- build
    @classmethod
    def from_blocks(cls, L1, L2=None, *, directed=False):
        """Graph from the Laplacian blocks ``L1`` (and optionally ``L2``)."""
        return cls(L1, L2, directed)

    @classmethod
    def from_laplacian(cls, L, n_followers=None, *, directed=False):
        """Graph from the full ``N x N`` Laplacian, followers first.

        Parameters
        ----------
        L : array_like or sparse, shape (N, N)
            ``L = D - A`` with ``a_ij > 0`` when node i receives from node j.
        n_followers : int, optional
            ``M``. When omitted, the trailing all-zero rows are taken to be
            the leaders.
        directed : bool
            Allow a directed follower graph (see the class docstring).
        """
        L = _as_csr("Laplacian", L)
        N = L.shape[0]
        if L.shape[1] != N:
            raise GraphError(f"the Laplacian must be square, got shape {L.shape}")
        M = n_followers_of(L, n_followers, "Laplacian")
        viol = []
        rows = np.abs(np.asarray(L.sum(axis=1)).ravel())
        scale = max(1.0, float(abs(L).max()) if L.nnz else 1.0)
        bad = np.flatnonzero(rows > 1e-12 * scale * N)
        if bad.size:
            viol.append(("not-laplacian",
                         f"row {bad[0] + 1} of the Laplacian does not sum to zero"))
        off = L - sp.diags_array(L.diagonal())
        neg = off.tocoo()
        pos = np.flatnonzero(neg.data > 0)
        if pos.size:
            i, j = neg.row[pos[0]], neg.col[pos[0]]
            viol.append(("negative-weight",
                         f"Laplacian entry ({i + 1}, {j + 1}) is positive "
                         f"(a negative edge weight)"))
        viol += leader_row_violations(L[M:], M)
        if viol:
            raise GraphError(viol)
        return cls(L[:M, :M], L[:M, M:], directed)

    @classmethod
    def from_adjacency(cls, adjacency, n_followers=None, *, directed=False):
        """Graph from the ``N x N`` adjacency matrix (``a_ij = 1`` when i
        receives from j), followers first.

        ``n_followers`` and ``directed`` as in :meth:`from_laplacian`
        (trailing all-zero rows are the leaders when omitted).
        """
        Adj = _as_csr("adjacency", adjacency)
        N = Adj.shape[0]
        if Adj.shape[1] != N:
            raise GraphError(f"the adjacency matrix must be square, got shape "
                             f"{Adj.shape}")
        M = n_followers_of(Adj, n_followers, "adjacency matrix")
        viol = []
        coo = Adj.tocoo()
        neg = np.flatnonzero(coo.data < 0)
        if neg.size:
            viol.append(("negative-weight",
                         f"adjacency entry ({coo.row[neg[0]] + 1}, "
                         f"{coo.col[neg[0]] + 1}) is negative"))
        loops = np.flatnonzero(Adj.diagonal() != 0)
        if loops.size:
            viol.append(("self-loop", f"node {loops[0] + 1} has a self-loop"))
        viol += leader_row_violations(Adj[M:], M)
        if viol:
            raise GraphError(viol)
        deg = np.asarray(Adj.sum(axis=1)).ravel()
        L = sp.diags_array(deg) - Adj
        L = sp.csr_array(L)
        return cls(L[:M, :M], L[:M, M:], directed)

    @classmethod
    def from_edges(cls, edges, n_followers, n_leaders, *, base=1, directed=False):
        """Graph from an edge list.

        Parameters
        ----------
        edges : array_like, shape (E, 2) or (E, 3)
            Node pairs ``[i, j]`` (optionally ``[i, j, weight]``), numbered
            from ``base`` with the followers first. An edge between two
            followers is undirected (one orientation is enough; giving both
            is allowed). An edge between a leader and a follower carries
            information from the leader to the follower, whichever way round
            it is written. An edge between two leaders is an error.
        n_followers, n_leaders : int
            ``M`` and ``K``.
        base : int
            Number of the first node: 1 (the paper's and the file format's
            convention) or 0.
        directed : bool
            Directed graph: ``[i, j]`` means node i receives from node j,
            between followers and from a leader alike (so ``[leader,
            follower]`` is an error); both orientations of a pair may be
            given, with different weights.
        """
        M, K = count("n_followers", n_followers, 1), count("n_leaders", n_leaders, 0)
        N = M + K
        ij, w, viol = edge_array(edges, M, N, base)
        is_leader = ij >= M
        if directed:
            return cls._directed_edges(ij, w, M, K, base, viol)
        ll = np.flatnonzero(is_leader.all(axis=1))
        if ll.size:
            a, b = ij[ll[0]] + base
            viol.append(("leader-receives",
                         f"edge ({a}, {b}) joins two leaders (leaders receive "
                         f"no information)"))
        if viol:
            raise GraphError(viol)
        # orient: follower-follower as (min, max); leader-follower as
        # (follower, leader) = "follower receives from leader"
        lo = ij.min(axis=1)
        hi = ij.max(axis=1)
        first = distinct_edges(lo * N + hi, w, N, base)
        lo, hi, w = lo[first], hi[first], w[first]
        ff = hi < M
        rows = np.concatenate([lo[ff], hi[ff]])
        cols = np.concatenate([hi[ff], lo[ff]])
        Aff = sp.csr_array((np.concatenate([w[ff], w[ff]]), (rows, cols)),
                           shape=(M, M))
        lf = ~ff
        Afl = sp.csr_array((w[lf], (lo[lf], hi[lf] - M)), shape=(M, K))
        return cls._from_adjacency_blocks(Aff, Afl, False)

    @classmethod
    def _directed_edges(cls, ij, w, M, K, base, viol):
        """:meth:`from_edges` with ``directed=True`` (after the common checks)."""
        recv = np.flatnonzero(ij[:, 0] >= M)
        if recv.size:
            a, b = ij[recv[0]] + base
            viol.append(("leader-receives",
                         f"edge ({a}, {b}) makes leader {a} receive from node "
                         f"{b} (directed edges [i, j] mean i receives from j)"))
        if viol:
            raise GraphError(viol)
        N = M + K
        first = distinct_edges(ij[:, 0] * N + ij[:, 1], w, N, base)
        i, j, w = ij[first, 0], ij[first, 1], w[first]
        ff = j < M
        Aff = sp.csr_array((w[ff], (i[ff], j[ff])), shape=(M, M))
        Afl = sp.csr_array((w[~ff], (i[~ff], j[~ff] - M)), shape=(M, K))
        return cls._from_adjacency_blocks(Aff, Afl, True)

    @classmethod
    def _from_adjacency_blocks(cls, Aff, Afl, directed):
        """``L1 = diag(in-degrees) - A_ff``, ``L2 = -A_fl``."""
        deg = np.asarray(Aff.sum(axis=1)).ravel() + np.asarray(Afl.sum(axis=1)).ravel()
        return cls(sp.csr_array(sp.diags_array(deg) - Aff), -Afl, directed)

    @classmethod
    def from_networkx(cls, G, leaders, *, weight="weight"):
        """Graph from an undirected :class:`networkx.Graph` (needs the
        optional ``networkx``: ``pip install 'h2lmi[graphs]'``).

        Parameters
        ----------
        G : networkx.Graph
            Nodes of any hashable type; an edge joins two followers
            (undirected) or a leader and a follower (the follower receives
            from the leader).
        leaders : iterable of nodes
            The leader nodes of ``G``; every other node is a follower.
        weight : str or None
            Edge attribute holding the weight ``a_ij`` (missing: 1); ``None``
            makes every weight 1.

        Returns
        -------
        Graph
            Followers numbered in the order of ``G.nodes`` (leaders left
            out), then the leaders in the order given (see
            :meth:`networkx_order`).

        Raises
        ------
        GraphError
            A directed or multi-graph, leaders not in ``G``, non-numeric
            weights, or any violation of Assumption 1.

        Examples
        --------
        >>> import networkx as nx
        >>> from h2lmi import Graph
        >>> G = nx.path_graph(["a", "b", "c", "L"])
        >>> Graph.from_networkx(G, leaders=["L"]).L1.toarray()
        array([[ 1., -1.,  0.],
               [-1.,  2., -1.],
               [ 0., -1.,  2.]])
        """
        return cls.from_edges(*networkx_edges(G, leaders, weight), base=0)

    @staticmethod
    def networkx_order(G, leaders):
        """``(followers, leaders)``: the nodes of ``G`` in the order
        :meth:`from_networkx` numbers them (lists of node labels).

        Raises
        ------
        GraphError
            ``G`` is not an undirected simple networkx graph, or a leader is
            not a node of ``G`` or is listed twice.
        """
        return networkx_order(G, leaders)

    def to_networkx(self, labels=None):
        """The graph as an undirected :class:`networkx.Graph` (needs ``L2``).

        Nodes are ``0 .. N-1`` (followers first), or ``labels``; node
        attribute ``role`` is ``"follower"`` or ``"leader"``, edge attribute
        ``weight`` is ``a_ij``. ``Graph.from_networkx(G, leaders=[v for v, r
        in G.nodes(data="role") if r == "leader"])`` gives this graph back.
        """
        self._need_L2("to_networkx")
        if self.directed:
            raise GraphError("to_networkx exports undirected graphs; this one is "
                             "directed (a networkx.DiGraph export is not "
                             "implemented yet)")
        return to_networkx(self.L1, self.L2, labels)

    # ----------------------------------------------------------- properties
    @property
    def n_followers(self):
        """Number of followers ``M``."""
        return self.L1.shape[0]

    @property
    def n_leaders(self):
        """Number of leaders ``K`` (``None`` when ``L2`` is unknown)."""
        return None if self.L2 is None else self.L2.shape[1]

    def L1_dense(self):
        """``L1`` as a dense array (a copy)."""
        return self.L1.toarray()

    def laplacian(self):
        """The full ``N x N`` Laplacian as a sparse array (needs ``L2``)."""
        self._need_L2("the full Laplacian")
        K = self.n_leaders
        top = sp.hstack([self.L1, self.L2])
        bottom = sp.csr_array((K, self.n_followers + K))
        return sp.csr_array(sp.vstack([top, bottom]))

    def _undirected_only(self, what):
        if self.directed:
            raise ParameterError(f"{what} is defined for undirected follower "
                                 f"graphs; this one is directed (its L1 is not "
                                 f"symmetric)")

    @cached_property
    def eigenvalues(self):
        """All eigenvalues ``0 < l_1 <= ... <= l_M`` of ``L1`` (undirected).

        A dense symmetric solve, or a banded one when ``L1`` has a narrow
        band after reordering (:func:`h2lmi.linalg.spectrum.all_eigenvalues`).
        Returns a read-only array.
        """
        self._undirected_only("the real spectrum l_1 <= ... <= l_M")
        return frozen(all_eigenvalues(self.L1))

    @cached_property
    def complex_eigenvalues(self):
        """All eigenvalues of ``L1`` as complex numbers, by ascending real
        part (any graph; for an undirected one they are real)."""
        if self.directed:
            w = np.linalg.eigvals(self.L1_dense())
            w = w[np.argsort(w.real, kind="stable")]
        else:
            w = self.eigenvalues.astype(complex)
        w.setflags(write=False)
        return w

    @cached_property
    def lambda_min(self):
        """Smallest eigenvalue ``l_1`` of ``L1``."""
        self._undirected_only("l_1")
        if self.n_followers <= DENSE_EIG_LIMIT:
            return float(self.eigenvalues[0])
        return extreme_eigenvalue(self.L1, smallest=True)

    @cached_property
    def lambda_max(self):
        """Largest eigenvalue ``l_M`` of ``L1``."""
        self._undirected_only("l_M")
        if self.n_followers <= DENSE_EIG_LIMIT:
            return float(self.eigenvalues[-1])
        return extreme_eigenvalue(self.L1, smallest=False)

    @cached_property
    def diag_L1_squared(self):
        """Diagonal of ``L1^2`` (squared row norms of the symmetric ``L1``)."""
        self._undirected_only("the diagonal of L1^2 (as squared row norms)")
        return frozen(np.asarray(self.L1.multiply(self.L1).sum(axis=1)).ravel())

    @cached_property
    def trace_L1_squared(self):
        """``tr(L1^2)``."""
        return float(self.diag_L1_squared.sum())

    @cached_property
    def _traces_3_4(self):
        """``(tr(L1^3), tr(L1^4))`` from sparse products of row blocks
        (``L1^2`` of a dense-ish graph with 10^6 followers would need tens of
        GB; a block of rows at a time needs a bounded amount):
        ``tr(L1^3) = sum (L1^2 o L1)``, ``tr(L1^4) = ||L1^2||_F^2``."""
        L = sp.csr_array(self.L1)
        M = L.shape[0]
        deg = np.diff(L.indptr).astype(float)
        # nnz of row i of L1^2 is at most the sum of its neighbours' degrees
        row_bound = np.add.reduceat(deg[L.indices], L.indptr[:-1]) if L.nnz else deg
        row_bound = np.where(np.diff(L.indptr) > 0, row_bound, 0.0)
        t3 = t4 = 0.0
        start = 0
        cum = np.cumsum(row_bound)
        while start < M:
            base = cum[start - 1] if start else 0.0
            stop = int(np.searchsorted(cum, base + TRACE_BLOCK_NNZ, side="right"))
            stop = min(max(stop, start + 1), M)
            rows = L[start:stop]
            S = rows @ L
            t3 += float(S.multiply(rows).sum())
            t4 += float(S.multiply(S).sum())
            start = stop
        return t3, t4

    @property
    def trace_L1_cubed(self):
        """``tr(L1^3)``."""
        return self._traces_3_4[0]

    @property
    def trace_L1_fourth(self):
        """``tr(L1^4) = ||L1^2||_F^2``."""
        return self._traces_3_4[1]

    def moments(self):
        """``(tr(L1^0), ..., tr(L1^4))`` = ``(M, tr L1, tr L1^2, tr L1^3,
        tr L1^4)``, without a dense matrix or any eigenvalue."""
        self._undirected_only("the moments of the mode-dependent certificate")
        return (float(self.n_followers), float(self.L1.diagonal().sum()),
                self.trace_L1_squared, self.trace_L1_cubed, self.trace_L1_fourth)

    def hull_weights(self):
        """``-L1^{-1} L2`` (rows sum to one): the convex-hull weights."""
        self._need_L2("the convex-hull weights")
        W = spla.spsolve(sp.csc_array(self.L1), -self.L2.toarray())
        return np.asarray(W).reshape(self.n_followers, self.n_leaders)

    def to_dict(self):
        """Schema representation (``edges`` form when ``L2`` is known,
        otherwise ``L1``)."""
        flag = {"directed": True} if self.directed else {}
        if self.L2 is None:
            return {"L1": self.L1.toarray().tolist(), **flag}
        M, K = self.n_followers, self.n_leaders
        off = -(self.L1 - sp.diags_array(self.L1.diagonal()))
        up = (sp.csr_array(off) if self.directed else sp.triu(off, k=1)).tocoo()
        lf = (-self.L2).tocoo()
        rows = [[int(i) + 1, int(j) + 1, float(w)] for i, j, w in
                zip(up.row, up.col, up.data) if w != 0]
        # directed edges [i, j]: i receives from j; undirected: [leader, follower]
        rows += [[int(i) + 1, int(j) + M + 1, float(w)] if self.directed else
                 [int(j) + M + 1, int(i) + 1, float(w)]
                 for i, j, w in zip(lf.row, lf.col, lf.data)]
        if all(r[2] == 1.0 for r in rows):
            rows = [r[:2] for r in rows]
        return {"followers": M, "leaders": K, "edges": rows, **flag}

    def _need_L2(self, what):
        if self.L2 is None:
            raise GraphError(f"{what} needs L2 (the leader block of the "
                             f"Laplacian), but the graph was given by L1 only")


def _freeze_csr(X):
    """Make a CSR array immutable in place: its data, indices and indptr
    move to ``bytes`` buffers that cannot be made writeable again, so a
    cached spectrum can never go stale behind the graph's back."""
    X.sort_indices()
    X.data = frozen(X.data)
    X.indices = frozen(X.indices, X.indices.dtype)
    X.indptr = frozen(X.indptr, X.indptr.dtype)
