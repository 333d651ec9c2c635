"""A-priori H2 certificates from a few numbers of the graph.

The valid per-mode reduction (docs/theory.md, "Mode-dependent
certificates"): for gains ``F`` and ``G = -Qt C1^T R1^{-1}``, if
``Qt > 0`` satisfies the filter inequality

    (A + G C1) Qt + Qt (A + G C1)^T + E E^T + G R1 G^T < 0

and, for every eigenvalue ``l`` of ``L1``, some ``P(l) > 0`` satisfies

    (A + l B F)^T P(l) + P(l) (A + l B F) + C2^T C2 / l^2 + F^T R2 F < 0,

then ``J(F, G) < sum_i [ l_i^4 tr(G R1 G^T P(l_i)) + l_i^2 tr(C2 Qt C2^T) ]``.
With ``P(l) = sum_{j<=d} P_j l^-j`` the right side is

    gamma = sum_j tr(L1^{4-j}) tr(G R1 G^T P_j) + tr(L1^2) tr(C2 Qt C2^T),

and asking the mode inequality on the whole interval ``[l_1, l_M]`` (a
matrix polynomial inequality after multiplying by ``l^k``) makes ``gamma``
depend on ``M``, ``l_1``, ``l_M`` and the moments ``tr(L1^k)``, ``k <= 4``,
only: never on the eigenvalues, and it holds for every graph with those
numbers. Polynomial positivity on an interval is exactly an LMI in Gram
matrices (matrix Lukacs theorem); the certificate of given gains is one
semidefinite program in ``(P_0, ..., P_d)`` plus one in ``Qt``.

Nothing the solver returns is trusted.
:func:`~h2lmi.evaluate.lukacs.prove_positive` proves ``N(t) > 0`` on the
interval in floating point with explicit margins, in the original state
coordinates: the returned Gram matrices give a Lukacs
form ``L(t) >= mu I`` (``mu`` from their certified smallest eigenvalues),
and the coefficient identity ``N = L + R`` leaves a residual ``R`` whose
norm on the interval is bounded from its coefficients; the proof holds when
``mu`` exceeds that bound plus the rounding margin. ``P(l) > 0`` is proved
the same way, ``Qt`` by Cholesky, the filter inequality and
``Qt C1^T = -G R1`` with margins; a grid of the interval and every known
eigenvalue are checked too, for information.
The spectrum enclosure ``[l_1, l_M]`` is widened beyond the eigensolvers'
tolerance, and the rounding of the moments is added to ``gamma``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._validation import frozen, gains, positive_int
from ..errors import CertificateError, NumericalError, ParameterError
from ..linalg.checks import (
    Certificate,
    first_unstable,
)
from ..linalg.sdp import SolverSettings
from .apriori_filter import NotApplicable, filter_part
from .apriori_program import _control_part
from .enclosure import SPECTRUM_WIDENING, Spectrum, spectra_of
from .mode_family import GRID_POINTS, ModeFamily, mode_polynomial, stable_on_interval

__all__ = ["Spectrum", "AprioriCertificate", "a_priori_certificate",
           "mode_polynomial", "stable_on_interval", "ModeFamily", "spectra_of",
           "DEFAULT_DEGREE", "MAX_DEGREE", "GRID_POINTS", "SPECTRUM_WIDENING"]


#: Degree of ``P(l)`` in ``1 / l`` used by default (degrees 3 and 4 compared:
#: benchmarks/apriori_scaling.py).
DEFAULT_DEGREE = 3


#: Highest degree: ``tr(L1^{4-d})`` needs ``d <= 4``.
MAX_DEGREE = 4


# ----------------------------------------------------------- certificate
@dataclass(frozen=True, eq=False)
class AprioriCertificate:
    """A spectrum-dependent (a-priori) certificate ``J(F, G) < gamma``.

    Attributes
    ----------
    gamma : float or None
        The certified bound; ``None`` when no certificate was found (see
        ``reason``).
    status : {"certified", "not-applicable", "failed"}
        ``not-applicable``: the gains do not fit the reduction (``G`` is not
        ``-Qt C1^T R1^{-1}`` for any ``Qt``, or a closed loop is unstable);
        ``failed``: they do, but no verified certificate was found.
    degree : int
        ``d`` in ``P(l) = sum_{j<=d} P_j l^-j``.
    reason : str
    spectra : tuple of Spectrum
        The graph numbers used (one per graph of a family).
    P : tuple of ndarray
        ``P_j`` (multiplying ``l^-j``), original coordinates.
    Qt : ndarray or None
    terms : dict
        ``control`` (the ``P`` part) and ``filter`` (``tr(L1^2) tr(C2 Qt
        C2^T)``) of ``gamma`` for the worst graph, and ``per_graph`` bounds.
    certificate : Certificate
        Every floating-point check.
    seconds : float
    """

    gamma: float | None
    status: str
    degree: int
    reason: str = ""
    spectra: tuple = ()
    P: tuple = ()
    Qt: np.ndarray | None = None
    terms: dict = field(default_factory=dict)
    certificate: Certificate = field(default_factory=lambda: Certificate(()))
    seconds: float = 0.0

    @property
    def certified(self):
        """True when ``gamma`` is a verified bound."""
        return self.status == "certified"

    def to_dict(self):
        """The ``h2lmi certify --json`` document (without matrices)."""
        one = self.spectra[0] if len(self.spectra) == 1 else None
        d = {"a_priori_gamma": self.gamma, "degree": self.degree,
             "status": self.status, "reason": self.reason or None,
             "seconds": self.seconds, "terms": dict(self.terms),
             "checks": self.certificate.to_list()}
        if one is not None:
            d.update(M=one.n_followers, lambda_min=one.lambda_min,
                     lambda_max=one.lambda_max, moments=list(one.moments),
                     enclosure=one.enclosure)
        else:
            d["graphs"] = [s.to_dict() for s in self.spectra]
        return d


def _no_certificate(status, degree, reason, spectra, t0):
    return AprioriCertificate(None, status, degree, reason, tuple(spectra),
                              seconds=time.perf_counter() - t0)


def a_priori_certificate(problem, F, G, *, degree=DEFAULT_DEGREE, graphs=None,
                         form="auto", Qt=None, settings=None, lowest=None):
    """Certify ``J(F, G) < gamma`` from ``M``, ``l_1``, ``l_M`` and the
    moments ``tr(L1^k)``, ``k <= 4`` (module docstring).

    Parameters
    ----------
    problem : HomogeneousProblem
        Its agent (and, unless ``graphs`` is given, its graph).
    F : (m, n) array_like
    G : (n, r) array_like
    degree : int
        ``d`` in ``P(l) = sum_{j<=d} P_j l^-j``, ``0 <= d <= 4`` (``d = 0`` is
        one common ``P``). When the proof at ``d`` fails, ``d - 1`` and
        ``d - 2`` (not below 1) are tried; the result's ``degree`` is the one
        that verified.
    graphs : Graph or sequence of Graph, optional
        Certify the worst case over several graphs (switching topologies;
        any sizes): ``P(l)`` must work on the hull of their spectra and
        ``gamma`` is the largest of their bounds.
    form : {"auto", "reduction", "full"}
        ``"reduction"``: the valid reduction (``n x n`` matrices), which needs
        ``G = -Qt C1^T R1^{-1}`` for a ``Qt`` satisfying the filter
        inequality (the paper's gains and the LMI designs are of that form;
        descent's generally are not: then ``status = "not-applicable"``).
        ``"full"``: the ``2n`` mode system, for any gains (see
        :class:`ModeFamily`). ``"auto"``: the reduction when it applies and
        verifies, else the full form; the better bound when both do.
    Qt : (n, n) array_like, optional
        A candidate filter matrix for the reduction (tried first).
    settings : SolverSettings, optional
    lowest : int, optional
        The lowest degree tried when the proof at ``degree`` fails (default
        ``degree - 2``, not below 1). A caller that already holds the lower
        degrees' results for these gains raises it: the programs are
        deterministic, so those fallbacks would only repeat them.

    Returns
    -------
    AprioriCertificate

    Raises
    ------
    ShapeError
        Gains of the wrong shape.
    ParameterError
        A bad degree, form or graph list, or a heterogeneous problem.

    Examples
    --------
    The paper's recipe claims 288.26 for gains whose exact cost is 10.867;
    the mode-dependent certificate proves a bound within 0.01 % of it:

    >>> import h2lmi
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> r = h2lmi.design(p, "riccati")
    >>> c = h2lmi.a_priori_certificate(p, r.F, r.G)
    >>> c.status, bool(r.J <= c.gamma <= 1.0001 * r.J)
    ('certified', True)
    """
    t0 = time.perf_counter()
    if getattr(problem, "kind", None) != "homogeneous":
        raise ParameterError("a_priori_certificate needs a HomogeneousProblem "
                             "(heterogeneous bounds are exact per follower)")
    degree = positive_int("degree", degree, minimum=0, maximum=MAX_DEGREE)
    if form not in ("auto", "reduction", "full"):
        raise ParameterError(f"form must be 'auto', 'reduction' or 'full', got "
                             f"{form!r}")
    agent = problem.agent
    F, G = gains(problem, F, G)
    F, G = np.array(F), np.array(G)
    spectra = spectra_of(problem, graphs)
    settings = SolverSettings.from_options(settings)
    l1 = min(s.lambda_min for s in spectra)
    lM = max(s.lambda_max for s in spectra)
    if not l1 > 0:
        return _no_certificate("failed", degree, f"the spectrum enclosure "
                               f"[{l1:.3g}, {lM:.3g}] reaches 0", spectra, t0)
    # stability on the whole interval is necessary for P(l) to exist
    if not stable_on_interval(agent, F, l1, lM):
        return _no_certificate("not-applicable", degree, "A + l B F is not "
                               "Hurwitz for some l in [l_1, l_M]", spectra, t0)
    if first_unstable(agent.A + G @ agent.C1) is not None:
        return _no_certificate("not-applicable", degree,
                               "A + G C1 is not Hurwitz", spectra, t0)
    # the requested degree first; when its proof fails, up to two lower ones
    # (cheaper and better conditioned)
    if lowest is not None:
        lowest = positive_int("lowest", lowest, minimum=0, maximum=MAX_DEGREE)
    degrees = [x for x in (degree, degree - 1, degree - 2) if x >= min(degree, 1)
               and (lowest is None or x >= lowest)] or [degree]
    found, reasons = [], []
    if form in ("auto", "reduction"):
        _reduction_candidate(agent, F, G, Qt, spectra, degrees, settings, found,
                             reasons)
    if form == "full" or (form == "auto" and (not found or degree >= 1)):
        _full_candidate(agent, F, G, spectra, degrees, settings, found, reasons)
    if not found:
        status = "failed" if any(s == "failed" for s, _ in reasons) \
            else "not-applicable"
        return _no_certificate(status, degree, "; ".join(r for _, r in reasons),
                               spectra, t0)
    kind, used, gamma, per, Ps, Qv, q, checks = min(found, key=lambda f: f[2])
    worst = int(np.argmax(per))
    filt = spectra[worst].moments[2] * q
    terms = {"form": kind, "control": per[worst] - filt, "filter": filt,
             "per_graph": per,
             "other_forms": {f[0]: f[2] for f in found if f[0] != kind},
             "not_used": [r for _, r in reasons]}
    return AprioriCertificate(gamma, "certified", used, "", tuple(spectra),
                              tuple(frozen(P) for P in Ps),
                              None if Qv is None else frozen(Qv), terms,
                              Certificate(checks), time.perf_counter() - t0)


def _reduction_candidate(agent, F, G, Qt, spectra, degrees, settings, found,
                         reasons):
    """The valid reduction's certificate at the first of ``degrees`` that
    verifies, appended to ``found`` (why not, to ``reasons``)."""
    try:
        Qv, fchecks = filter_part(agent, G, Qt, settings)
        q = float(np.trace(agent.C2 @ Qv @ agent.C2.T))
        fam = ModeFamily.reduction(agent, F, G)
        for d in degrees:
            try:
                Ps, gamma, per, cchecks = _control_part(fam, spectra, d, q, settings)
                found.append(("reduction", d, gamma, per, Ps, Qv, q,
                              tuple(fchecks) + tuple(cchecks)))
                return
            except (CertificateError, NumericalError) as exc:
                reasons.append(("failed", f"reduction, degree {d}: {exc}"))
    except NotApplicable as exc:
        reasons.append(("not-applicable", f"reduction: {exc}"))
    except (CertificateError, NumericalError) as exc:
        reasons.append(("failed", f"reduction: {exc}"))


def _full_candidate(agent, F, G, spectra, degrees, settings, found, reasons):
    """The full mode system's certificate at the first of ``degrees`` that
    verifies, appended to ``found`` (why not, to ``reasons``)."""
    fam = ModeFamily.full(agent, F, G)
    for d in degrees:
        try:
            Ps, gamma, per, cchecks = _control_part(fam, spectra, d, 0.0, settings)
            found.append(("full", d, gamma, per, Ps, None, 0.0, tuple(cchecks)))
            return
        except (CertificateError, NumericalError) as exc:
            reasons.append(("failed", f"full, degree {d}: {exc}"))
