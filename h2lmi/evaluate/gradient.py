"""The exact homogeneous cost ``J(F, G)`` and its gradient, one entry point with
a ``method=`` switch over the implementations (as python-control's ``method=``
selects its solvers): ``"cascade"`` (per mode, ``n x n`` solves by
eigen-decomposition: :mod:`h2lmi.evaluate.cascade`), ``"kron"`` (per mode,
``2n``-state Kronecker solves: :mod:`h2lmi.evaluate.kron`), ``"full"`` (the
dense full error system of the paper) and ``"directed"`` (the Schur form of
``L1``: :mod:`h2lmi.evaluate.directed`, any follower graph). They agree to
rounding (tests/test_gradient.py). Optimisers call the engine too: ``descent``
(and ``certified``'s refinement through it) evaluates its batches with
:func:`cost_and_gradients_lazy`, directed descent with
:func:`validated_cost_and_gradient`."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .._validation import gains, problem_kind
from ..errors import ParameterError
from ..linalg.checks import first_unstable
from ..protocols.paper import homogeneous_error_system
from .cascade import CascadeModes
from .directed import directed_cost_and_gradient
from .kron import KronModes
from .kron import cost_and_gradient as kron_cost_and_gradient

__all__ = ["cost_and_gradient", "validated_cost_and_gradient",
           "cost_and_gradients_lazy", "full_cost_and_gradient", "METHODS"]

#: The implementations :func:`cost_and_gradient` switches between.
METHODS = ("cascade", "kron", "full", "directed")


def cost_and_gradient(problem, F, G, *, method="cascade"):
    """Exact ``J(F, G)`` of the paper's protocol and its gradient.

    Parameters
    ----------
    problem : HomogeneousProblem
    F : (m, n) array_like
    G : (n, r) array_like
    method : {"cascade", "kron", "full", "directed"}
        ``"cascade"`` (default; falls back on ``"kron"`` where eigenvectors
        are ill-conditioned) and ``"kron"`` need an undirected follower
        graph; ``"full"`` forms the ``2 M n``-state error system (small
        networks); ``"directed"`` works on any graph.

    Returns
    -------
    J : float
        ``inf`` when the closed loop is not internally stable (the gradient
        is then ``None``).
    dF : (m, n) ndarray
    dG : (n, r) ndarray

    Raises
    ------
    ParameterError
        An unknown method, a method that needs an undirected graph on a
        directed one, or not a homogeneous problem.
    ShapeError
        Gains of the wrong shape.

    Examples
    --------
    >>> import numpy as np, h2lmi
    >>> from h2lmi.evaluate.gradient import cost_and_gradient
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> r = h2lmi.design(p, "riccati")
    >>> J, dF, dG = cost_and_gradient(p, r.F, r.G)
    >>> J2, dF2, dG2 = cost_and_gradient(p, r.F, r.G, method="full")
    >>> bool(abs(J / J2 - 1) < 1e-10 and np.allclose(dF, dF2, rtol=1e-8))
    True
    """
    if problem_kind(problem, "cost_and_gradient") != "homogeneous":
        raise ParameterError("cost_and_gradient needs a HomogeneousProblem (the "
                             "heterogeneous cost splits per follower)")
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r} (choose from "
                             f"{', '.join(METHODS)})")
    if problem.graph.directed and method in ("cascade", "kron"):
        raise ParameterError(f"method {method!r} needs an undirected follower "
                             f"graph; use 'directed' or 'full'")
    F, G = (np.array(X, float) for X in gains(problem, F, G))
    return validated_cost_and_gradient(problem, F, G, method=method)


def validated_cost_and_gradient(problem, F, G, *, method, schur=None):
    """:func:`cost_and_gradient` for gains already validated (an optimiser's
    inner loop): no checks. ``schur``: the Schur form of ``L1`` for
    ``method="directed"`` (:func:`~h2lmi.evaluate.directed.directed_schur`),
    computed once by the caller."""
    if method == "full":
        return full_cost_and_gradient(problem, F, G)
    if method == "directed":
        return directed_cost_and_gradient(problem, F, G, schur=schur)
    if method == "cascade":
        modes = CascadeModes(problem, F, G)
        if not modes.stable:
            return np.inf, None, None
        if modes.ok:
            dF, dG = modes.gradient()
            return modes.cost(), dF, dG
    return kron_cost_and_gradient(problem, F, G)


def full_cost_and_gradient(problem, F, G):
    """Exact ``J(F, G)`` and its gradient from the full error system.

    Returns
    -------
    J : float
        ``inf`` when the error system is not Hurwitz (gradient ``None``).
    dF : (m, n) ndarray
    dG : (n, r) ndarray
    """
    ag = problem.agent
    F, G = np.asarray(F, float), np.asarray(G, float)
    Ao, Eo, Co = homogeneous_error_system(problem, F, G)
    if first_unstable(Ao) is not None:
        return np.inf, None, None
    X = sla.solve_continuous_lyapunov(Ao, -Eo @ Eo.T)
    Y = sla.solve_continuous_lyapunov(Ao.T, -Co.T @ Co)
    J = float(np.trace(Co @ X @ Co.T))
    n, M = ag.n, problem.graph.n_followers
    L1 = problem.graph.L1_dense()
    B, C1, D1, D2 = ag.B, ag.C1, ag.D1, ag.D2
    Gam = (2 * Y @ X).reshape(2, M, n, 2, M, n)          # (Y X) in blocks
    YE = (2 * Y @ Eo).reshape(2, M, n, M, -1)            # (Y E_o) blocks
    CX = (2 * Co @ X).reshape(M, -1, 2, M, n)            # (C_o X) blocks
    diag = lambda T4: np.einsum("iaib->ab", T4)          # noqa: E731  sum_i T[i, i]
    weigh = lambda W, T4: np.einsum("ij,iajb->ab", W, T4)  # noqa: E731
    dF = (B.T @ (diag(Gam[0, :, :, 1]) + weigh(L1, Gam[1, :, :, 1]))
          + D2.T @ diag(CX[:, :, 1]))
    dG = ((diag(Gam[1, :, :, 1]) - weigh(L1, Gam[1, :, :, 0])) @ C1.T
          - weigh(L1 @ L1, YE[1]) @ D1.T)
    return J, dF, dG


def cost_and_gradients_lazy(problem, Fs, Gs, *, method="cascade"):
    """``J`` of a batch of gain pairs now, their gradients on request: what an
    optimiser over many points needs (the gradient of a rejected line-search
    trial is never computed).

    Parameters
    ----------
    problem : HomogeneousProblem
        On an undirected follower graph.
    Fs : (S, m, n) ndarray
    Gs : (S, n, r) ndarray
        Validated gains (internal callers; :func:`cost_and_gradient` is the
        checked entry point).
    method : {"cascade", "kron"}
        ``"cascade"``: one batched cascade evaluation, the Kronecker one for
        the points whose eigenvectors are ill-conditioned; ``"kron"``: the
        Kronecker one for all.

    Returns
    -------
    fs : (S,) ndarray
        ``J`` of each pair (``inf`` where a loop is unstable).
    gradients : callable
        ``gradients(index) -> [(dF, dG) or None, ...]`` for the pairs
        ``index``, from the Gramians of the same evaluation.

    Raises
    ------
    ParameterError
        A method other than ``"cascade"`` or ``"kron"``.
    """
    if method not in ("cascade", "kron"):
        raise ParameterError(f"batched evaluation is 'cascade' or 'kron', got "
                             f"{method!r}")
    fs = np.full(len(Fs), np.inf)
    if method == "cascade":
        modes = CascadeModes(problem, Fs, Gs)
        good = np.flatnonzero(modes.ok)
        others = np.flatnonzero(modes.stable & ~modes.ok)
    else:
        good, others = np.empty(0, int), np.arange(len(Fs))
    sub = kron = None
    if good.size:
        sub = modes.take(good)
        fs[good] = sub.cost()
    if others.size:
        kron = KronModes(problem, Fs[others], Gs[others])
        fs[others] = kron.costs
    position = {int(k): j for j, k in enumerate(good)}
    position_kron = {int(k): j for j, k in enumerate(others)}

    def gradients(index):
        index = [int(k) for k in index]
        out = [None] * len(index)
        wanted = [(i, k) for i, k in enumerate(index) if np.isfinite(fs[k])]
        cascade = [(i, position[k]) for i, k in wanted if k in position]
        if cascade:
            dF, dG = sub.take([j for _, j in cascade]).gradient()
            for (i, _), a, b in zip(cascade, dF, dG):
                out[i] = (a, b)
        solved = [(i, position_kron[k]) for i, k in wanted if k in position_kron]
        if solved:
            for (i, _), pair in zip(solved, kron.gradients([j for _, j in solved])):
                out[i] = pair
        return out
    return fs, gradients
