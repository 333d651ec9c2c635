"""Regression tests for the wrong numbers found by fault and fuzz testing:
a lower bound above the truth on badly scaled data, a filter Riccati
"solution" accepted on the imaginary axis, digits lost at high gains,
mutable problems, and tolerances that switch checks off.

Every expected number comes from outside the code under test: 60-digit
Newton solves of the Riccati equations (``h2lmi.evaluate.reference.mp_agent_optimum``,
started from scipy) and 40-digit Kronecker solves of the mode systems."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import h2lmi
from h2lmi import Agent, Graph, HomogeneousProblem, design, h2_cost, lower_bound
from h2lmi.errors import ParameterError, RiccatiError
from h2lmi.evaluate.optimal import agent_optimum
from h2lmi.evaluate.reference import mp_agent_optimum, mp_cost

SCALES = (1e-6, 1e-3, 1e3, 1e6)


def _truth(problem):
    """``tr(L1^2) J0*`` with J0* in 60 digits and tr(L1^2) exactly (integer
    weights)."""
    tr = float(np.sum(problem.graph.L1.toarray() ** 2))
    return float(mp_agent_optimum(problem.agent)) * tr


@pytest.mark.parametrize("matrix", ["A", "B", "E", "C1", "C2"])
@pytest.mark.parametrize("scale", SCALES)
def test_lower_bound_never_above_the_truth_on_scaled_data(hom, matrix, scale):
    """The paper's example with one matrix scaled by 1e-6 .. 1e6. With E
    scaled by 1e-6 scipy's filter Riccati solution is 2.3e-3 off and the
    old lower bound (2.189126e-06) was above every design's J."""
    agent = hom.agent.replace(**{matrix: getattr(hom.agent, matrix) * scale})
    p = HomogeneousProblem(agent, hom.graph)
    lb, truth = lower_bound(p), _truth(p)
    assert lb <= truth
    assert lb >= truth * (1 - 1e-6)      # and still a sharp bound


def test_issue_instance_E_times_1e_6(hom):
    """The reported instance: a 60-digit Newton solve gives 2.184000828e-06
    and descent reaches J = 2.1840008507e-06 (both above the bound)."""
    p = HomogeneousProblem(hom.agent.replace(E=hom.agent.E * 1e-6), hom.graph)
    lb = lower_bound(p)
    assert lb <= 2.1840008282e-06 and lb == pytest.approx(2.184000828e-06, rel=1e-9)
    r = design(p, "certified")
    assert lb <= r.J <= r.gamma


def test_heterogeneous_lower_bound_below_truth(het):
    w = het.graph.L1.toarray()
    w = np.sum(w * w, axis=1)
    truth = sum(wi * float(mp_agent_optimum(a)) for wi, a in zip(w, het.followers))
    lb = lower_bound(het)
    assert truth * (1 - 1e-9) <= lb <= truth


def pvtol_agent(noise=0.1):
    """The PVTOL aircraft of Astrom & Murray, *Feedback Systems*, ch. 5,
    linearised at hover as in python-control's ``pvtol-lqr`` example
    (m = 4, J = 0.0475, r = 0.25, g = 9.8, c = 0.05), with process noise on
    the x and y forces only: it never reaches the pitch integrator, so the
    filter Riccati equation has no stabilizing solution."""
    m, J, r, g, c = 4, 0.0475, 0.25, 9.8, 0.05
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1
    A[3, 2], A[3, 3], A[4, 4] = -g, -c / m, -c / m
    B = np.zeros((6, 2))
    B[3, 0], B[4, 1], B[5, 0] = 1 / m, 1 / m, r / J
    E = np.zeros((6, 5))
    E[3, 0] = E[4, 1] = noise / m
    D1 = np.hstack([np.zeros((3, 2)), 1e-2 * np.eye(3)])
    C1 = np.hstack([np.eye(3), np.zeros((3, 3))])
    C2 = np.vstack([C1, np.zeros((2, 6))])
    D2 = np.vstack([np.zeros((3, 2)), np.eye(2)])
    return Agent(A, B, E, C1, D1, C2, D2)


def test_filter_riccati_on_the_imaginary_axis_is_refused():
    """scipy returns a 'solution' whose closed loop has a pair of poles at
    Re ~ 1e-17, Im ~ 1.9e-8 (a split Jordan block): no lower bound."""
    with pytest.raises(RiccatiError, match="imaginary axis"):
        agent_optimum(pvtol_agent())
    p = HomogeneousProblem(pvtol_agent(), Graph.from_edges([[1, 2], [3, 1]], 2, 1))
    with pytest.raises(RiccatiError):
        lower_bound(p)
    table = h2lmi.compare(p, methods=["riccati"])
    assert table.lower_bound is None and "imaginary axis" in table.lower_bound_error
    assert table["riccati"].stable          # the regularised recipe still works


def test_riccati_margin_keeps_a_slow_but_genuine_pole(hom):
    """E scaled by 1e-6 puts a filter pole at -3.0e-7: genuine, accepted."""
    from h2lmi.linalg.are import solve_fare
    a = hom.agent
    sol = solve_fare(a.A, a.C1, 1e-12 * a.E @ a.E.T, a.R1)
    assert -3.1e-7 < sol.abscissa < -2.9e-7
    assert sol.newton_steps >= 1           # scipy's solution needed refinement


def test_high_gain_cost_keeps_nine_digits(hom):
    """Gains with ||F|| ~ 1e4 (the region descent ends in): the structured
    J agrees with a 40-digit solve of the mode systems to 1e-9 (it was
    1.7e-8 off before mixed-precision refinement; python-control's dense
    full system is 1.2e-7 off)."""
    opt = agent_optimum(hom.agent)
    lam = hom.graph.eigenvalues
    for ell in (lam[0] / 5e3, lam[0] / 2e4):
        F = opt.F / ell                       # ||F|| ~ 4e3 .. 2e4
        assert np.linalg.norm(F) > 1e3
        J = h2_cost(hom, F, opt.G).J
        exact = mp_cost(hom, F, opt.G, dps=40)
        assert abs(J - exact) <= 1e-9 * exact


def test_descent_result_to_nine_digits_and_tight_certificate(hom):
    r = design(hom, "descent")
    exact = mp_cost(hom, r.F, r.G, dps=40)
    assert abs(r.J - exact) <= 1e-9 * exact
    assert r.J <= r.gamma <= r.J * (1 + 1e-6)


# ------------------------------------------------------------- immutability
def test_problem_arrays_cannot_be_made_writeable(hom):
    g = hom.graph
    arrays = [getattr(hom.agent, k) for k in ("A", "B", "E", "C1", "D1", "C2", "D2")]
    arrays += [g.L1.data, g.L1.indices, g.L1.indptr, g.L2.data, g.eigenvalues,
               g.diag_L1_squared]
    for a in arrays:
        with pytest.raises(ValueError):
            a.flags.writeable = True
        with pytest.raises(ValueError):
            a[(0,) * a.ndim] = 1.0


def test_design_gains_cannot_be_made_writeable(hom):
    r = design(hom, "riccati")
    with pytest.raises(ValueError):
        r.F.flags.writeable = True


def test_graph_from_another_graphs_blocks(hom):
    g = hom.graph
    g2 = Graph.from_blocks(g.L1, g.L2)
    assert g2.trace_L1_squared == g.trace_L1_squared
    assert g2.L1 is not g.L1


def test_caller_arrays_are_copied():
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    a = Agent(A, [[0], [1]], [[1, 0], [0, 0]], [[1, 0]], [[0, 1]],
              [[1, 0], [0, 0]], [[0], [1]])
    A[0, 0] = 99.0
    assert a.A[0, 0] == 0.0


@given(st.sampled_from([float("nan"), float("inf"), -1e-9, 0.0, 1.0, 2.0]))
def test_bad_tolerances_are_refused(rtol):
    with pytest.raises(ParameterError, match="rtol"):
        Agent([[0.0]], [[1]], [[1, 0]], [[1]], [[0, 1]], [[1], [0]], [[0], [1]],
              rtol=rtol)
    with pytest.raises(ParameterError, match="rtol"):
        h2lmi.Leader([[0.0]], [[1.0]], rtol=rtol)
