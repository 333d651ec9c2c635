"""Exact H2 cost: structured (modes / followers) against the full error
system through python-control, against 50-digit arithmetic, and on
unstable loops."""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from h2lmi import design, h2_cost
from h2lmi.errors import NonFiniteError, NumericalError, ShapeError
from h2lmi.evaluate.h2 import heterogeneous_cost, homogeneous_cost
from h2lmi.evaluate.reference import mp_cost, mp_full_cost
from h2lmi.linalg.lyap import (
    kronecker_sum,
    solve_lyapunov_batched,
    solve_sylvester_batched,
)
from h2lmi.model.generate import random_homogeneous
from h2lmi.protocols.paper import homogeneous_error_system

from .strategies import heterogeneous_problems, homogeneous_problems, moderate

RTOL = 1e-9


def rel(a, b):
    return abs(a - b) / abs(b)


def _agree(problem, F, G, structured, full):
    """Structured and full agree to RTOL; where they do not, 40-digit
    arithmetic on the FULL error system (formed in 40 digits, no mode
    decomposition: independent of the structured code) arbitrates and must
    side with the structured value (the dense 2Mn double-precision reference
    loses digits first on poorly conditioned loops; the explore profile
    finds such draws, e.g. 1.8e-9 at J = 1.4e5)."""
    if rel(structured, full) < RTOL:
        return
    exact = mp_full_cost(problem, F, G, dps=40)
    assert rel(structured, exact) < RTOL / 10 < rel(full, exact), (
        structured, full, exact)


def test_paper_examples_structured_equals_full(hom, het):
    for p in (hom, het):
        r = design(p, "riccati")
        full = h2_cost(p, r.F, r.G, method="full")
        assert full.method == "full" and r.cost.method in ("modes", "followers")
        assert rel(r.J, full.J) < RTOL
        assert r.cost.contributions.sum() == pytest.approx(r.J, rel=1e-14)


@given(homogeneous_problems(), st.floats(0.5, 2.0))
def test_homogeneous_structured_equals_full(problem, scale):
    try:
        r = design(problem, "riccati")
    except NumericalError:
        assume(False)
    F, G = scale * r.F, r.G
    assume(moderate(F, G))
    a = h2_cost(problem, F, G)
    b = h2_cost(problem, F, G, method="full")
    assert a.stable == b.stable
    if a.stable:
        _agree(problem, F, G, a.J, b.J)
    else:
        assert a.J == b.J == np.inf


@given(heterogeneous_problems())
def test_heterogeneous_structured_equals_full(problem):
    try:
        r = design(problem, "riccati")
    except NumericalError:
        assume(False)
    assume(moderate(r.F, r.G))
    b = h2_cost(problem, r.F, r.G, method="full")
    assert b.stable and r.stable
    _agree(problem, r.F, r.G, r.J, b.J)


def test_unstable_loops_give_inf_both_ways(hom, het):
    r = design(hom, "riccati")
    for F, G, where in ((-r.F, r.G, "A + l_i B F"), (r.F, -r.G, "A + G C1")):
        a, b = h2_cost(hom, F, G), h2_cost(hom, F, G, method="full")
        assert (a.J, a.stable, b.J, b.stable) == (np.inf, False, np.inf, False)
        assert where in a.detail and np.isinf(a.h2_norm)
    r = design(het, "riccati")
    F = list(r.F)
    F[3] = -F[3]
    a, b = h2_cost(het, F, r.G), h2_cost(het, F, r.G, method="full")
    assert (a.J, b.J, a.stable, b.stable) == (np.inf, np.inf, False, False)
    assert "follower 4" in a.detail


def test_marginally_stable_counts_as_unstable(hom):
    # G = 0 leaves A + G C1 = A, whose eigenvalues sit near the imaginary axis
    # and partly right of it: never a finite number
    a = homogeneous_cost(hom, np.zeros((1, 3)), np.zeros((3, 1)))
    assert a.J == np.inf and not a.stable


def test_structured_matches_mpmath_on_a_badly_conditioned_design():
    """Seed 6 gives ||G|| ~ 6e3 and J ~ 5e12: the structured evaluation stays
    within 1e-9 of a 50-digit reference built from docs/theory.md's mode systems,
    where the python-control full system drifts by ~3e-8."""
    p = random_homogeneous(6, n=3, m=1, r=1, followers=7, leaders=1)
    r = design(p, "riccati")
    assert np.linalg.norm(r.G) > 1e3
    J = mp_cost(p, r.F, r.G, dps=50)
    assert rel(r.J, J) < 1e-9
    # and the python-control reference is the one that drifts
    assert rel(h2_cost(p, r.F, r.G, method="full").J, J) > 1e-9
    for solver in ("kron", "schur"):
        assert rel(homogeneous_cost(p, r.F, r.G, lyapunov=solver).J, float(J)) < 1e-9


def test_mode_systems_of_math_md_section_1(hom):
    """Each mode of docs/theory.md section 1 (a 2n system) costs exactly the
    contribution reported for it, and U^T reproduces the full system."""
    r = design(hom, "riccati")
    a, F, G = hom.agent, r.F, r.G
    lam = hom.graph.eigenvalues
    import scipy.linalg as sla
    for li, Ji in zip(lam, r.cost.contributions):
        Am = np.block([[a.A, a.B @ F],
                       [-li * G @ a.C1, a.A + G @ a.C1 + li * a.B @ F]])
        Em = np.vstack([li * a.E, -li**2 * G @ a.D1])
        Cm = np.hstack([a.C2, a.D2 @ F])
        X = sla.solve_continuous_lyapunov(Am, -Em @ Em.T)
        assert rel(np.trace(Cm @ X @ Cm.T), Ji) < 1e-11
    # the orthogonal transformation block-diagonalises the full system
    Ao, Eo, Co = homogeneous_error_system(hom, F, G)
    _, U = np.linalg.eigh(hom.graph.L1_dense())
    T = np.kron(np.eye(2), np.kron(U.T, np.eye(3)))
    At = T @ Ao @ T.T
    n, M = 3, 6
    for i in range(M):
        for j in range(M):
            if i != j:
                blk = At[np.ix_([i * n + k for k in range(n)] +
                                [M * n + i * n + k for k in range(n)],
                                [j * n + k for k in range(n)] +
                                [M * n + j * n + k for k in range(n)])]
                assert np.abs(blk).max() < 1e-12


def test_heterogeneous_decomposition_weights(het):
    """docs/theory.md section 4: J = sum_i (L1^2)_ii J_i."""
    r = design(het, "riccati")
    w = het.graph.diag_L1_squared
    # (L1^2)_ii = L_ii^2 + (number of follower neighbours), by hand
    np.testing.assert_array_equal(w, [16 + 4, 9 + 2, 16 + 3, 16 + 2, 9 + 3, 9 + 2])
    import scipy.linalg as sla
    for i, (ag, F, G) in enumerate(zip(het.followers, r.F, r.G)):
        Aa = np.block([[ag.A, ag.B @ F], [-G @ ag.C1, ag.A + ag.B @ F + G @ ag.C1]])
        Ea = np.vstack([ag.E, -G @ ag.D1])
        Ca = np.hstack([ag.C2, ag.D2 @ F])
        X = sla.solve_continuous_lyapunov(Aa, -Ea @ Ea.T)
        assert rel(w[i] * np.trace(Ca @ X @ Ca.T), r.cost.contributions[i]) < 1e-11


def test_gain_shapes_are_checked(hom, het):
    with pytest.raises(ShapeError, match="F must have 1 rows"):
        h2_cost(hom, np.zeros((2, 3)), np.zeros((3, 1)))
    with pytest.raises(ShapeError, match="one F and one G per follower"):
        heterogeneous_cost(het, [np.zeros((1, 3))], [np.zeros((3, 1))])
    with pytest.raises(ValueError, match="unknown method"):
        h2_cost(hom, np.zeros((1, 3)), np.zeros((3, 1)), method="fast")


@given(st.integers(1, 5), st.integers(1, 5), st.integers(1, 4), st.integers(0, 2**31))
def test_kronecker_sum_is_numpys_kron(n, m, k, seed):
    """The strided assembly against numpy.kron, and its meaning: it maps the
    row-major vec of X to that of A X + X B."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((k, n, n)), rng.standard_normal((k, m, m))
    K = kronecker_sum(A, B)
    X = rng.standard_normal((k, n, m))
    for j in range(k):
        np.testing.assert_array_equal(
            K[j], np.kron(A[j], np.eye(m)) + np.kron(np.eye(n), B[j].T))
        np.testing.assert_allclose(K[j] @ X[j].ravel(),
                                   (A[j] @ X[j] + X[j] @ B[j]).ravel(), atol=1e-12)


def test_heterogeneous_shared_gains_are_solved_once_and_agree(het):
    """Followers sharing one gain object are solved once: the same J as one
    copy per follower, and as python-control's full error system."""
    r = design(het, "riccati")
    shared_F = [r.F[0]] * len(het.followers)
    shared_G = [r.G[0]] * len(het.followers)
    same_model = type(het)(het.leader, (het.followers[0],) * len(het.followers),
                           het.graph)
    a = heterogeneous_cost(same_model, shared_F, shared_G)
    b = heterogeneous_cost(same_model, [f.copy() for f in shared_F],
                           [g.copy() for g in shared_G])
    full = h2_cost(same_model, shared_F, shared_G, method="full")
    assert rel(a.J, b.J) < 1e-14
    np.testing.assert_allclose(a.contributions, b.contributions, rtol=1e-14)
    assert rel(a.J, full.J) < 1e-8
    # a bad gain among shared ones is reported at its first follower
    bad = list(shared_F)
    bad[3] = bad[3] * np.nan
    with pytest.raises(NonFiniteError, match=r"F\[3\]"):
        heterogeneous_cost(same_model, bad, shared_G)
    bad[4] = bad[3]
    with pytest.raises(NonFiniteError, match=r"F\[3\]"):
        heterogeneous_cost(same_model, bad, shared_G)


@given(st.integers(1, 5), st.integers(1, 5), st.integers(0, 2**31))
def test_batched_sylvester_residuals(n, m, seed):
    rng = np.random.default_rng(seed)
    k = 7
    A = rng.standard_normal((k, n, n)) - 3 * n * np.eye(n)
    B = rng.standard_normal((k, m, m)) - 3 * m * np.eye(m)
    C = rng.standard_normal((k, n, m))
    for method in ("kron", "schur"):
        X = solve_sylvester_batched(A, B, C, method=method)
        res = A @ X + X @ B + C
        assert np.abs(res).max() < 1e-10 * (1 + np.abs(C).max())
    W = rng.standard_normal((k, n, n))
    W = W @ np.swapaxes(W, 1, 2)
    X = solve_lyapunov_batched(A, W)
    res = A @ X + X @ np.swapaxes(A, 1, 2) + W
    assert np.abs(res).max() < 1e-10 * (1 + np.abs(W).max())
    np.testing.assert_array_equal(X, np.swapaxes(X, 1, 2))


def test_reference_costs_for_every_kind_and_protocol(hom, het):
    """Both extended-precision references (by modes / followers, and on the
    full error system formed in 40 digits) agree with each other and with
    the structured double-precision J, for every protocol and kind."""
    for p, m in ((hom, "certified"), (het, "riccati"), (hom, "li2017"),
                 (hom, "descent")):
        r = design(p, m)
        ref = mp_cost(p, r.F, r.G, protocol=r.design.protocol, dps=30)
        full = mp_full_cost(p, r.F, r.G, protocol=r.design.protocol, dps=40)
        # descent's high gains (||F|| ~ 5e3) amplify the rounding of the
        # eigenvalues of L1 in the mode form to 5e-11 relative (2e-12 at
        # ||F|| ~ 1e3); the other designs agree to 1e-13
        tol = 1e-10 if m == "descent" else 1e-11
        assert rel(r.J, full) < tol and rel(ref, full) < tol
        assert rel(r.J, ref) < 1e-10


def test_full_reference_is_not_the_mode_reference():
    """The arbiter can fail: a wrong cost is caught by the full-system
    reference (here the cost of the paper's gains on a graph whose leaders
    pull 1 % harder, L1 + 0.01 I: a right mode decomposition of the wrong
    graph)."""
    import h2lmi
    hom = h2lmi.builtin_problem("paper-homogeneous")
    r = design(hom, "riccati")
    other = h2lmi.HomogeneousProblem(
        hom.agent, h2lmi.Graph.from_blocks(hom.graph.L1_dense() + 0.01 * np.eye(6)))
    wrong = h2_cost(other, r.F, r.G).J
    assert rel(wrong, mp_full_cost(hom, r.F, r.G)) > 1e-4


def test_robustness_suite_instance_where_python_control_drifts():
    """Instance 452 of the robustness suite (benchmarks/lmi_robustness.py;
    lmi-free, J ~ 1.1e9): python-control's full system is 1e-5 off; the
    structured value matches 40 digits."""
    from benchmarks.lmi_robustness import instance
    p = instance(452)
    r = design(p, "lmi-free")
    assume_big = r.J > 1e6  # the instance is badly conditioned by design
    ref = mp_cost(p, r.F, r.G)
    assert rel(r.J, ref) < 1e-8
    if assume_big:
        assert rel(h2_cost(p, r.F, r.G, method="full").J, ref) < 1e-3


def test_hurwitz_rule_is_one_rule():
    """hurwitz, first_unstable and check_hurwitz apply the same
    STABILITY_RTOL rule: eigenvalues within rtol (1 + ||A||_F) of the
    imaginary axis count as unstable (by hand: -1e-13 is inside that band
    for a 1 x 1 matrix, -1e-11 is not)."""
    from h2lmi.linalg.checks import check_hurwitz, first_unstable, hurwitz
    stack = np.array([[[-1.0]], [[-1e-11]], [[-1e-13]], [[0.0]], [[2.0]]])
    assert hurwitz(stack).tolist() == [True, True, False, False, False]
    assert hurwitz(stack.reshape(5, 1, 1, 1)).shape == (5, 1)
    assert first_unstable(stack) == (2, -1e-13)
    assert first_unstable(stack[:2]) is None
    assert check_hurwitz("two", stack[:2]).passed
    assert not check_hurwitz("three", stack[:3]).passed


@pytest.mark.parametrize("name", ["paper-homogeneous", "paper-heterogeneous"])
def test_h2_cost_validates_the_gains_once(name):
    """h2_cost validates its gains at the boundary and hands the validated
    arrays on (the per-mode and per-follower evaluations validated them
    again)."""
    from unittest.mock import patch

    from h2lmi import builtin_problem, design
    from h2lmi.evaluate import h2 as h2mod

    p = builtin_problem(name)
    r = design(p, "riccati")
    with patch.object(h2mod, "gains", wraps=h2mod.gains) as counted:
        J = h2mod.h2_cost(p, r.F, r.G).J
    assert counted.call_count == 1 and J == pytest.approx(r.J, rel=1e-12)
