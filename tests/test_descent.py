"""Method descent: exact gradient, the paper example near the lower bound,
a-posteriori certificates for any gains."""

import dataclasses
from unittest.mock import patch

import numpy as np
import pytest
from hypothesis import assume, given, settings

import h2lmi
from h2lmi import compare, design, h2_cost
from h2lmi.errors import CertificateError, NumericalError, ParameterError
from h2lmi.evaluate.cascade import CascadeModes
from h2lmi.evaluate.kron import KronModes, cost_and_gradient, cost_and_gradient_many
from h2lmi.evaluate.posteriori import a_posteriori_certificate
from h2lmi.linalg import lyap
from h2lmi.linalg.checks import hurwitz
from h2lmi.methods import descent, descent_starts
from h2lmi.methods.bfgs import bfgs, bfgs_many
from h2lmi.protocols import paper
from h2lmi.protocols.paper import mode_systems, modes_hurwitz

from .reference_values import DESCENT_HOM_F, DESCENT_HOM_G, REFS, approx
from .strategies import (
    families_instance,
    fd_gradient,
    heterogeneous_problems,
    homogeneous_problems,
    moderate,
    moderate_design,
)


def kron_fd_gradient(problem, F, G):
    """Central differences of the Kronecker-path J."""
    return fd_gradient(lambda F, G: cost_and_gradient(problem, F, G)[0], F, G)


def test_gradient_matches_finite_differences_on_paper_example(hom):
    r = design(hom, "riccati")
    J, dF, dG = cost_and_gradient(hom, r.F, r.G)
    assert J == pytest.approx(r.J, rel=1e-12)  # same cost as the structured path
    an = np.concatenate([dF.ravel(), dG.ravel()])
    num = kron_fd_gradient(hom, np.array(r.F), np.array(r.G))
    assert np.linalg.norm(an - num) / np.linalg.norm(num) < 1e-5


@settings(max_examples=15)
@given(homogeneous_problems(max_followers=5))
def test_gradient_matches_finite_differences(problem):
    r = moderate_design(problem)
    F, G = np.array(r.F), np.array(r.G)
    J, dF, dG = cost_and_gradient(problem, F, G)
    an = np.concatenate([dF.ravel(), dG.ravel()])
    num = kron_fd_gradient(problem, F, G)
    assert np.linalg.norm(an - num) <= 1e-5 * np.linalg.norm(num) + 1e-9 * J


@settings(max_examples=15)
@given(homogeneous_problems(max_followers=5))
def test_batched_kronecker_evaluation_repeats_single_calls(problem):
    """Several gain pairs in one cost_and_gradient_many call (stable and
    unstable ones mixed) give each pair's numbers to the bit, and the
    batched mode systems are each pair's own."""
    r = moderate_design(problem)
    F, G = np.array(r.F), np.array(r.G)
    rng = np.random.default_rng(0)
    Fs = np.stack([F, 3 * F, -F] + [F * (1 + 0.2 * rng.standard_normal(F.shape))
                                    for _ in range(3)])
    Gs = np.stack([G, G, G] + [G * (1 + 0.2 * rng.standard_normal(G.shape))
                               for _ in range(3)])
    many = cost_and_gradient_many(problem, Fs, Gs)
    assert np.isfinite(many[0][0]) and len(many) == len(Fs)
    nn = 2 * problem.agent.n
    # Kronecker solves in chunks of two equations instead of one call
    with patch.object(lyap, "CHUNK_BYTES", 2 * 8 * nn**4):
        chunked = cost_and_gradient_many(problem, Fs, Gs)
    for a, b in zip(many, chunked):
        assert a[0] == b[0] and (a[1] is None) == (b[1] is None)
        if a[1] is not None:
            assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    # gradients on request: those of a subset, in any order, are the same
    modes = KronModes(problem, Fs, Gs)
    stable = [k for k in range(len(Fs)) if np.isfinite(many[k][0])]
    assert np.array_equal(modes.costs, [r[0] for r in many])
    for k, (dF, dG) in zip(stable[::-1], modes.gradients(stable[::-1])):
        assert np.array_equal(dF, many[k][1]) and np.array_equal(dG, many[k][2])
    batched = mode_systems(problem, Fs, Gs)
    for k, (Fk, Gk) in enumerate(zip(Fs, Gs)):
        one = cost_and_gradient(problem, Fk, Gk)
        assert one[0] == many[k][0] or (np.isnan(one[0]) and np.isnan(many[k][0]))
        if one[1] is None:
            assert many[k][1] is None and one[0] == np.inf
        else:
            assert np.array_equal(one[1], many[k][1])
            assert np.array_equal(one[2], many[k][2])
        for a, b in zip(mode_systems(problem, Fk, Gk), batched):
            assert np.array_equal(a, b[k])


@settings(max_examples=25)
@given(homogeneous_problems(max_followers=6))
def test_mode_stability_from_the_triangular_blocks(problem):
    """modes_hurwitz (eigenvalues of A + G C1 and A + l_i B F) decides as
    the 2n x 2n test of the mode matrices does, on gains scaled across the
    stability boundary (stable and unstable modes in every batch), with
    the full test's fallback band and without it (the blocks alone)."""
    r = moderate_design(problem)
    F, G = np.array(r.F), np.array(r.G)
    rng = np.random.default_rng(1)
    scales = np.geomspace(0.01, 100, 9)
    Fs = np.stack([t * F + rng.standard_normal(F.shape) for t in scales] + [F])
    Gs = np.stack([G + rng.standard_normal(G.shape) / t for t in scales] + [G])
    A = mode_systems(problem, Fs, Gs)[0]
    full = hurwitz(A)
    assert full[-1].all()                       # the design's own modes
    assert np.array_equal(modes_hurwitz(problem, Fs, Gs, A), full)
    with patch.object(paper, "BLOCK_DECISION_BAND", 0.0):
        assert np.array_equal(modes_hurwitz(problem, Fs, Gs, A), full)
    # every decision by the 2n x 2n fallback (the band's own code path)
    with patch.object(paper, "BLOCK_DECISION_BAND", np.inf):
        assert np.array_equal(modes_hurwitz(problem, Fs, Gs, A), full)
    # one pair (no batch axis) as well
    assert np.array_equal(modes_hurwitz(problem, F, G, A[-1]), full[-1])


@settings(max_examples=15)
@given(homogeneous_problems(max_followers=6))
def test_cascade_evaluation_matches_the_kronecker_one(problem):
    """The eigen-decomposition cascade that drives the optimiser against the
    2n x 2n Kronecker solve of the mode systems (an independent route: no
    cascade, no eigenvectors) and the refined structured J."""
    r = moderate_design(problem)
    F, G = np.array(r.F), np.array(r.G)
    modes = CascadeModes(problem, F, G)
    assert modes.stable and modes.ok
    J, dF, dG = cost_and_gradient(problem, F, G)
    cF, cG = modes.gradient()
    assert modes.cost() == pytest.approx(r.J, rel=1e-9)
    assert modes.cost() == pytest.approx(J, rel=1e-9)
    scale = np.linalg.norm(np.concatenate([dF.ravel(), dG.ravel()]))
    assert np.linalg.norm(cF - dF) <= 1e-8 * scale
    assert np.linalg.norm(cG - dG) <= 1e-8 * scale


@pytest.mark.parametrize("scale, tol", [(1.0, 2e-9), (10.0, 5e-7), (100.0, 5e-5)])
def test_cascade_is_accurate_at_high_gains(hom, scale, tol):
    """The cascade descent optimises on, against 40-digit arithmetic
    (mpmath, h2lmi.evaluate.reference.mp_cost) at fixed descent gains of the
    paper's example (||F|| = 181; tests/reference_values.py) and at F x 10
    and x 100. Measured under the Haswell, Sandybridge and Prescott kernels:
    at most 1.3e-10, 4.5e-8 and 3.5e-6; the tolerances keep about a decade
    of margin. In the old (v + e, e) coordinates, whose parts cancel, the
    errors at such gains were 1.9e-7 and 1.6e-5."""
    from h2lmi.evaluate.reference import mp_cost

    F, G = scale * np.array(DESCENT_HOM_F), np.array(DESCENT_HOM_G)
    modes = CascadeModes(hom, F, G)
    assert modes.ok
    exact = float(mp_cost(hom, F, G, dps=40))
    assert abs(modes.cost() - exact) <= tol * exact


def test_cascade_refuses_unstable_and_defective_loops(hom):
    r = design(hom, "riccati")
    assert not CascadeModes(hom, -np.array(r.F), np.array(r.G)).stable
    # A + l_1 B F with a Jordan block: its eigenvectors are no basis; the
    # cascade says so and the optimiser falls back to the Kronecker solve
    agent = h2lmi.Agent(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]],
                        E=[[0.0, 0.0], [1.0, 0.0]],
                        C1=[[1.0, 0.0]], D1=[[0.0, 1.0]],
                        C2=[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]],
                        D2=[[0.0], [0.0], [1.0]])
    p = dataclasses.replace(hom, agent=agent)
    F = np.array([[-1.0, -2.0]]) / p.graph.eigenvalues[0]
    modes = CascadeModes(p, F, np.array([[-3.0], [-2.0]]))
    assert modes.stable and not modes.ok
    J, dF, dG = cost_and_gradient(p, F, np.array([[-3.0], [-2.0]]))
    assert np.isfinite(J)


def test_unstable_gains_have_no_gradient(hom):
    r = design(hom, "riccati")
    assert cost_and_gradient(hom, -np.array(r.F), r.G) == (np.inf, None, None)


@pytest.fixture(scope="module")
def hom_descent(hom):
    return design(hom, "descent")


def test_paper_example_within_one_percent_of_the_lower_bound(hom_descent):
    r = hom_descent
    d = r.design.data
    assert d["lower_bound"] == approx(REFS["hom.lower_bound"])
    assert r.J <= 1.01 * d["lower_bound"] and r.J <= 2.972
    assert r.J >= d["lower_bound"]
    assert r.status == "certified" and r.J <= r.gamma <= r.J * (1 + 1e-6)
    # whether the search reaches the gain cap on the paper's valley (its
    # infimum is at infinity) depends on the kernels: with OpenBLAS's
    # Sandybridge kernels it does, with others not; J above holds either
    # way, and the gains never exceed the cap
    assert d["iterations"] > 0 and isinstance(d["cap_active"], bool)
    norms = [np.linalg.norm(r.F), np.linalg.norm(r.G)]
    assert max(norms) <= d["gain_cap"] * (1 + 1e-9)
    assert d["history"][0] > d["history"][-1]
    assert all(b <= a for a, b in zip(d["history"], d["history"][1:]))
    assert len(d["starts"]) >= 5


def test_descent_reaches_the_lower_bound_on_paper_example(hom_descent, hom):
    """Against references outside the code: the exact J of descent's gains
    on the full error system in 40 digits, and the lower bound
    tr(L1^2) J0* from 60-digit Riccati solutions. The stopping rule's
    promise: where it fires, J is within lb_rtol = 5e-5 of the bound. Where
    descent stops along the paper's valley otherwise depends on the last
    bits of the arithmetic (J / LB - 1 = 4.8e-5 on the machine the README
    was written on, 5.3e-5 on an AMD EPYC with OpenBLAS's Haswell kernels,
    5.0e-5 with its Prescott kernels: benchmarks/README.md), so both runs
    are held to 1e-4; run to the end (lb_rtol=0), descent follows the same
    path and goes on, so it is never above the run that stopped."""
    from h2lmi.evaluate.reference import mp_agent_optimum, mp_full_cost
    lb = float(hom.graph.trace_L1_squared * mp_agent_optimum(hom.agent))
    full = design(hom, "descent", lb_rtol=0)
    for r in (hom_descent, full):
        J = mp_full_cost(hom, r.F, r.G)
        assert J == pytest.approx(r.J, rel=1e-10)
        assert lb <= J <= (1 + 1e-4) * lb and r.J <= r.gamma
    if "target" in hom_descent.design.data["stop_reason"]:
        assert hom_descent.J <= (1 + 5e-5) * lb
    assert "target" not in full.design.data["stop_reason"]
    assert full.J <= hom_descent.J


def test_bfgs_target_stops_every_run():
    """On a convex quadratic (minimum 0 at the origin): a run stops once
    f <= target, at the start or after a step; in lockstep the others stop
    where they stand (the iteration under way dropped), and without the
    target every run goes on."""
    w = np.array([1.0, 100.0])

    def fg(x):
        return float(w @ x**2), 2 * w * x

    def fg_many(xs):
        return [fg(x)[0] for x in xs], [fg(x)[1] for x in xs]

    far, near = np.array([30.0, -4.0]), np.array([0.01, 0.0])
    r = bfgs(fg, far, target=1.0)
    assert r["f"] <= 1.0 < r["history"][-2] and r["stop_reason"] == "reached the target"
    assert bfgs(fg, near, target=1e-3)["iterations"] == 0
    both = bfgs_many(fg_many, [far, near], target=1e-3)
    assert both[1]["iterations"] == 0 and both[1]["stop_reason"] == "reached the target"
    assert both[0]["stop_reason"] == "another start reached the target"
    assert np.array_equal(both[0]["x"], far) and both[0]["iterations"] == 0
    alone = bfgs_many(fg_many, [far, near])
    assert alone[0]["f"] < 1e-12 and "target" not in alone[0]["stop_reason"]
    assert alone[0]["iterations"] > 1


def test_heterogeneous_descent_is_the_optimum(het):
    r = design(het, "descent")
    d = r.design.data
    assert d["optimal"] is True and "globally optimal" in d["note"]
    assert r.ratio_to_lower_bound == pytest.approx(1.0, abs=1e-9)
    assert r.status == "certified" and r.J <= r.gamma <= r.J * (1 + 1e-6)
    assert r.design.data["iterations"] == 0


def test_gain_cap_is_reported(hom):
    start = design(hom, "certified", refine=False)
    cap = 1.05 * max(np.linalg.norm(start.F), np.linalg.norm(start.G))
    r = design(hom, "descent", gain_cap=cap, starts=("certified",))
    d = r.design.data
    assert d["gain_cap"] == cap and d["cap_active"] is True
    assert max(np.linalg.norm(r.F), np.linalg.norm(r.G)) <= cap


def test_descent_parameters(hom):
    with pytest.raises(ParameterError, match="unknown start"):
        design(hom, "descent", starts=("magic",))
    with pytest.raises(ParameterError, match="gain_cap"):
        design(hom, "descent", gain_cap=-1)
    r = design(hom, "descent", starts=(), maxiter=5)
    assert all(s["start"].startswith("are/") for s in r.design.data["starts"])


@settings(max_examples=8)
@given(homogeneous_problems(max_followers=5))
def test_descent_is_best_and_above_lower_bound(problem):
    try:
        c = compare(problem)
    except NumericalError:
        assume(False)
    assume(c.lower_bound is not None)
    d = c["descent"] if "descent" in [r.method for r in c.rows if r.result] else None
    assume(d is not None)
    cap = d.design.data["gain_cap"]
    for row in c.rows:
        # descent starts from every design within its gain cap (one above
        # it, e.g. certified's refinement of Kalman gains near the cap,
        # is skipped: under the Prescott kernel one such instance ends
        # 6.6e-7 above it at the cap)
        if row.result is not None and max(np.linalg.norm(row.result.F),
                                          np.linalg.norm(row.result.G)) <= cap:
            assert d.J <= row.result.J * (1 + 1e-9)
    assert d.J >= c.lower_bound * (1 - 1e-7)
    assert d.status == "certified" and d.J <= d.gamma
    if "target" in d.design.data["stop_reason"]:
        # stopped within lb_rtol = 5e-5 of the bound (the optimiser's J and
        # the exact one agree to far better than 1e-9)
        assert d.J <= c.lower_bound * (1 + 5e-5) * (1 + 1e-9)


@settings(max_examples=8)
@given(heterogeneous_problems(max_followers=4))
def test_heterogeneous_descent_attains_the_bound(problem):
    try:
        r = design(problem, "descent")
    except NumericalError:
        assume(False)
    assume(moderate(r.F, r.G))
    assert r.ratio_to_lower_bound == pytest.approx(1.0, rel=1e-8)


@pytest.mark.parametrize("method", ["riccati", "lmi", "lmi-free", "certified"])
def test_a_posteriori_certificate_for_any_design(hom, het, method):
    for p in (hom, het):
        r = design(p, method)
        post = a_posteriori_certificate(p, r.F, r.G)
        assert post.certificate.passed
        assert post.J == pytest.approx(r.J, rel=1e-9)
        assert r.J <= post.gamma <= r.J * (1 + 1e-6)
        # tighter than (or equal to) the method's own certified bound
        if r.status == "certified":
            assert post.gamma <= r.gamma * (1 + 1e-9)


def test_a_posteriori_refuses_unstable_gains(hom, het):
    r = design(hom, "riccati")
    with pytest.raises(CertificateError, match="not stable"):
        a_posteriori_certificate(hom, -np.array(r.F), r.G)
    rh = design(het, "riccati")
    F = list(rh.F)
    F[2] = -F[2]
    with pytest.raises(CertificateError, match="follower 3"):
        a_posteriori_certificate(het, F, rh.G)


def test_mode_systems_cost_equals_structured_cost(hom):
    r = design(hom, "lmi-free")
    A, E, C = mode_systems(hom, r.F, r.G)
    import scipy.linalg as sla
    J = sum(np.trace(C @ sla.solve_continuous_lyapunov(A[k], -E[k] @ E[k].T) @ C.T)
            for k in range(A.shape[0]))
    assert J == pytest.approx(h2_cost(hom, r.F, r.G).J, rel=1e-11)


def test_bfgs_on_a_quadratic_with_a_forbidden_region():
    Q = np.diag([1.0, 10.0])

    def fg(x):
        if x[0] < -0.5:  # inadmissible, like an unstable loop
            return np.inf, None
        return 0.5 * x @ Q @ x, Q @ x
    res = bfgs(fg, np.array([3.0, 1.0]))
    assert res["f"] < 1e-12 and res["stop_reason"].startswith("converged")
    with pytest.raises(NumericalError, match="starting point"):
        bfgs(fg, np.array([-1.0, 0.0]))


def test_bfgs_resets_a_poor_quasi_newton_matrix_at_a_stall():
    """A run whose inverse-Hessian guess makes every step tiny stalls; the
    reset to a scaled identity at the stall lets it converge (without it, it
    stopped at the start, "converged (no decrease)")."""
    Q = np.diag([1.0, 10.0])
    res = bfgs(lambda x: (0.5 * x @ Q @ x, Q @ x), np.array([3.0, 1.0]),
               H0=1e-20 * np.eye(2))
    assert res["f"] < 1e-12


def test_bfgs_goes_on_with_the_precise_value_when_rounding_stops_it():
    """Rosenbrock's function (scipy.optimize.rosen, minimum 0 at (1, 1))
    known only to a grid of 1e-6, as if by an evaluation's rounding: the
    line search fails once f is below the grid; with ``precise`` (the exact
    f) the run goes on to the minimum."""
    from scipy.optimize import rosen, rosen_der

    def fg(x):
        return np.floor(rosen(x) / 1e-6) * 1e-6, rosen_der(x)
    x0 = np.array([-1.2, 1.0])
    coarse = bfgs(fg, x0)
    assert coarse["stop_reason"] == "line search failed" and rosen(coarse["x"]) > 1e-9
    fine = bfgs(fg, x0, precise=rosen)
    assert rosen(fine["x"]) < 1e-14


def test_a_run_misled_by_rounding_gives_its_start_back():
    """descent ranks its runs by the exact J of their ends; a run whose end
    is not below its start's exact J (the fast evaluation's rounding misled
    it) is replaced by its start, so the design is never worse than any
    start it ran from."""
    class Values:
        exact = {0.0: 5.0, 1.0: 4.0, 2.0: 3.0, 3.0: 6.0}

        def precise(self, x):
            return self.exact[float(x[0])]

        def fg_lazy(self, xs):
            return np.array([9.0] * len(xs)), lambda index: [np.zeros(1)
                                                              for _ in index]
    cands = [(5.0, "a", np.array([0.0])), (3.0, "b", np.array([2.0]))]
    results = [("a", {"x": np.array([1.0]), "f": 1.0, "g": np.ones(1),
                      "stop_reason": "converged"}),     # 5 -> 4: kept
               ("b", {"x": np.array([3.0]), "f": 0.5, "g": np.ones(1),
                      "stop_reason": "converged"})]     # 3 -> 6: its start
    (na, ra, Ja), (nb, rb, Jb) = descent._exact_ends(Values(), cands, results)
    assert (na, Ja, float(ra["x"][0])) == ("a", 4.0, 1.0)
    assert (nb, Jb, float(rb["x"][0])) == ("b", 3.0, 2.0)
    assert "start kept" in rb["stop_reason"]


def test_bfgs_slides_along_the_cap_to_the_constrained_minimum():
    """The minimiser of ||x - c||^2 / 2 over ||x|| <= 1 with ||c|| > 1 is
    c / ||c|| (the KKT point); with the projected line search the run ends
    there, without it wherever it first touched the cap."""
    c = np.array([3.0, 4.0])

    def fg(x):
        return 0.5 * (x - c) @ (x - c), x - c

    def project(x, cap):
        r = np.linalg.norm(x)
        return x if r <= cap else x * (cap / r)
    x0 = np.array([-0.5, 0.1])
    norms = lambda x: (np.linalg.norm(x),)  # noqa: E731
    res = bfgs(fg, x0, cap=1.0, norms=norms, project=project)
    assert np.linalg.norm(res["x"] - c / 5) < 1e-6 and res["cap_hit"]
    halved = bfgs(fg, x0, cap=1.0, norms=norms)
    assert np.linalg.norm(halved["x"] - c / 5) > 1e-3


@pytest.mark.parametrize("line_search", ["interpolate", "halve"])
def test_lockstep_bfgs_repeats_the_sequential_runs(line_search):
    """bfgs_many advances several starts together; each must follow exactly
    the iterates of bfgs from that start alone (Rosenbrock with a forbidden
    half-plane, different iteration budgets)."""
    def fg(x):
        if x[1] < -1.5:
            return np.inf, None
        f = (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
        g = np.array([-2 * (1 - x[0]) - 400 * x[0] * (x[1] - x[0] ** 2),
                      200 * (x[1] - x[0] ** 2)])
        return f, g

    def fg_many(xs):
        out = [fg(x) for x in xs]
        return np.array([f for f, _ in out]), [g for _, g in out]

    asked = []

    def fg_lazy(xs):
        """Values now, gradients on request (only where a run needs one)."""
        out = [fg(x) for x in xs]

        def gradients(index):
            asked.extend(index)
            return [out[k][1] for k in index]
        return np.array([f for f, _ in out]), gradients

    starts = [np.array([-1.2, 1.0]), np.array([2.0, -1.0]), np.array([0.0, 3.0])]
    budgets = [500, 7, 500]
    runs = [{"x0": x, "maxiter": b} for x, b in zip(starts, budgets)]
    many = bfgs_many(fg_many, runs, line_search=line_search)
    lazy = bfgs_many(fg_lazy, runs, line_search=line_search)
    for x0, b, res, res2 in zip(starts, budgets, many, lazy):
        one = bfgs(fg, x0, maxiter=b, line_search=line_search)
        for r in (res, res2):
            assert np.array_equal(r["x"], one["x"])
            assert r["history"] == one["history"]
            assert r["stop_reason"] == one["stop_reason"]
    assert many[0]["f"] < 1e-10 and many[1]["stop_reason"] == "maxiter"
    # a gradient per start and per accepted step at most, none for the
    # rejected trials
    assert len(asked) <= sum(r["iterations"] + 1 for r in lazy) \
        < sum(r["evaluations"] for r in lazy)


def test_descent_in_the_command_line(capsys):
    import json

    from h2lmi.cli import main
    assert main(["tune", "--method", "descent", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "certified" and doc["J_over_lower_bound"] < 1.01
    assert h2lmi.available_methods("heterogeneous")[-1] == "descent"


def test_descent_reports_the_best_run_that_certifies(hom, monkeypatch):
    """When the a-posteriori certificate of the best run fails, the next
    best run is reported (never an uncertified number); when every run
    fails, the certificate's error is raised."""
    import h2lmi.methods.descent as descent_module

    real = descent_module.a_posteriori_certificate
    calls = []

    def first_fails(problem, F, G, **kw):
        calls.append(1)
        if len(calls) == 1:
            raise CertificateError("pretend: fails re-verification")
        return real(problem, F, G, **kw)

    monkeypatch.setattr(descent_module, "a_posteriori_certificate", first_fails)
    r = design(hom, "riccati")
    starts = [("riccati", r.F, r.G)] + descent_starts.riccati_starts(hom)
    des = descent_module.descent_homogeneous(hom, starts, maxiter=30)
    runs = sorted(des.data["starts"], key=lambda r: r["J"])
    skipped = des.data["uncertified_runs"]
    assert len(skipped) == 1 and skipped[0]["J"] == runs[0]["J"]
    assert des.bound == "certified" and des.certificate.passed
    J = h2_cost(hom, des.F, des.G).J
    assert J == pytest.approx(runs[1]["J"], rel=1e-9) and des.gamma >= J

    def always_fails(problem, F, G, **kw):
        raise CertificateError("pretend: fails re-verification")
    monkeypatch.setattr(descent_module, "a_posteriori_certificate", always_fails)
    with pytest.raises(CertificateError, match="pretend"):
        descent_module.descent_homogeneous(hom, starts, maxiter=30)


def test_interval_keeps_the_closed_loops_stable_between_the_eigenvalues():
    """Descent only sees the eigenvalues of L1; families instance 44 ends
    with A + l B F unstable between them, so no a-priori certificate on
    [l_1, l_M] exists. With ``interval`` every iterate stays Hurwitz on the
    grid the certificate checks (``certified`` descends again so when its
    refinement's certificate is not applicable)."""
    from h2lmi.linalg.checks import first_unstable
    from h2lmi.methods.descent import descent_homogeneous
    from h2lmi.methods.descent_starts import riccati_starts
    from h2lmi.methods.reduction import kalman_gains

    problem = families_instance(44)
    g = problem.graph
    grid = np.linspace(g.lambda_min, g.lambda_max, 257)
    starts = [("kalman", *kalman_gains(problem))] + riccati_starts(problem)

    def grid_stable(d):
        A, B = problem.agent.A, problem.agent.B
        return first_unstable(A[None] + grid[:, None, None] * (B @ d.F)[None]) is None

    free = descent_homogeneous(problem, starts, gain_cap=1e3, maxiter=200)
    kept = descent_homogeneous(problem, starts, gain_cap=1e3, maxiter=200,
                               interval=(g.lambda_min, g.lambda_max))
    assert not grid_stable(free) and grid_stable(kept)
    with pytest.raises(ParameterError, match="interval"):
        descent_homogeneous(problem, starts, interval=(2.0, 1.0))
    with pytest.raises(ParameterError, match="interval"):
        descent_homogeneous(problem, starts, interval="wide")


def test_descent_reuses_the_kalman_gains_a_certified_design_records(hom):
    """A certified design records its Kalman-route gains; descent handed
    that design (as compare and sweeps do) starts from them instead of
    computing them again, and ends where it ends when it computes them
    (the same numbers, to the bit)."""
    from h2lmi.methods.reduction import kalman_gains
    from h2lmi.methods.registry import METHODS

    cert = design(hom, "certified")
    F, G = cert.design.data["kalman_gains"]
    Fk, Gk = kalman_gains(hom)
    assert np.array_equal(F, Fk) and np.array_equal(G, Gk)
    initial = METHODS["descent"].starts_from([cert])
    assert [name for name, _, _ in initial] == ["certified", "kalman"]
    def computed_again(problem):
        raise AssertionError("the Kalman-route gains computed again")

    boom = dataclasses.replace(METHODS["certified"], start=computed_again)
    with patch.dict(METHODS, {"certified": boom}):
        reused = design(hom, "descent", initial=initial)
        with pytest.raises(AssertionError, match="computed again"):
            design(hom, "descent", initial=[("certified", cert.F, cert.G)])
    again = design(hom, "descent", initial=[("certified", cert.F, cert.G)])
    assert np.array_equal(reused.F, again.F) and np.array_equal(reused.G, again.G)
    assert reused.gamma == again.gamma
    # a one-pass iterable of starts is read once, not consumed by the check
    once = design(hom, "descent", initial=iter(initial))
    names = [run["start"] for run in once.design.data["starts"]]
    assert {"certified", "kalman"} <= set(names)
    assert names == [run["start"] for run in reused.design.data["starts"]]
    assert np.array_equal(once.F, reused.F) and once.gamma == reused.gamma


@pytest.mark.parametrize("initial", [5, [5], [("a", 1)], "abc"])
def test_descent_refuses_malformed_starting_gains(hom, initial):
    with pytest.raises(ParameterError, match="initial"):
        design(hom, "descent", initial=initial)


@settings(max_examples=15)
@given(homogeneous_problems(max_followers=5))
def test_random_lqg_starts_are_lqg_gains(problem):
    """Every random start is a pair of LQG gains: A + G C1 is Hurwitz (a
    stabilizing filter Riccati solution), and so is A + l B F for every l
    at least half the draw's own l (F = F_lqr / l and the LQR loop's gain
    margin [1/2, inf) for a positive definite state weight), in particular
    at l_M. The same seed gives the same starts to the bit, another seed
    others."""
    starts = descent_starts.random_lqg_starts(problem, 6, seed=3)
    again = descent_starts.random_lqg_starts(problem, 6, seed=3)
    assert len(starts) == len(again) <= 6
    for (na, Fa, Ga), (nb, Fb, Gb) in zip(starts, again):
        assert na == nb and np.array_equal(Fa, Fb) and np.array_equal(Ga, Gb)
    ag = problem.agent
    l_M = float(np.max(problem.graph.eigenvalues))
    for _, F, G in starts:
        assert hurwitz(ag.A + G @ ag.C1).all()
        assert hurwitz(ag.A + l_M * ag.B @ F).all()
    other = descent_starts.random_lqg_starts(problem, 6, seed=4)
    if starts and other:
        assert not np.array_equal(starts[0][1], other[0][1])
    assert descent_starts.random_lqg_starts(problem, 0) == []


@pytest.mark.parametrize("option", [{"random_starts": -1}, {"random_starts": 2.5},
                                    {"random_starts": True}, {"seed": -3},
                                    {"seed": "a"}])
def test_descent_refuses_bad_random_start_options(hom, option):
    with pytest.raises(ParameterError, match="random_starts|seed"):
        design(hom, "descent", **option)


def test_random_starts_find_lower_minima():
    """benchmarks/multistart.py: on families instances 60 and 108 random LQG
    starts find minima at 1.195 and 1.390 x the lower bound. With 20 random
    starts descent ends there on every machine measured (60: 1.1989 /
    1.1959, 108: 1.3905 / 1.3903 with OpenBLAS's Haswell / Prescott kernels
    on an AMD EPYC), above the lower bound, and the runs from the designs'
    starts are still there (the random ones are added, not substituted).
    On 60 the designs' starts alone miss that minimum on every machine
    (1.3562 x); on 108 whether they find it depends on the machine (1.624 x
    on the one the benchmark was recorded on, 1.3905 x on the AMD), so that
    is not asserted."""
    for index, found in ((60, 1.20), (108, 1.40)):
        problem = families_instance(index)
        plain = design(problem, "descent")
        wide = design(problem, "descent", random_starts=20)
        assert wide.lower_bound <= wide.J <= found * wide.lower_bound
        if index == 60:
            assert wide.J <= 0.92 * plain.J
        names = {run["start"] for run in wide.design.data["starts"]}
        assert {run["start"] for run in plain.design.data["starts"]} <= names
        assert any(name.startswith("random ") for name in names)
