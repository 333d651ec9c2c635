"""The direct conic programs: vectorisation helpers, the assembled
certificate program against the polynomial identities it encodes, and
Clarabel directly against Clarabel through cvxpy and closed forms."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from h2lmi.errors import SolverError
from h2lmi.evaluate.apriori_program import certificate_program
from h2lmi.evaluate.lukacs import gram_sizes, lukacs_coefficients
from h2lmi.evaluate.mode_family import ModeFamily, mode_polynomial
from h2lmi.linalg.conic import (
    ConicProblem,
    _via_cvxpy,
    lyapunov_map,
    psd_scaling,
    solve_conic,
    sym_from_triu,
    triu_count,
    triu_entries,
    triu_vector,
)
from h2lmi.linalg.sdp import SolverSettings


def _sym(rng, n):
    X = rng.standard_normal((n, n))
    return X + X.T


@given(st.integers(1, 7), st.integers(0, 2**31))
@settings(max_examples=20, deadline=None)
def test_triangle_round_trip_and_lyapunov_map(n, seed):
    rng = np.random.default_rng(seed)
    P, X = _sym(rng, n), rng.standard_normal((n, n))
    v = triu_vector(P)
    assert v.shape == (triu_count(n),)
    assert np.array_equal(sym_from_triu(v, n), P)
    rows, cols = triu_entries(n)          # the same order, entry by entry
    assert np.array_equal(P[rows, cols], v) and np.all(rows <= cols)
    # the map against the matrix product it stands for
    assert np.allclose(lyapunov_map(X) @ v, triu_vector(X.T @ P + P @ X),
                       rtol=1e-12, atol=1e-12)
    # Clarabel's scaling: <S, S> = ||scaled triangle||^2
    assert np.isclose(np.sum(P * P), np.sum((psd_scaling(n) * v) ** 2))


def _max_eig_program(A):
    """min t s.t. S = t I - A, S >= 0 (S a PSD variable): lambda_max(A)."""
    n = A.shape[0]
    k = triu_count(n)
    # x = [triu(S), t]; zero rows: triu(S) - t triu(I) = -triu(A)
    eye = triu_vector(np.eye(n))
    Aeq = sp.hstack([sp.eye(k), sp.csr_matrix(-eye[:, None])])
    Apsd = sp.hstack([sp.diags(-psd_scaling(n)), sp.csr_matrix((k, 1))])
    q = np.zeros(k + 1)
    q[-1] = 1.0
    return ConicProblem(q, sp.csc_matrix(sp.vstack([Aeq, Apsd])),
                        np.concatenate([-triu_vector(A), np.zeros(k)]), k, 0, (n,))


@given(st.integers(1, 6), st.integers(0, 2**31))
@settings(max_examples=10, deadline=None)
def test_direct_clarabel_and_cvxpy_agree_with_the_largest_eigenvalue(n, seed):
    A = _sym(np.random.default_rng(seed), n)
    prob = _max_eig_program(A)
    st_ = SolverSettings()
    lmax = np.linalg.eigvalsh(A)[-1]       # the closed form
    # directly, and the same data through cvxpy
    via = _via_cvxpy(prob, st_, "test")
    for x, s in (solve_conic(prob, st_, "test"), (via.x, via.s)):
        assert x[-1] == pytest.approx(lmax, abs=1e-6)
        # the cone point is lambda_max I - A, positive semidefinite
        S = sym_from_triu(s[triu_count(n):] / psd_scaling(n), n)
        assert np.allclose(S, lmax * np.eye(n) - A, atol=1e-6)
        assert np.linalg.eigvalsh(S)[0] > -1e-7


def test_solver_threads_do_not_change_the_solution(monkeypatch):
    """The setting reaches Clarabel, and on a small program one thread (the
    default) and Clarabel's own choice give the same solution to the bit
    (larger programs can round differently: benchmarks/solver_threads.py)."""
    import clarabel

    seen = []
    original = clarabel.DefaultSolver

    def spy(P, q, A, b, cones, settings):
        seen.append(settings.max_threads)
        return original(P, q, A, b, cones, settings)

    monkeypatch.setattr(clarabel, "DefaultSolver", spy)
    prob = _max_eig_program(_sym(np.random.default_rng(3), 5))
    x1, s1 = solve_conic(prob, SolverSettings(), "test")
    x0, s0 = solve_conic(prob, SolverSettings(solver_threads=0), "test")
    assert seen == [1, 0]
    assert np.array_equal(x0, x1) and np.array_equal(s0, s1)


def test_infeasible_program_is_a_solver_error():
    # t = 1 and t = 2 at once
    prob = ConicProblem(np.zeros(1), sp.csc_matrix(np.array([[1.0], [1.0]])),
                        np.array([1.0, 2.0]), 2, 0, ())
    with pytest.raises(SolverError, match="status"):
        solve_conic(prob, SolverSettings(), "test")


@given(st.integers(1, 4), st.integers(0, 4), st.integers(0, 2**31))
@settings(max_examples=15, deadline=None)
def test_certificate_program_encodes_the_lukacs_identities(n, d, seed):
    """A x - b on random variables equals the residuals of the coefficient
    identities (mode polynomial and t^d P(t) against their Lukacs forms),
    computed with the numpy polynomial code the verification uses."""
    rng = np.random.default_rng(seed)
    fam = ModeFamily("full", rng.standard_normal((n, n)), rng.standard_normal((n, n)),
                     rng.standard_normal((2, n)), rng.standard_normal((1, n)),
                     rng.standard_normal((n, 2)))
    lM, a, floor = 3.0, 0.2, 1e-3
    prob, unpack = certificate_program(fam, lM, a, d, [np.ones(5)], [0.0], 1.0, floor)
    x = rng.standard_normal(prob.A.shape[1])
    s = prob.b - prob.A @ x
    Ps, grams, grams2 = unpack(x, s)
    D = max(d, 2) + 1
    assert [Z.shape[0] for Z in grams] == [n * (s + 1) for s in gram_sizes(D)]
    res = (prob.A @ x - prob.b)[:prob.zero]
    w = psd_scaling(n)
    coeffs = mode_polynomial(fam, Ps, lM)
    rep = lukacs_coefficients(grams, D, n, a, 1.0)
    want = [w * triu_vector(np.asarray(c - r, float) * np.ones((n, n)))
            for c, r in zip(coeffs, rep)
            if not (np.isscalar(c) and np.isscalar(r))]
    rep2 = lukacs_coefficients(grams2, d, n, a, 1.0)
    want += [w * triu_vector(Ps[d - p] - rep2[p]) for p in range(d + 1)]
    assert np.allclose(res, np.concatenate(want), rtol=1e-12, atol=1e-12)
    # the cones: every Gram matrix minus the floor, in Clarabel's scaling
    off = prob.zero + prob.nonneg
    for Z in grams + grams2:
        m = Z.shape[0]
        k = triu_count(m)
        assert np.allclose(s[off:off + k],
                           psd_scaling(m) * triu_vector(Z - floor * np.eye(m)))
        off += k
