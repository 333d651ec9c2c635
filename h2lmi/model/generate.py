"""Seeded random problem instances that satisfy the standing assumptions.

Every generator takes a :class:`numpy.random.Generator` (or an integer
seed), so the same seed gives the same instance on any machine with the
same numpy version. The instances satisfy the paper's assumptions by
construction (``D1 E^T = 0``, ``D2^T C2 = 0``, ``R1, R2 > 0``) and are
re-validated by the model classes (stabilizability and detectability are
generic; failing draws are redrawn).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._validation import random_generator
from ..errors import AssumptionError, ParameterError
from .graph import Graph
from .problem import Agent, HeterogeneousProblem, HomogeneousProblem, Leader

__all__ = ["GRAPH_FAMILIES", "DIRECTED_FAMILIES", "SWEEP_FAMILIES", "random_agent",
           "random_graph",
           "random_directed_graph", "random_leader",
           "random_follower", "random_homogeneous", "random_heterogeneous"]

_MAX_TRIES = 200


def _rng(seed):
    return random_generator(seed)


def _orth(rng, k):
    if k == 0:
        return np.zeros((0, 0))
    Q, R = np.linalg.qr(rng.standard_normal((k, k)))
    return Q * np.sign(np.diag(R))


def _invertible(rng, k, general):
    if not general:
        return np.eye(k)
    # well-conditioned: singular values in [0.5, 2]
    return _orth(rng, k) @ np.diag(rng.uniform(0.5, 2.0, k)) @ _orth(rng, k)


def _noise(rng, n, r, q_process, scale, general):
    E0 = rng.uniform(-scale, scale, (n, q_process))
    D1p = _invertible(rng, r, general)
    E = np.hstack([E0, np.zeros((n, r))])
    D1 = np.hstack([np.zeros((r, q_process)), D1p])
    V = _orth(rng, q_process + r)
    return E @ V, D1 @ V


def random_agent(seed=None, *, n=3, m=1, r=1, p_state=1, q_process=None,
                 scale=1.0, general_weights=True, name="agent"):
    """A random agent satisfying the standing assumptions.

    Parameters
    ----------
    seed : int or numpy.random.Generator
    n, m, r : int
        State, input and measured-output dimensions.
    p_state : int
        Rows of the state part of the performance output (``p = p_state + m``).
    q_process : int, optional
        Process-noise channels (default ``n``); ``q = q_process + r``.
    scale : float
        Entries of ``A``, ``B``, ``C1``, ``C2`` and ``E`` are uniform in
        ``[-scale, scale]`` (``A`` is usually unstable).
    general_weights : bool
        Random well-conditioned ``D1 D1^T`` and ``D2^T D2`` instead of ``I``.
    """
    rng = _rng(seed)
    q_process = n if q_process is None else q_process
    for _ in range(_MAX_TRIES):
        A = rng.uniform(-scale, scale, (n, n))
        B = rng.uniform(-scale, scale, (n, m))
        C1 = rng.uniform(-scale, scale, (r, n))
        E, D1 = _noise(rng, n, r, q_process, scale, general_weights)
        U = _orth(rng, p_state + m)
        C2 = U[:, :p_state] @ rng.uniform(-scale, scale, (p_state, n))
        D2 = U[:, p_state:] @ _invertible(rng, m, general_weights)
        try:
            return Agent(A, B, E, C1, D1, C2, D2, name=name)
        except AssumptionError:
            continue
    raise ParameterError("could not draw a stabilizable and detectable agent")


#: Graph families of :func:`random_graph`.
GRAPH_FAMILIES = ("tree", "ring", "grid", "erdos-renyi", "star")

# above this many follower pairs, random extra edges are drawn as a sample
# of pairs instead of one Bernoulli draw per pair (no M x M arrays)
_DENSE_PAIRS = 5_000_000


def _random_pairs(rng, M, p):
    """Each of the ``M (M - 1) / 2`` follower pairs independently with
    probability ``p``, as an ``(E, 2)`` array of ``(i < j)`` rows."""
    npairs = M * (M - 1) // 2
    if p <= 0 or M < 2:
        return np.zeros((0, 2), dtype=np.int64)
    if npairs <= _DENSE_PAIRS:
        iu, ju = np.triu_indices(M, 1)
        pick = rng.random(iu.size) < p
        return np.column_stack([iu[pick], ju[pick]])
    k = int(rng.binomial(npairs, min(p, 1.0)))
    keys = np.zeros(0, dtype=np.int64)
    while keys.size < k:
        i = rng.integers(0, M, 2 * (k - keys.size) + 16)
        j = rng.integers(0, M, i.size)
        ok = i != j
        lo, hi = np.minimum(i, j)[ok], np.maximum(i, j)[ok]
        keys = np.unique(np.concatenate([keys, lo * M + hi]))
    keys = rng.permutation(keys)[:k]
    return np.column_stack([keys // M, keys % M])


def _connected(M, edges):
    if M == 1:
        return True
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    A = sp.coo_array((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(M, M))
    return connected_components(A, directed=False)[0] == 1


def _graph_size(followers, leaders, family, families, what):
    """``(M, K)`` after checking the counts and the family."""
    M, K = int(followers), int(leaders)
    if M < 1 or K < 1:
        raise ParameterError("need at least one follower and one leader")
    if family not in families:
        raise ParameterError(f"unknown {what} {family!r} (choose from "
                             f"{', '.join(families)})")
    return M, K


def _grid_edges(M, shape):
    if shape is None:
        cols = int(np.ceil(np.sqrt(M)))
    else:
        rows, cols = (int(v) for v in shape)
        if rows * cols != M or rows < 1 or cols < 1:
            raise ParameterError(f"grid shape {shape} does not have {M} nodes")
    k = np.arange(M)
    right = k[(k % cols != cols - 1) & (k + 1 < M)]
    down = k[k + cols < M]
    return np.vstack([np.column_stack([right, right + 1]),
                      np.column_stack([down, down + cols])])


def random_graph(seed=None, *, followers=5, leaders=2, family="tree",
                 extra_edges=0.3, p=None, shape=None, leader_links=(1, 3),
                 weights=None):
    """A random graph satisfying Assumption 1.

    Parameters
    ----------
    seed : int or numpy.random.Generator
    followers, leaders : int
        ``M >= 1`` and ``K >= 1``.
    family : {"tree", "ring", "grid", "erdos-renyi", "star"}
        The follower graph:

        ``"tree"``
            A random recursive tree (each follower attaches to a uniformly
            random earlier one) plus every other pair with probability
            ``extra_edges``.
        ``"ring"``
            The cycle ``1 - 2 - ... - M - 1``.
        ``"grid"``
            A two-dimensional grid, ``shape = (rows, cols)`` or row-major
            with ``ceil(sqrt(M))`` columns (a shorter last row).
        ``"erdos-renyi"``
            ``G(M, p)`` conditioned on connectivity (redrawn until connected);
            ``p`` defaults to ``min(1, 2 ln(M) / M)``.
        ``"star"``
            Follower 1 is joined to every other follower.
    leader_links : (int, int)
        Every leader talks to between ``leader_links[0]`` and
        ``leader_links[1]`` distinct random followers.
    weights : (float, float), optional
        Edge weights uniform in this range (default: all 1).

    Returns
    -------
    Graph

    Notes
    -----
    The same seed gives the same graph on any machine (numpy's
    ``default_rng`` streams are platform independent). Extra and
    Erdos-Renyi edges are one Bernoulli draw per pair up to 5 million pairs
    and a binomial count of uniformly sampled pairs above, so huge sparse
    graphs never need an ``M x M`` array.
    """
    rng = _rng(seed)
    M, K = _graph_size(followers, leaders, family, GRAPH_FAMILIES, "graph family")
    lo_links, hi_links = (int(v) for v in leader_links)
    if not 1 <= lo_links <= hi_links:
        raise ParameterError(f"leader_links must be 1 <= lo <= hi, got "
                             f"{leader_links}")
    if weights is not None and not 0 < float(weights[0]) <= float(weights[1]):
        raise ParameterError(f"weights must be a range 0 < lo <= hi, got {weights}")
    if family == "tree":
        parent = [int(rng.integers(0, i)) for i in range(1, M)] if M <= 10_000 \
            else (rng.random(M - 1) * np.arange(1, M)).astype(np.int64).tolist()
        ff = np.column_stack([parent, np.arange(1, M)]).reshape(-1, 2)
        if extra_edges > 0 and M > 2:
            ff = np.vstack([ff, _random_pairs(rng, M, extra_edges)])
    elif family == "ring":
        k = np.arange(M)
        ff = np.column_stack([k, (k + 1) % M])[: (M if M > 2 else M - 1)]
    elif family == "grid":
        ff = _grid_edges(M, shape)
    elif family == "star":
        ff = np.column_stack([np.zeros(M - 1, dtype=np.int64), np.arange(1, M)])
    else:
        prob = min(1.0, 2.0 * np.log(max(M, 2)) / M) if p is None else float(p)
        if not 0 < prob <= 1:
            raise ParameterError(f"Erdos-Renyi p must be in (0, 1], got {p}")
        for _ in range(_MAX_TRIES):
            ff = _random_pairs(rng, M, prob)
            if _connected(M, ff):
                break
        else:
            raise ParameterError(f"G({M}, {prob:.3g}) was disconnected in "
                                 f"{_MAX_TRIES} draws; choose a larger p")
    lf = []
    for k in range(K):
        nlinks = min(M, int(rng.integers(lo_links, hi_links + 1)))
        for f in rng.choice(M, size=nlinks, replace=False):
            lf.append((M + k, int(f)))
    edges = np.vstack([np.asarray(ff, dtype=np.int64).reshape(-1, 2),
                       np.asarray(lf, dtype=np.int64).reshape(-1, 2)])
    if weights is not None:
        # one weight per distinct edge
        keys = np.unique(np.minimum(edges[:, 0], edges[:, 1]) * (M + K)
                         + np.maximum(edges[:, 0], edges[:, 1]))
        edges = np.column_stack([keys // (M + K), keys % (M + K)])
        w = rng.uniform(float(weights[0]), float(weights[1]), len(edges))
        edges = np.column_stack([edges, w])
    return Graph.from_edges(edges, M, K, base=0)


#: Families of :func:`random_directed_graph`.
DIRECTED_FAMILIES = ("tree", "ring")
#: Graph families of homogeneous sweeps: the undirected ones and
#: ``"directed-" + f`` for the directed ones.
SWEEP_FAMILIES = GRAPH_FAMILIES + tuple(f"directed-{f}" for f in DIRECTED_FAMILIES)


def random_directed_graph(seed=None, *, followers=5, leaders=2, family="tree",
                          extra_arcs=0.3, leader_links=(1, 3), weights=(0.5, 2.0)):
    """A random directed follower graph with every follower reachable from a
    leader (docs/theory.md section 11).

    Parameters
    ----------
    seed : int or numpy.random.Generator
    followers, leaders : int
        ``M >= 1`` and ``K >= 1``.
    family : {"tree", "ring"}
        ``"tree"``: a random directed tree grown from the leaders (follower
        ``i`` receives from a uniformly random earlier follower, or from a
        leader when it is the first) plus every other ordered follower pair
        with probability ``extra_arcs / M`` (about ``extra_arcs`` extra arcs
        per follower); ``"ring"``: the directed cycle (follower ``i + 1``
        receives from ``i``, follower 1 from ``M``).
    leader_links : (int, int)
        Every leader talks to between this many distinct random followers
        (follower 1 always hears leader 1, so the graph is rooted).
    weights : (float, float)
        Arc weights uniform in this range.

    Returns
    -------
    Graph
        ``directed=True``.
    """
    rng = _rng(seed)
    M, K = _graph_size(followers, leaders, family, DIRECTED_FAMILIES,
                       "directed graph family")
    lo_w, hi_w = (float(v) for v in weights)
    if not 0 < lo_w <= hi_w:
        raise ParameterError(f"weights must be a range 0 < lo <= hi, got {weights}")
    if family == "tree":
        src = np.array([int(rng.integers(0, i)) for i in range(1, M)], dtype=np.int64)
        arcs = np.column_stack([np.arange(1, M), src])          # (receiver, sender)
        if M > 2 and extra_arcs > 0:
            count = int(rng.binomial(M * (M - 1), min(1.0, extra_arcs / M)))
            i = rng.integers(0, M, count)
            j = rng.integers(0, M, i.size)
            arcs = np.vstack([arcs, np.column_stack([i, j])[i != j]])
    else:
        k = np.arange(M)
        arcs = np.column_stack([(k + 1) % M, k])[: (M if M > 2 else M - 1)]
    keys = np.unique(arcs[:, 0] * M + arcs[:, 1]) if len(arcs) else np.zeros(0, int)
    arcs = np.column_stack([keys // M, keys % M])
    lead = [(0, M)]
    for k in range(K):
        lo, hi = int(leader_links[0]), int(leader_links[1])
        nlinks = min(M, int(rng.integers(lo, hi + 1)))
        lead += [(int(f), M + k) for f in rng.choice(M, size=nlinks, replace=False)]
    lead = np.unique(np.asarray(lead, dtype=np.int64), axis=0)
    edges = np.vstack([arcs.reshape(-1, 2), lead])
    w = rng.uniform(lo_w, hi_w, len(edges))
    return Graph.from_edges(np.column_stack([edges, w]), M, K, base=0, directed=True)


def random_leader(seed=None, *, dim=2, p=2, scale=1.0):
    """A leader ``(S, R)``: ``S`` with eigenvalues on the imaginary axis
    (rotation blocks, plus a double integrator block when ``dim`` is odd or
    by chance) and a random ``R`` with ``(R, S)`` observable."""
    rng = _rng(seed)
    for _ in range(_MAX_TRIES):
        blocks = []
        left = dim
        if left % 2 == 1:
            blocks.append(np.zeros((1, 1)))
            left -= 1
        while left >= 2:
            if rng.random() < 0.3:
                blocks.append(np.array([[0.0, 1.0], [0.0, 0.0]]))
            else:
                w = rng.uniform(0.2, 2.0) * scale
                blocks.append(np.array([[0.0, w], [-w, 0.0]]))
            left -= 2
        S = sla.block_diag(*blocks)
        T = _orth(rng, dim)
        S = T @ S @ T.T
        R = rng.uniform(-scale, scale, (p, dim))
        try:
            return Leader(S, R)
        except AssumptionError:
            continue
    raise ParameterError("could not draw an observable leader")


def random_follower(seed, leader, *, n=3, m=1, r=1, q_process=None, scale=1.0,
                    general_weights=True, name="follower"):
    """A random follower whose regulator equations with ``leader`` are solvable.

    The performance output has ``p = leader.p`` rows, so ``m <= p`` and
    ``leader.dim <= n`` are needed. Construction: ``Gamma`` from the input
    part of ``R``, ``Pi`` from the Sylvester equation
    ``A Pi - Pi S = -B Gamma``, then ``C2`` so that ``C2 Pi = R`` on the
    state part of the output.
    """
    rng = _rng(seed)
    p, nl = leader.p, leader.dim
    if m > p or nl > n:
        raise ParameterError(f"need m <= p ({m} > {p}?) and leader dimension "
                             f"<= n ({nl} > {n}?)")
    q_process = n if q_process is None else q_process
    p1 = p - m
    for _ in range(_MAX_TRIES):
        A = rng.uniform(-scale, scale, (n, n))
        B = rng.uniform(-scale, scale, (n, m))
        C1 = rng.uniform(-scale, scale, (r, n))
        E, D1 = _noise(rng, n, r, q_process, scale, general_weights)
        U = _orth(rng, p)
        U1, U2 = U[:, :p1], U[:, p1:]
        D2p = _invertible(rng, m, general_weights)
        Gamma = np.linalg.solve(D2p, U2.T @ leader.R)
        try:
            Pi = sla.solve_sylvester(A, -leader.S, -B @ Gamma)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.linalg.matrix_rank(Pi) < nl or np.linalg.cond(Pi) > 1e6:
            continue
        Pinv = np.linalg.pinv(Pi)
        Z = rng.uniform(-scale, scale, (p1, n))
        C20 = U1.T @ leader.R @ Pinv + Z @ (np.eye(n) - Pi @ Pinv)
        C2 = U1 @ C20
        D2 = U2 @ D2p
        try:
            return Agent(A, B, E, C1, D1, C2, D2, name=name)
        except AssumptionError:
            continue
    raise ParameterError("could not draw a follower with solvable regulator "
                         "equations")


def random_homogeneous(seed=None, *, n=3, m=1, r=1, p_state=1, followers=5,
                       leaders=2, scale=1.0, general_weights=True,
                       extra_edges=0.3, family="tree", graph_options=None):
    """A random :class:`~h2lmi.model.HomogeneousProblem` (see
    :func:`random_agent` and :func:`random_graph` for the arguments;
    ``graph_options`` are further keywords of :func:`random_graph`).
    ``family`` may also be ``"directed-tree"`` or ``"directed-ring"``
    (:func:`random_directed_graph`, with ``extra_arcs = extra_edges``)."""
    rng = _rng(seed)
    agent = random_agent(rng, n=n, m=m, r=r, p_state=p_state, scale=scale,
                         general_weights=general_weights)
    if family in SWEEP_FAMILIES[len(GRAPH_FAMILIES):]:
        graph = random_directed_graph(rng, followers=followers, leaders=leaders,
                                      family=family.removeprefix("directed-"),
                                      extra_arcs=extra_edges,
                                      **dict(graph_options or {}))
    else:
        graph = random_graph(rng, followers=followers, leaders=leaders,
                             extra_edges=extra_edges, family=family,
                             **dict(graph_options or {}))
    return HomogeneousProblem(agent, graph, name="random")


def random_heterogeneous(seed=None, *, dims=((3, 1, 1),), leader_dim=2, p=2,
                         followers=4, leaders=2, scale=1.0,
                         general_weights=True, family="tree",
                         graph_options=None):
    """A random :class:`~h2lmi.model.HeterogeneousProblem`.

    ``dims`` lists ``(n, m, r)`` choices; follower ``i`` takes
    ``dims[i % len(dims)]``. ``family`` and ``graph_options`` are passed to
    :func:`random_graph`.
    """
    rng = _rng(seed)
    leader = random_leader(rng, dim=leader_dim, p=p, scale=scale)
    fol = []
    for i in range(followers):
        n, m, r = dims[i % len(dims)]
        fol.append(random_follower(rng, leader, n=n, m=m, r=r, scale=scale,
                                   general_weights=general_weights,
                                   name=f"follower {i + 1}"))
    graph = random_graph(rng, followers=followers, leaders=leaders,
                         family=family, **dict(graph_options or {}))
    return HeterogeneousProblem(leader, tuple(fol), graph, name="random")
