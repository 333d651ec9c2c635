"""LMI methods: their numbers on the paper's examples, certificates, statuses,
failures."""

import numpy as np
import pytest
from hypothesis import assume, given, settings

import h2lmi
from h2lmi import SolverSettings, compare, design, h2_cost, lemma1_lmi
from h2lmi.errors import CertificateError, NumericalError, ParameterError, SolverError
from h2lmi.evaluate.optimal import lower_bound
from h2lmi.linalg.sdp import solve

from .reference_values import REFS, approx
from .strategies import fake_clarabel, heterogeneous_problems, homogeneous_problems
from .test_mathnotes import regression_problem


def common_P(problem, **options):
    """The common-P LMI alternation (the ``certified`` method before
    mode-dependent certificates; now its last fallback), evaluated."""
    from h2lmi.methods.lmi_designs import certified_common_P_design
    from h2lmi.methods.registry import evaluate
    return evaluate(problem, certified_common_P_design(problem, **options))


@pytest.fixture(scope="module")
def hom_cmp(hom):
    return compare(hom)


@pytest.fixture(scope="module")
def het_cmp(het):
    return compare(het)


def test_lmi_improves_the_paper_bound(hom_cmp):
    r = hom_cmp["lmi"]
    assert r.gamma == approx(REFS["hom.lmi.gamma"])
    assert abs(r.design.data["c_p"] - REFS["hom.c_p.full"].value) < 1e-4
    assert r.status == "claimed"
    d = r.design.data
    assert d["iterations"] >= 1 and d["decrease"] > 0.015
    assert d["history"][0] == approx(REFS["hom.riccati.gamma"])  # Riccati start
    assert all(b <= a * (1 + 1e-9) for a, b in zip(d["history"], d["history"][1:3]))
    # the paper's bound M (tr(C1 Q P Q C1^T R1^-1) + l_M^4 tr(C2 Q C2^T)),
    # written out here, from the returned P and Q
    hom = h2lmi.builtin_problem("paper-homogeneous")
    a, P, Q = hom.agent, np.asarray(d["P"]), np.asarray(d["Q"])
    lM = np.linalg.eigvalsh(hom.graph.L1_dense())[-1]
    paper = 6 * (np.trace(a.C1 @ Q @ P @ Q @ a.C1.T @ np.linalg.inv(a.R1))
                 + lM**4 * np.trace(a.C2 @ Q @ a.C2.T))
    assert paper == pytest.approx(r.gamma, rel=1e-10)


def test_common_P_certified_on_paper_example(hom):
    r = common_P(hom)
    assert r.status == "certified" and r.gamma <= 35
    assert r.J < r.gamma
    b = r.design.bounds
    # first P step with the filter Riccati Qt: docs/theory.md section 5
    assert b["first_step"] == approx(REFS["hom.common_P.first_step"])
    first = r.design.data["steps"][1]
    assert first.label == "P 1"
    # the first step's bound is a convex optimum (34.4662 on three machines,
    # to 7e-7); the J of its gains is not determined by it (the optimiser's
    # point is one of many: 4.5700, 4.5771, 4.5725 on the benchmark's
    # machine and with OpenBLAS's Haswell and Prescott kernels on an AMD)
    J_first = h2_cost(hom, first.F, first.G).J
    assert J_first == pytest.approx(REFS["hom.common_P.J"].value, rel=5e-3)
    assert J_first < b["first_step"]
    # the alternation then improves both the bound and the design
    assert r.gamma < b["first_step"] and r.J < REFS["hom.common_P.J"].value


def test_lower_bound_on_paper_examples(hom_cmp, het_cmp):
    assert hom_cmp.lower_bound == approx(REFS["hom.lower_bound"])
    assert np.sqrt(hom_cmp.lower_bound) == approx(REFS["hom.lower_bound.norm"])
    assert het_cmp.lower_bound == approx(REFS["het.lower_bound"])
    for c in (hom_cmp, het_cmp):
        for row in c.rows:
            assert row.result.J >= c.lower_bound * (1 - 1e-9)


def test_heterogeneous_certified_is_tight(het_cmp):
    r = het_cmp["certified"]
    assert r.status == "certified"
    assert r.J < r.gamma < r.J * 1.001
    for m in ("riccati", "lmi", "lmi-free"):
        assert het_cmp[m].status == "certified"
    assert het_cmp["lmi"].gamma < het_cmp["riccati"].gamma


def test_regression_instance_statuses():
    c = compare(regression_problem(), delta=1e-6, eta=1e-6)
    assert c["riccati"].status == "violated"
    assert c["riccati"].gamma == approx(REFS["s3.riccati.gamma"])
    assert c["riccati"].J == approx(REFS["s3.riccati.J"])
    assert c["lmi"].status == "violated" and c["lmi"].gamma < c["lmi"].J
    cert = c["certified"]
    assert cert.status == "certified" and cert.J < cert.gamma
    assert c.lower_bound <= cert.J


def test_every_certificate_was_rechecked(hom_cmp):
    for row in hom_cmp.rows:
        checks = row.result.design.certificate.checks
        names = " ".join(c.name for c in checks)
        assert all(c.passed and c.value < c.threshold for c in checks)
        if row.method in ("descent", "li2017"):  # a-posteriori certificates
            assert "X_i > 0" in names and "Hurwitz" in names
        elif row.method == "certified":   # the a-priori certificate's proofs
            assert "on [l_1, l_M]" in names and "P(l) > 0" in names
        else:
            assert "P > 0" in names and "Q > 0" in names and "Hurwitz" in names


@settings(max_examples=12)
@given(homogeneous_problems(max_followers=6))
def test_bounds_ladder_homogeneous(problem):
    """lower bound <= J(any method); J < gamma for every certified result;
    'violated' exactly when a claimed gamma < J."""
    try:
        lb = lower_bound(problem)
        # certified without its descent; the side certificates have tests
        # of their own (tests/test_apriori.py)
        c = compare(problem, refine=False, certificates=False)
    except NumericalError:
        assume(False)
    ok = [r.result for r in c.rows if r.result is not None]
    assume(any(r.method == "certified" for r in ok))
    for r in ok:
        # both sides carry rounding ~ cond * eps; draws can be ill-conditioned
        assert lb <= r.J * (1 + 1e-7)
        if r.design.bound == "certified":
            # J = gamma = 0 when the best gains are zero (C2 = 0, A Hurwitz)
            assert r.status == "certified" and r.J <= r.gamma
            assert r.J < r.gamma or r.gamma == 0
        else:
            assert (r.status == "violated") == (r.gamma < r.J)


@settings(max_examples=8)
@given(heterogeneous_problems(max_followers=4))
def test_bounds_ladder_heterogeneous(problem):
    try:
        c = compare(problem)
    except NumericalError:
        assume(False)
    for row in c.rows:
        if row.result is None:
            continue
        r = row.result
        assert r.status == "certified" and r.J <= r.gamma  # = only when J = 0
        if c.lower_bound is not None:  # None: the optimum is not attained
            assert c.lower_bound <= r.J * (1 + 1e-7)


def test_lemma1_lmi_single_system(het):
    ag = het.followers[0]
    d = lemma1_lmi(ag)
    assert d.certificate.passed and d.info["iterations"] >= 1
    from h2lmi.evaluate.optimal import agent_optimum
    opt = agent_optimum(ag).J
    J = h2_cost(h2lmi.HeterogeneousProblem(het.leader, (ag,) * 6, het.graph),
                [d.F] * 6, [d.G] * 6).J / het.graph.diag_L1_squared.sum()
    assert opt <= J < d.S < opt * 1.001
    r = lemma1_lmi(ag, gain="riccati")  # Theorem 2's structure: same optimum
    assert r.certificate.passed and abs(r.S - d.S) < 1e-3 * d.S
    with pytest.raises(ValueError):
        lemma1_lmi(ag, gain="static")


def test_solver_settings_are_validated_and_used(hom):
    with pytest.raises(ParameterError, match="does not take option.*tolerance"):
        design(hom, "lmi", tolerance=1e-3)
    r = design(hom, "lmi", max_alternations=1)
    assert r.design.data["iterations"] == 1
    loose = design(hom, "certified", tol_feas=1e-5, tol_gap_abs=1e-5, tol_gap_rel=1e-5,
                   refine=False)
    assert loose.status == "certified"
    with pytest.raises(ParameterError):
        SolverSettings.from_options(object())


def test_solver_failure_is_a_specific_error(hom, monkeypatch):
    import cvxpy as cp

    def broken(self, *a, **k):
        raise cp.error.SolverError("simulated crash")
    monkeypatch.setattr(cp.Problem, "solve", broken)
    fake_clarabel(monkeypatch, "NumericalError")   # the direct programs too
    with pytest.raises(SolverError, match="simulated crash") as info:
        common_P(hom, fallback="raise")
    for rung in ("clarabel", "tolerances 1e-10", "margins x10", "feasibility below"):
        assert rung in str(info.value)  # says what was tried
    # default: the verified starting point, flagged as such
    r = common_P(hom)
    assert r.design.data["lmi_steps"] == 0 and r.status == "certified"
    assert "verified starting point" in r.design.data["stop_reason"]
    assert r.gamma == pytest.approx(r.design.bounds["constructive_start"])
    # certified: no SDP solves, so its last fallback is that same start
    r = design(hom, "certified", refine=False)
    assert r.design.data["source"] == "common-P" and r.status == "certified"
    assert r.gamma == pytest.approx(r.design.bounds["constructive_start"])
    c = compare(hom, fallback="raise", refine=False)  # a failing method is a row
    assert c["riccati"].status == "claimed"
    failed = [r for r in c.rows if r.result is None]
    assert {r.method for r in failed} == {"lmi", "lmi-free", "certified"}
    assert all("simulated crash" in r.error for r in failed)


def test_bad_status_raises(hom, monkeypatch):
    import cvxpy as cp

    def infeasible(self, *a, **k):
        self._status = cp.INFEASIBLE
    monkeypatch.setattr(cp.Problem, "solve", infeasible)      # the SCS rung
    monkeypatch.setattr(cp.Problem, "status", property(lambda self: self._status))
    fake_clarabel(monkeypatch, "PrimalInfeasible")              # the LMI steps
    with pytest.raises(SolverError, match="status 'PrimalInfeasible'") as info:
        design(hom, "lmi", fallback="raise")
    assert "status 'infeasible'" in str(info.value)             # SCS's, via cvxpy


def test_inaccurate_solution_failing_reverification_is_rejected(hom, monkeypatch):
    """An optimal_inaccurate status whose solution fails the floating-point
    checks must not be reported: the very first step raises."""
    import cvxpy as cp
    real = cp.Problem.solve

    def inaccurate(self, *a, **k):
        real(self, *a, **k)
        for v in self.variables():
            if v.value is not None and v.ndim == 2 and v.shape[0] == v.shape[1]:
                # garbage, not positive definite (save_value skips the
                # check cvxpy makes for variables declared PSD)
                v.save_value(-np.eye(v.shape[0]))
            elif v.value is not None:
                # the LMI steps' data through cvxpy (the SCS rung): one
                # vector, zero (P = X^-1 with X = 0 does not exist)
                v.save_value(np.zeros(v.shape))
        self._status = cp.OPTIMAL_INACCURATE
    monkeypatch.setattr(cp.Problem, "solve", inaccurate)
    monkeypatch.setattr(cp.Problem, "status", property(lambda self: self._status))
    # the direct certificate programs: "almost solved", a garbage point
    fake_clarabel(monkeypatch, "AlmostSolved", garbage=True)
    with pytest.raises(SolverError, match="fails re-verification"):
        common_P(hom, fallback="raise")
    r = common_P(hom)  # never reported: the verified start is used
    assert r.design.data["lmi_steps"] == 0 and r.J <= r.gamma
    # the a-priori certificate's proofs refuse the garbage too
    r = design(hom, "certified", refine=False)
    assert r.design.data["source"] == "common-P" and r.J <= r.gamma


def test_solve_helper_passes_on_good_problems():
    import cvxpy as cp
    x = cp.Variable()
    prob = cp.Problem(cp.Minimize(x), [x >= 1])
    assert solve(prob, SolverSettings(), "toy") == "optimal"
    prob = cp.Problem(cp.Minimize(x), [x >= 1, x <= 0])
    with pytest.raises(SolverError, match="infeasible"):
        solve(prob, SolverSettings(), "toy")


def test_scs_cross_check(hom):
    """Another conic solver reaches the same certified bound (a check that
    the Clarabel result is not an artefact)."""
    import cvxpy as cp
    if "SCS" not in cp.installed_solvers():
        pytest.skip("SCS not installed")
    a = common_P(hom, max_alternations=1)
    b = common_P(hom, solver="SCS", tol_feas=1e-6, max_alternations=1)
    assert b.status == "certified" and b.J < b.gamma
    assert b.design.data["solver_statuses"][0] in ("optimal", "optimal_inaccurate")
    # the first P step is one convex problem: both solvers agree on it
    assert b.design.bounds["first_step"] == pytest.approx(
        a.design.bounds["first_step"], rel=0.01)


def test_comparison_views(hom_cmp, monkeypatch):
    text = hom_cmp.table()
    assert "J / LB" in text and "lower bound" in text
    html = hom_cmp._repr_html_()
    assert html.startswith("<table>") and "certified" in html
    recs = hom_cmp.records()
    assert [r["method"] for r in recs] == ["riccati", "lmi", "lmi-free", "certified",
                                           "li2017", "descent"]
    assert all(r["J_over_lower_bound"] >= 1 - 1e-9 for r in recs)
    with pytest.raises(ParameterError, match="no row for method"):
        hom_cmp["no-such-method"]
    import builtins
    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas":
            raise ImportError("no pandas here")
        return real_import(name, *args, **kwargs)
    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match="needs pandas"):
        hom_cmp.to_frame()


def test_to_frame_with_pandas(hom_cmp):
    pd = pytest.importorskip("pandas")
    df = hom_cmp.to_frame()
    assert isinstance(df, pd.DataFrame) and df.loc["certified", "status"] == "certified"


def fragile_problem():
    """An unstable mode barely seen by C1 (1e-5; 1e-4 re-verifies since the
    Riccati solutions are Newton-refined): the paper's recipe with
    delta = eta = 1e-3 cannot be re-verified in double precision."""
    return h2lmi.problem_from_dict({
        "kind": "homogeneous",
        "agent": {"A": [[1, 0], [0, -1]], "B": [[1], [1]], "E": [[1, 0], [0, 0]],
                  "C1": [[1e-5, 1]], "D1": [[0, 1]], "C2": [[1, 0], [0, 0]],
                  "D2": [[0], [1]]},
        "graph": {"followers": 1, "leaders": 1, "edges": [[2, 1]]}})


def test_start_ladder_rescues_an_unverifiable_recipe():
    p = fragile_problem()
    with pytest.raises(CertificateError):
        design(p, "riccati")
    for m in ("lmi", "lmi-free"):
        r = design(p, m)
        assert r.design.data["start_delta"] > 1e-3  # a larger delta was needed
        assert r.design.certificate.passed and np.isfinite(r.J)
    assert design(p, "certified").status == "certified"


def test_tolerances_are_refused_where_they_would_be_dropped():
    """A solver whose options h2lmi does not translate runs with its own
    tolerances: a changed tolerance is refused by name instead of dropped
    without a word (as cvxpy refuses unknown settings), the defaults are
    accepted and its ladder has no tighter-tolerance rung; SCS gets them
    translated."""
    import cvxpy as cp

    from h2lmi.linalg.sdp import TRANSLATED_SOLVERS
    other = sorted(set(cp.installed_solvers()) - set(TRANSLATED_SOLVERS))
    if not other:
        pytest.skip("no installed cvxpy solver without translated options")
    with pytest.raises(ParameterError, match=f"tol_feas, max_iter: .*{other[0]}"):
        SolverSettings(solver=other[0], tol_feas=1e-6, max_iter=50)
    st = SolverSettings(solver=other[0])
    assert st.solver_options() == {}
    assert not any("tolerances" in r[0] for r in st.ladder())
    assert SolverSettings(solver="SCS", tol_feas=1e-6).solver_options()["eps"] == 1e-6


def test_solver_settings_validation():
    with pytest.raises(ParameterError, match="fallback"):
        SolverSettings(fallback="ignore")
    with pytest.raises(ParameterError, match="tol_feas"):
        SolverSettings(tol_feas=-1)
    with pytest.raises(ParameterError, match="max_alternations"):
        SolverSettings(max_alternations=0)
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ParameterError, match="solver_threads"):
            SolverSettings(solver_threads=bad)
    assert SolverSettings().solver_options()["max_threads"] == 1
    labels = [r[0] for r in SolverSettings().ladder()]
    assert labels[0] == "clarabel" and labels[-1] == "feasibility below the bound"
    assert len(SolverSettings(retry=False).ladder()) == 1


def test_robustness_benchmark_small():
    from benchmarks import lmi_robustness
    # certified without its descent refinement (the full suite runs it)
    s = lmi_robustness.run(count=4, out=lambda *a: None,
                           options={"certified": {"refine": False}})
    assert s["wrong_numbers"] == []
    for v in s["methods"].values():
        assert v["ok"] + v["errors"] == 4
        assert v["success_rate"] >= 0.75


@pytest.mark.slow
def test_robustness_benchmark_full():
    """The robustness suite (benchmarks/lmi_robustness.py): 500 instances;
    >= 99% success, no wrong numbers."""
    from benchmarks import lmi_robustness
    s = lmi_robustness.run(count=500)
    assert s["wrong_numbers"] == []
    for v in s["methods"].values():
        assert v["success_rate"] >= 0.99


def test_a_solver_panic_is_a_solver_error(monkeypatch):
    """Clarabel reports internal failures as pyo3's PanicException, a
    BaseException; it must become a SolverError (the ladder goes on)."""
    import cvxpy as cp

    from h2lmi.errors import SolverError
    from h2lmi.linalg.sdp import SolverSettings, solve

    panic = type("PanicException", (BaseException,), {})

    def boom(self, *a, **k):
        raise panic("Eigval error: Eigen(1)")
    monkeypatch.setattr(cp.Problem, "solve", boom)
    x = cp.Variable()
    with pytest.raises(SolverError, match="panicked"):
        solve(cp.Problem(cp.Minimize(x), [x >= 1]), SolverSettings(), "test")


class _LadderStub:
    """Stands in for an Alternation in its feasibility rung: ``outcomes``
    maps a level to what one solve there returns (``(value, status)``)."""

    def __init__(self, outcomes):
        from h2lmi.methods.alternation import Alternation
        self.outcomes, self.levels, self.current = outcomes, [], None
        self._skip_demanding_levels = Alternation._skip_demanding_levels

    @staticmethod
    def build(factor, frac):
        return frac         # the "program" is its level

    def _try(self, tag, st, step, program, candidate, track, tries):
        self.levels.append(program)
        tries.append(tag)
        return self.outcomes.get(program, (None, None))


@pytest.mark.parametrize("outcomes,levels,value", [
    # the least demanding level infeasible: nothing more demanding is tried
    ({0.01: (None, "infeasible_inaccurate")}, [0.01], None),
    ({0.01: (None, "infeasible")}, [0.01], None),
    # a solver failure, or a solution that does not verify: no more
    # demanding level verified after one in the measurements
    # (benchmarks/lmi_ladder.py --outcomes), so they are skipped too
    ({0.01: (None, "failed")}, [0.01], None),
    ({0.01: (None, None)}, [0.01], None),
    # the most demanding verified level wins, as before the probe
    ({0.01: ("1%", None), 0.2: ("20%", None)}, [0.01, 0.5, 0.2], "20%"),
    ({0.01: ("1%", None)}, [0.01, 0.5, 0.2, 0.05], "1%"),
])
def test_feasibility_rung_probes_the_least_demanding_level_first(outcomes, levels,
                                                                 value):
    from h2lmi.methods.alternation import Alternation
    stub, tries = _LadderStub(outcomes), []
    got = Alternation._feasibility_rung(stub, "feasibility", None, "P step",
                                        stub.build, 10.0, None, None, tries)
    assert got == value and stub.levels == levels
    assert ("skipped" in tries[-1]) == (levels == [0.01])


class _RungStub:
    """Stands in for an Alternation in its ladder: the first rung's solve
    ends as ``first`` (``"failed"``: the solver failed outright; ``None``:
    a solution that does not verify), every other one unverified; the
    agent has ``n`` states."""

    def __init__(self, first, n=2):
        from types import SimpleNamespace

        from h2lmi.methods.alternation import Alternation
        self.settings, self.first, self.solved = SolverSettings(), first, []
        self.agent = SimpleNamespace(n=n)
        self._ladder = Alternation._ladder.__get__(self)

    def _try(self, tag, st, step, prob, candidate, track, tries):
        self.solved.append(tag)
        tries.append(f"{tag}: tried")
        return None, (self.first if len(self.solved) == 1 else None)

    def _feasibility_rung(self, rung, st, step, build, factor, candidate, track,
                          tries):
        self.solved.append(rung)
        return None


@pytest.mark.parametrize("first", ["failed", None])
def test_ladder_skips_the_retry_rungs_after_a_solver_failure(first):
    """After the solver failed outright on the first rung, the tighter
    tolerances and margins x10 are skipped (logged), margins x100, SCS (while
    the design has no verified step) and the feasibility rung still run;
    after an unverified solution every rung runs."""
    from types import SimpleNamespace
    stub = _RungStub(first)
    track = SimpleNamespace(steps=[None], log=[])
    got = stub._ladder("P 1", "P step", lambda factor, frac: None, None, track)
    labels = [r[0] for r in SolverSettings().ladder()]
    assert got is None
    if first == "failed":
        assert stub.solved == [x for x in labels
                               if x not in (labels[1], "margins x10")]
        assert "tolerances 1e-10" in labels[1]
        assert track.log[0].count("skipped (the solver failed on the first rung)") \
            == 2
    else:
        assert stub.solved == labels and "skipped" not in track.log[0]


@pytest.mark.parametrize("n", [3, 4])
def test_ladder_tries_scs_only_for_small_agents(n):
    """The SCS rescue rung runs for agents with at most SCS_RESCUE_MAX_N = 3
    states (it verified 7 of 46 steps there and none of 178 at n = 4..12:
    benchmarks/lmi_ladder.py --scs-size); above, it is skipped and logged,
    and every other rung runs."""
    from types import SimpleNamespace

    from h2lmi.methods.alternation import SCS_RESCUE_MAX_N
    assert SCS_RESCUE_MAX_N == 3
    stub = _RungStub(None, n=n)
    track = SimpleNamespace(steps=[None], log=[])
    stub._ladder("P 1", "P step", lambda factor, frac: None, None, track)
    labels = [r[0] for r in SolverSettings().ladder()]
    assert "scs" in labels
    if n <= SCS_RESCUE_MAX_N:
        assert stub.solved == labels
    else:
        assert stub.solved == [x for x in labels if x != "scs"]
        assert f"scs: skipped (n = {n} > 3" in track.log[0]


def test_q_step_margin_is_one_reverification_can_confirm(monkeypatch):
    """Instance 65 of the robustness suite (J about 9e10): the terms of its
    filter inequality nearly cancel, so a Q step on the boundary of the
    margin ``rel_margin * ||inequality||`` fails re-verification (100 n eps
    times the terms' norms) on every rung and no LMI step verifies; with the
    margin at least VERIFIABLE_MARGIN times what re-verification demands,
    the first Q step verifies and lowers the bound. Both designs are
    certified by the same floating-point checks."""
    from benchmarks.lmi_robustness import instance
    from h2lmi.methods import alternation

    p = instance(65)
    floor = design(p, "lmi")
    assert floor.design.data["lmi_steps"] >= 1
    assert floor.design.data["ladder_log"][1].startswith("Q 1: clarabel: verified")
    monkeypatch.setattr(alternation, "VERIFIABLE_MARGIN", 0.0)
    plain = design(p, "lmi")
    assert plain.design.data["lmi_steps"] == 0
    assert floor.gamma < plain.gamma and floor.J <= floor.gamma
    assert floor.status == plain.status == "claimed"
