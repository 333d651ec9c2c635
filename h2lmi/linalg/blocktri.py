"""Sylvester equations whose coefficients are block triangular Kronecker sums.

The error system of a protocol on a directed graph has the state matrix
``I (x) A0 + L1 (x) A1``. With the complex Schur form ``L1 = U T U^*``
(unitary ``U``, upper triangular ``T``; it exists for every matrix,
defective or not, and is computed stably) the coefficient becomes
``I (x) A0 + T (x) A1``: block upper triangular with ``n x n`` blocks.
:func:`solve_kron_sylvester` solves

    (I_p (x) A0 + T (x) A1) X + X (I_q (x) B0 + S (x) B1)^* + C = 0

for upper triangular ``T`` (``p x p``) and ``S`` (``q x q``) by recursive
blocking (Jonsson and Kagstrom's recursive Sylvester solvers, here on the
block level): the larger of the two block dimensions is split in half, the
trailing half solved first, its coupling to the leading half applied as
one matrix product (a GEMM with ``T_12`` or ``S_12``), then the leading
half; below ``block`` rows of blocks the equation is solved directly in
the Schur forms of its two diagonal chunks (LAPACK ``ztrsyl``), each chunk's
Schur form computed once. The work is ``O(p q (p + q) n^2)`` in matrix
products plus ``O(p q block n^3)`` in the chunk solves, instead of the
``O((p n)^3 + (q n)^3)`` of a dense Bartels-Stewart solve, and the memory
is that of ``X`` (benchmarks/directed_h2.py; tests/test_directed.py checks
it against :func:`scipy.linalg.solve_sylvester` on the dense matrices,
triangular ``T`` with repeated eigenvalues included).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..errors import NumericalError

__all__ = ["solve_kron_sylvester", "kron_sum", "BLOCK_ROWS"]

#: Target size (rows) of the chunks solved directly.
BLOCK_ROWS = 96
#: A chunk pair is solved in its eigenbases (four matrix products) when
#: both eigenvector matrices are better conditioned than this (error about
#: ``EIG_COND * eps``), in its Schur forms (LAPACK ``ztrsyl``, which is
#: level-2 code and ten times slower at this size) otherwise: defective
#: chunks, as on a directed path with equal weights, take that route.
EIG_COND = 1e5


def kron_sum(T, A0, A1):
    """The dense ``I (x) A0 + T (x) A1`` (for small sizes and tests)."""
    T = np.asarray(T)
    return np.kron(np.eye(T.shape[0]), A0) + np.kron(T, A1)


class _Side:
    """One coefficient ``I (x) K0 + T (x) K1`` split into chunks of
    ``size`` blocks, with each diagonal chunk's eigenbasis (when well
    conditioned) and, computed when a chunk pair first needs it, its
    complex Schur form."""

    def __init__(self, T, K0, K1, size):
        self.T = np.asarray(T, dtype=complex)
        self.K0 = np.asarray(K0, dtype=float)
        self.K1 = np.asarray(K1, dtype=float)
        self.n = self.K0.shape[0]
        p = self.T.shape[0]
        self.edges = list(range(0, p, size)) + [p]
        self.chunks = [kron_sum(self.T[a:b, a:b], self.K0, self.K1)
                       for a, b in zip(self.edges[:-1], self.edges[1:])]
        self.eig = [_eigenbasis(K) for K in self.chunks]
        self._schur = {}

    def schur(self, c):
        """``(R, Q)`` with chunk ``c`` = ``Q R Q^*``."""
        if c not in self._schur:
            self._schur[c] = sla.schur(self.chunks[c], output="complex")
        return self._schur[c]

    def rows(self, c0, c1):
        """Row (block) range of chunks ``c0 .. c1 - 1``, times ``n``."""
        return self.edges[c0] * self.n, self.edges[c1] * self.n

    def couple_left(self, c0, h, c1, X2):
        """``(T[a:m, m:b] (x) K1) X2`` with the chunk boundaries ``a, m, b``."""
        a, m, b = self.edges[c0], self.edges[h], self.edges[c1]
        n = self.n
        cols = X2.shape[1]
        Y = self.T[a:m, m:b] @ X2.reshape(b - m, n * cols)     # one GEMM
        return (self.K1 @ Y.reshape(m - a, n, cols)).reshape((m - a) * n, cols)

    def couple_right(self, c0, h, c1, X2):
        """``X2 (T[a:m, m:b]^* (x) K1^T)``: the coupling through ``(.)^*``."""
        a, m, b = self.edges[c0], self.edges[h], self.edges[c1]
        n = self.n
        rows = X2.shape[0]
        Y = np.ascontiguousarray(np.swapaxes(X2.reshape(rows, b - m, n), 1, 2))
        Y = Y.reshape(rows * n, b - m) @ self.T[a:m, m:b].conj().T  # one GEMM
        Y = np.swapaxes(Y.reshape(rows, n, m - a), 1, 2) @ self.K1.T
        return Y.reshape(rows, (m - a) * n)


def _eigenbasis(K):
    """``(V, V^{-1}, eigenvalues)`` of a chunk when its eigenvectors are
    well conditioned (``||V||_1 ||V^{-1}||_1 < EIG_COND``), else None."""
    w, V = np.linalg.eig(K)
    try:
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    cond = np.abs(V).sum(axis=0).max() * np.abs(Vi).sum(axis=0).max()
    return (V, Vi, w) if np.isfinite(cond) and cond < EIG_COND else None


def _solve(left, right, r0, r1, c0, c1, C):
    """The chunk ranges ``[r0, r1) x [c0, c1)`` of ``X`` (``C`` their
    right-hand side)."""
    if r1 - r0 == 1 and c1 - c0 == 1:
        el, er = left.eig[r0], right.eig[c0]
        if el is not None and er is not None:
            # A = V D V^-1, B = W E W^-1:  X = V Z W^*,
            # Z = -(V^-1 C W^-*) / (d_i + conj(e_j))
            (V, Vi, d), (W, Wi, e) = el, er
            den = d[:, None] + e.conj()[None, :]
            tiny = 1e3 * np.finfo(float).eps * (np.abs(d).max() + np.abs(e).max())
            if np.abs(den).min() > tiny:
                return V @ ((Vi @ C @ Wi.conj().T) / -den) @ W.conj().T
        R, Q = left.schur(r0)
        W, Z = right.schur(c0)
        # (Q R Q^*) X + X (Z W Z^*)^* = -C  ->  R Y + Y W^* = -Q^* C Z
        Y, scale, info = sla.lapack.ztrsyl(R, W, -(Q.conj().T @ C @ Z),
                                           tranb="C")
        if info < 0:
            raise NumericalError(f"ztrsyl failed (info {info})")
        if info == 1 or scale != 1.0:
            raise NumericalError("the block triangular Sylvester equation is "
                                 "(nearly) singular: the two coefficients have "
                                 "(nearly) opposite eigenvalues")
        return Q @ Y @ Z.conj().T
    if r1 - r0 >= c1 - c0:
        h = (r0 + r1) // 2
        lo, mid = left.rows(r0, h)
        top, bottom = C[: mid - lo], C[mid - lo:]
        X2 = _solve(left, right, h, r1, c0, c1, bottom)
        X1 = _solve(left, right, r0, h, c0, c1,
                    top + left.couple_left(r0, h, r1, X2))
        return np.vstack([X1, X2])
    h = (c0 + c1) // 2
    lo, mid = right.rows(c0, h)
    first, second = C[:, : mid - lo], C[:, mid - lo:]
    X2 = _solve(left, right, r0, r1, h, c1, second)
    X1 = _solve(left, right, r0, r1, c0, h,
                first + right.couple_right(c0, h, c1, X2))
    return np.hstack([X1, X2])


def solve_kron_sylvester(T, A0, A1, S, B0, B1, C, *, block=None):
    """Solve ``(I (x) A0 + T (x) A1) X + X (I (x) B0 + S (x) B1)^* + C = 0``.

    Parameters
    ----------
    T : (p, p) array_like
        Upper triangular (complex).
    A0, A1 : (n, n) array_like
        Real.
    S : (q, q) array_like
        Upper triangular (complex); ``S = T`` for a Lyapunov equation.
    B0, B1 : (m, m) array_like
        Real.
    C : (p n, q m) array_like
    block : int, optional
        Blocks per directly solved chunk (default ``BLOCK_ROWS // n``).

    Returns
    -------
    X : (p n, q m) complex ndarray

    Raises
    ------
    NumericalError
        The equation is singular or nearly so (an eigenvalue of the first
        coefficient is minus the conjugate of one of the second): this does
        not happen when both are Hurwitz.
    """
    T, S = np.asarray(T, dtype=complex), np.asarray(S, dtype=complex)
    n, m = np.shape(A0)[0], np.shape(B0)[0]
    C = np.asarray(C, dtype=complex)
    if C.shape != (T.shape[0] * n, S.shape[0] * m):
        raise ValueError(f"C has shape {C.shape}, expected "
                         f"{(T.shape[0] * n, S.shape[0] * m)}")
    size_l = block or max(1, BLOCK_ROWS // n)
    size_r = block or max(1, BLOCK_ROWS // m)
    left = _Side(T, A0, A1, size_l)
    right = left if (S is T and m == n and size_r == size_l
                     and np.array_equal(B0, A0) and np.array_equal(B1, A1)) \
        else _Side(S, B0, B1, size_r)
    return _solve(left, right, 0, len(left.edges) - 1, 0, len(right.edges) - 1, C)
