"""Exact H2 cost of the paper's protocol on a directed follower graph.

On a directed graph ``L1`` is not symmetric and the error system does not
split into independent modes. It still is a cascade, for any ``L1``
(docs/theory.md section 11): with ``e = (L1 (x) I) xi_x - xi_w``,

    e'    = (I (x) Ae) e + (L1^2 (x) E2) d,              Ae = A + G C1, E2 = E + G D1
    xi_x' = (I (x) A + L1 (x) B F) xi_x - (I (x) B F) e + (L1 (x) E) d
    eps   = (I (x) C2 + L1 (x) D2 F) xi_x - (I (x) D2 F) e.

In the complex Schur coordinates of ``L1 = U T U^*`` (applied to ``xi_x``,
``e`` and, without changing the norm, to ``eps``) ``L1`` becomes ``T``.
The observer-error Gramian is ``(T^2 T^2*) (x) P_e`` with one ``n x n``
Lyapunov solve for ``P_e``; the cross Gramian and the state Gramian are
Sylvester / Lyapunov equations with the block triangular coefficient
``I (x) A + T (x) B F``, solved by :func:`h2lmi.linalg.blocktri.solve_kron_sylvester`;
the cost is then read off block traces. Work: the Schur form of ``L1``
(about ``25 M^3`` flops) and the two block triangular solves
(``O(M^3 n^2)`` in matrix products), memory ``O(M^2 n^2)``; python-control's
dense solve of the ``2 M n``-state error system is ``O((2 M n)^3)`` with a
large constant (benchmarks/directed_h2.py measures both).

Internal stability: ``A + G C1`` and every ``A + lambda B F``, ``lambda`` an
eigenvalue of ``L1`` (complex), Hurwitz.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..errors import NumericalError
from ..linalg.blocktri import solve_kron_sylvester
from ..linalg.checks import decided_unstable
from ..protocols.paper import homogeneous_error_system
from .h2cost import H2Cost
from .loops import EXACT_RTOL, stack_costs

__all__ = ["directed_cost", "directed_cost_and_gradient", "directed_schur"]


def directed_schur(graph):
    """``(T, U)``: the complex Schur form ``L1 = U T U^*`` of a graph's ``L1``."""
    T, U = sla.schur(graph.L1_dense(), output="complex")
    return T, U


def _block_traces(X, K, n):
    """``Y[k, l] = tr(K^T X_kl)``, i.e. ``tr(L X_kl R^T)`` for ``K = L^T R``,
    over the ``n x n`` blocks of ``X``."""
    M = X.shape[0] // n
    return np.einsum("kalb,ab->kl", X.reshape(M, n, M, n), K)


def _unstable(ag, lam, BF, Ae):
    """Why the loops are not Hurwitz (``None`` when they are; raises where
    double precision cannot decide: :func:`h2lmi.linalg.checks.decided_unstable`)."""
    if (bad := decided_unstable(Ae[None], "h2_cost: A + G C1")) is not None:
        return f"A + G C1 is not Hurwitz (spectral abscissa {bad[1]:.3g})"
    modes = ag.A[None] + lam[:, None, None] * BF[None]
    if (bad := decided_unstable(modes, "h2_cost: A + lambda B F")) is not None:
        return (f"A + lambda B F is not Hurwitz for the eigenvalue lambda = "
                f"{lam[bad[0]]:.6g} of L1 (spectral abscissa {bad[1]:.3g})")
    return None


def _left(K, X, n):
    """``(I (x) K) X`` block row by block row (no ``M n x M n`` product)."""
    return (K @ X.reshape(X.shape[0] // n, n, -1)).reshape(X.shape)


def _right(X, K, n):
    """``X (I (x) K)`` block column by block column."""
    return (X.reshape(X.shape[0], -1, n) @ K).reshape(X.shape)


def _gramians(ag, T, BF, Ae, E2):
    """``(P_e, X_xe, X_xx)``: the observer-error Lyapunov solution (``X_ee =
    (T^2 T^2*) (x) P_e``) and the cross and state Gramians in Schur
    coordinates."""
    A, E, n, M = ag.A, ag.E, ag.n, T.shape[0]
    Pe = sla.solve_continuous_lyapunov(Ae, -E2 @ E2.T)
    T2 = T @ T
    T2T2 = T2 @ T2.conj().T
    Wxe = -np.kron(T2T2, BF @ Pe) + np.kron(T @ T2.conj().T, E @ E2.T)
    Xxe = solve_kron_sylvester(T, A, BF, np.zeros((M, M), complex), Ae,
                               np.zeros((n, n)), Wxe)
    K = _left(BF, Xxe.conj().T, n)                   # (I (x) B F) Xxe^*
    Wxx = -(K + K.conj().T) + np.kron(T @ T.conj().T, E @ E.T)
    Xxx = solve_kron_sylvester(T, A, BF, T, A, BF, Wxx)
    return Pe, Xxe, (Xxx + Xxx.conj().T) / 2


def _parts(ag, T, DF, Pe, Xxe, Xxx):
    """The state, cross and observer-error parts of ``J = tr(Cx Xxx Cx^*) +
    2 Re tr(Cx Xxe Ce^*) + tr(Ce Xee Ce^*)``, with ``Cx = I (x) C2 + T (x)
    D2 F`` and ``Ce = -I (x) D2 F``, from block traces."""
    C2, n = ag.C2, ag.n
    Y_cc = _block_traces(Xxx, C2.T @ C2, n)
    Y_dc = _block_traces(Xxx, DF.T @ C2, n)      # tr(DF X_kl C2^T)
    Y_dd = _block_traces(Xxx, DF.T @ DF, n)
    J_x = (np.trace(Y_cc).real + 2 * np.sum(T * Y_dc.T).real
           + np.trace(T @ Y_dd @ T.conj().T).real)
    Z_cd = _block_traces(Xxe, C2.T @ DF, n)      # tr(C2 X_kl DF^T)
    Z_dd = _block_traces(Xxe, DF.T @ DF, n)
    J_xe = -2 * (np.trace(Z_cd) + np.sum(T * Z_dd.T)).real
    T2 = T @ T
    J_e = float(np.trace(T2 @ T2.conj().T).real * np.trace(DF @ Pe @ DF.T))
    return np.array([J_x, J_xe, J_e])


def _checked_cost(problem, F, G, parts):
    """``J`` from its parts: refused when it lost its sign, recomputed on the
    full system when the parts cancel (:func:`_refined`)."""
    J = float(parts.sum())
    if not np.isfinite(J) or J < -1e-9 * np.abs(parts).sum():
        raise NumericalError(f"the directed H2 evaluation lost accuracy "
                             f"(J = {J:.3g}); the closed loop is close to "
                             f"instability")
    # high gains make the three parts huge and cancelling (||F|| ~ 1e4 on
    # paper-directed: 4e8 - 9e8 + 4e8 = 1.39, 6e-7 relative error); the
    # rounding of the parts bounds the error of their sum
    error = CANCELLATION_EPS * np.abs(parts).sum() / max(J, 1e-300)
    if error > EXACT_RTOL:
        return _refined(problem, F, G, error, parts)
    return H2Cost(max(J, 0.0), True, "directed", contributions=parts,
                  rel_error=max(error, np.finfo(float).eps))


def directed_cost(problem, F, G, *, schur=None):
    """Exact ``J(F, G)`` of the paper's homogeneous protocol, any ``L1``.

    Parameters
    ----------
    problem : HomogeneousProblem
    F : (m, n) ndarray
    G : (n, r) ndarray
    schur : (T, U), optional
        A precomputed :func:`directed_schur` of the problem's graph.

    Returns
    -------
    H2Cost
        ``stable`` False with ``J = inf`` (and the reason in ``detail``)
        when a loop is not Hurwitz; ``contributions`` holds the three parts
        ``(state, cross, observer error)`` of ``J``.
    """
    ag = problem.agent
    F, G = np.asarray(F, float), np.asarray(G, float)
    T, _ = schur if schur is not None else directed_schur(problem.graph)
    BF, Ae, E2 = ag.B @ F, ag.A + G @ ag.C1, ag.E + G @ ag.D1
    if (why := _unstable(ag, np.diag(T), BF, Ae)) is not None:
        return H2Cost(np.inf, False, "directed", detail=why)
    grams = _gramians(ag, T, BF, Ae, E2)
    return _checked_cost(problem, F, G, _parts(ag, T, ag.D2 @ F, *grams))


#: Relative rounding of each part of the directed J (a generous multiple of
#: the double epsilon: the parts come from solves of size ``M n``).
CANCELLATION_EPS = 1e3 * np.finfo(float).eps
#: Where the parts' rounding could exceed ``EXACT_RTOL``, J is recomputed
#: from the full error system formed and refined in double-double, up to
#: this many states (its double-double products cost ``O(N^3)`` numpy
#: element-wise operations); beyond it the evaluation raises.
DIRECTED_REFINE_STATES = 240


def _refined(problem, F, G, error, parts):
    """J from the full error system's Gramian, formed and refined in
    double-double (:func:`h2lmi.evaluate.loops.stack_costs`), when the
    structured parts cancel."""
    states = 2 * problem.graph.n_followers * problem.agent.n
    if states > DIRECTED_REFINE_STATES:
        raise NumericalError(
            f"the directed H2 evaluation cancels: its parts are "
            f"{np.abs(parts).max():.3g} for J = {parts.sum():.6g} (estimated "
            f"relative error {error:.1e}, above {EXACT_RTOL:.0e}), and the full "
            f"system ({states} states) is too large to refine (limit "
            f"{DIRECTED_REFINE_STATES}); lower the gains")
    Ao, Eo, Co = homogeneous_error_system(problem, F, G, double_double=True)
    J, err = stack_costs(Ao[None], Eo[None], Co[None])
    rel = float(err[0]) / max(float(J[0]), np.finfo(float).tiny)
    if rel > EXACT_RTOL:
        raise NumericalError(
            f"the directed H2 cost is known only to about {rel:.0e} relative "
            f"(J = {float(J[0]):.6g}) even after double-double refinement of "
            f"the full system; lower the gains")
    return H2Cost(float(J[0]), True, "directed",
                  detail=f"refined on the full system in double-double: the "
                         f"structured parts cancel (their estimated error "
                         f"{error:.1e})",
                  contributions=parts, rel_error=max(rel, np.finfo(float).eps))


def _reverse_blocks(X, n, axes=(0, 1)):
    """``R X R`` (or ``R X`` / ``X R``) for the block reversal ``R`` of
    ``M`` blocks of size ``n`` on the given axes."""
    M = X.shape[axes[0]] // n if 0 in axes else X.shape[1] // n
    out = X
    if 0 in axes:
        out = out.reshape(M, n, -1)[::-1].reshape(X.shape)
    if 1 in axes:
        out = out.reshape(X.shape[0], M, n)[:, ::-1].reshape(X.shape)
    return out


def _block_sum(W, Z, n, q=None):
    """``sum_kl W[k, l] Z[l, k]`` over the ``n x q`` blocks of ``Z``."""
    q = n if q is None else q
    M = W.shape[0]
    return np.einsum("kl,lakb->ab", W, Z.reshape(M, n, M, q))


def directed_cost_and_gradient(problem, F, G, *, schur=None):
    """``J(F, G)`` on a directed graph and its Levine-Athans gradient, through
    the structured solves of :func:`directed_cost` (docs/theory.md
    section 11): the controllability Gramian as there (computed once), the
    observability Gramian by the same block triangular solver on the
    block-reversed (again upper triangular) ``Ac^*``, and the gradient as
    block contractions with ``T``.

    Returns
    -------
    J : float
        ``inf`` (gradient ``None``) when a loop is not Hurwitz.
    dF : (m, n) ndarray
    dG : (n, r) ndarray
    """
    ag = problem.agent
    F, G = np.asarray(F, float), np.asarray(G, float)
    T, _ = schur if schur is not None else directed_schur(problem.graph)
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    BF, DF, Ae, E2 = B @ F, D2 @ F, A + G @ C1, E + G @ D1
    if _unstable(ag, np.diag(T), BF, Ae) is not None:
        return np.inf, None, None
    n, M = ag.n, T.shape[0]
    Pe, Xxe, Xxx = _gramians(ag, T, BF, Ae, E2)
    cost = _checked_cost(problem, F, G, _parts(ag, T, DF, Pe, Xxe, Xxx))
    I = np.eye(M)
    Z0, ZM = np.zeros((n, n)), np.zeros((M, M), complex)
    T2 = T @ T
    Xee = np.kron(T2 @ T2.conj().T, Pe)
    # observability Gramian: Ac^* is block lower triangular; reversed, upper
    Tr = T.conj().T[::-1, ::-1]
    Cx = np.kron(I, C2) + np.kron(T, DF)
    Ce = -np.kron(I, DF)
    rev = lambda X: _reverse_blocks(X, n)                  # noqa: E731
    Yxx = rev(solve_kron_sylvester(Tr, A.T, BF.T, Tr, A.T, BF.T,
                                   rev(Cx.conj().T @ Cx)))
    # Yxx K + Cx^* Ce with the cascade's K = -(I (x) B F)
    Wye = -_right(Yxx, BF, n) + Cx.conj().T @ Ce
    Yxe = _reverse_blocks(solve_kron_sylvester(Tr, A.T, BF.T, ZM, Ae.T, Z0,
                                               _reverse_blocks(Wye, n, (0,))),
                          n, (0,))
    KY = -_left(BF.T, Yxe, n)                             # K^* Yxe
    Yee = solve_kron_sylvester(ZM, Ae.T, Z0, ZM, Ae.T, Z0,
                               KY + KY.conj().T + Ce.conj().T @ Ce)
    Xex, Yex = Xxe.conj().T, Yxe.conj().T
    Pxx = Xxx @ Yxx + Xxe @ Yex            # blocks of P = X Y
    Pex = Xex @ Yxx + Xee @ Yex
    Pee = Xex @ Yxe + Xee @ Yee
    Et = np.vstack([np.kron(T, E), np.kron(T2, E2)])
    Qe = (Et.conj().T @ np.vstack([Yxe, Yee]))          # (E^* Y)_e block
    Rx = Xxx @ Cx.conj().T + Xxe @ Ce.conj().T          # (X C^*)_x block
    Re = Xex @ Cx.conj().T + Xee @ Ce.conj().T          # (X C^*)_e block
    q, p = E.shape[1], C2.shape[0]
    N1, N2 = _block_sum(T, Pxx, n), _block_sum(I, Pex, n)
    N3 = _block_sum(I, Pee, n)
    N4 = np.einsum("kl,lakb->ab", T2, Qe.reshape(M, q, M, n))
    N5 = np.einsum("kl,lakb->ab", T, Rx.reshape(M, n, M, p))
    N6 = np.einsum("kk,kakb->ab", I, Re.reshape(M, n, M, p))
    dF = 2 * (B.T @ (N1 - N2).T + D2.T @ (N5 - N6).T).real
    dG = 2 * (N3.T @ C1.T + N4.T @ D1.T).real
    return cost.J, dF, dG
