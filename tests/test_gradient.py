"""The one J + gradient engine (h2lmi.evaluate.gradient): its four methods
agree with each other on random problems, the gradient agrees with central
differences of the independent full-system cost, and bad input is refused.

The independent references: "full" is the dense error system of the paper
(no modes, no Schur form), "directed" the complex Schur form of L1, both
against the per-mode "cascade" and "kron"; the finite differences use
python-control-free dense Lyapunov solves of "full"."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import h2lmi
from h2lmi.errors import ParameterError, ShapeError
from h2lmi.evaluate.gradient import METHODS, cost_and_gradient

from .strategies import fd_gradient, homogeneous_problems, moderate_design

pytestmark = pytest.mark.numerical


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(
        np.linalg.norm(np.asarray(b)), 1e-300)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(homogeneous_problems(max_followers=5))
def test_methods_agree_on_random_problems(problem):
    """cascade, kron, full and directed (an undirected graph is a directed
    one with symmetric arcs) give the same J to 1e-10 and the same gradient
    to 1e-8. Measured: at most 2.3e-12 and 8.0e-12 over 127 random problems
    of these sizes with the native kernel, but hypothesis found a gradient
    1.8e-9 apart (kron against full, gradient entries ~1e4) under the
    Sandybridge kernel: the gradient is a difference of Gramian products,
    which rounds more than J."""
    r = moderate_design(problem)
    ref = cost_and_gradient(problem, r.F, r.G, method="full")
    assert np.isfinite(ref[0])
    for method in ("cascade", "kron", "directed"):
        J, dF, dG = cost_and_gradient(problem, r.F, r.G, method=method)
        assert abs(J / ref[0] - 1) < 1e-10, method
        assert _rel(np.concatenate([dF.ravel(), dG.ravel()]),
                    np.concatenate([ref[1].ravel(), ref[2].ravel()])) < 1e-8, method


def test_gradient_matches_finite_differences_on_the_paper_example():
    p = h2lmi.builtin_problem("paper-homogeneous")
    r = h2lmi.design(p, "riccati")
    J, dF, dG = cost_and_gradient(p, r.F, r.G)
    fd = fd_gradient(lambda F, G: cost_and_gradient(p, F, G, method="full")[0],
                     r.F, r.G, h=1e-6)
    # central differences: O(h^2) truncation and O(eps J / h) rounding
    assert _rel(np.concatenate([dF.ravel(), dG.ravel()]), fd) < 1e-6


def test_every_method_on_a_directed_graph_that_allows_it():
    p = h2lmi.builtin_problem("paper-directed")
    r = h2lmi.design(p, "riccati")
    J, dF, dG = cost_and_gradient(p, r.F, r.G, method="directed")
    J2, dF2, dG2 = cost_and_gradient(p, r.F, r.G, method="full")
    assert abs(J / J2 - 1) < 1e-10 and _rel(dF, dF2) < 1e-8
    for method in ("cascade", "kron"):
        with pytest.raises(ParameterError, match="undirected"):
            cost_and_gradient(p, r.F, r.G, method=method)


def test_unstable_gains_give_inf_and_no_gradient():
    p = h2lmi.builtin_problem("paper-homogeneous")
    r = h2lmi.design(p, "riccati")
    for method in METHODS:
        J, dF, dG = cost_and_gradient(p, -10 * r.F, r.G, method=method)
        assert J == np.inf and dF is None and dG is None, method


def test_bad_input_is_refused():
    p = h2lmi.builtin_problem("paper-homogeneous")
    r = h2lmi.design(p, "riccati")
    with pytest.raises(ParameterError, match="unknown method"):
        cost_and_gradient(p, r.F, r.G, method="magic")
    with pytest.raises(ShapeError):
        cost_and_gradient(p, r.F.T, r.G)
    with pytest.raises(ParameterError, match="HomogeneousProblem"):
        cost_and_gradient(h2lmi.builtin_problem("paper-heterogeneous"), r.F, r.G)
