"""The LMI design methods ``lmi``, ``lmi-free``, the common-``P`` bound and
heterogeneous ``certified``.

Homogeneous problems (docs/theory.md sections 2, 3, 5):

``lmi``
    The paper's own inequalities (Theorem 8) as LMIs, minimising the
    paper's bound ``M (tr(C1 Q P Q C1^T R1^{-1}) + l_M^4 tr(C2 Q C2^T))``
    jointly over ``P``, ``Q`` and ``c_p`` (``F = -c_p R2^{-1} B^T P``) from
    the Riccati recipe. The bound is the paper's: *claimed*.
``lmi-free``
    The same bound with a free gain ``F = Z X^{-1}`` (Lemma 9 with a common
    ``P``; the mode LMIs are convex in ``l``, so ``l_1`` and ``l_M`` imply all
    modes). *Claimed*.
common ``P`` (:func:`certified_common_P_design`)
    The valid per-mode reduction with one ``P`` for every mode: minimise
    ``tr(L1^4) tr(C1 Qt P Qt C1^T R1^{-1}) + tr(L1^2) tr(C2 Qt C2^T)`` over
    ``(X, Z)`` and ``Qt`` (filter inequality with ``E``, not ``E / l_1``),
    from a starting point that is feasible by construction (docs/theory.md
    section 5). A theorem: *certified*, never below the exact ``J``; the
    fallback of method ``certified`` (:mod:`h2lmi.methods.certified`, mode-dependent
    ``P(l)``), which is far tighter.

Heterogeneous problems (docs/theory.md section 4), per follower with Lemma 1:

``lmi``
    Theorem 2's inequalities (``F_i = -R2^{-1} B_i^T P_i``) as LMIs, each
    ``S_i`` minimised; ``gamma = M l_M^2 max_i S_i``. *Certified*.
``lmi-free``
    The same with free ``F_i``. *Certified*.
``certified``
    Free ``F_i`` and the exact weighting ``gamma = sum_i (L1^2)_ii S_i``,
    started from the Riccati solutions with small regularisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CertificateError, RiccatiError
from ..evaluate.inequalities import (
    common_P_checks,
    paper_weights,
    theorem8_checks,
    valid_weights,
)
from ..linalg.affine import bmat
from ..linalg.are import control_gain, observer_gain, solve_care, solve_fare
from ..linalg.checks import sym
from ..linalg.sdp import SolverSettings
from .alternation import Alternation
from .details import AlternationDetails
from .formulation import Formulation
from .result import Design
from .riccati import (
    lemma9_sum,
    paper_homogeneous_design,
)

__all__ = ["CouplingFormulation", "FreeGainFormulation", "lmi_homogeneous_design",
           "lmi_free_homogeneous_design", "certified_common_P_design",
           "constructive_start", "verified_constructive_start",
           "verified_riccati_start", "inv_sym"]


def inv_sym(X):
    """The inverse of a symmetric matrix, symmetrised."""
    return sym(np.linalg.inv(sym(X)))


# ------------------------------------------------------------- formulations
@dataclass(frozen=True, eq=False)
class CouplingFormulation(Formulation):
    """Method ``lmi`` (homogeneous): Theorem 8's inequality in ``X = P^{-1}``
    with the coupling ``c_p`` and ``r_p <= 2 c l - c^2 l^4`` (at both ends
    of the spectrum) as variables; ``F = -c_p R2^{-1} B^T P``."""

    problem: object
    start: tuple
    wP: float
    wQ: float
    E_scale: float = 1.0
    what: str = "lmi"

    def _lmi(self, bmat, v, X, r):
        lM = self.problem.graph.lambda_max
        BRB = v.B @ np.linalg.solve(v.R2, v.B.T)
        return bmat([[v.A @ X + X @ v.A.T - r * BRB, lM**2 * X @ v.C2.T],
                     [lM**2 * v.C2 @ X, -np.eye(v.p)]])

    def p_step(self, prog, v, X, x, e0):
        gr = self.problem.graph
        l1, lM = gr.lambda_min, gr.lambda_max
        r0 = e0["r_p"]
        c = e0["c_p"] * prog.variable()
        r = r0 * prog.variable()
        # r <= 2 c l - c^2 l^4 at both endpoints, divided by r0 so that the
        # solver's tolerance on it is relative to r, as the 2 x 2 LMI
        # [[(2 c l - r) / r0, l^2 c / sqrt(r0)], [., 1]] >= 0 (its Schur
        # complement; P is re-verified with c alone, i.e. with
        # min_l 2 c l - c^2 l^4)
        for ell in (l1, lM):
            off = ell**2 * c / np.sqrt(r0)
            prog.psd(bmat([[(2 * ell * c - r) / r0, off], [off, np.eye(1)]]))
        prog.nonneg(c)
        prog.nonneg(2 / lM**3 - c)
        L = self._lmi(bmat, v, X, r)
        return {"c": c, "r": r}, [(L + L.T) / 2]

    def start_lmis(self, v, X0, e0):
        return [self._lmi(np.block, v, X0, e0["r_p"])]

    def recover(self, v, Xv, ev, Q):
        gr = self.problem.graph
        P = inv_sym(Xv)
        c = float(np.ravel(ev["c"])[0])
        # report the r that c guarantees (what the certificate checks)
        r_p = min(2 * c * ell - c**2 * ell**4 for ell in (gr.lambda_min,
                                                          gr.lambda_max))
        return P, control_gain(v.B, v.R2, P, c), {"c_p": c, "r_p": r_p}

    def verify(self, P, Q, F, G, extra):
        return theorem8_checks(self.problem, P, Q, F, G, extra["c_p"])


@dataclass(frozen=True, eq=False)
class FreeGainFormulation(Formulation):
    """Methods ``lmi-free`` (``reduction="paper"``) and the common-``P``
    bound (``"valid"``): the mode inequalities at ``l_1`` and ``l_M`` with a
    free gain ``F = Z X^{-1}`` (docs/theory.md section 5)."""

    problem: object
    reduction: str
    start: tuple
    wP: float
    wQ: float
    E_scale: float = 1.0
    what: str = "lmi-free"

    def _mode_lmi(self, bmat, v, X, Z, ell):
        C = (ell**2 * (v.C2 @ X + v.D2 @ Z) if self.reduction == "paper"
             else v.C2 @ X / ell + v.D2 @ Z)
        return bmat([[v.A @ X + X @ v.A.T + ell * (v.B @ Z + Z.T @ v.B.T), C.T],
                     [C, -np.eye(v.p)]])

    def _ells(self):
        gr = self.problem.graph
        return sorted({gr.lambda_min, gr.lambda_max})

    def p_step(self, prog, v, X, x, e0):
        Z = x * prog.variable((v.m, v.n))
        lmis = [self._mode_lmi(bmat, v, X, Z, ell) for ell in self._ells()]
        return {"Z": Z}, [(L + L.T) / 2 for L in lmis]

    def start_lmis(self, v, X0, e0):
        # the start's gain in balanced coordinates is recovered from X0 and
        # F: Z0 = F_t X0_t, with F_t = F T
        Z0 = (self.start[2] @ v.T) @ X0
        return [self._mode_lmi(np.block, v, X0, Z0, ell) for ell in self._ells()]

    def recover(self, v, Xv, ev, Q):
        P = inv_sym(Xv)
        return P, ev["Z"] @ P, {}

    def verify(self, P, Q, F, G, extra):
        return common_P_checks(self.problem, P, Q, F, G, reduction=self.reduction)


# ------------------------------------------------------------- homogeneous
#: Growth of the Riccati regularisation when the paper's recipe cannot be
#: re-verified as a starting point (its slack is delta, which can be below
#: what double precision resolves on badly scaled problems).
START_LADDER = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5)


def verified_riccati_start(problem, delta, eta, method):
    """The paper's recipe as a starting point, re-verified.

    Tries ``delta, eta`` and then ten, a hundred, ... times larger values
    (:data:`START_LADDER`) until the Theorem 8 solution passes every check.

    Returns
    -------
    Design
        The Riccati design used (``data["delta"]``, ``data["eta"]`` say which).

    Raises
    ------
    CertificateError or RiccatiError
        Naming the values tried, when none of them can be verified.
    """
    last = None
    for f in START_LADDER:
        try:
            return paper_homogeneous_design(problem, delta=delta * f, eta=eta * f)
        except (CertificateError, RiccatiError) as exc:
            last = exc
    tried = ", ".join(f"{delta * f:.0e}" for f in START_LADDER)
    raise type(last)(f"{method}: no verifiable Riccati starting point (delta = eta "
                     f"x {tried}); last: {last}")


def lmi_homogeneous_design(problem, *, delta=1e-3, eta=1e-3, settings=None,
                           **solver):
    """Method ``lmi`` (homogeneous): Theorem 8 minimised over P, Q and c_p.

    Parameters
    ----------
    problem : HomogeneousProblem
    delta, eta : float
        Regularisation of the Riccati starting point.
    settings : SolverSettings, optional
    **solver
        Overrides of :class:`~h2lmi.linalg.sdp.SolverSettings` fields
        (``tol_feas``, ``rel_margin``, ``max_alternations``...).

    Returns
    -------
    Design
        ``bound = "claimed"``; ``data`` holds ``P, Q, c_p, r_p`` and the
        alternation record (``iterations``, ``history``, ``decrease``...).
    """
    st = SolverSettings.from_options(settings, **solver)
    ag, gr = problem.agent, problem.graph
    start = verified_riccati_start(problem, delta, eta, "lmi")
    d0 = start.data
    form = CouplingFormulation(
        problem, (d0["P"], d0["Q"], start.F, {"c_p": d0["c_p"], "r_p": d0["r_p"]}),
        *paper_weights(gr), E_scale=1 / gr.lambda_min)
    alt = Alternation(ag, form, settings=st)
    res = alt.run()
    bounds = {"paper": res.gamma, "riccati_start": start.gamma}
    if (s := lemma9_sum(problem, res.P, res.Q)) is not None:
        bounds["lemma9"] = s
    return Design("lmi", "homogeneous", res.F, res.G, res.gamma, "claimed",
                  res.certificate, bounds,
                  AlternationDetails.from_result(
                      res, problem.graph, start_delta=start.data.delta,
                      start_eta=start.data.eta))


def constructive_start(problem, *, alpha_factor=2.0, eta=None):
    """A certified starting point by construction (docs/theory.md section 5).

    ``P0`` solves ``A^T P0 + P0 A - P0 B R2^{-1} B^T P0 + I = 0``,
    ``F = -R2^{-1} B^T P0 / l_1`` and ``P = alpha P0`` with
    ``alpha = alpha_factor * max(||C2||^2, 1) / l_1^2``; ``Qt`` is the
    stabilizing filter solution with ``E E^T + eta I`` (``eta`` relative to
    ``||E E^T||`` by default).

    Returns
    -------
    P, Qt, F : ndarrays
    """
    ag, gr = problem.agent, problem.graph
    l1 = gr.lambda_min
    P0 = solve_care(ag.A, ag.B, np.eye(ag.n), ag.R2, name="P0").X
    F = -np.linalg.solve(ag.R2, ag.B.T @ P0) / l1
    alpha = alpha_factor * max(np.linalg.norm(ag.C2, 2)**2, 1.0) / l1**2
    EE = ag.E @ ag.E.T
    if eta is None:
        eta = 1e-6 * max(np.linalg.norm(EE, 2), 1e-12)
    Qt = solve_fare(ag.A, ag.C1, EE + eta * np.eye(ag.n), ag.R1, name="Qt").X
    return alpha * P0, Qt, F


def verified_constructive_start(problem):
    """:func:`constructive_start`, re-verified; the filter regularisation
    (1e-6 to 1 relative to ``||E E^T||``) and ``alpha`` (x2 to x100) grow
    until the valid reduction's inequalities pass in floating point.

    Raises
    ------
    CertificateError
        Naming what was tried, when nothing passes.
    """
    EE = np.linalg.norm(problem.agent.E @ problem.agent.E.T, 2)
    last = None
    for eta_rel in (1e-6, 1e-4, 1e-2, 1.0):
        for af in (2.0, 10.0, 100.0):
            try:
                P, Qt, F = constructive_start(problem, alpha_factor=af,
                                              eta=eta_rel * max(EE, 1e-12))
            except RiccatiError as exc:
                last = exc
                continue
            G = observer_gain(problem.agent.C1, problem.agent.R1, Qt)
            checks = common_P_checks(problem, P, Qt, F, G, reduction="valid")
            if all(c.passed for c in checks):
                return P, Qt, F
            last = CertificateError(", ".join(c.name for c in checks
                                              if not c.passed))
    raise CertificateError(f"certified: no verifiable constructive start (filter "
                           f"regularisation 1e-6 ... 1 x ||E E^T||, alpha x2 ... "
                           f"x100); last failure: {last}")


def _free_homogeneous(problem, reduction, start, settings, method):
    gr = problem.graph
    paper = reduction == "paper"
    weights = paper_weights(gr) if paper else valid_weights(gr)
    form = FreeGainFormulation(problem, reduction, (*start, {}), *weights,
                               E_scale=1 / gr.lambda_min if paper else 1.0,
                               what=method)
    return Alternation(problem.agent, form, settings=settings).run()


def lmi_free_homogeneous_design(problem, *, delta=1e-3, eta=1e-3, settings=None,
                                **solver):
    """Method ``lmi-free`` (homogeneous): the paper's bound, free gain.

    Starts from the Riccati recipe (``delta``, ``eta``); see
    :func:`lmi_homogeneous_design` for the other parameters. ``bound =
    "claimed"`` (the paper's reduction).
    """
    st = SolverSettings.from_options(settings, **solver)
    s = verified_riccati_start(problem, delta, eta, "lmi-free")
    res = _free_homogeneous(problem, "paper", (s.data.P, s.data.Q, s.F),
                            st, "lmi-free")
    bounds = {"paper": res.gamma, "riccati_start": s.gamma}
    if (v := lemma9_sum(problem, res.P, res.Q)) is not None:
        bounds["lemma9"] = v
    gr = problem.graph
    return Design("lmi-free", "homogeneous", res.F, res.G, res.gamma, "claimed",
                  res.certificate, bounds,
                  AlternationDetails.from_result(res, gr, start_delta=s.data.delta,
                                                 start_eta=s.data.eta))


def certified_common_P_design(problem, *, settings=None, **solver):
    """The common-``P`` valid bound (the ``certified`` method before
    mode-dependent certificates, now its fallback; see
    :mod:`h2lmi.methods.certified`).

    Minimises ``tr(L1^4) tr(C1 Qt P Qt C1^T R1^{-1}) + tr(L1^2)
    tr(C2 Qt C2^T)`` over the free gain ``F = Z X^{-1}`` and ``Qt`` from the
    constructive starting point (:func:`constructive_start`). The bound is a
    theorem, re-verified: ``bound = "certified"``. ``bounds["first_step"]``
    is the bound after the first P step (the ``Qt`` of the filter Riccati
    equation; docs/theory.md's 34.46 on the paper's example).
    """
    st = SolverSettings.from_options(settings, **solver)
    gr = problem.graph
    start = verified_constructive_start(problem)
    res = _free_homogeneous(problem, "valid", start, st, "certified")
    bounds = {"valid": res.gamma, "constructive_start": res.history[0]}
    if len(res.history) > 1:
        bounds["first_step"] = res.history[1]
    return Design("certified", "homogeneous", res.F, res.G, res.gamma,
                  "certified", res.certificate, bounds,
                  AlternationDetails.from_result(
                      res, gr, trace_L1_squared=gr.trace_L1_squared,
                      trace_L1_fourth=gr.trace_L1_fourth))
