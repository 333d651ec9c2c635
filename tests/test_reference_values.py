"""The reference values that are not printed in the paper, recomputed from
sources outside the code under test (see tests/reference_values.py)."""

import pathlib

import numpy as np

import h2lmi
from h2lmi.evaluate.reference import mp_agent_optimum, mp_full_cost

from .reference_values import REFS, approx


def test_lower_bounds_in_extended_precision(hom, het):
    """tr(L1^2) J0* and sum_i (L1^2)_ii J_i*, with J* from 60-digit Newton
    iterations started from scipy's Riccati solutions."""
    lb = float(hom.graph.trace_L1_squared * mp_agent_optimum(hom.agent))
    assert lb == approx(REFS["hom.lower_bound"])
    assert np.sqrt(lb) == approx(REFS["hom.lower_bound.norm"])
    w = het.graph.diag_L1_squared
    lb = float(sum(wi * mp_agent_optimum(a) for wi, a in zip(w, het.followers)))
    assert lb == approx(REFS["het.lower_bound"])


def test_regression_costs_are_exact_costs(hom, het):
    """The exact J of the recipe's gains, on the full error system in 40
    digits (no mode decomposition)."""
    for p, key in ((hom, "hom.riccati.J"), (het, "het.riccati.J")):
        r = h2lmi.design(p, "riccati")
        assert mp_full_cost(p, r.F, r.G) == approx(REFS[key])


def test_every_reference_value_is_used():
    here = pathlib.Path(__file__).parent
    text = "".join(f.read_text() for f in here.glob("test_*.py"))
    unused = [k for k in REFS if f'"{k}"' not in text]
    assert unused == []
