"""Every identity of docs/theory.md that does not need the LMI
solver, checked numerically (sections 2-8)."""

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import assume, given
from hypothesis import strategies as st

from h2lmi import Agent, Graph, HomogeneousProblem, design, h2_cost
from h2lmi.errors import NumericalError
from h2lmi.evaluate.optimal import agent_optimum, lower_bound
from h2lmi.linalg.are import solve_care, solve_fare

from .reference_values import REFS, approx
from .strategies import heterogeneous_problems, homogeneous_problems, moderate


def obs_gramian(A, C):
    return sla.solve_continuous_lyapunov(A.T, -C.T @ C)


def separation_terms(problem, F):
    """Right-hand side of docs/theory.md section 2 with Qt the filter ARE solution
    (E, not E / l_1) and P_i the observability Gramians."""
    a = problem.agent
    R1inv = np.linalg.inv(a.R1)
    Qt = solve_fare(a.A, a.C1, a.E @ a.E.T, a.R1).X
    G = -Qt @ a.C1.T @ R1inv
    total = 0.0
    for li in problem.graph.eigenvalues:
        Pi = obs_gramian(a.A + li * a.B @ F, a.C2 / li + a.D2 @ F)
        total += (li**4 * np.trace(a.C1 @ Qt @ Pi @ Qt @ a.C1.T @ R1inv)
                  + li**2 * np.trace(a.C2 @ Qt @ a.C2.T))
    return G, total


def test_separation_formula_on_paper_example(hom):
    F = design(hom, "riccati").F
    G, rhs = separation_terms(hom, F)
    assert h2_cost(hom, F, G).J == pytest.approx(rhs, rel=1e-10)


@given(homogeneous_problems())
def test_separation_formula_and_lower_bound(problem):
    """Section 2: the separation formula is exact, and J >= tr(L1^2) J0*."""
    try:
        r = design(problem, "riccati")
        G, rhs = separation_terms(problem, r.F)
        lb = lower_bound(problem)
    except NumericalError:
        assume(False)
    assume(moderate(r.F, G))
    J = h2_cost(problem, r.F, G).J
    assert J == pytest.approx(rhs, rel=1e-8)
    assert lb <= J * (1 + 1e-9) and lb <= r.J * (1 + 1e-9)


def test_lower_bound_and_table_of_section_6(hom):
    opt = agent_optimum(hom.agent)
    lb = lower_bound(hom)
    # the reported bound sits just below tr(L1^2) J0* (error bound subtracted)
    assert hom.graph.trace_L1_squared * opt.J * (1 - 1e-10) <= lb
    assert lb < hom.graph.trace_L1_squared * opt.J
    assert lb == approx(REFS["hom.lower_bound"])
    assert np.sqrt(lb) == approx(REFS["hom.lower_bound.norm"])
    # F = -B^T P0 / l with l = sqrt(mean l_i^2), G = -Q0 C1^T: J = 2.982
    lam = hom.graph.eigenvalues
    ell = np.sqrt(np.mean(lam**2))
    J = h2_cost(hom, opt.F / ell, opt.G).J
    assert J == approx(REFS["hom.riccati_scaled.J"])
    assert J > lb
    # the lower bound is reached when all l_i are equal (one follower)
    one = HomogeneousProblem(hom.agent, Graph.from_blocks([[2.0]]))
    assert h2_cost(one, opt.F / 2.0, opt.G).J == pytest.approx(lower_bound(one),
                                                               rel=1e-10)


def regression_problem():
    agent = Agent(A=[[0, 1], [0, 0]], B=[[0], [1]], E=[[1, 0, 0], [0, 1, 0]],
                  D1=[[0, 0, 1]], C1=[[1, 0]],
                  C2=[[0.1, 0], [0, 0.1], [0, 0]], D2=[[0], [0], [1]])
    # one follower linked to two leaders: L1 = [[2]]
    graph = Graph.from_edges([[2, 1], [3, 1]], 1, 2)
    return HomogeneousProblem(agent, graph, name="docs/theory.md s. 3 regression")


def test_section_3_regression_instance_violates_theorem_8():
    p = regression_problem()
    assert p.graph.L1_dense().tolist() == [[2.0]]
    r = design(p, "riccati", delta=1e-6, eta=1e-6)
    assert r.design.data["c_p"] == pytest.approx(2 / (4 * 8))
    assert r.gamma == approx(REFS["s3.riccati.gamma"])
    assert r.J == approx(REFS["s3.riccati.J"])
    assert h2_cost(p, r.F, r.G, method="full").J == pytest.approx(r.J, rel=1e-9)
    assert r.status == "violated"


def test_section_4_heterogeneous_optimum(het):
    """J_min = sum_i (L1^2)_ii J_i* = 39.607 is attained by the per-follower
    optimal gains, and the paper's design is within 1e-4 relative of it."""
    lb = lower_bound(het)
    assert lb == approx(REFS["het.lower_bound"])
    opts = [agent_optimum(a) for a in het.followers]
    J = h2_cost(het, [o.F for o in opts], [o.G for o in opts]).J
    assert J == pytest.approx(lb, rel=1e-10)
    assert lb < design(het, "riccati").J < lb * (1 + 1e-4)


@given(heterogeneous_problems())
def test_section_4_optimal_gains_attain_the_bound(problem):
    try:
        opts = [agent_optimum(a) for a in problem.followers]
        lb = lower_bound(problem)
        r = design(problem, "riccati")
    except NumericalError:
        assume(False)
    Fs, Gs = [o.F for o in opts], [o.G for o in opts]
    assume(moderate(Fs, Gs))
    J = h2_cost(problem, Fs, Gs).J
    assert J == pytest.approx(lb, rel=1e-8)
    assert lb <= r.J * (1 + 1e-9)
    assert r.J < r.gamma  # Theorem 2's bound is valid (certified)
    b = r.design.bounds
    assert r.J < b["weighted"] <= b["theorem1"] * (1 + 1e-12)


@given(homogeneous_problems(), st.floats(1.0, 20.0))
def test_section_5_feasibility_by_construction(problem, stretch):
    """P = alpha P0, F = -R2^{-1} B^T P0 / l_1 satisfies every mode
    inequality of the valid reduction once alpha > max(||C2||^2, 1) / l_1^2,
    for every l >= l_1; and the key identity holds."""
    a = problem.agent
    l1 = problem.graph.lambda_min
    try:
        P0 = solve_care(a.A, a.B, np.eye(a.n), a.R2).X
    except NumericalError:
        assume(False)
    K = P0 @ a.B @ np.linalg.solve(a.R2, a.B.T @ P0)
    F = -np.linalg.solve(a.R2, a.B.T @ P0) / l1
    alpha = 1.01 * max(np.linalg.norm(a.C2, 2)**2, 1) / l1**2
    P = alpha * P0
    for ell in (l1, l1 * stretch, problem.graph.lambda_max):
        Acl = a.A + ell * a.B @ F
        ident = Acl.T @ P0 + P0 @ Acl
        np.testing.assert_allclose(ident, -np.eye(a.n) + (1 - 2 * ell / l1) * K,
                                   atol=1e-8 * (1 + np.abs(K).max()))
        Cz = a.C2 / ell + a.D2 @ F
        lhs = Acl.T @ P + P @ Acl + Cz.T @ Cz
        assert np.linalg.eigvalsh((lhs + lhs.T) / 2).max() < 0


@given(homogeneous_problems(), st.floats(0.1, 10), st.floats(0.1, 10),
       st.floats(0, 1), st.integers(0, 2**31))
def test_section_5_free_gain_lmi_is_convex_in_l(problem, la, lb, theta, seed):
    """With D2^T C2 = 0 the Schur form of the free-gain mode inequality,
    A X + X A^T + l (B Z + Z^T B^T) + (C2 X / l + D2 Z)^T (C2 X / l + D2 Z),
    is matrix-convex in l > 0, so the endpoints imply every mode."""
    a = problem.agent
    rng = np.random.default_rng(seed)
    Xh = rng.standard_normal((a.n, a.n))
    X = Xh @ Xh.T + np.eye(a.n)
    Z = rng.standard_normal((a.m, a.n))

    def f(ell):
        W = a.C2 @ X / ell + a.D2 @ Z
        return a.A @ X + X @ a.A.T + ell * (a.B @ Z + Z.T @ a.B.T) + W.T @ W

    lm = theta * la + (1 - theta) * lb
    gap = theta * f(la) + (1 - theta) * f(lb) - f(lm)
    scale = 1 + np.abs(f(la)).max() + np.abs(f(lb)).max()
    assert np.linalg.eigvalsh((gap + gap.T) / 2).min() >= -1e-10 * scale


def test_section_7_graph_is_consistent(hom):
    L1 = hom.graph.L1_dense()
    L2 = hom.graph.L2.toarray()
    # row sums of L1 = number of leader links = -row sums of L2
    np.testing.assert_array_equal(L1.sum(axis=1), -L2.sum(axis=1))
    np.testing.assert_array_equal(L1.sum(axis=1), [0, 1, 1, 2, 0, 1])
    # every leader talks to at least one follower
    assert np.all((L2 != 0).sum(axis=0) >= 1)


def test_section_8_corrected_P_equation_reproduces_printed_gains(het):
    """The printed P equation (A^T P + P A^T ... + C2 C2^T) does not give the
    printed F_i; the corrected one does."""
    a = het.followers[0]
    P = solve_care(a.A, a.B, a.C2.T @ a.C2 + 1e-3 * np.eye(3), a.R2).X
    assert np.allclose(np.round(-a.B.T @ P, 4), [[-1.0005, -1.7329, -0.7326]])


def test_section_5_free_gain_valid_bound_one_shot(hom):
    """docs/theory.md section 5: with Qt the filter Riccati solution (E, eta = 0)
    the free-gain LMI of the valid reduction gives 34.46, and its gains have
    J = 4.570. Solved here directly with tight strictness."""
    import cvxpy as cp

    from h2lmi.evaluate.inequalities import valid_bound
    a, g = hom.agent, hom.graph
    Qt = solve_fare(a.A, a.C1, a.E @ a.E.T, a.R1).X
    n, eps = a.n, 1e-9
    X = cp.Variable((n, n), symmetric=True)
    Z = cp.Variable((a.m, n))
    W = cp.Variable((a.r, a.r), symmetric=True)
    cons = [X >> eps * np.eye(n), cp.bmat([[W, a.C1 @ Qt], [Qt @ a.C1.T, X]]) >> 0]
    for ell in (g.lambda_min, g.lambda_max):
        Cz = a.C2 @ X / ell + a.D2 @ Z
        L = cp.bmat([[a.A @ X + X @ a.A.T + ell * (a.B @ Z + Z.T @ a.B.T), Cz.T],
                     [Cz, -np.eye(a.p)]])
        cons.append((L + L.T) / 2 << -eps * np.eye(n + a.p))
    cp.Problem(cp.Minimize(cp.trace(W)), cons).solve(solver="CLARABEL")
    P = np.linalg.inv(X.value)
    assert valid_bound(hom, P, Qt) == approx(REFS["hom.common_P.first_step"])
    # the LMI's optimal gain is not unique: its J is 4.570 to within 0.1 %
    # (4.5719 from the Newton-refined Riccati Qt, 4.5704 from scipy's)
    assert h2_cost(hom, Z.value @ P, -Qt @ a.C1.T).J == approx(REFS["hom.common_P.J"])
