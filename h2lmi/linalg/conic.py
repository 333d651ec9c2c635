"""Conic programs in standard form, solved by Clarabel directly.

``minimise q^T x (+ x^T P x / 2)  subject to  A x + s = b,  s in K`` with
``K`` a product of a zero cone, a nonnegative cone, second-order cones and
positive semidefinite cones in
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
from .sdp import solve, solver_panics

__all__ = ["ConicProblem", "ConicSolution", "conic_solution", "triu_count",
           "triu_index", "triu_entries", "sym_from_triu", "triu_vector", "psd_scaling",
           "lyapunov_map", "solve_conic"]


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


def triu_entries(n):
    """``(rows, cols)`` of the upper triangle of an ``n x n`` matrix in
    :func:`triu_index` order (column by column)."""
    cols, rows = np.tril_indices(n)
    return rows, cols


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
    """``min q^T x + x^T P x / 2`` s.t. ``A x + s = b``, ``s`` in ``zero``
    equalities, ``nonneg`` inequalities, second-order cones of dimensions
    ``soc`` (``s_0 >= ||s_1..||``), then PSD cones of orders ``psd`` (rows
    in that order). ``P`` (upper triangle, positive semidefinite) is
    optional."""

    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    zero: int
    nonneg: int
    psd: tuple
    soc: tuple = ()
    P: object = None


@dataclass(frozen=True)
class ConicSolution:
    """A solver's primal point ``x``, cone point ``s`` and status, named as
    cvxpy names them (``"optimal"`` or ``"optimal_inaccurate"``: any other
    status is a :class:`~h2lmi.errors.SolverError`)."""

    x: np.ndarray
    s: np.ndarray
    status: str


#: Clarabel's statuses as cvxpy reports them (cvxpy's Clarabel interface);
#: ``None``: the solver failed (cvxpy raises its SolverError).
_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
           "PrimalInfeasible": "infeasible", "DualInfeasible": "unbounded",
           "AlmostPrimalInfeasible": "infeasible_inaccurate",
           "AlmostDualInfeasible": "unbounded_inaccurate",
           "MaxIterations": "user_limit", "MaxTime": "user_limit"}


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
    sol = conic_solution(prob, settings, what, max_iter=max_iter)
    return sol.x, sol.s


def conic_solution(prob, settings, what, *, max_iter=None, cone_point=True):
    """:func:`solve_conic` with the solver's status: a :class:`ConicSolution`.

    ``cone_point=False`` (callers that use ``x`` only): a solver other than
    Clarabel gets the PSD constraints as cvxpy's ``>>`` on the affine
    expressions, without a PSD variable per cone tied to them by
    equalities (better conditioned for first-order solvers: on the paper's
    example SCS then verifies the common-``P`` design's first P step at
    margins x100, as it did with the cvxpy model), and ``s`` is ``b - A x``.

    Raises
    ------
    SolverError
        As :func:`solve_conic`; ``status`` set when the solver returned one
        (e.g. ``"infeasible"``), ``None`` when it failed outright.
    """
    if settings.solver == "CLARABEL":
        if max_iter is not None:
            settings = replace(settings, max_iter=max_iter)
        return _clarabel(prob, settings, what)
    return _via_cvxpy(prob, settings, what, cone_point=cone_point)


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
    cones += [clarabel.SecondOrderConeT(int(m)) for m in prob.soc]
    cones += [clarabel.PSDTriangleConeT(int(m)) for m in prob.psd]
    nx = prob.A.shape[1]
    P = sp.csc_matrix((nx, nx)) if prob.P is None else sp.csc_matrix(prob.P)
    with solver_panics(what, "CLARABEL"):
        sol = clarabel.DefaultSolver(P, prob.q, prob.A, prob.b, cones, st).solve()
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        raise SolverError(f"{what}: CLARABEL returned status '{status}'",
                          status=_STATUS.get(status))
    x, slack = np.asarray(sol.x, float), np.asarray(sol.s, float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(slack))):
        raise SolverError(f"{what}: CLARABEL returned non-finite values")
    return ConicSolution(x, slack, _STATUS[status])


def _via_cvxpy(prob, settings, what, cone_point=True):
    import cvxpy as cp


    x = cp.Variable(prob.A.shape[1])
    r = prob.zero
    cons = []
    if prob.zero:
        cons.append(prob.A[:r] @ x == prob.b[:r])
    if prob.nonneg:
        cons.append(prob.A[r:r + prob.nonneg] @ x <= prob.b[r:r + prob.nonneg])
        r += prob.nonneg
    for m in prob.soc:
        s_ = prob.b[r:r + m] - prob.A[r:r + m] @ x
        cons.append(cp.SOC(s_[0], s_[1:]))
        r += m
    cones = []
    for m in prob.psd:
        k = triu_count(m)
        if not cone_point:
            v = cp.multiply(1 / psd_scaling(m), prob.b[r:r + k] - prob.A[r:r + k] @ x)
            cons.append(cp.reshape(_dup(m) @ v, (m, m), order="F") >> 0)
            r += k
            continue
        Y = cp.Variable((m, m), PSD=True)
        # b - A x is the scaled triangle of Y (triu_index order)
        rows, cols = triu_entries(m)
        cons.append(prob.b[r:r + k] - prob.A[r:r + k] @ x
                    == cp.multiply(psd_scaling(m), Y[rows, cols]))
        cones.append(Y)
        r += k
    objective = prob.q @ x
    if prob.P is not None:
        P = sp.csc_matrix(prob.P)
        objective = objective + 0.5 * cp.quad_form(x, cp.psd_wrap(P + sp.triu(P, 1).T))
    problem = cp.Problem(cp.Minimize(objective), cons)
    status = solve(problem, settings, what)
    if x.value is None or any(Y.value is None for Y in cones):
        raise SolverError(f"{what}: {settings.solver} returned no values")
    xv = np.asarray(x.value, float)
    slack = np.asarray(prob.b - prob.A @ xv, float)
    if not cone_point:
        return ConicSolution(xv, slack, status)
    r = prob.zero + prob.nonneg + sum(prob.soc)
    for m, Y in zip(prob.psd, cones):
        k = triu_count(m)
        slack[r:r + k] = psd_scaling(m) * triu_vector(np.asarray(Y.value, float))
        r += k
    return ConicSolution(xv, slack, status)
