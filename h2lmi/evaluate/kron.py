"""The exact homogeneous ``J`` and its Levine-Athans gradient through the
``2n``-state mode systems and their Kronecker-form Lyapunov solves: the
reference the cascade evaluation (:mod:`h2lmi.evaluate.cascade`) is checked
against, and its fallback where eigenvectors are ill-conditioned."""

from __future__ import annotations

import numpy as np

from ..linalg.lyap import solve_lyapunov_batched
from ..protocols.paper import mode_systems, modes_hurwitz

__all__ = ["cost_and_gradient", "cost_and_gradient_many", "KronModes"]


def cost_and_gradient(problem, F, G):
    """Exact ``J(F, G)`` and its gradient (homogeneous problems).

    Returns
    -------
    J : float
        ``inf`` when a mode is unstable (the gradient is then ``None``).
    dF : (m, n) ndarray
    dG : (n, r) ndarray

    See Also
    --------
    cost_and_gradient_many : several gain pairs in one call.
    KronModes : the same evaluation, gradients on request.
    """
    F, G = np.asarray(F, float), np.asarray(G, float)
    return cost_and_gradient_many(problem, F[None], G[None])[0]


def cost_and_gradient_many(problem, Fs, Gs):
    """:func:`cost_and_gradient` of several gain pairs in one
    :class:`KronModes` evaluation (the same numbers, to the bit, as one
    pair at a time; tests/test_descent.py).

    Parameters
    ----------
    Fs : (S, m, n) array_like
    Gs : (S, n, r) array_like

    Returns
    -------
    list of (J, dF, dG)
        One :func:`cost_and_gradient` result per pair.
    """
    modes = KronModes(problem, Fs, Gs)
    stable = np.flatnonzero(np.isfinite(modes.costs))
    out = [(np.inf, None, None)] * len(modes.costs)
    for s, (dF, dG) in zip(stable, modes.gradients(stable)):
        out[s] = (float(modes.costs[s]), dF, dG)
    return out


class KronModes:
    """The mode systems of several gain pairs by ``2n x 2n`` Kronecker
    solves: ``J`` of every pair at once, gradients on request.

    The stability test (from the triangular blocks,
    :func:`h2lmi.protocols.paper.modes_hurwitz`) and the controllability
    Gramians are batched LAPACK calls over the modes of all pairs; the
    observability Gramians (the adjoint solves, half of the Kronecker work)
    are solved only for the pairs whose gradient is asked for, so a rejected
    line-search trial costs one solve per mode, not two
    (benchmarks/certified_time.py ``--variants eager,kron``). Each matrix of
    a stack is factored on its own, so every number is the same, to the bit,
    as one pair at a time and as computing every gradient
    (tests/test_descent.py).

    Parameters
    ----------
    problem : HomogeneousProblem
    Fs : (S, m, n) array_like
    Gs : (S, n, r) array_like

    Attributes
    ----------
    costs : (S,) ndarray
        ``J`` of each pair, ``inf`` where a mode is unstable.
    """

    def __init__(self, problem, Fs, Gs):
        Fs, Gs = np.asarray(Fs, float), np.asarray(Gs, float)
        self._problem = problem
        A, E, C = mode_systems(problem, Fs, Gs)          # (S, M, ..), C (S, p, 2n)
        S, M = A.shape[:2]
        idx = np.flatnonzero(np.all(modes_hurwitz(problem, Fs, Gs, A), axis=1))
        self.costs = np.full(S, np.inf)
        self._row = {int(s): j for j, s in enumerate(idx)}
        self._A, self._E, self._C = A[idx], E[idx], C[idx]
        if idx.size == 0:
            return
        k, nn = idx.size, A.shape[-1]
        Ek = self._E.reshape(k * M, nn, -1)
        X = solve_lyapunov_batched(self._A.reshape(k * M, nn, nn),
                                   Ek @ np.swapaxes(Ek, -1, -2))
        self._X = X.reshape(k, M, nn, nn)
        for j, s in enumerate(idx):
            Cs = self._C[j]
            self.costs[s] = float(np.einsum("kii->", Cs @ self._X[j] @ Cs.T))

    def gradients(self, index):
        """``[(dF, dG)]`` of the pairs ``index`` (batch positions of stable
        pairs): one batched adjoint solve for all of them."""
        rows = [self._row[int(s)] for s in index]
        if not rows:
            return []
        ag = self._problem.agent
        n = ag.n
        A, E, C, X = self._A[rows], self._E[rows], self._C[rows], self._X[rows]
        k, M, nn = A.shape[0], A.shape[1], A.shape[-1]
        Ck = np.repeat(C, M, axis=0)
        Y = solve_lyapunov_batched(np.swapaxes(A.reshape(k * M, nn, nn), -1, -2),
                                   np.swapaxes(Ck, -1, -2) @ Ck).reshape(k, M, nn, nn)
        l = np.asarray(self._problem.graph.eigenvalues)[:, None, None]
        B, C1, D1, D2 = ag.B, ag.C1, ag.D1, ag.D2
        out = []
        for j in range(k):
            Gam = 2 * Y[j] @ X[j]                 # d J / d A_i
            YE = 2 * Y[j] @ E[j]                  # d J / d E_i
            CX = 2 * C[j] @ X[j]                  # d J / d C (per mode)
            dF = (B.T @ (Gam[:, :n, n:] + l * Gam[:, n:, n:])).sum(axis=0) \
                + D2.T @ CX[:, :, n:].sum(axis=0)
            dG = ((Gam[:, n:, n:] - l * Gam[:, n:, :n]) @ C1.T
                  - l**2 * YE[:, n:, :] @ D1.T).sum(axis=0)
            out.append((dF, dG))
        return out
