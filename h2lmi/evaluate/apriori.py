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
import scipy.linalg as sla
import scipy.sparse as sp

from .._validation import frozen, gains, positive_int
from ..errors import CertificateError, NumericalError, ParameterError, SolverError
from ..linalg.affine import Program, trace
from ..linalg.checks import (
    STABILITY_RTOL,
    Certificate,
    Check,
    all_hurwitz,
    check_positive_definite,
    first_unstable,
    sym,
)
from ..linalg.conic import (
    ConicProblem,
    conic_solution,
    lyapunov_map,
    psd_scaling,
    solve_conic,
    sym_from_triu,
    triu_count,
    triu_vector,
)
from ..linalg.sdp import SolverSettings
from .inequalities import inequality_check
from .lukacs import (
    gram_coefficient_rows,
    grid_minimum,
    project_grams,
    prove_positive,
)

__all__ = ["Spectrum", "AprioriCertificate", "a_priori_certificate",
           "mode_polynomial", "certificate_program", "stable_on_interval",
           "side_certificates", "ModeFamily", "spectra_of", "DEFAULT_DEGREE",
           "MAX_DEGREE"]

#: Points of the grid of ``[l_1, l_M]`` on which ``A + l B F`` must be
#: Hurwitz (:func:`stable_on_interval`) and the mode inequality is checked
#: for information.
GRID_POINTS = 257

#: A floor raise that leaves the proof's residual / eigenvalue ratio above
#: this fraction of the previous one ends the attempts at that degree.
STAGNATION = 0.8

#: Degree of ``P(l)`` in ``1 / l`` used by default (degrees 3 and 4 compared:
#: benchmarks/apriori_scaling.py).
DEFAULT_DEGREE = 3
#: Highest degree: ``tr(L1^{4-d})`` needs ``d <= 4``.
MAX_DEGREE = 4
#: Relative widening of the spectrum enclosure (100x the eigensolvers'
#: tolerance of 1e-10).
SPECTRUM_WIDENING = 1e-8
_EPS = np.finfo(float).eps
#: Solves per certificate: the Gram matrices' floor starts at ``FIRST_FLOOR``
#: times ``rel_margin`` times the scale of the mode inequality and grows ten
#: times after a solver failure or, after a failed proof, to four times what
#: the proof lacked (a larger floor leaves room for the
#: rounding and change-of-coordinates margins at a small cost in the bound).
FLOOR_ATTEMPTS = 4
#: The first floor, in units of ``rel_margin`` times that scale (1e-10 of
#: the scale with the default ``rel_margin``). The floor is what the bound
#: pays for: the mode polynomial is ``t^k`` times the inequality, so a floor
#: uniform on ``[a, 1]`` asks ``a^-k`` times more slack at ``l_1`` than at
#: ``l_M``, so a small first floor gives much tighter bounds without more
#: failed proofs (benchmarks/apriori_scaling.py; the proof's own margins are
#: separate: :func:`~h2lmi.evaluate.lukacs.prove_positive`).
FIRST_FLOOR = 1e-3
#: The first floor for SCS, a first-order solver whose solutions are not
#: accurate enough for the interior-point floor (benchmarks/lmi_scaling.py's
#: solver comparison).
FIRST_FLOOR_SCS = 1.0
#: Modes whose Gramians define the balanced coordinates of the certificate's
#: program (:func:`_balance`). The mode at ``l_M`` alone left the Gramians
#: at ``l_1`` badly conditioned on spread spectra with high gains, where
#: solves failed or verified nothing (benchmarks/apriori_scaling.py).
BALANCE_POINTS = 9


# --------------------------------------------------------------- spectrum
@dataclass(frozen=True, eq=False)
class Spectrum:
    """What a certificate uses from one graph.

    Attributes
    ----------
    n_followers : int
    lambda_min, lambda_max : float
        An enclosure of the spectrum of ``L1`` (the computed extreme
        eigenvalues widened by :data:`SPECTRUM_WIDENING` relative and by the
        rounding of a dense eigensolver).
    moments : tuple of float
        ``tr(L1^k)``, ``k = 0..4``.
    moment_error : float
        Relative bound on the rounding of the moments.
    eigenvalues : ndarray or None
        All eigenvalues when the graph is small enough to have them (used
        only for extra checks, never by the bound).
    enclosure : {"eigenvalues", "inertia", "lanczos"}
        How ``[lambda_min, lambda_max]`` is known to contain the spectrum:
        from all eigenvalues (dense or banded solver); proved by Sylvester's
        law of inertia on sparse ``L D L^T`` factors of ``L1 - sigma I`` at
        both ends (low-fill graphs); or Lanczos estimates widened by
        :data:`SPECTRUM_WIDENING` (graphs where a sparse factorisation is
        too expensive: Lanczos converged to 1e-10, but a missed extreme
        eigenvalue is not excluded by a proof).
    """

    n_followers: int
    lambda_min: float
    lambda_max: float
    moments: tuple
    moment_error: float
    eigenvalues: np.ndarray | None = None
    enclosure: str = "eigenvalues"

    @classmethod
    def of(cls, graph, *, eigenvalues=None):
        """The spectrum data of a :class:`~h2lmi.model.graph.Graph` (no dense
        matrix; all eigenvalues only when ``eigenvalues`` is True, or by
        default when ``M <= DENSE_EIG_LIMIT``)."""
        from ..model.graph import DENSE_EIG_LIMIT

        M = graph.n_followers
        l1, lM = graph.lambda_min, graph.lambda_max
        lo = l1 * (1 - SPECTRUM_WIDENING) - 64 * M * _EPS * lM
        hi = lM * (1 + SPECTRUM_WIDENING)
        if eigenvalues is None:
            eigenvalues = M <= DENSE_EIG_LIMIT
        lam = np.asarray(graph.eigenvalues) if eigenvalues else None
        how = "eigenvalues"
        if lam is None:
            lo, hi, how = _proved_enclosure(graph.L1, lo, hi)
        err = 8 * (graph.L1.nnz + M + 8) * _EPS
        return cls(M, float(lo), float(hi), tuple(float(m) for m in graph.moments()),
                   float(err), None if lam is None else frozen(lam), how)

    def to_dict(self):
        """JSON-friendly summary."""
        return {"M": self.n_followers, "lambda_min": self.lambda_min,
                "lambda_max": self.lambda_max, "moments": list(self.moments),
                "enclosure": self.enclosure}


def _proved_enclosure(L1, lo, hi):
    """``(lo, hi, how)``: the estimates proved by inertia counts on low-fill
    graphs (lowered / raised until the counts prove them), else unchanged
    with ``how = "lanczos"``."""
    from ..linalg.spectrum import eigenvalues_below, low_fill

    M = L1.shape[0]
    if not low_fill(L1):
        return lo, hi, "lanczos"
    # the counts hold for L1 + Delta, ||Delta|| <= c eps ||L1||: keep that far
    slack = 64 * M * _EPS * hi
    for _ in range(30):
        below = eigenvalues_below(L1, lo)
        if below is None:
            return lo, hi, "lanczos"
        if below == 0:
            break
        lo = lo / 2                     # Lanczos missed an eigenvalue below
    else:
        return lo, hi, "lanczos"
    for _ in range(30):
        below = eigenvalues_below(L1, hi)
        if below is None:
            return lo, hi, "lanczos"
        if below == M:
            break
        hi = hi * 1.5
    else:
        return lo, hi, "lanczos"
    return max(lo - slack, 0.0), hi + slack, "inertia"


# ------------------------------------------------------------ polynomials
@dataclass(frozen=True, eq=False)
class ModeFamily:
    """The mode systems as one family in ``l``: state matrix ``A0 + l A1``,
    output weight ``W0 + Wm2 / l^2`` and the input weight ``Min``, so that
    ``P(l) > 0`` with

        (A0 + l A1)^T P(l) + P(l) (A0 + l A1) + W0 + Wm2 / l^2 < 0

    for all ``l`` in the spectrum gives ``J <= sum_i l_i^4 tr(Min P(l_i)) +
    offset_i``.

    The weights are kept as factors, ``W0 = W0f^T W0f``, ``Wm2 = Wm2f^T Wm2f``,
    ``Min = Minf Minf^T``.

    ``reduction``: the valid reduction, ``n x n``, ``A0 = A``, ``A1 = B F``,
    ``W0 = F^T R2 F``, ``Wm2 = C2^T C2``, ``Min = G R1 G^T`` (plus the filter
    term ``l^2 tr(C2 Qt C2^T)``).
    ``full``: the ``2n`` mode system in the coordinates ``(l x, l x - w)``,
    ``A0 = diag(A, A + G C1)``, ``A1 = [[B F, -B F], [0, 0]]``,
    ``W0 = [[F^T R2 F, -F^T R2 F], [-F^T R2 F, F^T R2 F]]``,
    ``Wm2 = diag(C2^T C2, 0)``, ``Min = [E; E + G D1] [E; E + G D1]^T``
    (any gains; no filter term).
    """

    kind: str
    A0: np.ndarray
    A1: np.ndarray
    W0f: np.ndarray
    Wm2f: np.ndarray
    Minf: np.ndarray

    # the weights from their factors (formed once; the factors are what a
    # change of coordinates transforms, which keeps its error small)
    @property
    def W0(self):
        return self.W0f.T @ self.W0f

    @property
    def Wm2(self):
        return self.Wm2f.T @ self.Wm2f

    @property
    def Min(self):
        return self.Minf @ self.Minf.T

    @property
    def n(self):
        return self.A0.shape[0]

    @classmethod
    def reduction(cls, agent, F, G):
        L2 = np.linalg.cholesky(agent.R2).T          # R2 = L2^T L2
        L1 = np.linalg.cholesky(agent.R1)            # R1 = L1 L1^T
        return cls("reduction", agent.A, agent.B @ F, L2 @ F, agent.C2, G @ L1)

    @classmethod
    def full(cls, agent, F, G):
        A, B, C1, E, D1, C2 = agent.A, agent.B, agent.C1, agent.E, agent.D1, agent.C2
        n = agent.n
        Z = np.zeros((n, n))
        BF = B @ F
        LF = np.linalg.cholesky(agent.R2).T @ F
        return cls("full", np.block([[A, Z], [Z, A + G @ C1]]),
                   np.block([[BF, -BF], [Z, Z]]), np.hstack([LF, -LF]),
                   np.hstack([C2, np.zeros_like(C2)]), np.vstack([E, E + G @ D1]))

    def transformed(self, T, Ti):
        """The family in state coordinates ``x = T xt``."""
        return ModeFamily(self.kind, Ti @ self.A0 @ T, Ti @ self.A1 @ T,
                          self.W0f @ T, self.Wm2f @ T, Ti @ self.Minf)


def mode_polynomial(fam, Ps, lam_max):
    """Coefficients of the mode inequality as a polynomial in ``t = l / l_M``.

    With ``P(t) = sum_j Ps[j] t^-j`` (so ``P_j = Ps[j] l_M^j`` in powers of
    ``1 / l``) and ``k = max(d, 2)``,

        N(t) = -t^k [ (A0 + t l_M A1)^T P(t) + P(t) (A0 + t l_M A1)
                      + Wm2 / (l_M t)^2 + W0 ],

    a matrix polynomial of degree ``k + 1`` (``fam`` a :class:`ModeFamily`).
    Works on numpy arrays and on cvxpy expressions (``Ps``).

    Returns
    -------
    list
        ``coeffs[p]`` multiplies ``t^p``.
    """
    d = len(Ps) - 1
    k = max(d, 2)
    A, K = fam.A0, lam_max * fam.A1
    out = [0] * (k + 2)
    for q in range(d + 1):
        Pq = Ps[d - q]                     # Pi(t) = t^d P(t) = sum_q Pi_q t^q
        out[q + k - d] = out[q + k - d] - (A.T @ Pq + Pq @ A)
        out[q + k - d + 1] = out[q + k - d + 1] - (K.T @ Pq + Pq @ K)
    out[k - 2] = out[k - 2] - fam.Wm2 / lam_max**2
    out[k] = out[k] - fam.W0
    return out


def _pi_polynomial(Ps):
    """``t^d P(t) = sum_q Ps[d - q] t^q``."""
    d = len(Ps) - 1
    return [Ps[d - q] for q in range(d + 1)]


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


def _nothing(status, degree, reason, spectra, t0):
    return AprioriCertificate(None, status, degree, reason, tuple(spectra),
                              seconds=time.perf_counter() - t0)


def _filter_part(agent, G, Qt_candidate, settings):
    """A verified ``Qt`` with ``Qt C1^T = -G R1`` for ``G``: the candidate
    if it verifies, else the solution of ``min tr(C2 Qt C2^T)`` over
    ``Qt = Q0 + W N W^T`` (``W`` a basis of ``ker C1``).

    Returns ``(Qt, checks)`` or raises ``_NotApplicable`` / ``CertificateError``.
    """
    A, C1, E, R1 = agent.A, agent.C1, agent.E, agent.R1
    H = -G @ R1
    CH = C1 @ H
    asym = np.linalg.norm(CH - CH.T) / max(np.linalg.norm(C1) * np.linalg.norm(H),
                                           1e-300)
    if asym > 1e-9:
        raise _NotApplicable(f"G is not of the form -Qt C1^T R1^-1 (C1 G R1 is "
                             f"not symmetric: relative asymmetry {asym:.1e}); "
                             f"the reduction needs an observer gain of that form")
    Acl = A + G @ C1
    if first_unstable(Acl) is not None:
        raise _NotApplicable("A + G C1 is not Hurwitz")
    base = E @ E.T + G @ R1 @ G.T

    def checks_for(Qt):
        res = np.linalg.norm(Qt @ C1.T - H) / max(
            np.linalg.norm(Qt) * np.linalg.norm(C1) + np.linalg.norm(H), 1e-300)
        return [check_positive_definite("Qt > 0", Qt),
                inequality_check("(A + G C1) Qt + Qt (A + G C1)^T + E E^T + "
                                 "G R1 G^T < 0", [Acl @ Qt, Qt @ Acl.T, base]),
                Check("Qt C1^T = -G R1", float(res), 1e-11, res < 1e-11,
                      "relative residual of the equality")]

    if Qt_candidate is not None:
        chk = checks_for(sym(np.asarray(Qt_candidate, float)))
        if all(c.passed for c in chk):
            return sym(np.asarray(Qt_candidate, float)), chk
    K1 = np.linalg.pinv(C1)                      # C1 K1 = I for full row rank
    CHs = sym(CH)
    Q0 = sym(H @ K1.T + K1 @ H.T - K1 @ CHs @ K1.T)
    W = sla.null_space(C1)
    if not W.shape[1]:
        # C1 invertible: Qt = Q0 is the only candidate
        chk = checks_for(Q0)
        if all(c.passed for c in chk):
            return Q0, chk
        raise CertificateError(f"no verified Qt for the filter part "
                               f"({', '.join(c.name for c in chk if not c.passed)})")
    return _filter_program(agent, Acl, base, Q0, W, settings, checks_for)


def _filter_program(agent, Acl, base, Q0, W, settings, checks_for):
    """``min tr(C2 Qt C2^T)`` over ``Qt = Q0 + W N W^T`` with the filter
    inequality and ``Qt > 0`` strict by a margin relative to their scale,
    retried with margins x10 and x100 until the solution verifies."""
    Xs = sla.solve_continuous_lyapunov(Acl, -base)      # the Gramian of e
    scale = max(np.linalg.norm(base, 2), 2 * np.linalg.norm(Acl, 2)
                * np.linalg.norm(Xs, 2), 1e-300)
    last = None
    for factor in (1.0, 10.0, 100.0):
        eps = settings.rel_margin * factor * scale
        prog = Program()
        Qt = Q0 + W @ prog.variable((W.shape[1], W.shape[1]), symmetric=True) @ W.T
        Qt = (Qt + Qt.T) / 2
        L = Acl @ Qt + Qt @ Acl.T + base
        prog.psd(-(L + L.T) / 2 - eps * np.eye(agent.n))
        prog.psd(Qt - eps / max(np.linalg.norm(Acl, 2), 1e-300) * np.eye(agent.n))
        prog.minimise(trace(agent.C2 @ Qt @ agent.C2.T))
        try:
            sol = conic_solution(prog.conic(), settings,
                                 "a-priori certificate, filter part", cone_point=False)
        except SolverError as exc:
            last = str(exc)
            continue
        Qv = sym(prog.value(Qt, sol.x))
        chk = checks_for(Qv)
        if all(c.passed for c in chk):
            return Qv, chk
        last = ", ".join(c.name for c in chk if not c.passed)
    raise CertificateError(f"no verified Qt for the filter part ({last})")


class _NotApplicable(Exception):
    pass


def _balance(fam, lam_min, lam_max, points=BALANCE_POINTS):
    """A state transformation ``T`` making the certificate's matrices well
    scaled on the whole interval: the Lyapunov solutions of the modes at
    ``points`` geometrically spaced ``l`` in ``[l_1, l_M]`` (``points = 1``:
    ``l_M`` only) for the output weight and for ``Min`` (dual), each
    normalised to norm 1 and summed, then balanced as in
    :meth:`h2lmi.methods.alternation.AgentView.balanced`. Identity when that
    fails."""
    n = fam.n
    modes = np.geomspace(lam_min, lam_max, points) if points > 1 else [lam_max]
    try:
        P1, X1 = np.zeros((n, n)), np.zeros((n, n))
        for lam in modes:
            Ac = fam.A0 + lam * fam.A1
            W = fam.W0 + fam.Wm2 / lam**2
            Pl = sym(sla.solve_continuous_lyapunov(
                Ac.T, -(W + 1e-12 * max(np.trace(W), 1e-300) * np.eye(n))))
            Xl = sym(sla.solve_continuous_lyapunov(
                Ac, -(fam.Min + 1e-12 * max(np.trace(fam.Min), 1e-300) * np.eye(n))))
            P1 += Pl / np.linalg.norm(Pl, 2)
            X1 += Xl / np.linalg.norm(Xl, 2)
        L = np.linalg.cholesky(X1)
        mu, V = np.linalg.eigh(sym(L.T @ P1 @ L))
        if mu[0] <= 0 or not np.all(np.isfinite(mu)):
            raise np.linalg.LinAlgError
        T = L @ V * mu ** -0.25
        Ti = np.linalg.inv(T)
        if not np.all(np.isfinite(Ti)) or np.linalg.cond(T) > 1e10:
            raise np.linalg.LinAlgError
        return T, Ti
    except (np.linalg.LinAlgError, ValueError):
        return np.eye(n), np.eye(n)


def _transform_errors(fam, T, Ti):
    """Bounds on how far the computed balanced family ``fam.transformed(T,
    Ti)`` is from the exact transform with ``S = Ti^-1`` (the exact inverse
    of the computed ``Ti``, so ``P = Ti^T Pt Ti`` is the certificate):
    ``Ti A S`` versus ``fl(Ti A T)``, ``(Wf S)^T (Wf S)`` versus the weight
    formed from ``fl(Wf T)``, and the rounding of ``fl(Ti Minf)``.

    With ``e = ||Ti T - I||`` (plus its rounding), ``X S - X T = X S (I - Ti
    T)`` is at most ``||X T|| e / (1 - e)``: relative to the *balanced*
    matrices, which stay small even when ``T`` is ill-conditioned. Returns
    ``(dA0, dA1, dW0, dWm2, dMin)`` (2-norms) or ``None`` when ``e >= 1/2``."""
    n = fam.n
    E = Ti @ T - np.eye(n)
    e = np.linalg.norm(E, 2) + 4 * n * _EPS * np.linalg.norm(np.abs(Ti) @ np.abs(T), 2)
    if not e < 0.5:
        return None
    r = e / (1 - e)
    g = 4 * (n + 2) * _EPS

    def sim(X):       # || Ti X S - fl(Ti X T) ||
        XT = Ti @ X @ T
        return (np.linalg.norm(XT, 2) * r
                + g * np.linalg.norm(np.abs(Ti) @ np.abs(X) @ np.abs(T), 2))

    def weight(Wf):   # || (Wf S)^T (Wf S) - fl(Wf T)^T fl(Wf T) ||
        WT = Wf @ T
        d = np.linalg.norm(WT, 2) * r + g * np.linalg.norm(np.abs(Wf) @ np.abs(T), 2)
        return (2 * np.linalg.norm(WT, 2) + d) * d + g * np.linalg.norm(WT, 2) ** 2

    def dual(Mf):     # rounding of fl(Ti Mf) in Min = (Ti Mf)(Ti Mf)^T
        MT = Ti @ Mf
        d = g * np.linalg.norm(np.abs(Ti) @ np.abs(Mf), 2)
        return (2 * np.linalg.norm(MT, 2) + d) * d + g * np.linalg.norm(MT, 2) ** 2
    return (sim(fam.A0), sim(fam.A1), weight(fam.W0f), weight(fam.Wm2f),
            dual(fam.Minf))


def stable_on_interval(agent, F, lo, hi, margin=None):
    """Whether ``A + l B F`` is Hurwitz on the :data:`GRID_POINTS`-point
    uniform and geometric grids of ``[lo, hi]`` (necessary for a
    mode-dependent certificate there). The geometric grid resolves the low
    end of spread spectra, where a uniform grid can miss a narrow band of
    unstable modes (and the certificate's program is then infeasible).
    ``margin``: ask for a spectral abscissa below
    ``-margin (1 + ||A + l B F||_F)`` instead of the rounding rule
    (:data:`~h2lmi.linalg.checks.STABILITY_RTOL`) of
    :func:`~h2lmi.linalg.checks.hurwitz`. The grid is tested by
    :func:`~h2lmi.linalg.checks.all_hurwitz`, which stops at the first
    chunk with an unstable point: most calls from the interval-stable
    descent are refusals, and they cost about one chunk of the points."""
    ts = np.concatenate([np.linspace(lo, hi, GRID_POINTS),
                         np.geomspace(lo, hi, GRID_POINTS)])
    M = agent.A[None] + ts[:, None, None] * (agent.B @ F)[None]
    return all_hurwitz(M, rtol=STABILITY_RTOL if margin is None else margin)


def certificate_program(fam, lam_max, a, d, mus, qterm, onorm, floor):
    """The conic program of the control part for one Gram floor.

    Variables: ``Pt_0..Pt_d`` (multiplying ``t^-j``, ``t = l / l_M``), the
    Gram matrices of the mode inequality's Lukacs form (degree ``D = max(d,
    2) + 1`` on ``[a, 1]``) and of ``t^d P(t)``'s (degree ``d``), and the
    objective ``tau``. Equalities: the upper triangles of every coefficient
    of :func:`mode_polynomial` and of ``t^d P(t)`` equal their Lukacs forms;
    inequalities ``tau >= (sum_j mu_{4-j} tr(Min Pt_j) + qterm / l_M^4) /
    onorm`` per graph (``mus`` the moments of ``t``); cones ``Z - floor I >=
    0`` for every Gram matrix.

    Returns
    -------
    problem : ConicProblem
    unpack : callable
        ``(x, s) -> (Pts, grams, grams_pi)`` as symmetric matrices, from the
        solver's point ``x`` and cone point ``s``.
    """
    n, nt = fam.n, triu_count(fam.n)
    k = max(d, 2)
    sizes, rows = gram_coefficient_rows(n, k + 1, a, 1.0)
    sizes2, rows2 = gram_coefficient_rows(n, d, a, 1.0)
    offP = [j * nt for j in range(d + 1)]
    offZ = list((d + 1) * nt + np.cumsum([0] + [triu_count(m) for m in
                                                sizes + sizes2])[:-1])
    ntau = (d + 1) * nt + sum(triu_count(m) for m in sizes + sizes2)
    b = _Rows(n, offZ)
    _polynomial_identities(b, fam, lam_max, d, k, offP, rows, rows2, len(sizes))
    n_zero = b.row
    _objective_rows(b, fam, d, mus, qterm, onorm, lam_max, offP, ntau)
    _gram_floors(b, offZ, sizes + sizes2, floor)
    A = sp.csc_matrix((np.concatenate(b.vv), (np.concatenate(b.rr),
                                              np.concatenate(b.cc))),
                      shape=(b.row, ntau + 1))
    q = np.zeros(ntau + 1)
    q[ntau] = 1.0
    problem = ConicProblem(q, A, np.concatenate(b.rhs), n_zero, len(mus),
                           tuple(sizes + sizes2))

    def unpack(x, s):
        """``(Pts, grams, grams_pi)`` from the solver's point: the Gram
        matrices from the cone point ``s`` (positive semidefinite up to
        rounding; the equations' residual is what the proof bounds)."""
        Ps = [sym_from_triu(x[o:o + nt], n) for o in offP]
        Zs, r = [], n_zero + len(mus)
        for m in sizes + sizes2:
            t = triu_count(m)
            Zs.append(floor * np.eye(m) + sym_from_triu(s[r:r + t] / psd_scaling(m), m))
            r += t
        return Ps, Zs[:len(sizes)], Zs[len(sizes):]
    return problem, unpack


class _Rows:
    """The sparse triplets and right-hand side of a conic program, filled
    row block by row block (:func:`certificate_program`)."""

    def __init__(self, n, offZ):
        self.rr, self.cc, self.vv, self.rhs = [], [], [], []
        self.row, self.nt, self.offZ = 0, triu_count(n), offZ
        # equations between symmetric matrices, off-diagonal rows times
        # sqrt 2 (the residual's Frobenius norm, as Clarabel's cones measure it)
        self.w = psd_scaling(n)

    def identity(self, lin, grams, goff, b):
        """One matrix equation ``sum lin = sum grams + b`` on upper triangles:
        ``lin`` are ``(column offset, map)`` pairs, ``grams`` the Lukacs
        coefficient rows of Gram matrices ``goff + g``."""
        w, row = self.w, self.row
        for off, Mx in lin:
            i, j = np.nonzero(Mx)
            self.rr.append(row + i)
            self.cc.append(off + j)
            self.vv.append(w[i] * Mx[i, j])
        for g, r, c, factor in grams:
            self.rr.append(row + r)
            self.cc.append(self.offZ[goff + g] + c)
            self.vv.append(-factor * w[r])
        self.rhs.append(w * b)
        self.row += self.nt


def _polynomial_identities(b, fam, lam_max, d, k, offP, rows, rows2, n_mode_grams):
    """The equalities: each coefficient ``p`` of the mode polynomial (the
    Lyapunov terms of ``Pt_{d-q}``, ``p = q + k - d`` with ``A0`` and ``p + 1``
    with ``l_M A1``, minus the constant weights) equals its Lukacs form, and
    so does each coefficient of ``t^d P(t) = sum_p Pt_{d-p} t^p``."""
    nt = b.nt
    LA, LK = -lyapunov_map(fam.A0), -lyapunov_map(lam_max * fam.A1)
    lin = [[] for _ in range(k + 2)]
    for q in range(d + 1):
        lin[q + k - d].append((offP[d - q], LA))
        lin[q + k - d + 1].append((offP[d - q], LK))
    const = [np.zeros(nt) for _ in range(k + 2)]
    const[k - 2] = const[k - 2] + triu_vector(fam.Wm2) / lam_max**2
    const[k] = const[k] + triu_vector(fam.W0)
    for p in range(k + 2):
        if lin[p] or rows[p] or np.any(const[p]):
            b.identity(lin[p], rows[p], 0, const[p])
    eye = np.eye(nt)
    for p in range(d + 1):
        b.identity([(offP[d - p], eye)], rows2[p], n_mode_grams, np.zeros(nt))


def _objective_rows(b, fam, d, mus, qterm, onorm, lam_max, offP, ntau):
    """``tau >= (sum_j mu_{4-j} tr(Min Pt_j) + qterm / l_M^4) / onorm``, one
    row per graph."""
    nt = b.nt
    wmin = triu_vector(fam.Min * (2 - np.eye(fam.n)))   # tr(Min P) on triangles
    for mu, qt in zip(mus, qterm):
        for j in range(d + 1):
            b.rr.append(np.full(nt, b.row))
            b.cc.append(offP[j] + np.arange(nt))
            b.vv.append(mu[4 - j] * wmin / onorm)
        b.rr.append([b.row])
        b.cc.append([ntau])
        b.vv.append([-1.0])
        b.rhs.append([-qt / lam_max**4 / onorm])
        b.row += 1


def _gram_floors(b, offZ, sizes, floor):
    """The cones ``Z - floor I >= 0`` of every Gram matrix."""
    for off, m in zip(offZ, sizes):
        scale = psd_scaling(m)
        t = triu_count(m)
        b.rr.append(b.row + np.arange(t))
        b.cc.append(off + np.arange(t))
        b.vv.append(-scale)
        b.rhs.append(-floor * scale * triu_vector(np.eye(m)))
        b.row += t


def _control_part(fam, spectra, degree, q_filter, settings):
    """Solve for ``P_0..P_d`` of the family ``fam`` and verify; returns
    ``(Ps (original coordinates, powers of 1/l), gamma, per_graph, checks)``.

    The SDP is solved, and its solution verified, in balanced coordinates
    ``x = T xt`` (where the matrices are well scaled); the verification adds
    the error of the change of coordinates to its margins, so the
    certificate ``P_j = Ti^T Pt_j Ti`` holds for the original system."""
    l1 = min(s.lambda_min for s in spectra)
    lM = max(s.lambda_max for s in spectra)
    a = l1 / lM
    Ti, ft, errs = _balanced(fam, l1, lM)
    mus = [np.array(s.moments) / lM ** np.arange(5) for s in spectra]
    qterm = [s.moments[2] * q_filter for s in spectra]
    d = degree
    D = max(d, 2) + 1
    # normalise the objective by the reduction's value at the start scale
    scale = max(np.linalg.norm(ft.Wm2, 2) / lM**2 + np.linalg.norm(ft.W0, 2), 1e-300)
    onorm = max(float(np.trace(ft.Min)) * scale, 1e-300)
    last = None
    # how the certified eigenvalue bound mu follows the floor (odd degree:
    # (b - a) floor; even: floor)
    gain = {D: (1 - a) if D % 2 else 1.0, d: (1 - a) if d % 2 else 1.0}
    first = FIRST_FLOOR_SCS if settings.solver == "SCS" else FIRST_FLOOR
    value = first * settings.rel_margin * scale
    failures = 0
    ratio = np.inf      # residual / certified eigenvalue of the last proof
    for _ in range(FLOOR_ATTEMPTS):
        if failures > 2:
            break
        prob, unpack = certificate_program(ft, lM, a, d, mus, qterm, onorm, value)
        try:
            Pb, grams, grams2 = unpack(*solve_conic(
                prob, settings, f"a-priori certificate, degree {d}",
                max_iter=settings.certificate_max_iter))
        except SolverError as exc:
            # interior-point methods struggle when the floor leaves the
            # optimum nearly degenerate: retry with a larger floor
            last = str(exc)
            failures += 1
            value *= 10
            continue
        chk, gam, per = _verify_control(ft, Pb, grams, grams2, spectra, qterm,
                                        l1, lM, errs)
        if all(c.passed for c in chk):
            # the certificate in the original coordinates, powers of 1 / l
            Porig = [sym(Ti.T @ P @ Ti) * lM**j for j, P in enumerate(Pb)]
            return Porig, gam, per, chk
        last = ", ".join(f"{c.name} ({c.value:.3g} !< {c.threshold:.3g})"
                         for c in chk if not c.passed)
        c = chk[0]
        now = c.value / c.threshold if c.threshold > 0 else np.inf
        if np.isfinite(now) and now > STAGNATION * ratio:
            # a larger floor made the residual grow as much: the program is
            # feasible only with a vanishing floor (on the families spec no
            # such run ever verified at a later floor)
            break
        ratio = now
        # the floor the failed proofs needed, with room to spare
        need = max([value + (c.value - c.threshold) / gain[D if i == 0 else d]
                    for i, c in enumerate(chk[:2]) if not c.passed] + [0.0])
        value = max(8 * value, 4 * need) if np.isfinite(need) else 10 * value
    raise CertificateError(f"no verified P(l) of degree {d} ({last})")


def _balanced(fam, l1, lM):
    """``(Ti, family in balanced coordinates, its transform errors)``; the
    original coordinates when the balancing transform is unusable."""
    T, Ti = _balance(fam, l1, lM)
    errs = _transform_errors(fam, T, Ti)
    if errs is None:
        return np.eye(fam.n), fam, (0.0,) * 5
    return Ti, fam.transformed(T, Ti), errs


def _verify_control(fam, Pt, grams, grams_pi, spectra, qterm, l1, lM, errs):
    """Re-verify the control part from the returned ``Pt_j`` (multiplying
    ``t^-j``, ``t = l / l_M``, in the coordinates of ``fam``) and Gram
    matrices, with ``errs`` (:func:`_transform_errors`) the distance of
    ``fam`` from the exact transform of the original family; recompute
    gamma."""
    d = len(Pt) - 1
    k = max(d, 2)
    a = l1 / lM
    coeffs = mode_polynomial(fam, Pt, lM)
    dA0, dA1, dW0, dWm2, dMin = errs
    nA0, nK = np.linalg.norm(fam.A0, 2), lM * np.linalg.norm(fam.A1, 2)
    tsize = np.zeros(len(coeffs))
    pert = np.zeros(len(coeffs))
    for q in range(d + 1):
        nP = np.linalg.norm(Pt[d - q], 2)
        tsize[q + k - d] += 2 * nA0 * nP
        tsize[q + k - d + 1] += 2 * nK * nP
        pert[q + k - d] += 2 * dA0 * nP
        pert[q + k - d + 1] += 2 * lM * dA1 * nP
    pert[k - 2] += dWm2 / lM**2
    pert[k] += dW0
    grams = project_grams(coeffs, grams, a, 1.0)
    ok, mu, res = prove_positive(coeffs, grams, a, 1.0, terms=tsize,
                                 perturbation=pert)
    checks = [Check(f"mode inequality < 0 on [l_1, l_M] (degree {d}, {fam.kind})",
                    res, mu, ok,
                    "Lukacs form in balanced coordinates: value = residual of the "
                    "Gram identity + rounding margin + change-of-coordinates "
                    "error, threshold = certified smallest eigenvalue of the sum "
                    "of squares")]
    grams_pi = project_grams(_pi_polynomial(Pt), grams_pi, a, 1.0)
    ok2, mu2, res2 = prove_positive(_pi_polynomial(Pt), grams_pi, a, 1.0)
    checks.append(Check("P(l) > 0 on [l_1, l_M]", res2, mu2, ok2,
                        "Lukacs form, as above (a congruence keeps it)"))
    extra = []
    for s in spectra:
        if s.eigenvalues is not None:
            extra.extend((np.asarray(s.eigenvalues) / lM).tolist())
    g = grid_minimum(coeffs, a, 1.0, points=GRID_POINTS, extra=extra)
    checks.append(Check(f"mode inequality on a {GRID_POINTS}-point grid"
                        + (f" and at all {len(extra)} eigenvalues" if extra else ""),
                        -g, 0.0, g > -1e-12, "information: -min relative "
                                              "lambda_min (balanced coordinates)"))
    # tr(Min_orig P_orig) = tr(Ti Min Ti^T Pt): the rounding of the balanced Min
    # (dMin) enters each trace with the nuclear norm of Pt
    traces = [float(np.trace(fam.Min @ P)) * lM**j for j, P in enumerate(Pt)]
    tr_err = [dMin * float(np.abs(np.linalg.eigvalsh(P)).sum()) * lM**j
              for j, P in enumerate(Pt)]
    per = []
    for s, qt in zip(spectra, qterm):
        m = s.moments
        val = sum(m[4 - j] * traces[j] for j in range(d + 1)) + qt
        val += (s.moment_error + 8 * (d + 2) * _EPS) * (
            sum(abs(m[4 - j] * traces[j]) for j in range(d + 1)) + abs(qt))
        val += sum(m[4 - j] * tr_err[j] for j in range(d + 1))
        per.append(float(val))
    return checks, max(per), per


def spectra_of(problem, graphs=None):
    """The :class:`Spectrum` of ``problem``'s graph, or of each graph (or
    ready spectrum) of a family ``graphs``."""
    from ..model.graph import Graph

    if graphs is None:
        return [Spectrum.of(problem.graph)]
    if isinstance(graphs, (Graph, Spectrum)):
        graphs = [graphs]
    try:
        graphs = list(graphs)
    except TypeError:
        raise ParameterError("graphs must be a Graph or a sequence of Graphs") from None
    if not graphs:
        raise ParameterError("graphs must not be empty")
    out = []
    for g in graphs:
        if isinstance(g, Spectrum):
            out.append(g)
        elif isinstance(g, Graph):
            out.append(Spectrum.of(g))
        else:
            raise ParameterError(f"graphs must be h2lmi.Graph objects, got "
                                 f"{type(g).__name__}")
    return out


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
        return _nothing("failed", degree, f"the spectrum enclosure [{l1:.3g}, "
                        f"{lM:.3g}] reaches 0", spectra, t0)
    # stability on the whole interval is necessary for P(l) to exist
    if not stable_on_interval(agent, F, l1, lM):
        return _nothing("not-applicable", degree, "A + l B F is not Hurwitz for "
                        "some l in [l_1, l_M]", spectra, t0)
    if first_unstable(agent.A + G @ agent.C1) is not None:
        return _nothing("not-applicable", degree, "A + G C1 is not Hurwitz",
                        spectra, t0)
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
        return _nothing(status, degree, "; ".join(r for _, r in reasons), spectra, t0)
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
        Qv, fchecks = _filter_part(agent, G, Qt, settings)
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
    except _NotApplicable as exc:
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


def side_certificates(problem, result, *, degree=DEFAULT_DEGREE, settings=None):
    """The a-priori and a-posteriori bounds of a design's gains, beside its
    own ``gamma`` (the ``a_priori_gamma`` / ``a_posteriori_gamma`` of
    ``compare`` rows and sweep tables).

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    result : h2lmi.Result

    Returns
    -------
    dict
        ``a_priori_gamma`` (float or None), ``a_priori_form``,
        ``a_priori_reason`` (why there is none) and ``a_posteriori_gamma``
        (None when the graph is too large for all eigenvalues or the
        certificate fails).
    """
    from ..errors import H2LMIError
    from ..model.graph import DENSE_EIG_LIMIT
    from ..protocols import get_protocol
    from .posteriori import a_posteriori_certificate

    des = result.design
    out = {"a_priori_gamma": None, "a_priori_form": "", "a_priori_reason": "",
           "a_posteriori_gamma": None}
    if not result.stable:
        out["a_priori_reason"] = "unstable closed loop"
        return out
    if "a_posteriori" in des.bounds:
        out["a_posteriori_gamma"] = float(des.bounds["a_posteriori"])
    elif problem.graph.n_followers <= DENSE_EIG_LIMIT:
        try:
            out["a_posteriori_gamma"] = a_posteriori_certificate(
                problem, des.F, des.G, protocol=des.protocol).gamma
        except H2LMIError:
            pass
    if problem.kind != "homogeneous":
        out["a_priori_reason"] = "heterogeneous: the bounds are exact per follower"
        return out
    if not get_protocol(des.protocol).observer_form:
        out["a_priori_reason"] = (f"{des.protocol}: the a-priori certificate needs "
                                  f"the paper's observer form")
        return out
    if des.method == "certified" and des.data.get("source") != "common-P":
        out.update(a_priori_gamma=float(des.gamma),
                   a_priori_form=str(des.data.get("form") or ""))
        return out
    try:
        c = a_priori_certificate(problem, des.F, des.G, degree=degree,
                                 settings=settings)
    except H2LMIError as exc:
        out["a_priori_reason"] = str(exc)
        return out
    if c.certified:
        out.update(a_priori_gamma=float(c.gamma), a_priori_form=c.terms["form"])
    else:
        out["a_priori_reason"] = f"{c.status}: {c.reason}"
    return out
