"""Hypothesis strategies for random problems satisfying every assumption."""

import numpy as np
from hypothesis import strategies as st

from h2lmi.model.generate import (
    GRAPH_FAMILIES,
    random_heterogeneous,
    random_homogeneous,
)

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@st.composite
def homogeneous_problems(draw, max_followers=8):
    """Random stabilizable/detectable agents (general R1, R2, unstable A
    allowed) on random graphs of every family satisfying Assumption 1."""
    n = draw(st.integers(1, 4))
    m = draw(st.integers(1, 2))
    r = draw(st.integers(1, 2))
    p_state = draw(st.integers(0, 2))
    M = draw(st.integers(1, max_followers))
    K = draw(st.integers(1, 3))
    general = draw(st.booleans())
    family = draw(st.sampled_from(GRAPH_FAMILIES))
    return random_homogeneous(draw(seeds), n=n, m=m, r=r, p_state=p_state,
                              followers=M, leaders=K, general_weights=general,
                              family=family)


@st.composite
def heterogeneous_problems(draw, max_followers=6):
    """Random heterogeneous followers (different n_i, m_i, r_i) with solvable
    regulator equations, a random leader and a random graph."""
    leader_dim = draw(st.integers(1, 2))
    p = draw(st.integers(1, 3))
    dims = draw(st.lists(st.tuples(st.integers(max(leader_dim, 1), 4),
                                   st.integers(1, p), st.integers(1, 2)),
                         min_size=1, max_size=3))
    M = draw(st.integers(1, max_followers))
    K = draw(st.integers(1, 3))
    return random_heterogeneous(draw(seeds), dims=tuple(dims),
                                leader_dim=leader_dim, p=p, followers=M,
                                leaders=K, general_weights=draw(st.booleans()),
                                family=draw(st.sampled_from(GRAPH_FAMILIES)))


def moderate(F, G, limit=100.0):
    """Gains small enough for double-precision references to be accurate to
    ~1e-10. Random draws include nearly uncontrollable or unobservable modes;
    their optimal gains are huge and every dense reference (python-control's
    2Mn Bartels-Stewart solve, Riccati-based trace formulas) loses digits
    first (see tests/test_h2.py::test_structured_matches_mpmath...)."""
    Fs = F if isinstance(F, (tuple, list)) else (F,)
    Gs = G if isinstance(G, (tuple, list)) else (G,)
    return max(np.linalg.norm(x) for x in tuple(Fs) + tuple(Gs)) < limit


def moderate_design(problem, method="riccati", *, limit=20.0, J_max=1e4,
                    errors=None):
    """The design of ``method``, or the example rejected (hypothesis
    ``assume``) when the method fails with one of ``errors`` (default
    :class:`~h2lmi.errors.NumericalError`) or its gains or cost are too large
    for the double-precision references (:func:`moderate`, ``J < J_max``)."""
    from hypothesis import assume

    from h2lmi import design
    from h2lmi.errors import NumericalError
    errors = NumericalError if errors is None else errors
    try:
        r = design(problem, method)
    except errors:
        assume(False)
    assume(moderate(r.F, r.G, limit=limit) and r.J < J_max)
    return r


def fd_gradient(cost, F, G, h=1e-6):
    """Central differences of ``cost(F, G) -> J`` in every entry of ``F``
    and ``G`` (step ``h max(1, |entry|)``), as one vector."""
    out = []
    for X, which in ((F, 0), (G, 1)):
        for k in range(X.size):
            d = np.zeros(X.size)
            d[k] = h * max(1.0, abs(X.ravel()[k]))
            d = d.reshape(X.shape)
            plus = (F + d, G) if which == 0 else (F, G + d)
            minus = (F - d, G) if which == 0 else (F, G - d)
            out.append((cost(*plus) - cost(*minus)) / (2 * d.ravel()[k]))
    return np.array(out)



def fake_clarabel(monkeypatch, status="NumericalError", garbage=False):
    """Replace the direct Clarabel call of :mod:`h2lmi.linalg.conic` (cvxpy's
    own Clarabel interface is left alone): a failing ``status`` raises the
    SolverError the real call raises for it; ``garbage`` returns a point
    whose cone part is ``-1`` everywhere (not positive semidefinite), as an
    "almost solved" run might: the failures the retry logic and the proofs
    must catch."""
    from h2lmi.errors import SolverError
    from h2lmi.linalg import conic

    def fake(prob, settings, what):
        if not garbage:
            raise SolverError(f"{what}: CLARABEL returned status '{status}'",
                              status=conic._STATUS.get(status))
        return conic.ConicSolution(np.zeros(prob.A.shape[1]), -np.ones(prob.A.shape[0]),
                                   conic._STATUS[status])

    monkeypatch.setattr(conic, "_clarabel", fake)


def families_instance(index):
    """Instance ``index`` of benchmarks/specs/families.toml (the same on
    every machine: the spec is seeded), wherever pytest runs from."""
    from pathlib import Path

    from h2lmi.batch.spec import load_spec
    specs = Path(__file__).resolve().parents[1] / "benchmarks" / "specs"
    return load_spec(specs / "families.toml").instance_at(index).problem
