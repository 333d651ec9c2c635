"""Method ``certified`` (homogeneous): the best a-priori certified bound.

Three steps (docs/theory.md, "Mode-dependent certificates"):

1. ``G`` is the observer gain of the filter Riccati equation with a small
   regularisation, ``A Qe + Qe A^T - Qe C1^T R1^-1 C1 Qe + E E^T + eta I = 0``,
   ``G = -Qe C1^T R1^-1``: then ``Qt = Qe`` satisfies the filter inequality
   of the reduction strictly (by ``eta I``) and ``Qt C1^T = -G R1`` holds by
   construction; with ``eta -> 0`` this is the Kalman gain, for which the
   reduction with exact per-mode Gramians equals ``J``.
2. ``F`` minimises the reduction's exact value
   ``f(F) = sum_i l_i^4 tr(G R1 G^T P_i(F))`` (``P_i`` the observability
   Gramian of mode ``i``), by BFGS with the adjoint gradient
   ``sum_i l_i^4 (2 l_i B^T P_i X_i + 2 R2 F X_i)`` (``X_i`` the dual
   Gramian of ``G R1 G^T``): two ``n x n`` Lyapunov solves per mode, batched.
   Graphs too large for all eigenvalues use a two-node Gauss rule built
   from the moments ``tr(L1^k)``, ``k <= 3``.
3. :func:`h2lmi.evaluate.apriori.a_priori_certificate` certifies the gains with a
   mode-dependent ``P(l)`` of degree ``d``; ``gamma`` needs only ``M``,
   ``l_1``, ``l_M`` and ``tr(L1^k)``, ``k <= 4``.

Unless a candidate is already within :data:`TIGHT_RTOL` of the lower bound, the
gains of the paper's recipe (``riccati``) are certified too (on spread
spectra they can be far better than the Kalman structure) unless their
exact ``J`` is already above the best certified bound (no certificate of
them can be lower), and the best certified candidate is reported. When the
recipe's gains are the best so far, nothing verified, or the best bound is
more than ``refine_above`` (default :data:`RICCATI_REFINE`) times the lower
bound or :data:`RICCATI_REFINE` times the recipe gains' ``J``, descent from
them is tried too; when nothing verified at all, the common-``P`` LMI
alternation of :mod:`h2lmi.methods.lmi_designs` (``data["fallback"]`` says
why). When the best bound is still more than ``refine_above`` times the
lower bound (or nothing verified), method
``descent``'s own schedule from the Kalman-route, recipe and ``lmi-free``
gains is certified as one more candidate (``source = "descent"``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .._validation import positive_int, positive_scalar
from ..errors import (
    CertificateError,
    H2LMIError,
    NumericalError,
    ParameterError,
    RiccatiError,
)
from ..evaluate.apriori import DEFAULT_DEGREE, MAX_DEGREE, a_priori_certificate
from ..evaluate.enclosure import spectra_of
from ..evaluate.h2 import h2_cost
from ..evaluate.optimal import lower_bound
from ..linalg.sdp import SolverSettings
from ..model.graph import DENSE_EIG_LIMIT
from .descent_starts import riccati_starts
from .details import CertifiedDetails
from .lmi_designs import certified_common_P_design, lmi_free_homogeneous_design
from .reduction import (
    ETA_LADDER,
    KALMAN_GAIN_CAP,
    optimise_reduction,
    regularised_kalman_gain,
    spectral_nodes,
)
from .refinement import (
    TIGHT_RTOL,
    _descend_and_certify,
    _descent_label,
    _refined_candidate,
    _top_degree,
    _with_interval_fallback,
)
from .result import Design
from .riccati import paper_homogeneous_design

__all__ = ["certified_homogeneous_design"]


def _check_degree(degree):
    return positive_int("degree", degree, minimum=0, maximum=MAX_DEGREE)


def _kalman_candidate(problem, spectra, node_sets, degree, graphs, st, tried,
                      cap=KALMAN_GAIN_CAP):
    """Steps 1-3 with the regularisation ladder: ``(cert, F, G, info)`` or
    ``None``."""
    agent = problem.agent
    for eta_rel in ETA_LADDER:
        try:
            G, Qe = regularised_kalman_gain(agent, eta_rel)
        except RiccatiError as exc:
            tried.append(f"kalman, eta {eta_rel:.0e}: {exc}")
            continue
        gain_weight = (G @ agent.R1 @ G.T + (G @ agent.R1 @ G.T).T) / 2
        try:
            F, f, info = optimise_reduction(agent, gain_weight, node_sets, gain_cap=cap)
        except CertificateError as exc:
            tried.append(f"kalman, eta {eta_rel:.0e}: {exc}")
            continue
        info = dict(info, eta_rel=eta_rel, reduction_value=f + spectra[0].moments[2]
                    * float(np.trace(agent.C2 @ Qe @ agent.C2.T)))
        # with the Kalman-type G the reduction is exact up to the degree of
        # P(l), so the (costlier) full form cannot do better
        cert = a_priori_certificate(problem, F, G, degree=degree, graphs=graphs,
                                    form="reduction", Qt=Qe, settings=st)
        if cert.certified:
            return cert, F, G, info
        tried.append(f"kalman, eta {eta_rel:.0e}, degree {degree}: {cert.status}: "
                     f"{cert.reason}")
        # the gains are fine; only the certificate failed: later etas would
        # give nearly the same gains
        return None, F, G, info
    return None, None, None, None


#: The recipe's gains are refined by descent when the best certified bound
#: so far is above this times the lower bound or this times their exact J:
#: there the recipe's gains can lead far lower than the Kalman route's
#: (benchmarks/apriori_certificates.py).
RICCATI_REFINE = 2.0


@dataclass(frozen=True)
class _Options:
    """The options every candidate route shares; ``tried`` collects what
    failed, for the design's record; ``lower_bound`` (computed once, ``None``
    when unavailable or for graph families) decides when a candidate is
    near-optimal."""

    degree: int
    gain_cap: float
    maxiter: int
    settings: object
    tried: list
    lower_bound: float | None = None
    interval: tuple | None = None
    #: "far from optimal": the best bound above this times the lower bound
    refine_above: float = RICCATI_REFINE
    #: refinement results by refined gains: descents from different
    #: starts share the Riccati-scaled starts and can end at the same gains
    #: (certifying them twice costs seconds)
    refined: dict = field(default_factory=dict)
    #: the Kalman-route and recipe gains, as the routes computed them (the
    #: descent route starts from them)
    gains: dict = field(default_factory=dict)


def _riccati_gains(problem, tried):
    """The paper's recipe gains ``(F, G)`` (Theorem 8 with Remark 4), or
    ``None``."""
    try:
        d = paper_homogeneous_design(problem)
    except (RiccatiError, CertificateError, NumericalError) as exc:
        tried.append(f"riccati gains: {exc}")
        return None
    return np.asarray(d.F), np.asarray(d.G)


def _riccati_candidate(problem, F, G, degree, st, tried):
    """The certificate of the paper's recipe gains (its observer gain is
    regularised with ``E E^T / l_1^2``, its ``F`` scaled by ``c_p``: on
    spread spectra these gains can beat the Kalman structure by a wide
    margin, measured on the families spec)."""
    top = _top_degree(problem, degree)
    c = a_priori_certificate(problem, F, G, degree=top, settings=st)
    if not c.certified:
        tried.append(f"riccati gains, degree {top}: {c.status}: {c.reason}")
        return None
    return ("riccati", c, F, G)


def _exact_cost_or_none(problem, F, G):
    """The exact ``J`` of the gains when the graph is small enough for all
    eigenvalues (a screen: no certificate of the gains is below it)."""
    if problem.graph.n_followers > DENSE_EIG_LIMIT:
        return None
    try:
        cost = h2_cost(problem, F, G)
    except (NumericalError, CertificateError):
        return None
    return float(cost.J) if cost.stable else np.inf


def _lower_bound_or_none(problem):
    try:
        return lower_bound(problem)
    except (RiccatiError, NumericalError):
        return None


def _near_optimal(opts, cert):
    """True when ``cert`` is within :data:`TIGHT_RTOL` of the lower bound (no
    refinement can gain more than that)."""
    if cert is None or opts.lower_bound is None:
        return False
    return cert.gamma <= (1 + TIGHT_RTOL) * opts.lower_bound


def certified_homogeneous_design(problem, *, degree=DEFAULT_DEGREE, graphs=None,
                                 refine=True, gain_cap=1e3, maxiter=200,
                                 refine_above=RICCATI_REFINE, settings=None,
                                 **solver):
    """Method ``certified`` (homogeneous): see the module docstring.

    Parameters
    ----------
    problem : HomogeneousProblem
    degree : int
        Degree of the mode-dependent ``P(l)`` (0..4; 0 is one common ``P``).
    graphs : sequence of Graph, optional
        Design for a family of graphs (switching topologies): ``F`` minimises
        the sum of the reductions' costs, and ``gamma`` certifies the worst
        graph.
    refine : bool
        Also refine the Kalman-type gains by descent on the exact ``J``
        (``maxiter`` BFGS steps, gains below ``gain_cap``, then a tenth and a
        thirtieth of it until a certificate verifies) and certify the result
        in the full form (degrees ``degree`` and 4); the better certified
        bound is reported.
        On spread spectra the Kalman structure costs a lot (the best
        common ``F`` with the Kalman ``G`` can be several times the lower
        bound where descent's free ``G`` is near it).
        Not used for graph families.
    refine_above : float
        When the best certified bound so far is above this times the lower
        bound, the recipe's gains are refined as well and method
        ``descent``'s own schedule is certified as one more candidate
        (module docstring). Lower values search more: lower bounds on some
        instances, none higher, in about twice the time
        (benchmarks/certified_time.py ``--variants kron,refine-1.05``).
    settings : SolverSettings, optional
        Conic solver settings (also as keyword options, e.g. ``solver``).

    Returns
    -------
    Design
        ``bound = "certified"``; ``data`` has the ``a_priori`` certificate
        record (degree, form, spectrum numbers, terms), ``source``
        (``"kalman"``, ``"refined"``, ``"kalman-capped"``, ``"refined-capped"``,
        ``"riccati"``, ``"refined-riccati"`` or ``"descent"``),
        the candidates' bounds, the
        optimisation record and what was tried.
    """

    degree = _check_degree(degree)
    gain_cap = positive_scalar("gain_cap", gain_cap)
    maxiter = positive_int("maxiter", maxiter, minimum=0)
    refine_above = positive_scalar("refine_above", refine_above)
    if not isinstance(refine, bool):
        raise ParameterError(f"refine must be True or False, got {refine!r}")
    st = SolverSettings.from_options(settings, **solver)
    t0 = time.perf_counter()
    spectra = spectra_of(problem, graphs)
    tried = []
    opts = _Options(degree, gain_cap, maxiter, st, tried,
                    None if graphs is not None else _lower_bound_or_none(problem),
                    (min(s.lambda_min for s in spectra),
                     max(s.lambda_max for s in spectra)), refine_above)
    cands, info = _kalman_route(problem, spectra, graphs, refine, opts)
    if graphs is None and not _near_optimal(
            opts, min((c[1] for c in cands), key=lambda c: c.gamma,
                         default=None)):
        cands += _riccati_route(problem, cands, refine, opts)
    if graphs is None and refine and _far_from_lower_bound(cands, opts):
        cands += _descent_route(problem, opts)
    common = None
    if not cands and graphs is None:
        # neither worked: the common-P LMI design, and descent from its gains
        common = certified_common_P_design(problem, settings=st)
        if refine:
            ref = _refined_candidate(problem, np.asarray(common.F),
                                     np.asarray(common.G), opts)
            if ref is not None:
                cands.append(ref)
    kalman = None if graphs is not None else opts.gains.get("kalman")
    if cands:
        return _best_design(cands, info, spectra, tried, t0, kalman)
    if graphs is not None:
        raise CertificateError("certified: no verified certificate for the graph "
                               "family; tried " + "; ".join(tried))
    data = replace(common.data, extra={
        **common.data.extra, "source": "common-P", "tried": tuple(tried),
        "fallback": "no mode-dependent certificate verified; common-P LMI "
                    "alternation used", "kalman_gains": kalman})
    return Design(common.method, common.kind, common.F, common.G, common.gamma,
                  common.bound, common.certificate, common.bounds, data)


def _kalman_route(problem, spectra, graphs, refine, opts):
    """The Kalman-type candidate, its refinement by descent, and (when the
    Kalman gains exceed the refinement's cap) the capped variants; returns
    ``(candidates, optimisation record)``."""
    degree, gain_cap, st, tried = (opts.degree, opts.gain_cap, opts.settings,
                                   opts.tried)
    node_sets = [spectral_nodes(s) for s in spectra]
    cands = []
    cert, F, G, info = _kalman_candidate(problem, spectra, node_sets, degree,
                                         graphs, st, tried)
    if F is not None:
        opts.gains["kalman"] = (F, G)
    if cert is not None:
        cands.append(("kalman", cert, F, G))
    if not (refine and graphs is None and F is not None
            and not _near_optimal(opts, cert)):
        return cands, info
    ref = _refined_candidate(problem, F, G, opts)
    if ref is not None:
        cands.append(ref)
    elif max(np.linalg.norm(F), np.linalg.norm(G)) > gain_cap:
        # the Kalman gains are above the refinement's cap, where the
        # full-form SDP fails (Clarabel): the Kalman route again with F
        # capped, and its refinement
        c2, F2, G2, _ = _kalman_candidate(problem, spectra, node_sets, degree,
                                          graphs, st, tried, cap=gain_cap)
        if c2 is not None:
            cands.append(("kalman-capped", c2, F2, G2))
        if F2 is not None and not _near_optimal(opts, c2):
            ref = _refined_candidate(problem, F2, G2, opts)
            if ref is not None:
                cands.append(("refined-capped",) + ref[1:])
    return cands, info


def _riccati_route(problem, cands, refine, opts):
    """The recipe's gains certified (unless their exact J is already above
    the best certified bound: their certificate cannot be lower than J), and
    refined by descent when the candidates so far are far from optimal (see
    the module docstring); returns the new candidates."""
    degree, st, tried = opts.degree, opts.settings, opts.tried
    gains = _riccati_gains(problem, tried)
    if gains is None:
        return []
    opts.gains["riccati"] = gains
    best = min(cands, key=lambda c: c[1].gamma, default=None)
    J = _exact_cost_or_none(problem, *gains)
    out = []
    if best is not None and J is not None and J >= best[1].gamma:
        tried.append(f"riccati gains: J = {J:.6g} >= the best certified "
                     f"bound {best[1].gamma:.6g}; not certified")
    else:
        rec = _riccati_candidate(problem, *gains, degree, st, tried)
        if rec is not None:
            out.append(rec)
    best = min(cands + out, key=lambda c: c[1].gamma, default=None)
    # descent from the recipe's gains when they are the best candidate, or
    # when the best bound so far is far from the lower bound or from the
    # recipe gains' own J (descent can move far from either start)
    far = _far_from_lower_bound(cands + out, opts) or best[0] == "riccati" or (
        J is not None and RICCATI_REFINE * J < best[1].gamma)
    if refine and far:
        ref = _refined_candidate(problem, *gains, opts)
        if ref is not None:
            out.append(("refined-riccati",) + ref[1:])
    return out


def _far_from_lower_bound(cands, opts):
    """Nothing certified yet, or the best bound is more than
    ``opts.refine_above`` (default :data:`RICCATI_REFINE`) times the lower
    bound."""
    best = min((c[1].gamma for c in cands), default=None)
    return best is None or (opts.lower_bound is not None
                            and best > opts.refine_above * opts.lower_bound)


def _descent_route(problem, opts):
    """Method ``descent``'s own schedule (its starts: the Kalman-route,
    recipe and ``lmi-free`` gains and the Riccati-scaled ones; its gain cap
    and line search) with the result certified in the full form, for
    instances still far from the lower bound: its minimum can be lower and
    certifiable where the refinements' (smaller cap, halving line search)
    are not (benchmarks/apriori_certificates.py). When its gains leave ``A + l B F``
    unstable between the eigenvalues, the same descent keeps the interval
    stable."""

    # the Kalman-route and recipe gains as those routes computed them
    starts = [(name, *opts.gains[name]) for name in ("kalman", "riccati")
              if name in opts.gains]
    try:
        lf = lmi_free_homogeneous_design(problem, settings=opts.settings)
        starts.append(("lmi-free", np.asarray(lf.F), np.asarray(lf.G)))
    except H2LMIError as exc:
        opts.tried.append(f"descent route, lmi-free start: {exc}")
    starts += riccati_starts(problem)
    top = _top_degree(problem, opts.degree)

    def descend_and_certify(interval, margin):
        label = "descent route, descent's schedule" + _descent_label(
            ", interval-stable", interval, margin)
        return _descend_and_certify(problem, starts, top, opts, label,
                                    interval=interval, interval_margin=margin)
    found, _ = _with_interval_fallback(descend_and_certify, opts)
    return [] if found is None else [("descent",) + found[1:]]


def _best_design(cands, info, spectra, tried, t0, kalman=None):
    """The Design of the candidate with the smallest certified bound
    (``kalman``: the Kalman route's gains, for the record)."""
    source, cert, F, G = min(cands, key=lambda c: c[1].gamma)
    return Design(
        "certified", "homogeneous", F, G, cert.gamma, "certified",
        cert.certificate,
        {"a_priori": cert.gamma, **{f"a_priori_{c[0]}": c[1].gamma
                                    for c in cands}},
        CertifiedDetails(cert.to_dict(), cert.degree, source,
                         str(cert.terms.get("form") or ""), cert.P, cert.Qt, info,
                         spectra[0].lambda_min, spectra[0].lambda_max,
                         tuple(spectra[0].moments), len(spectra), tuple(tried),
                         time.perf_counter() - t0, kalman))
