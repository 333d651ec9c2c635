"""The paper's recipes: both c_p cases, parameters, general R1/R2, checks."""

import numpy as np
import pytest
from hypothesis import assume, given

from h2lmi import HomogeneousProblem, design
from h2lmi.errors import CertificateError, NumericalError, ParameterError
from h2lmi.evaluate.inequalities import strictness_margin
from h2lmi.methods.riccati import (
    cp_star,
    paper_heterogeneous_design,
    paper_homogeneous_design,
)

from .strategies import homogeneous_problems


def test_cp_star_balances_the_two_endpoints(hom):
    l1, lM = hom.graph.lambda_min, hom.graph.lambda_max
    c = cp_star(l1, lM)
    r = lambda ell: 2 * c * ell - c**2 * ell**4  # noqa: E731
    assert r(l1) == pytest.approx(r(lM), rel=1e-12)
    # c_p* maximises the smaller endpoint value (Remark 4)
    for cc in (0.9 * c, 1.1 * c):
        rr = min(2 * cc * l1 - cc**2 * l1**4, 2 * cc * lM - cc**2 * lM**4)
        assert rr < r(l1)


@pytest.mark.parametrize("factor,case", [(0.5, 1), (1.0, 2), (1.1, 2)])
def test_both_cp_cases(hom, factor, case):
    l1, lM = hom.graph.lambda_min, hom.graph.lambda_max
    c = factor * cp_star(l1, lM)
    d = paper_homogeneous_design(hom, c_p=c)
    assert d.data["case"] == case
    ell = l1 if case == 1 else lM
    assert d.data["r_p"] == pytest.approx(2 * c * ell - c**2 * ell**4)
    # r_p is the smaller of the two endpoint values: valid for every mode
    assert d.data["r_p"] <= min(2 * c * x - c**2 * x**4 for x in (l1, lM)) * (1 + 1e-12)
    np.testing.assert_allclose(d.F, -c * hom.agent.B.T @ d.data["P"])
    assert d.certificate.passed
    assert any(ch.name == "(thm8_p)" for ch in d.certificate.checks)
    assert design(hom, c_p=c).J < np.inf


def test_default_cp_gives_the_smallest_gamma(hom):
    g = {f: paper_homogeneous_design(hom, c_p=f * cp_star(hom.graph.lambda_min,
                                                          hom.graph.lambda_max)).gamma
         for f in (0.8, 1.0, 1.1)}
    assert g[1.0] < g[0.8] and g[1.0] < g[1.1]


@pytest.mark.parametrize("kw,fragment", [
    (dict(c_p=0.0), "c_p must be > 0"),
    (dict(c_p=-1e-3), "c_p must be > 0"),
    (dict(c_p=1.0), "c_p must be <"),
    (dict(c_p=float("nan")), "finite"),
    (dict(delta=0.0), "delta must be > 0"),
    (dict(eta=-1), "eta must be > 0"),
    (dict(delta="1e-3"), "real number"),
])
def test_parameter_errors(hom, kw, fragment):
    with pytest.raises(ParameterError, match=fragment):
        paper_homogeneous_design(hom, **kw)


def test_heterogeneous_rejects_c_p(het):
    with pytest.raises(ParameterError, match="does not take option"):
        design(het, "riccati", c_p=0.01)
    with pytest.raises(ParameterError, match="delta must be > 0"):
        paper_heterogeneous_design(het, delta=0)


def test_general_weights_match_a_rescaled_identity_problem(hom):
    """Scaling D2 by s (R2 = s^2) is the same as scaling the input: the
    design with general R2 must give the same closed loop as the identity
    design for the rescaled input u' = s u."""
    s = 3.0
    a = hom.agent
    scaled = HomogeneousProblem(a.replace(D2=s * a.D2, B=s * a.B), hom.graph)
    r0 = design(hom, "riccati")
    r1 = design(scaled, "riccati")
    # u = F w with B F invariant
    np.testing.assert_allclose(scaled.agent.B @ r1.F, a.B @ r0.F, rtol=1e-8)
    assert r1.J == pytest.approx(r0.J, rel=1e-8)
    assert r1.gamma == pytest.approx(r0.gamma, rel=1e-8)


def test_checks_recorded_with_margins(hom, het):
    d = paper_homogeneous_design(hom)
    names = [c.name for c in d.certificate.checks]
    assert "P > 0" in names and "(thm8_c1_q): Q > 0" in names
    assert "(thm8_p)" in names and "(thm8_c1_q)" in names
    assert "A + l_i B F Hurwitz, all modes" in names
    for c in d.certificate.checks:
        assert c.passed and c.value < c.threshold <= 0
    # the Riccati residual leaves about -delta on the inequality
    ineq = next(c for c in d.certificate.checks if c.name == "(thm8_c1_q)")
    assert ineq.value == pytest.approx(-1e-3, rel=1e-6)
    h = paper_heterogeneous_design(het)
    assert len(h.certificate.checks) == 6 * 6 and h.certificate.passed
    assert strictness_margin([np.eye(3), -2 * np.eye(3)]) == pytest.approx(
        100 * 3 * np.finfo(float).eps * 3)


@given(homogeneous_problems())
def test_recipe_never_returns_unverified_numbers(problem):
    """Either a design whose every check passed and whose closed loop is
    stable, or a NumericalError; never a silent failure."""
    try:
        r = design(problem, "riccati")
    except (CertificateError, NumericalError):
        assume(False)
    assert r.design.certificate.passed
    assert r.stable and np.isfinite(r.J)
    assert r.status in ("claimed", "violated")
    assert (r.status == "violated") == (r.J > r.gamma)
