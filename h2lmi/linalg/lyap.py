"""Batched Sylvester and Lyapunov solvers for many small equations.

The structured H2 evaluation solves one small (``n x n``) equation per mode
or per follower. For small ``n`` the equations are solved together through
their Kronecker form with one batched LU (:func:`numpy.linalg.solve`),
which is much faster than a Python loop of Bartels-Stewart solves; larger
``n`` falls back to :func:`scipy.linalg.solve_sylvester` per equation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .doubledouble import DD

__all__ = ["solve_sylvester_batched", "solve_lyapunov_batched",
           "kronecker_sum", "refine_sylvester", "Refined", "as_double",
           "SylvesterSolver", "sylvester_solver"]

#: Use the batched Kronecker form when ``n * m`` is at most this.
KRON_LIMIT = 64
#: Memory budget (bytes) of one batched Kronecker chunk: small enough for the
#: assembly and the LU of a chunk to stay in cache (benchmarks/exact_h2.py).
CHUNK_BYTES = 2 * 2**20


def kronecker_sum(A, B):
    """The Kronecker matrices of ``X -> A_k X + X B_k`` in row-major ``vec``:
    ``kron(A_k, I_m) + kron(I_n, B_k^T)``, shape ``(k, n m, n m)``.

    Assembled by ``n + m`` strided additions into a zero array rather than
    by :func:`numpy.einsum` with identity factors, which is much slower for
    large stacks and no faster for small ones (benchmarks/exact_h2.py times
    the evaluations that use it).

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
        Steps of mixed-precision iterative refinement in
        ``numpy.longdouble`` (:func:`refine_sylvester`, which also reports
        the corrections).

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
        return refine_sylvester(Al, Bl, Cl, steps=int(refine), method=method).X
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


#: The Kronecker matrices of a :class:`SylvesterSolver` are kept when they
#: take at most this many bytes (else every call assembles them again).
KRON_BYTES = 64 * 2**20


@dataclass(frozen=True, eq=False)
class SylvesterSolver:
    """Solves ``A_k X + X B_k + C = 0`` for right-hand sides sharing ``A``
    and ``B``, several at a time: built by :func:`sylvester_solver`.

    With the Kronecker method the ``nm x nm`` Kronecker matrices are
    assembled once and each call solves all its right-hand sides with one
    batched LU. (Not an explicit inverse: its error is relative to
    ``||K^-1|| ||C||``, not to ``||X||``; the refinement's error estimate
    assumes a backward stable solve.)
    """

    A: np.ndarray
    B: np.ndarray
    method: str
    kron: np.ndarray | None

    def __call__(self, *Cs):
        """Solutions for each stack of ``Cs``, as a list."""
        Cs = [np.asarray(C, dtype=float) for C in Cs]
        if self.kron is None:
            return [solve_sylvester_batched(self.A, self.B, C, method=self.method)
                    for C in Cs]
        n, m = self.A.shape[-1], self.B.shape[-1]
        k = np.broadcast_shapes(self.kron.shape[:-2], *(C.shape[:-2] for C in Cs))
        rhs = np.stack([np.broadcast_to(C, k + (n, m)).reshape(k + (n * m,))
                        for C in Cs], axis=-1)
        K = np.broadcast_to(self.kron, k + self.kron.shape[-2:])
        out = -np.linalg.solve(K, rhs)
        return [out[..., j].reshape(k + (n, m)) for j in range(len(Cs))]


def sylvester_solver(A, B, *, method="auto"):
    """A :class:`SylvesterSolver` for ``A_k X + X B_k + C = 0``; ``method``
    as in :func:`solve_sylvester_batched`. ``A`` and ``B`` broadcast
    against each other and against the right-hand sides."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = A.shape[-1], B.shape[-1]
    if method == "auto":
        method = "kron" if n * m <= KRON_LIMIT else "schur"
    if method not in ("kron", "schur"):
        raise ValueError(f"unknown method {method!r}")
    k = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    kron = None
    if method == "kron" and 8 * int(np.prod(k)) * (n * m) ** 2 <= KRON_BYTES:
        a = np.broadcast_to(A, k + (n, n)).reshape(-1, n, n)
        b = np.broadcast_to(B, k + (m, m)).reshape(-1, m, m)
        kron = kronecker_sum(a, b).reshape(k + (n * m, n * m))
    return SylvesterSolver(A, B, method, kron)


def as_double(x):
    """A ``longdouble`` array or a :class:`~h2lmi.linalg.doubledouble.DD` as
    the nearest double array."""
    return x.to_float() if isinstance(x, DD) else np.asarray(x, dtype=float)


@dataclass(frozen=True, eq=False)
class Refined:
    """A Sylvester solution after mixed-precision iterative refinement.

    Attributes
    ----------
    X : ndarray or DD
        The solution, in the arithmetic of the data (``numpy.longdouble`` or
        double-double).
    first : ndarray
        The first correction (double): to first order the error of the
        double-precision solve, from which callers estimate how much the
        refined solution's rounding can move what they compute from it.
    last : ndarray
        The last correction (double).
    rate : ndarray
        Per equation, the largest relative correction ``max|D| / max|X|``
        of the first step: the contraction factor of the iteration
        (``cond * eps`` of the double solve).
    steps : int
    """

    X: object
    first: np.ndarray
    last: np.ndarray
    rate: np.ndarray
    steps: int


def _relative(D, X):
    axes = (-2, -1)
    return np.abs(D).max(axis=axes) / np.maximum(np.abs(X).max(axis=axes),
                                                 np.finfo(float).tiny)


def refine_sylvester(A, B, C, *, steps=1, method="auto", tol=0.0):
    """Solve ``A X + X B + C = 0`` (stacks) by iterative refinement.

    The data ``A, B, C`` are given in an extended arithmetic: arrays of
    ``numpy.longdouble`` or :class:`~h2lmi.linalg.doubledouble.DD`, formed by
    the caller from the exact double data so that forming them loses
    nothing. The residual ``A X + X B + C`` is computed in that arithmetic,
    the correction solved in double (:func:`solve_sylvester_batched`). Each
    step multiplies the error by the double solve's ``cond * eps`` (as long
    as that is below one) until the arithmetic's own rounding of the
    residual is reached.

    Parameters
    ----------
    A, B, C : ndarrays of longdouble, or DD
    steps : int
        At most this many corrections.
    tol : float
        Stop earlier once every relative correction is at most ``tol`` or
        the corrections stop contracting (halving at least).

    Returns
    -------
    Refined
    """
    Af, Bf = as_double(A), as_double(B)
    X = solve_sylvester_batched(Af, Bf, as_double(C), method=method)
    X = DD.of(X) if isinstance(A, DD) else X.astype(np.longdouble)
    first = last = None
    previous = np.inf
    step = 0
    while step < steps:
        step += 1
        R = A @ X + X @ B + C
        D = solve_sylvester_batched(Af, Bf, as_double(R), method=method)
        X = X + D
        rel = _relative(D, as_double(X))
        if first is None:
            first, rate = D, rel
        last = D
        worst = float(rel.max(initial=0.0))
        if worst <= tol or worst > previous / 2:
            break
        previous = worst
    return Refined(X, first, last, rate, step)


def solve_lyapunov_batched(A, W, *, method="auto", refine=0):
    """Solve ``A_k X_k + X_k A_k^T + W_k = 0`` (symmetric ``W_k``).

    Returns the symmetrised solutions, shape ``(k, n, n)``; see
    :func:`solve_sylvester_batched` for ``method`` and ``refine``.
    """
    A = np.asarray(A, dtype=np.longdouble if refine else float)
    X = solve_sylvester_batched(A, np.swapaxes(A, -1, -2), W, method=method,
                                refine=refine)
    return (X + np.swapaxes(X, -1, -2)) / 2
