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

__all__ = ["solve_sylvester_batched", "solve_lyapunov_batched",
           "kronecker_sum"]

#: Use the batched Kronecker form when ``n * m`` is at most this.
KRON_LIMIT = 64
#: Memory budget (bytes) of one batched Kronecker chunk: small enough for the
#: assembly and the LU of a chunk to stay in cache (10^5 heterogeneous
#: followers: 4.3 s with 2 MiB, 5.5 s with 64 MiB; benchmarks/exact_h2.py).
CHUNK_BYTES = 2 * 2**20


def kronecker_sum(A, B):
    """The Kronecker matrices of ``X -> A_k X + X B_k`` in row-major ``vec``:
    ``kron(A_k, I_m) + kron(I_n, B_k^T)``, shape ``(k, n m, n m)``.

    Assembled by ``n + m`` strided additions into a zero array rather than
    by :func:`numpy.einsum` with identity factors, which is up to 27x slower
    for large stacks (``k = 10^5``, ``n = m = 4``: 4.6 s against 0.17 s)
    and no faster for small ones (benchmarks/exact_h2.py times the
    evaluations that use it).

    Parameters
    ----------
    A : (k, n, n) ndarray
    B : (k, m, m) ndarray
    """
    k, n, m = A.shape[0], A.shape[-1], B.shape[-1]
    K = np.zeros((k, n, m, n, m), dtype=np.result_type(A, B))
    Bt = np.swapaxes(B, -1, -2)
    for j in range(m):                  # kron(A, I_m)[(i, j), (l, j)] = A[i, l]
        K[:, :, j, :, j] += A
    for i in range(n):                  # kron(I_n, B^T)[(i, a), (i, b)] = B[b, a]
        K[:, i, :, i, :] += Bt
    return K.reshape(k, n * m, n * m)


def solve_sylvester_batched(A, B, C, *, method="auto", refine=0):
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
    refine : int
        Steps of mixed-precision iterative refinement: the residual
        ``A X + X B + C`` is formed in ``numpy.longdouble`` (64-bit
        mantissa on x86) from the data as given (which may itself be
        ``longdouble``), the correction solved in double. One step brings
        the forward error from ``cond * eps`` to about ``eps`` as long as
        ``cond * eps < 1``: on high-gain closed loops (``||F|| ~ 4e3``) the
        H2 cost goes from 2e-7 to 1e-11 relative.

    Returns
    -------
    X : (k, n, m) ndarray
        ``longdouble`` when ``refine > 0``.

    Notes
    -----
    The equations must be uniquely solvable (``spec(A_k)`` and
    ``spec(-B_k)`` disjoint), which holds whenever both are Hurwitz.
    """
    if refine:
        Al, Bl, Cl = (np.asarray(x, dtype=np.longdouble) for x in (A, B, C))
        Af, Bf = Al.astype(float), Bl.astype(float)
        X = solve_sylvester_batched(Af, Bf, Cl.astype(float),
                                    method=method).astype(np.longdouble)
        for _ in range(int(refine)):
            R = Al @ X + X @ Bl + Cl
            X = X + solve_sylvester_batched(Af, Bf, R.astype(float), method=method)
        return X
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
        for s in range(0, C.shape[0], step):
            a, b, c = A[s:s + step], B[s:s + step], C[s:s + step]
            # row-major vec: vec(A X + X B) = kronecker_sum(A, B) vec X
            x = np.linalg.solve(kronecker_sum(a, b), -c.reshape(-1, nm, 1))
            out[s:s + step] = x.reshape(-1, n, m)
    elif method == "schur":
        for i in range(C.shape[0]):
            out[i] = sla.solve_sylvester(A[i], B[i], -C[i])
    else:
        raise ValueError(f"unknown method {method!r}")
    return out.reshape(k + (n, m))


def solve_lyapunov_batched(A, W, *, method="auto", refine=0):
    """Solve ``A_k X_k + X_k A_k^T + W_k = 0`` (symmetric ``W_k``).

    Returns the symmetrised solutions, shape ``(k, n, n)``; see
    :func:`solve_sylvester_batched` for ``method`` and ``refine``.
    """
    A = np.asarray(A, dtype=np.longdouble if refine else float)
    X = solve_sylvester_batched(A, np.swapaxes(A, -1, -2), W, method=method,
                                refine=refine)
    return (X + np.swapaxes(X, -1, -2)) / 2
