"""Every expected number of the test suite, with where it comes from.

Sources, strongest first:

``paper``
    printed in the paper's Section 5 (four digits);
``extended precision``
    recomputed here in 40-60 digits by ``h2lmi.evaluate.reference`` from
    scipy's Riccati starts (Newton in mpmath; independent of h2lmi's
    solvers), see ``test_reference_values_in_extended_precision``;
``independent library``
    scipy / python-control on the full error system;
``regression``
    recorded from this code when the method was validated (and listed in
    docs/theory.md section 6 where it is a number of the paper's example):
    a change means the method changed, not necessarily a bug.
"""

from dataclasses import dataclass

import pytest

__all__ = ["Ref", "REFS", "approx", "PAPER_HOM_F", "PAPER_HOM_G", "PAPER_HET_F",
           "PAPER_HET_G", "PAPER_HET_S"]


@dataclass(frozen=True)
class Ref:
    """An expected value, its tolerance (absolute) and its source."""

    value: float
    abs: float
    source: str


def approx(ref):
    """``pytest.approx`` of a :class:`Ref`."""
    return pytest.approx(ref.value, abs=ref.abs)


P4 = 5e-5   # four printed digits: |x - printed| <= half a unit of the last digit

REFS = {
    # ---- the paper's homogeneous example (Section 5)
    "hom.lambda_min": Ref(0.6856, P4, "paper"),
    "hom.lambda_max": Ref(5.8245, P4, "paper"),
    "hom.c_p": Ref(0.0089, P4, "paper"),
    "hom.riccati.gamma": Ref(288.2621, P4, "paper"),
    "hom.riccati.h2_norm": Ref(3.2966, P4, "paper"),
    "hom.riccati.J": Ref(10.867, 5e-4, "regression (docs/theory.md s. 6)"),
    # ---- the paper's heterogeneous example (Section 5)
    "het.riccati.h2_norm": Ref(6.2937, P4, "paper"),
    "het.S_bound": Ref(0.5650, P4, "paper (115 / (6 l_M^2))"),
    "het.riccati.J": Ref(39.611, 5e-4, "regression (docs/theory.md s. 4)"),
    # ---- lower bounds tr(L1^2) J0* (hom) and sum (L1^2)_ii J_i* (het)
    "hom.lower_bound": Ref(2.9427, P4, "extended precision"),
    "hom.lower_bound.norm": Ref(1.7154, P4, "extended precision"),
    "het.lower_bound": Ref(39.607, 5e-4, "extended precision"),
    "hom.c_p.full": Ref(0.0089318, 1e-7, "regression (docs/theory.md s. 6; the "
                                          "paper prints 0.0089)"),
    "hom.common_P.first_step": Ref(34.46, 0.02, "regression (docs/theory.md s. 6)"),
    "hom.common_P.J": Ref(4.570, 5e-3, "regression (docs/theory.md s. 6)"),
    # ---- docs/theory.md section 6 (paper's homogeneous example)
    "hom.riccati_scaled.J": Ref(2.982, 5e-4,
                                "regression (docs/theory.md s. 6: F = -B^T P0 / l)"),
    "hom.lmi.gamma": Ref(283.81, 0.01, "regression (docs/theory.md s. 6)"),
    "hom.lmi_free.gamma": Ref(274.59, 0.03, "regression (docs/theory.md s. 5)"),
    "hom.common_F_kalman.J": Ref(2.97406, 5e-6, "regression (docs/theory.md s. 6)"),
    "hom.common_F_kalman.a_priori": Ref(2.97421, 5e-5,
                                        "regression (docs/theory.md s. 9, degree 3)"),
    "hom.riccati.a_priori_over_J": Ref(1.1036, 2e-3,
                                       "regression (docs/theory.md s. 9, degree 3)"),
    "hom.riccati.common_P_over_J": Ref(7.92, 0.01,
                                       "regression (docs/theory.md s. 9, degree 0)"),
    # ---- docs/theory.md section 3: the instance where Theorem 8 fails
    "s3.riccati.gamma": Ref(2.828, 5e-4, "regression (docs/theory.md s. 3)"),
    "s3.riccati.J": Ref(4.205, 5e-4, "independent library (python-control, full "
                                     "system; docs/theory.md s. 3)"),
    # ---- peers with their default weights (the paper does not state them)
    "hom.li2017.h2_norm": Ref(19.5384, 1e-4, "regression (benchmarks/peer_search.py)"),
    "het.qin2018.h2_norm": Ref(8.9725, 1e-4, "regression (benchmarks/peer_search.py)"),
    "het.qin2018_weighted.h2_norm": Ref(15.0542, 1e-3,
                                        "regression (benchmarks/peer_search.py)"),
}

#: The gains printed in the paper's Section 5 (heterogeneous: for followers
#: 1-3; 4-6 repeat them; ``G_i`` printed with the opposite sign,
#: docs/theory.md s. 8).
PAPER_HOM_F = [[-0.9439, -0.7750, -0.6738]]
PAPER_HOM_G = [-0.0502, -0.3429, -0.0337]
PAPER_HET_F = {0: [-1.0005, -1.7329, -0.7326], 1: [-1.0005, -1.2345, -0.4951],
               2: [-1.0005, -1.0327, -0.3982]}
PAPER_HET_G = {0: [0.3051, 0.0433, 0.0157], 1: [0.2712, 0.0265, 0.0121],
               2: [0.2534, 0.0187, 0.0111]}
PAPER_HET_S = [0.5630, 0.3917, 0.3350]

# Gains of method descent on paper-homogeneous as designed on the machine the
# cascade-accuracy test was written on (OpenBLAS Haswell kernels). Where a
# nonconvex search ends depends on the kernel (with Prescott's it ends at
# ||F|| = 2527 instead of 181), so tests of the evaluation at "descent's
# gains" use these fixed ones, not a fresh design.
DESCENT_HOM_F = [[-166.84811036615864, -70.3032122450869, -1.3157178182243374]]
DESCENT_HOM_G = [[0.38056876069053613], [-0.9181973957665657], [0.788171086500357]]
