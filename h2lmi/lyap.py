"""Batched Sylvester and Lyapunov solvers for many small equations.

The structured H2 evaluation solves one small (``n x n``) equation per mode
or per follower. For small ``n`` the equations are solved together through
their Kronecker form with one batched LU (:func:`numpy.linalg.solve`),
which is much faster than a Python loop of Bartels-Stewart solves; larger
``n`` falls back to :func:`scipy.linalg.solve_sylvester` per equation.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["solve_sylvester_batched", "solve_lyapunov_batched"]

#: Use the batched Kronecker form when ``n * m`` is at most this.
KRON_LIMIT = 64
#: Memory budget (bytes) of one batched Kronecker chunk.
CHUNK_BYTES = 64 * 2**20


def solve_sylvester_batched(A, B, C, *, method="auto"):
    """Solve ``A_k X_k + X_k B_k + C_k = 0`` for a stack of equations.

    Parameters
    ----------
    A : (k, n, n) array_like
    B : (k, m, m) array_like
    C : (k, n, m) array_like
        Leading dimensions broadcast against each other.
    method : {"auto", "kron", "schur"}
        ``"kron"``: batched LU of the ``nm x nm`` Kronecker matrices;
        ``"schur"``: Bartels-Stewart (:func:`scipy.linalg.solve_sylvester`)
        one equation at a time; ``"auto"`` picks ``"kron"`` when
        ``n * m <= KRON_LIMIT``.

    Returns
    -------
    X : (k, n, m) ndarray

    Notes
    -----
    The equations must be uniquely solvable (``spec(A_k)`` and
    ``spec(-B_k)`` disjoint), which holds whenever both are Hurwitz.
    """
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    k = np.broadcast_shapes(A.shape[:-2], B.shape[:-2], C.shape[:-2])
    n, m = A.shape[-1], B.shape[-1]
    A = np.broadcast_to(A, k + (n, n)).reshape(-1, n, n)
    B = np.broadcast_to(B, k + (m, m)).reshape(-1, m, m)
    C = np.broadcast_to(C, k + (n, m)).reshape(-1, n, m)
    if method == "auto":
        method = "kron" if n * m <= KRON_LIMIT else "schur"
    out = np.empty_like(C)
    if method == "kron":
        nm = n * m
        step = max(1, CHUNK_BYTES // (8 * nm * nm))
        In, Im = np.eye(n), np.eye(m)
        for s in range(0, C.shape[0], step):
            a, b, c = A[s:s + step], B[s:s + step], C[s:s + step]
            # row-major vec: vec(A X) = kron(A, I_m) vec X,
            #                vec(X B) = kron(I_n, B^T) vec X
            K = (np.einsum("kij,ab->kiajb", a, Im)
                 + np.einsum("ij,kba->kiajb", In, b)).reshape(-1, nm, nm)
            x = np.linalg.solve(K, -c.reshape(-1, nm, 1))
            out[s:s + step] = x.reshape(-1, n, m)
    elif method == "schur":
        for i in range(C.shape[0]):
            out[i] = sla.solve_sylvester(A[i], B[i], -C[i])
    else:
        raise ValueError(f"unknown method {method!r}")
    return out.reshape(k + (n, m))


def solve_lyapunov_batched(A, W, *, method="auto"):
    """Solve ``A_k X_k + X_k A_k^T + W_k = 0`` (symmetric ``W_k``).

    Returns the symmetrised solutions, shape ``(k, n, n)``; see
    :func:`solve_sylvester_batched` for ``method``.
    """
    A = np.asarray(A, dtype=float)
    X = solve_sylvester_batched(A, np.swapaxes(A, -1, -2), W, method=method)
    return (X + np.swapaxes(X, -1, -2)) / 2
