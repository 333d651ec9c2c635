"""Every number printed in the paper's Section 5, at the printed precision."""

import numpy as np
import pytest

from h2lmi import design
from h2lmi.studies.paper import reproduce

from .reference_values import (
    PAPER_HET_F,
    PAPER_HET_G,
    PAPER_HET_S,
    PAPER_HOM_F,
    PAPER_HOM_G,
    REFS,
    approx,
)


def r4(x):
    return np.round(np.asarray(x, float), 4) + 0.0


@pytest.fixture(scope="module")
def hom_result(hom):
    return design(hom, "riccati")


@pytest.fixture(scope="module")
def het_result(het):
    return design(het, "riccati")


def test_homogeneous_numbers(hom_result):
    d = hom_result.design.data
    assert d["lambda_min"] == approx(REFS["hom.lambda_min"])
    assert d["lambda_max"] == approx(REFS["hom.lambda_max"])
    assert d["c_p"] == approx(REFS["hom.c_p"])
    assert d["c_p"] == approx(REFS["hom.c_p.full"])
    assert d["case"] == 2  # c_p = c_p* falls in the paper's case 2
    np.testing.assert_array_equal(r4(hom_result.F), PAPER_HOM_F)
    np.testing.assert_array_equal(r4(hom_result.G).ravel(),
                                  PAPER_HOM_G)
    assert hom_result.gamma == approx(REFS["hom.riccati.gamma"])
    assert hom_result.h2_norm == approx(REFS["hom.riccati.h2_norm"])
    assert hom_result.J == approx(REFS["hom.riccati.J"])
    assert hom_result.status == "claimed"


def test_heterogeneous_numbers(het, het_result):
    F_printed, G_printed, S_printed = PAPER_HET_F, PAPER_HET_G, PAPER_HET_S
    S = het_result.design.data["S"]
    for i in range(6):
        k = i % 3
        np.testing.assert_array_equal(r4(het_result.F[i]).ravel(), F_printed[k])
        # printed with the wrong sign (docs/theory.md section 8): G_i = -Q_i C1i^T
        np.testing.assert_array_equal(r4(het_result.G[i]).ravel(),
                                      -np.array(G_printed[k]))
        assert r4(S[i]) == S_printed[k]
    lM = het.graph.lambda_max
    assert lM == approx(REFS["hom.lambda_max"])
    assert 115 / (6 * lM**2) == approx(REFS["het.S_bound"])
    assert S.max() < 115 / (6 * lM**2)
    assert het_result.h2_norm == approx(REFS["het.riccati.h2_norm"])
    assert het_result.J == approx(REFS["het.riccati.J"])
    assert abs(het_result.gamma - 114.59) < 5e-3
    assert abs(het_result.design.bounds["theorem1"] - 87.51) < 5e-3
    assert het_result.status == "certified"


def test_regulator_solution(het):
    for Pi, Gamma in het.regulation:
        np.testing.assert_allclose(Pi, [[1, 0], [0, 1], [0, 0]], atol=1e-12)
        # the paper prints [1 0], which does not satisfy (regulation)
        np.testing.assert_allclose(Gamma, [[0, 1]], atol=1e-12)


def test_printed_gamma_below_paper_targets(hom_result, het_result):
    assert hom_result.gamma < 289 and hom_result.h2_norm < 17
    assert het_result.gamma < 115 and het_result.h2_norm < np.sqrt(115)


def test_reproduction_table_agrees_and_detects_mismatch():
    rep = reproduce()
    assert rep.all_agree
    assert len(rep.rows) >= 25
    # the comparison must be able to fail: perturb one value
    row = rep.rows[0]
    bad = type(row)(row.example, row.quantity, row.printed, row.ours + 1e-3,
                    row.expected)
    assert not bad.agrees
    # a different delta changes printed quantities, so the table notices
    assert not reproduce(delta=1e-1).all_agree
