"""The affine expressions and programs of h2lmi.linalg.affine: every
operation against the numpy arithmetic it stands for (at random variable
values), and assembled programs against closed forms, directly and through
cvxpy (the same data, another modelling path)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from h2lmi.linalg.affine import Affine, Program, bmat, trace
from h2lmi.linalg.conic import _via_cvxpy, conic_solution
from h2lmi.linalg.sdp import SolverSettings


@given(st.integers(1, 5), st.integers(1, 3), st.integers(0, 2**31))
@settings(max_examples=30, deadline=None)
def test_expressions_evaluate_as_numpy_does(n, m, seed):
    rng = np.random.default_rng(seed)
    prog = Program()
    X = prog.variable((n, n), symmetric=True)
    Z = prog.variable((m, n))
    c = prog.variable()
    A, B, C = (rng.standard_normal(s) for s in ((n, n), (n, m), (2, n)))
    M = rng.standard_normal((n, n))
    expr = bmat([[A @ X + X @ A.T + 2.5 * (B @ Z + Z.T @ B.T) - c * M, (C @ X).T],
                 [C @ X, -np.eye(2)]]) / 3.0 - 1.0
    x = rng.standard_normal(prog.size)
    Xv, Zv, cv = (prog.value(e, x) for e in (X, Z, c))
    assert np.array_equal(Xv, Xv.T) and Zv.shape == (m, n) and cv.shape == (1, 1)
    want = np.block([[A @ Xv + Xv @ A.T + 2.5 * (B @ Zv + Zv.T @ B.T) - cv[0, 0] * M,
                      (C @ Xv).T], [C @ Xv, -np.eye(2)]]) / 3.0 - 1.0
    assert np.allclose(prog.value(expr, x), want, rtol=1e-12, atol=1e-12)
    assert np.isclose(prog.value(trace(expr), x)[0, 0], np.trace(want))
    assert np.allclose(prog.value(3 - expr.T, x), 3 - want.T)


def test_products_of_expressions_and_asymmetric_cones_are_refused():
    prog = Program()
    X = prog.variable((2, 2))
    with pytest.raises(TypeError):
        X @ X
    with pytest.raises(TypeError):
        X * X
    with pytest.raises(TypeError):
        X * np.eye(2)               # only a 1 x 1 expression times a matrix
    with pytest.raises(ValueError, match="not symmetric"):
        prog.psd(X)                 # a general 2 x 2 variable
    prog.psd((X + X.T) / 2)         # symmetrised: accepted


def _solve_both(prog):
    st_ = SolverSettings()
    prob = prog.conic()
    return conic_solution(prob, st_, "test"), _via_cvxpy(prob, st_, "test")


@given(st.integers(1, 5), st.integers(0, 2**31))
@settings(max_examples=10, deadline=None)
def test_largest_eigenvalue_and_its_matrix(n, seed):
    """min t s.t. t I - A >= 0: lambda_max(A) (closed form), as a PSD cone
    over an affine expression of a scalar variable."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A = A + A.T
    prog = Program()
    t = prog.variable()
    prog.psd(t * np.eye(n) - A)
    prog.minimise(t)
    for sol in _solve_both(prog):
        assert prog.value(t, sol.x)[0, 0] == pytest.approx(np.linalg.eigvalsh(A)[-1],
                                                           abs=1e-6)
        assert sol.status in ("optimal", "optimal_inaccurate")


@given(st.integers(1, 4), st.integers(1, 3), st.integers(0, 2**31))
@settings(max_examples=10, deadline=None)
def test_quadratic_objective_and_second_order_cone(n, k, seed):
    """Least squares ``min w ||M X - Y||^2 + tr(C X)`` over a free ``X``
    (closed form from the normal equations), and the same value as the
    smallest ``bound`` that ``quadratic_at_most`` admits: minimising the
    linear part with the quadratic bounded by the optimum reproduces it."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n + 2, n))
    Y = rng.standard_normal((n + 2, k))
    C = rng.standard_normal((k, n))
    w = 0.7
    # d/dX: 2 w M^T (M X - Y) + C^T = 0
    Xs = np.linalg.solve(M.T @ M, M.T @ Y - C.T / (2 * w))
    best = w * np.sum((M @ Xs - Y) ** 2) + np.trace(C @ Xs)
    prog = Program()
    X = prog.variable((n, k))
    prog.minimise(trace(C @ X), (M @ X - Y, w))
    for sol in _solve_both(prog):
        Xv = prog.value(X, sol.x)
        assert np.allclose(Xv, Xs, atol=1e-5)
    # feasibility at the optimum plus a little: the point found satisfies it
    prog2 = Program()
    X2 = prog2.variable((n, k))
    prog2.quadratic_at_most(M @ X2 - Y, w, trace(C @ X2), best + 1e-3)
    for sol in _solve_both(prog2):
        Xv = prog2.value(X2, sol.x)
        assert w * np.sum((M @ Xv - Y) ** 2) + np.trace(C @ Xv) <= best + 1e-3 + 1e-7
    # below the optimum: infeasible
    prog3 = Program()
    X3 = prog3.variable((n, k))
    prog3.quadratic_at_most(M @ X3 - Y, w, trace(C @ X3), best - 0.1 * (1 + abs(best)))
    from h2lmi.errors import SolverError
    with pytest.raises(SolverError) as err:
        conic_solution(prog3.conic(), SolverSettings(), "test")
    assert err.value.status in ("infeasible", "infeasible_inaccurate")


def test_affine_of_constants_has_no_terms():
    e = Affine.of(np.ones((2, 3)))
    assert e.shape == (2, 3) and e.terms == {}
    assert Affine.of(e) is e
