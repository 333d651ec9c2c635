"""Agents, leaders, problems: validation on construction, specific errors."""

import numpy as np
import pytest

from h2lmi import Agent, HeterogeneousProblem, HomogeneousProblem, Leader
from h2lmi import errors as E
from h2lmi.model import solve_regulator_equations


def paper_agent(**changes):
    data = dict(A=[[0, 0, -1], [0, 0, 2], [1, 0, -1.5]], B=[[1], [1.2], [1.5]],
                E=[[0.1, 0, 0], [0.1, 0, 0], [0, 0, 0.1]], C1=[[1, 1, 0]],
                D1=[[0, 1, 0]], C2=[[0.2, 0.2, 0.2], [0.2, 0.2, 0.2], [0, 0, 0]],
                D2=[[0], [0], [1]])
    data.update(changes)
    return Agent(**data)


def test_agent_is_immutable_and_dims():
    a = paper_agent()
    assert (a.n, a.m, a.q, a.r, a.p) == (3, 1, 3, 1, 3)
    with pytest.raises(ValueError):
        a.A[0, 0] = 1.0
    with pytest.raises(AttributeError):
        a.A = np.eye(3)
    np.testing.assert_array_equal(a.R1, [[1.0]])
    b = a.replace(D2=[[0], [0], [2]])
    np.testing.assert_array_equal(b.R2, [[4.0]])


@pytest.mark.parametrize("changes,exc,fragment", [
    (dict(B=[[1], [1.2]]), E.ShapeError, "B must have 3 rows"),
    (dict(B=[1, 1.2, 1.5]), E.ShapeError, "2-D matrix"),
    (dict(A=[[0, 0], [0, 0], [1, 0]]), E.ShapeError, "square"),
    (dict(D1=[[0, 1]]), E.ShapeError, "D1 must have 3 columns"),
    (dict(C1=[[1, "a", 0]]), E.ShapeError, "numeric"),
    (dict(C1=[[1, 2], [3]]), E.ShapeError, "rectangular"),
    (dict(A=[[0, 0, -1], [0, np.nan, 2], [1, 0, -1.5]]), E.NonFiniteError,
     r"NaN or Inf \(first at entry \(2, 2\)"),
    (dict(E=[[0.1, np.inf, 0], [0.1, 0, 0], [0, 0, 0.1]]), E.NonFiniteError,
     "E contains NaN or Inf"),
    (dict(D1=[[0, 1, 0.1]]), E.CrossTermError, r"D1 E\^T != 0"),
    (dict(D2=[[0], [1], [1]]), E.CrossTermError, r"D2\^T C2 != 0"),
    (dict(D1=[[0, 0, 0]]), E.RegularityError, r"D1 D1\^T is not positive"),
    (dict(D2=[[0], [0], [0]]), E.RegularityError, r"D2\^T D2 is not positive"),
    (dict(A=[[1, 0, 0], [0, -1, 0], [0, 0, -2]], B=[[0], [1], [1]]),
     E.StabilizabilityError, r"not stabilizable: uncontrollable mode\(s\) at 1"),
    (dict(A=[[1, 0, 0], [0, -1, 0], [0, 0, -2]], C1=[[0, 1, 1]]),
     E.DetectabilityError, r"not detectable: unobservable mode\(s\) at 1"),
])
def test_agent_errors(changes, exc, fragment):
    with pytest.raises(exc, match=fragment):
        paper_agent(**changes)


def test_errors_are_input_errors_with_exit_code_2():
    for cls in (E.ShapeError, E.NonFiniteError, E.CrossTermError,
                E.RegularityError, E.StabilizabilityError, E.DetectabilityError,
                E.LeaderModelError, E.RegulatorEquationError, E.GraphError,
                E.ProblemFileError, E.ParameterError):
        assert issubclass(cls, E.InputError) and cls.exit_code == 2
    for cls in (E.RiccatiError, E.SolverError, E.CertificateError):
        assert issubclass(cls, E.NumericalError) and cls.exit_code == 3


def test_marginally_stable_uncontrollable_mode_is_rejected():
    # an uncontrollable mode on the imaginary axis is not stabilizable
    with pytest.raises(E.StabilizabilityError):
        paper_agent(A=[[0, 0, 0], [0, -1, 0], [0, 0, -2]], B=[[0], [1], [1]])
    # ... but a stable uncontrollable mode is fine
    paper_agent(A=[[-1, 0, 0], [0, 1, 0], [0, 0, -2]], B=[[0], [1], [1]])


def test_tolerances_are_relative_to_the_data():
    # a tiny cross term relative to large data passes, a relatively big one fails
    paper_agent(D1=[[0, 1e6, 1e-8]], E=[[1e5, 0, 0], [1e5, 0, 0], [0, 0, 1e5]])
    with pytest.raises(E.CrossTermError):
        paper_agent(D1=[[0, 1, 1e-6]])


def test_leader_checks():
    Leader([[0, 1], [0, 0]], [[1, 1], [0, 1]])
    Leader([[0, 2], [-2, 0]], [[1, 0]])
    with pytest.raises(E.LeaderModelError, match="imaginary axis"):
        Leader([[-1, 0], [0, 0]], [[1, 1]])
    with pytest.raises(E.LeaderModelError, match="not observable"):
        Leader([[0, 1], [0, 0]], [[0, 1]])
    with pytest.raises(E.ShapeError):
        Leader([[0, 1], [0, 0]], [[0, 1, 2]])


def het_follower(b=1.0, f=1.0, **changes):
    data = dict(A=[[0, 1, 0], [0, 0, 1], [0, -f, -2]], B=[[0], [0], [b]],
                E=[[0, 0.2], [0, 0], [0, 0.2]], C1=[[1, 2, 1]], D1=[[1, 0]],
                C2=[[1, 1, 0], [0, 0, 0]], D2=[[0], [1]])
    data.update(changes)
    return Agent(**data, name="follower")


def test_regulator_equations_solution_and_residual():
    leader = Leader([[0, 1], [0, 0]], [[1, 1], [0, 1]])
    for b, f in ((1, 1), (2, 2), (3, 3)):
        ag = het_follower(b, f)
        Pi, Gamma = solve_regulator_equations(ag, leader)
        np.testing.assert_allclose(ag.A @ Pi + ag.B @ Gamma, Pi @ leader.S,
                                   atol=1e-12)
        np.testing.assert_allclose(ag.C2 @ Pi + ag.D2 @ Gamma, leader.R,
                                   atol=1e-12)
    # b != f breaks the paper's structure: no solution exists
    with pytest.raises(E.RegulatorEquationError, match="no solution"):
        solve_regulator_equations(het_follower(1.0, 2.0), leader)
    with pytest.raises(E.ShapeError, match="performance output"):
        solve_regulator_equations(het_follower(), Leader([[0]], [[1]]))


def test_problem_construction(hom, het):
    assert isinstance(hom, HomogeneousProblem) and hom.n_followers == 6
    assert isinstance(het, HeterogeneousProblem) and len(het.regulation) == 6
    with pytest.raises(E.ShapeError, match="6 followers"):
        HeterogeneousProblem(het.leader, het.followers[:5], het.graph)
    with pytest.raises(E.RegulatorEquationError):
        HeterogeneousProblem(het.leader, (het_follower(1.0, 2.0),) * 6, het.graph)
