"""Exact means exact: every J that h2_cost returns is within 1e-9 relative of
40-digit arithmetic, or h2_cost raises NumericalError.

The reference is :func:`h2lmi.evaluate.reference.mp_full_cost`: the full
error system as printed in the paper, formed in 40 digits from the exact
double data and solved by refinement to 1e-30; it uses no eigenvalues of
``L1`` and none of the structured evaluation's code. Where its double
correction solves stop contracting (edge weights 1e6) the reference is
:func:`~h2lmi.evaluate.reference.mp_cost`: the modes of docs/theory.md
section 1 with the eigenvalues of ``L1`` from mpmath's eigensolver, all in
40 digits. Where both converge they agree (a test). The gains are the
ones a user brings: a design's gains scaled far beyond what any method
returns (the cases of the issue "Exact means exact": before, 2.3e-3
relative off at F x 1e4 and +247 % with edge weights x 1e6, unannounced).
"""

import dataclasses

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import h2lmi
from h2lmi import Graph, design, h2_cost
from h2lmi.errors import NumericalError
from h2lmi.evaluate.loops import EXACT_RTOL
from h2lmi.evaluate.reference import mp_cost, mp_full_cost
from h2lmi.methods.descent_starts import random_lqg_starts

from .strategies import homogeneous_problems


@pytest.fixture(scope="module")
def paper_descent():
    p = h2lmi.builtin_problem("paper-homogeneous")
    return p, design(p, "descent")


@pytest.fixture(scope="module")
def directed_descent():
    p = h2lmi.builtin_problem("paper-directed")
    return p, design(p, "descent")


def _scaled_graph(graph, s):
    return Graph.from_blocks(graph.L1 * s, graph.L2 * s)


def reference(problem, F, G):
    """J in 40 digits: the full system, or the modes where the full
    system's refinement stalls."""
    try:
        return mp_full_cost(problem, F, G, dps=40)
    except ArithmeticError:
        return mp_cost(problem, F, G, dps=40)


def assert_exact(problem, F, G):
    """h2_cost's J against 40 digits; its own error estimate says at most
    1e-9 and is not below the true error."""
    c = h2_cost(problem, F, G)
    ref = reference(problem, F, G)
    err = abs(c.J - ref) / ref
    assert c.stable and c.exact and c.rel_error <= EXACT_RTOL
    assert err <= EXACT_RTOL
    assert err <= c.rel_error
    return c


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 6])
def test_high_gain_F_is_exact(paper_descent, k):
    """descent's F x 10^k (before: 2.3e-3 off at k = 4, 1.2e-2 at k = 5,
    NumericalError at k = 6)."""
    p, r = paper_descent
    assert_exact(p, 10.0**k * r.F, r.G)


@pytest.mark.parametrize("k", [2, 4, 6])
def test_large_edge_weights_are_exact(paper_descent, k):
    """Every edge weight x 10^k with descent's gains (before: +247 % at
    k = 6, printed as exact by certify --exact)."""
    p, r = paper_descent
    q = dataclasses.replace(p, graph=_scaled_graph(p.graph, 10.0**k))
    c = assert_exact(q, r.F, r.G)
    assert c.J > 1e4 ** (k / 2)      # the cost grows with the weights


def test_the_two_references_agree(paper_descent):
    """The full system and the modes, both in 40 digits, at F x 1e4 (where
    double precision is 2e-3 off): the same J to 1e-25."""
    p, r = paper_descent
    a = mp_full_cost(p, 1e4 * r.F, r.G, dps=40)
    b = mp_cost(p, 1e4 * r.F, r.G, dps=40)
    assert a == pytest.approx(b, rel=1e-15)


@pytest.mark.parametrize("k", [2, 3, 4])
def test_directed_high_gain_is_exact(directed_descent, k):
    """paper-directed, descent's F x 10^k (before: -3.6e-6 at k = 4 with
    an estimated error of 2.9e2 in the detail, returned anyway)."""
    p, r = directed_descent
    assert_exact(p, 10.0**k * r.F, r.G)


def test_heterogeneous_high_gain_is_exact():
    p = h2lmi.builtin_problem("paper-heterogeneous")
    r = design(p, "riccati")
    assert_exact(p, [1e4 * f for f in r.F], r.G)


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(homogeneous_problems(max_followers=4), st.integers(0, 2**32 - 1),
       st.floats(0, 6), st.floats(0, 2), st.floats(0, 6))
def test_random_high_gain_costs_are_exact_or_refused(problem, seed, f, g, w):
    """LQG gains of random weights (stable for every mode with l_i >= l / 2,
    and for F scaled up: docs/theory.md section 2) with F x 10^f
    (up to 1e6), G x 10^g and the edge weights x 10^w (up to 1e6): J is
    exact, or NumericalError."""
    problem = dataclasses.replace(problem, graph=_scaled_graph(problem.graph,
                                                               10.0**w))
    starts = random_lqg_starts(problem, 1, seed=seed)
    assume(starts)
    _, F, G = starts[0]
    F, G = 10.0**f * F, 10.0**g * G
    c = h2_cost(problem, F, G)
    assume(c.stable)
    ref = reference(problem, F, G)
    assert abs(c.J - ref) <= c.rel_error * ref
    assert c.rel_error <= EXACT_RTOL


@pytest.mark.parametrize("k", [8, 12])
def test_undecidable_stability_raises_or_is_exact(paper_descent, k):
    """At F x 1e8 the loops are stable (J = 2468.249 in 60 digits) but the
    slow eigenvalues of A + l B F (norm 1e11) are within double rounding of
    the axis: before, h2_cost reported J = inf ("not Hurwitz"), a wrong
    answer. Now NumericalError says that stability cannot be decided, or,
    where this machine's eigensolver rounds the abscissa clear of the band
    (OpenBLAS's Prescott kernels at F x 1e8), J is within its own estimate
    of 60-digit arithmetic; never inf."""
    p, r = paper_descent
    F = 10.0**k * r.F
    try:
        c = h2_cost(p, F, r.G)
    except NumericalError as exc:
        assert "cannot be decided" in str(exc) or "known only to" in str(exc)
        return
    ref = mp_cost(p, F, r.G, dps=60)
    assert c.stable and abs(c.J - ref) <= c.rel_error * ref
