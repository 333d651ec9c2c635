"""Peer protocols li2017 and qin2018."""

import numpy as np
import pytest
from hypothesis import assume, given, settings

import h2lmi
from h2lmi import design, h2_cost
from h2lmi.errors import NumericalError, ParameterError, ShapeError
from h2lmi.protocols import li2017

from .reference_values import REFS, approx
from .strategies import homogeneous_problems, moderate


def test_li2017_defaults_and_structure(hom):
    r = design(hom, "li2017")
    d = r.design.data
    assert r.design.protocol == "li2017" and r.status == "certified"
    assert d["c"] == pytest.approx(1 / hom.graph.lambda_min)
    np.testing.assert_allclose(r.G, d["c"] * d["L"])
    # K is the LQR gain with identity weights, L the identity-weight observer
    import scipy.linalg as sla
    a = hom.agent
    P = sla.solve_continuous_are(a.A, a.B, np.eye(3), np.eye(1))
    np.testing.assert_allclose(r.F, -a.B.T @ P, rtol=1e-10)
    Y = sla.solve_continuous_are(a.A.T, a.C1.T, np.eye(3), np.eye(1))
    np.testing.assert_allclose(d["L"], -Y @ a.C1.T, rtol=1e-10)
    assert r.J <= r.gamma <= r.J * (1 + 1e-6)
    assert r.h2_norm == approx(REFS["hom.li2017.h2_norm"])
    # the paper's protocol evaluated with this recipe's gains
    pj = d["paper_protocol_J"]
    assert pj["F = K, G = L"] == pytest.approx(h2_cost(hom, r.F, d["L"]).J)
    assert pj["F = K, G = c L"] == pytest.approx(h2_cost(hom, r.F, r.G).J)


def test_li2017_structured_equals_full(hom):
    r = design(hom, "li2017")
    full = h2_cost(hom, r.F, r.G, protocol="li2017", method="full")
    assert full.J == pytest.approx(r.J, rel=1e-9)
    # the mode systems are the full system block-diagonalised by U (x) I
    A, E, C = li2017.mode_systems(hom, r.F, r.G)
    Ao, Eo, Co, _ = li2017.error_system(hom, r.F, r.G)
    assert np.sort(np.linalg.eigvals(A).ravel().real) == pytest.approx(
        np.sort(np.linalg.eigvals(Ao).real), rel=1e-8, abs=1e-10)


@settings(max_examples=15)
@given(homogeneous_problems(max_followers=6))
def test_li2017_structured_equals_full_random(problem):
    try:
        r = design(problem, "li2017")
    except NumericalError:
        assume(False)
    assume(moderate(r.F, r.G))
    full = h2_cost(problem, r.F, r.G, protocol="li2017", method="full")
    assert full.J == pytest.approx(r.J, rel=1e-9)
    try:
        lb = h2lmi.lower_bound(problem)
    except NumericalError:     # an agent whose Riccati equations fail to 1e-8
        assume(False)
    assert r.J >= lb * (1 - 1e-7)


def test_li2017_parameters(hom):
    r = design(hom, "li2017", c=2 / hom.graph.lambda_min, Q_K=10.0,
               Q_L=lambda a: a.E @ a.E.T + 1e-6 * np.eye(a.n))
    assert r.design.data["c"] == pytest.approx(2 / hom.graph.lambda_min)
    np.testing.assert_allclose(r.design.data["Q_K"], 10 * np.eye(3))
    with pytest.raises(ParameterError, match="c must be > 0"):
        design(hom, "li2017", c=-1)
    with pytest.raises(ShapeError):
        design(hom, "li2017", Q_K=np.eye(2))
    # too small a coupling leaves an unstable mode unobserved: a clean error
    unstable = h2lmi.problem_from_dict({
        "kind": "homogeneous",
        "agent": {"A": [[1, 0], [0, -1]], "B": [[1], [1]], "E": [[1, 0], [0, 0]],
                  "C1": [[1, 1]], "D1": [[0, 1]], "C2": [[1, 0], [0, 0]],
                  "D2": [[0], [1]]},
        "graph": {"followers": 1, "leaders": 1, "edges": [[2, 1]]}})
    assert design(unstable, "li2017").stable
    with pytest.raises(NumericalError, match="not stable"):
        design(unstable, "li2017", c=1e-3)


def test_li2017_unstable_gains_give_inf(hom):
    r = design(hom, "li2017")
    for method in ("structured", "full"):
        c = h2_cost(hom, -np.array(r.F), r.G, protocol="li2017", method=method)
        assert c.J == np.inf and not c.stable


def test_qin2018(het):
    r = design(het, "qin2018")
    assert r.status == "certified" and r.design.protocol == "paper"
    assert r.h2_norm == approx(REFS["het.qin2018.h2_norm"])
    assert r.J > design(het, "riccati").J  # the paper's design is better
    full = h2_cost(het, r.F, r.G, method="full")
    assert full.J == pytest.approx(r.J, rel=1e-9)
    r2 = design(het, "qin2018", Q=lambda a: a.C2.T @ a.C2 + 1e-6 * np.eye(a.n),
                W=10.0)
    assert r2.h2_norm == approx(REFS["het.qin2018_weighted.h2_norm"])


def test_peers_are_registered_for_their_kind(hom, het):
    assert "li2017" in h2lmi.available_methods("homogeneous")
    assert "li2017" not in h2lmi.available_methods("heterogeneous")
    assert "qin2018" in h2lmi.available_methods("heterogeneous")
    with pytest.raises(ParameterError, match="does not support heterogeneous"):
        design(het, "li2017")


def test_peer_search_reports_the_closest_choices():
    from benchmarks import peer_search
    res = peer_search.run(top=1, out=lambda *a: None)
    best_li = res["li2017"][0][0]
    best_qin = res["qin2018"][0][0]
    # not reproduced exactly: the README says so
    assert abs(best_li - 32.9022) > 1e-2 and abs(best_li - 32.9022) < 2
    assert abs(best_qin - 15.1388) > 1e-2 and abs(best_qin - 15.1388) < 0.2
