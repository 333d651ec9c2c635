"""Conic programs in standard form, solved by Clarabel directly.

``minimise q^T x  subject to  A x + s = b,  s in K`` with ``K`` a product
of a zero cone, a nonnegative cone and positive semidefinite cones in
Clarabel's triangular vectorisation (the upper triangle, column by column,
off-diagonal entries times ``sqrt 2``). Programs whose structure is known
(the sums-of-squares certificates of :mod:`h2lmi.evaluate.apriori`) are
assembled as sparse matrices with the helpers here, without cvxpy's
compilation (a third of the time on those programs,
benchmarks/apriori_programs.py); any other solver named in
:class:`~h2lmi.linalg.sdp.SolverSettings` gets the same data through cvxpy.

Symmetric matrix variables are stored by their upper triangle, column by
column (:func:`triu_index`, :func:`sym_from_triu`), without the ``sqrt 2``:
a PSD cone over such a variable has the diagonal scaling of
:func:`psd_scaling` in its rows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError

__all__ = ["ConicProblem", "triu_count", "triu_index", "sym_from_triu",
           "triu_vector", "psd_scaling", "lyapunov_map", "solve_conic"]


def triu_count(n):
    """Number of entries of an ``n x n`` upper triangle."""
    return n * (n + 1) // 2


def triu_index(n):
    """``idx[r, c]``: position of entry ``(r, c)`` (or ``(c, r)``) of a
    symmetric ``n x n`` matrix in its upper triangle, column by column."""
    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    lo, hi = np.minimum(r, c), np.maximum(r, c)
    return hi * (hi + 1) // 2 + lo


def sym_from_triu(v, n):
    """The symmetric matrix of the upper-triangle vector ``v``."""
    return np.asarray(v, float)[triu_index(n)]


def triu_vector(X):
    """The upper triangle of a symmetric matrix, column by column."""
    n = X.shape[0]
    r, c = np.triu_indices(n)
    v = np.empty(triu_count(n))
    v[triu_index(n)[r, c]] = X[r, c]
    return v


def psd_scaling(n):
    """Clarabel's scaling of the triangular vectorisation: 1 on the
    diagonal, ``sqrt 2`` off it (in :func:`triu_index` order)."""
    return triu_vector(np.where(np.eye(n, dtype=bool), 1.0, np.sqrt(2.0)))


def _dup(n):
    """Duplication matrix: ``vec(X) = D triu(X)`` (``vec`` column-major)."""
    idx = triu_index(n).ravel(order="F")
    return sp.csr_matrix((np.ones(n * n), (np.arange(n * n), idx)),
                         shape=(n * n, triu_count(n)))


def _upper(n):
    """Selection of the upper triangle from ``vec`` (column-major)."""
    r, c = np.triu_indices(n)
    return sp.csr_matrix((np.ones(len(r)), (triu_index(n)[r, c], c * n + r)),
                         shape=(triu_count(n), n * n))


def lyapunov_map(X):
    """The matrix of ``P -> X^T P + P X`` on upper triangles (``P``
    symmetric, ``n x n``)."""
    X = np.asarray(X, float)
    n = X.shape[0]
    eye = np.eye(n)
    L = np.kron(eye, X.T) + np.kron(X.T, eye)
    return np.asarray(_upper(n) @ (L @ _dup(n).toarray()))


@dataclass(frozen=True)
class ConicProblem:
    """``min q^T x`` s.t. ``A x + s = b``, ``s`` in ``zero`` equalities,
    ``nonneg`` inequalities, then PSD cones of orders ``psd`` (rows in that
    order)."""

    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    zero: int
    nonneg: int
    psd: tuple


def solve_conic(prob, settings, what, *, max_iter=None):
    """Solve ``prob``; return the primal point ``x`` and the solver's cone
    point ``s``.

    Clarabel is called directly, another solver of ``settings`` through
    cvxpy with the same data; ``max_iter`` overrides the settings' iteration
    limit of Clarabel (other solvers count iterations differently). ``s`` is
    what the solver keeps inside the cones (Clarabel's interior slack,
    cvxpy's value of PSD-typed variables), so a matrix read from ``s`` is
    positive semidefinite up to rounding, while ``b - A x`` carries the
    solver's residual: callers that prove something from the cones read
    them from ``s`` and bound the residual of the equations.

    Raises
    ------
    SolverError
        The solver failed (an exception or panic, or a status other than
        solved / almost solved): the caller retries or gives up; a returned
        point is still only a candidate to re-verify.
    """
    if settings.solver == "CLARABEL":
        if max_iter is not None:
            settings = replace(settings, max_iter=max_iter)
        return _clarabel(prob, settings, what)
    return _via_cvxpy(prob, settings, what)


def _clarabel(prob, settings, what):
    import clarabel

    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = settings.tol_gap_abs
    st.tol_gap_rel = settings.tol_gap_rel
    st.tol_feas = settings.tol_feas
    st.max_iter = settings.max_iter
    st.max_threads = int(settings.solver_threads)
    cones = []
    if prob.zero:
        cones.append(clarabel.ZeroConeT(prob.zero))
    if prob.nonneg:
        cones.append(clarabel.NonnegativeConeT(prob.nonneg))
    cones += [clarabel.PSDTriangleConeT(int(m)) for m in prob.psd]
    nx = prob.A.shape[1]
    try:
        solver = clarabel.DefaultSolver(sp.csc_matrix((nx, nx)), prob.q, prob.A,
                                        prob.b, cones, st)
        sol = solver.solve()
    except BaseException as exc:
        # Clarabel (Rust) reports internal failures such as "Eigval error"
        # as pyo3's PanicException, a BaseException
        if type(exc).__name__ != "PanicException":
            raise
        raise SolverError(f"{what}: CLARABEL failed "
                          f"({' '.join(str(exc).split())[:200]})") from None
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        raise SolverError(f"{what}: CLARABEL returned status '{status}'")
    x, slack = np.asarray(sol.x, float), np.asarray(sol.s, float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(slack))):
        raise SolverError(f"{what}: CLARABEL returned non-finite values")
    return x, slack


def _via_cvxpy(prob, settings, what):
    import cvxpy as cp

    from .sdp import solve

    x = cp.Variable(prob.A.shape[1])
    r = prob.zero
    cons = []
    if prob.zero:
        cons.append(prob.A[:r] @ x == prob.b[:r])
    if prob.nonneg:
        cons.append(prob.A[r:r + prob.nonneg] @ x <= prob.b[r:r + prob.nonneg])
        r += prob.nonneg
    cones = []
    for m in prob.psd:
        k = triu_count(m)
        Y = cp.Variable((m, m), PSD=True)
        # b - A x is the scaled triangle of Y (triu_index order)
        rows, cols = np.triu_indices(m)
        order = np.argsort(triu_index(m)[rows, cols])
        cons.append(prob.b[r:r + k] - prob.A[r:r + k] @ x
                    == cp.multiply(psd_scaling(m), Y[rows[order], cols[order]]))
        cones.append(Y)
        r += k
    problem = cp.Problem(cp.Minimize(prob.q @ x), cons)
    solve(problem, settings, what)
    if x.value is None or any(Y.value is None for Y in cones):
        raise SolverError(f"{what}: {settings.solver} returned no values")
    xv = np.asarray(x.value, float)
    slack = np.asarray(prob.b - prob.A @ xv, float)
    r = prob.zero + prob.nonneg
    for m, Y in zip(prob.psd, cones):
        k = triu_count(m)
        slack[r:r + k] = psd_scaling(m) * triu_vector(np.asarray(Y.value, float))
        r += k
    return xv, slack
