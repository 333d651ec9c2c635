"""A-priori (spectrum-dependent) certificates and the redesigned ``certified``
method (docs/theory.md section 9).

Expected numbers: the paper's example (its lower bound and the exact J
come from independent computations in tests/test_mathnotes.py and
tests/test_h2.py), python-control / 40-digit references for J, and
invariants (lower bound <= J <= certified gamma) on random instances."""

import json
import types

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares
from scipy.stats import ortho_group

import h2lmi
from h2lmi import Graph, HomogeneousProblem, design, h2_cost, lower_bound
from h2lmi.cli import main
from h2lmi.errors import ParameterError, ShapeError
from h2lmi.evaluate.apriori import Spectrum, a_priori_certificate
from h2lmi.evaluate.lukacs import lukacs_coefficients, project_grams, prove_positive
from h2lmi.evaluate.reference import mp_cost

from .reference_values import REFS, approx
from .strategies import families_instance, homogeneous_problems, moderate


def _assert_not_below_J(problem, gamma, F, G):
    """gamma >= J, with 40-digit arithmetic arbitrating near-ties."""
    J = h2_cost(problem, F, G).J
    if gamma < J * (1 + 1e-8):
        J = mp_cost(problem, F, G, dps=40)
    assert gamma >= J


# ------------------------------------------------------- paper's example
@pytest.fixture(scope="module")
def hom_certified(hom):
    return design(hom, "certified")


def test_paper_example_certified_within_two_percent(hom, hom_certified):
    """Issue target: gamma <= 3.00 (the common-P bound was 15.69),
    re-verified, gamma >= J, J <= 1.02 x the lower bound 2.9427."""
    r = hom_certified
    lb = lower_bound(hom)
    assert r.status == "certified" and r.design.certificate.passed
    assert r.J <= r.gamma <= 3.00
    assert r.J <= 1.02 * lb
    _assert_not_below_J(hom, r.gamma, r.F, r.G)
    d = r.design.data
    assert d["a_priori"]["status"] == "certified"
    assert d["a_priori"]["M"] == 6
    assert d["a_priori"]["moments"] == [6, 21, 91, 432, 2159]


def test_paper_example_kalman_design_numbers(hom):
    """Without refinement: the Kalman-type G with the best common F
    (J = 2.97406, 1.07 % above the lower bound) and its certificate at
    degree 3, 2.97421 (the prototype numbers of the issue)."""
    r = design(hom, "certified", refine=False)
    assert r.design.data["source"] == "kalman"
    assert r.J == approx(REFS["hom.common_F_kalman.J"])
    assert r.J <= r.gamma <= r.J * (1 + 1e-4)
    assert r.gamma == approx(REFS["hom.common_F_kalman.a_priori"])


def test_riccati_gains_a_priori_within_fifteen_percent(hom):
    """The paper's recipe claims 288.26 (26.5 x J). The valid reduction
    certifies 1.104 x J at degree 3, the full mode system 1.0001 x J."""
    r = design(hom, "riccati")
    red = a_priori_certificate(hom, r.F, r.G, degree=3, form="reduction")
    assert red.certified and r.J <= red.gamma <= 1.15 * r.J
    assert red.gamma / r.J == approx(REFS["hom.riccati.a_priori_over_J"])
    auto = a_priori_certificate(hom, r.F, r.G, degree=3)
    assert auto.certified and r.J <= auto.gamma <= 1.001 * r.J
    assert auto.terms["form"] == "full"


def test_degree_zero_is_the_common_P_bound(hom):
    """Degree 0 is one common P: the reduction then gives the common-P
    valid bound of the riccati gains (7.92 x J in the issue's prototype)."""
    r = design(hom, "riccati")
    c = a_priori_certificate(hom, r.F, r.G, degree=0, form="reduction")
    assert c.certified and c.gamma / r.J == approx(REFS["hom.riccati.common_P_over_J"])


def test_certificate_needs_no_eigenvalues(hom, monkeypatch):
    """Only M, l_1, l_M and tr(L1^k) enter: with the eigenvalues hidden the
    bound is the same."""
    r = design(hom, "riccati")
    with_eigs = a_priori_certificate(hom, r.F, r.G, degree=2)
    sp = Spectrum.of(hom.graph, eigenvalues=False)
    assert sp.eigenvalues is None
    without = a_priori_certificate(hom, r.F, r.G, degree=2, graphs=[sp])
    assert without.gamma == pytest.approx(with_eigs.gamma, rel=1e-6)


def test_descent_gains_do_not_fit_the_reduction(hom):
    d = design(hom, "descent")
    c = a_priori_certificate(hom, d.F, d.G, form="reduction")
    # C1 is 1 x 3, so C1 G R1 is symmetric for any G: the reduction is
    # tried, but no Qt with Qt C1^T = -G R1 satisfies its filter inequality
    assert c.status in ("not-applicable", "failed") and c.gamma is None
    assert "Qt" in c.reason
    full = a_priori_certificate(hom, d.F, d.G, form="full")
    assert full.certified
    _assert_not_below_J(hom, full.gamma, d.F, d.G)


# --------------------------------------- graphs that share the moments
def _cluster_spectra(M=8, seed=3):
    """Two different spectra with the same M, l_1, l_M and tr(L1^k), k<=4:
    l_1 = 1 and the rest near 3, so that L1 = l_1 11^T / M + V diag V^T
    (V orthonormal, orthogonal to 1) is a valid follower Laplacian (row
    sums l_1 > 0, negative off-diagonal entries)."""
    rng = np.random.default_rng(seed)
    base = np.concatenate([[1.0], 3 + 0.02 * np.sort(rng.standard_normal(M - 1))])
    base[-1] = base[-2] + 0.03
    mom = [np.sum(base**k) for k in range(1, 5)]

    def other(start):
        def res(x):
            lam = np.concatenate([[base[0]], x, [base[-1]]])
            return [np.sum(lam**k) - m for k, m in zip(range(1, 5), mom)]
        sol = least_squares(res, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        return np.concatenate([[base[0]], np.sort(sol.x), [base[-1]]])

    alt = other(base[1:-1] + 0.004 * rng.standard_normal(M - 2))
    return base, alt


def _laplacian(lam, seed):
    M = lam.size
    Q = ortho_group.rvs(M, random_state=seed)
    Q[:, 0] = 1 / np.sqrt(M)
    Q, _ = np.linalg.qr(Q)
    Q[:, 0] = np.abs(Q[:, 0])
    L = (Q * lam) @ Q.T
    return Graph.from_blocks((L + L.T) / 2)


def test_one_certificate_holds_for_every_graph_sharing_the_moments(hom):
    lam_a, lam_b = _cluster_spectra()
    assert np.max(np.abs(lam_a - lam_b)) > 1e-3           # different spectra
    graphs = [_laplacian(lam_a, 1), _laplacian(lam_a, 2), _laplacian(lam_b, 3)]
    ref = graphs[0].moments()
    for g in graphs:
        assert np.allclose(g.moments(), ref, rtol=1e-12)
        assert g.lambda_min == pytest.approx(1.0, rel=1e-12)
    problems = [HomogeneousProblem(hom.agent, g) for g in graphs]
    r = design(problems[0], "riccati")
    cert = a_priori_certificate(problems[0], r.F, r.G, degree=3)
    assert cert.certified
    # different matrices, not a relabelling of one graph
    assert not np.allclose(np.sort(graphs[2].L1.toarray().ravel()),
                           np.sort(graphs[0].L1.toarray().ravel()), atol=1e-6)
    # each graph's exact J is below the one certificate; computed from
    # any of the graphs (whose M, l_1, l_M and moments agree to rounding),
    # the certificate bounds every graph's J too. Its value is the same to
    # within the solver path (the margin ladder can stop at a different
    # rung on data that differ in the last bit: measured 0.6 %)
    Js = [h2_cost(p, r.F, r.G).J for p in problems]
    assert max(Js) <= cert.gamma
    for p in problems:
        other = a_priori_certificate(p, r.F, r.G, degree=3)
        assert other.certified and max(Js) <= other.gamma
        assert other.gamma == pytest.approx(cert.gamma, rel=2e-2)


def test_switching_topologies_worst_case(hom):
    """A family of graphs of different sizes: one P(l) on the hull of their
    spectra, gamma the worst graph's bound, above every graph's J."""
    from h2lmi.model.generate import random_graph
    graphs = [hom.graph] + [random_graph(s, followers=M, leaders=2)
                            for s, M in ((1, 5), (2, 9))]
    r = design(hom, "riccati")
    cert = a_priori_certificate(hom, r.F, r.G, degree=2, graphs=graphs)
    assert cert.certified and len(cert.spectra) == 3
    assert cert.gamma == pytest.approx(max(cert.terms["per_graph"]))
    for g in graphs:
        p = HomogeneousProblem(hom.agent, g)
        assert h2_cost(p, r.F, r.G).J <= cert.gamma
    fam = design(hom, "certified", graphs=graphs, refine=False)
    assert fam.status == "certified" and fam.design.data["graphs"] == 3
    for g in graphs:
        p = HomogeneousProblem(hom.agent, g)
        _assert_not_below_J(p, fam.gamma, fam.F, fam.G)


# ----------------------------------------------------------- invariants
@settings(max_examples=12)
@given(homogeneous_problems(max_followers=6))
def test_lower_bound_le_J_le_certified_gamma(problem):
    try:
        r = design(problem, "certified", refine=False)
        lb = lower_bound(problem)
    except h2lmi.errors.NumericalError:
        assume(False)
    assume(moderate(r.F, r.G, limit=1e3))
    assert r.status == "certified"
    assert lb <= r.J * (1 + 1e-9)
    _assert_not_below_J(problem, r.gamma, r.F, r.G)


@settings(max_examples=10)
@given(homogeneous_problems(max_followers=6))
def test_a_priori_of_riccati_gains_never_below_J(problem):
    try:
        r = design(problem, "riccati")
    except h2lmi.errors.NumericalError:
        assume(False)
    c = a_priori_certificate(problem, r.F, r.G, degree=2)
    assume(c.certified)
    _assert_not_below_J(problem, c.gamma, r.F, r.G)


# --------------------------------------------------------- verification
def test_prove_positive_refuses_an_indefinite_polynomial():
    """A test of the proof itself: a certified Lukacs form proves, the same
    coefficients shifted by -2 mu I are refused."""
    n, a, b = 2, 0.3, 1.0
    rng = np.random.default_rng(1)
    grams = []
    for s in (1, 1):
        X = rng.standard_normal((n * (s + 1), n * (s + 1)))
        grams.append(X @ X.T + 0.1 * np.eye(n * (s + 1)))
    coeffs = lukacs_coefficients(grams, 3, n, a, b)
    ok, mu, res = prove_positive(coeffs, grams, a, b)
    scale = max(np.linalg.norm(c) for c in coeffs)
    assert ok and mu > 0 and res < 1e-11 * scale
    bad = [np.asarray(c, float) for c in coeffs]
    bad[0] = bad[0] - 2 * (mu + 5) * np.eye(n)    # N(t) shifted down
    ok2, *_ = prove_positive(bad, project_grams(bad, grams, a, b), a, b)
    assert not ok2


def test_lowest_limits_the_degree_fallbacks(hom, monkeypatch):
    """When every proof fails, degree 3 falls back to 2 and 1; ``lowest``
    stops the fallbacks there (``certified`` passes it so as not to repeat
    degrees it has just tried on the same gains)."""
    import h2lmi.evaluate.apriori as ap
    from h2lmi.errors import CertificateError
    r = design(hom, "riccati")
    tried = []

    def failing(fam, spectra, d, q, settings):
        tried.append(d)
        raise CertificateError("refused by the test")
    monkeypatch.setattr(ap, "_control_part", failing)
    for lowest, expected in ((None, [3, 2, 1]), (2, [3, 2]), (3, [3]), (4, [3])):
        tried.clear()
        c = a_priori_certificate(hom, r.F, r.G, degree=3, form="full", lowest=lowest)
        assert not c.certified and c.status == "failed"
        assert tried == expected
    with pytest.raises(ParameterError, match="lowest"):
        a_priori_certificate(hom, r.F, r.G, lowest=-1)


def test_certified_at_the_highest_degree(hom):
    """degree=4 in certified: the refinement's retry at degree 4 is skipped
    (it has just been tried), and the bound is still verified and >= J."""
    d = design(hom, "certified", degree=4)
    assert d.design.bound == "certified" and d.J <= d.gamma <= 3.0


def test_descent_route_on_an_instance_far_from_the_lower_bound():
    """Families instance 24 (n = 4, a 13-follower star): the recipe's gains
    certify 20.5 x the lower bound and no refinement certifies; descent's
    own schedule, certified in the full form, 1.57 x (its J 1.43 x; 1.86 x
    when descent's lmi-free start came from the cvxpy models). The
    certified gamma is above J, and J agrees with 40-digit arithmetic
    (5e-14 relative) and with python-control's full error system to its
    accuracy on this J of 2.2e10 (2.5e-8)."""
    from h2lmi.evaluate.reference import mp_cost

    p = families_instance(24)
    d = design(p, "certified")
    lb = lower_bound(p)
    full = h2_cost(p, d.F, d.G, method="full")
    assert d.design.data.source == "descent"
    assert abs(float(mp_cost(p, d.F, d.G)) - d.J) <= 1e-12 * d.J
    assert abs(full.J - d.J) <= 1e-7 * d.J
    assert lb <= d.J <= d.gamma <= 2 * lb
    assert d.design.bounds["a_priori_riccati"] > 10 * lb


def test_refine_above_searches_more():
    """Families instance 20: refine_above = 1.05 makes certified try more
    candidates than the default 2 (descent's schedule among them), so its
    bound is never higher, and here lower than the default's. Both bounds
    are certified and at least J, and J agrees with python-control's full
    error system. Which candidate wins, and by how much, depends on the
    machine (default 1.2085 / 1.0920 / 1.0874 x the lower bound, with 1.05
    1.0101 / 1.0480 / 1.0098: the benchmark's machine, an AMD EPYC with
    OpenBLAS's Haswell and with its Prescott kernels), so only the order
    and a bound of 1.1 x are asserted."""
    p = families_instance(20)
    lb = lower_bound(p)
    default = design(p, "certified")
    wide = design(p, "certified", refine_above=1.05)
    assert set(default.design.bounds) < set(wide.design.bounds)
    assert wide.gamma <= default.gamma and wide.gamma <= 1.1 * lb
    for d in (default, wide):
        assert d.status == "certified" and lb <= d.J <= d.gamma
        # J to its own estimate of 40-digit arithmetic; python-control's
        # dense evaluation of the full system loses digits on these
        # high-gain designs (7.5e-7 relative with the Prescott kernels)
        assert abs(mp_cost(p, d.F, d.G, dps=40) - d.J) <= d.cost.rel_error * d.J
        assert abs(h2_cost(p, d.F, d.G, method="full").J - d.J) <= 1e-6 * d.J


@pytest.mark.parametrize("value", [0, -1.0, "x", True, float("nan")])
def test_refine_above_must_be_positive(hom, value):
    with pytest.raises(ParameterError, match="refine_above"):
        design(hom, "certified", refine_above=value)


def test_interval_margin_when_the_interval_stable_gains_do_not_certify():
    """Families instance 33 (n = 4, a 12-follower grid): the refinement's
    gains leave A + l B F unstable between the eigenvalues, the
    interval-stable descent's end on the stability boundary (no certificate
    exists there), and the descent with a stability margin on the interval
    certifies 1.30 x the lower bound (the recipe's gains: 24 x)."""
    p = families_instance(33)
    d = design(p, "certified")
    lb = lower_bound(p)
    tried = d.design.data.tried
    # the interval-stable descent without the margin failed to certify; no
    # failure with it
    assert any(t.startswith("refined, cap 1e+03, interval-stable descent, degree")
               and "failed" in t for t in tried)
    assert not any("margin" in t for t in tried)
    assert d.design.data.source == "refined"
    assert lb <= d.J <= d.gamma <= 1.5 * lb
    assert abs(h2_cost(p, d.F, d.G, method="full").J - d.J) <= 1e-8 * d.J


@settings(max_examples=40)
@given(st.integers(0, 2**32 - 1), st.integers(1, 300), st.integers(1, 5),
       st.sampled_from([1, 7, 64, 1000]))
def test_all_hurwitz_is_hurwitz_all(seed, K, n, chunk):
    """The chunked, early-stopping test answers as the whole stack's
    hurwitz(...).all(), with stable, unstable and near-boundary matrices (a
    shift puts one matrix's abscissa within 1e-13 of the threshold) at random
    places, for any chunk size."""
    from h2lmi.linalg.checks import STABILITY_RTOL, all_hurwitz, hurwitz
    from h2lmi.linalg.checks import spectral_abscissa as sa
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((K, n, n)) - 3.0 * np.eye(n)
    kind = rng.integers(0, 3)
    if kind == 1:                                   # one unstable matrix
        A[rng.integers(K)] += 10 * np.eye(n)
    elif kind == 2:                                 # one at the threshold
        k = rng.integers(K)
        A[k] -= (sa(A[k]) + STABILITY_RTOL * (1 + np.linalg.norm(A[k]))
                 + rng.choice([-1e-13, 1e-13])) * np.eye(n)
    assert all_hurwitz(A, chunk=chunk) == bool(hurwitz(A).all())
    assert all_hurwitz(A, rtol=1e-3, chunk=chunk) == bool(hurwitz(A, rtol=1e-3).all())


def test_stable_on_interval_margin():
    """A scalar agent x' = x + l u with F = -1/l0: A + l B F = 1 - l / l0 is
    stable exactly for l > l0; a margin asks 1 - l / l0 < -margin (1 + |1 -
    l / l0|)."""
    from h2lmi.evaluate.mode_family import stable_on_interval
    agent = types.SimpleNamespace(A=np.array([[1.0]]), B=np.array([[1.0]]))
    F = np.array([[-1.0 / 0.5]])                      # stable for l > 0.5
    assert stable_on_interval(agent, F, 0.51, 2.0)
    assert not stable_on_interval(agent, F, 0.49, 2.0)
    # at l = 0.51: 1 - 1.02 = -0.02 against -0.1 (1 + 0.02)
    assert not stable_on_interval(agent, F, 0.51, 2.0, margin=0.1)
    assert stable_on_interval(agent, F, 0.6, 2.0, margin=0.1)


def test_bad_input():
    p = h2lmi.builtin_problem("paper-homogeneous")
    r = design(p, "riccati")
    with pytest.raises(ShapeError):
        a_priori_certificate(p, r.F.T, r.G)
    with pytest.raises(ParameterError, match="degree"):
        a_priori_certificate(p, r.F, r.G, degree=-1)
    with pytest.raises(ParameterError, match="degree"):
        a_priori_certificate(p, r.F, r.G, degree=5)
    with pytest.raises(ParameterError, match="form"):
        a_priori_certificate(p, r.F, r.G, form="nosuch")
    with pytest.raises(ParameterError, match="Homogeneous"):
        a_priori_certificate(h2lmi.builtin_problem("paper-heterogeneous"), r.F, r.G)
    unstable = a_priori_certificate(p, -r.F, r.G)
    assert unstable.status == "not-applicable" and "Hurwitz" in unstable.reason


# ----------------------------------------------------------------- CLI
def _run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_certify_cli(tmp_path, capsys):
    gains = tmp_path / "gains.json"
    assert _run(["tune", "--method", "riccati", "-o", str(gains)], capsys)[0] == 0
    rc, out, err = _run(["certify", "--gains", str(gains), "--exact", "--json"],
                        capsys)
    assert rc == 0 and err == ""
    doc = json.loads(out)
    for key in ("a_priori_gamma", "degree", "status", "lambda_min", "lambda_max",
                "moments", "seconds", "J"):
        assert key in doc
    assert doc["status"] == "certified" and doc["J"] <= doc["a_priori_gamma"]
    assert doc["a_priori_gamma"] <= 1.15 * doc["J"]
    rc, out, _ = _run(["certify", "--gains", str(gains), "--degree", "1"], capsys)
    assert rc == 0 and "a-priori gamma" in out


@pytest.mark.parametrize("case, fragment", [
    ("shape", "must have 3 columns"),
    ("degree", "degree"),
    ("unstable", "do not stabilize"),
    ("notjson", "invalid JSON"),
    ("nogains", "'F' and 'G'"),
])
def test_certify_cli_bad_input(tmp_path, capsys, case, fragment):
    gains = tmp_path / "gains.json"
    assert _run(["tune", "--method", "riccati", "-o", str(gains)], capsys)[0] == 0
    doc = json.loads(gains.read_text())
    argv = ["certify", "--gains", str(gains)]
    if case == "shape":
        doc["F"] = [row + [0.0] for row in doc["F"]]
    elif case == "degree":
        argv += ["--degree", "-1"]
    elif case == "unstable":
        doc["F"] = [[-v for v in row] for row in doc["F"]]
    elif case == "nogains":
        doc = {"kind": "homogeneous"}
    gains.write_text("{not json" if case == "notjson" else json.dumps(doc))
    rc, out, err = _run(argv, capsys)
    assert rc == 2 and out == "" and fragment in err and err.count("\n") == 1


# ------------------------------------------------- enclosures of spectra
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), M=st.integers(2, 60),
       family=st.sampled_from(["tree", "ring", "grid", "star", "erdos-renyi"]),
       shift=st.floats(0.0, 1.2))
def test_inertia_counts_agree_with_numpy(seed, M, family, shift):
    """eigenvalues_below (signs of sparse LDL^T pivots) against numpy's
    dense spectrum, at points away from the eigenvalues."""
    from h2lmi.linalg.spectrum import eigenvalues_below
    from h2lmi.model.generate import random_graph
    g = random_graph(seed, followers=M, leaders=2, family=family)
    lam = np.linalg.eigvalsh(g.L1.toarray())
    sigma = shift * lam[-1]
    assume(np.min(np.abs(lam - sigma)) > 1e-6 * lam[-1])
    count = eigenvalues_below(g.L1, sigma)
    assert count is None or count == int(np.sum(lam < sigma))


def test_enclosure_proved_by_inertia_contains_the_spectrum():
    """A near-tree of 3000 followers (above the dense limit): l_1, l_M by
    Lanczos / shift-invert, proved by inertia, and numpy's dense spectrum
    inside; a dense-ish graph gets the labelled Lanczos enclosure."""
    from h2lmi.model.generate import random_graph
    g = random_graph(4, followers=3000, leaders=3, family="tree",
                     extra_edges=3e-5)
    s = Spectrum.of(g, eigenvalues=False)
    lam = np.linalg.eigvalsh(g.L1.toarray())
    assert s.enclosure == "inertia"
    assert s.lambda_min <= lam[0] and lam[-1] <= s.lambda_max
    assert s.lambda_min == pytest.approx(lam[0], rel=1e-5)   # slack 64 M eps l_M
    assert s.lambda_max == pytest.approx(lam[-1], rel=1e-6)
    dense = random_graph(4, followers=400, leaders=3, family="erdos-renyi", p=0.3)
    assert Spectrum.of(dense, eigenvalues=False).enclosure == "lanczos"
    assert Spectrum.of(dense).enclosure == "eigenvalues"
