"""The paper's Riccati recipes: Theorem 8 / Remark 4 and Theorem 2 / Remark 1.

These are the baselines every other method is measured against. They are
implemented exactly as printed (with the typos of docs/theory.md section 8
corrected) and generalised to ``R1 = D1 D1^T`` and ``R2 = D2^T D2`` other
than the identity, as Lemma 1 allows.

* Homogeneous (Theorem 8): ``F = -c_p R2^{-1} B^T P``,
  ``G = -Q C1^T R1^{-1}`` with

      A^T P + P A - r_p P B R2^{-1} B^T P + l_M^4 C2^T C2 + delta I = 0,
      A Q + Q A^T - Q C1^T R1^{-1} C1 Q + E E^T / l_1^2 + eta I = 0,

  ``r_p = 2 c_p l - c_p^2 l^4`` at ``l = l_1`` (case 1, ``c_p < c_p*``) or
  ``l = l_M`` (case 2, ``c_p* <= c_p < 2 / l_M^3``), and the bound
  ``gamma = M (tr(C1 Q P Q C1^T R1^{-1}) + l_M^4 tr(C2 Q C2^T))``.
  The bound rests on Theorem 7, which is not valid in general (docs/theory.md
  section 3), so it is reported as *claimed*.
* Heterogeneous (Theorem 2): per follower ``F_i = -R2^{-1} B_i^T P_i``,
  ``G_i = -Q_i C1_i^T R1^{-1}`` and ``S_i`` the Lemma-1 trace; the bound
  ``M l_M^2 max_i S_i`` (and the sharper ``l_M^2 sum_i S_i`` of Theorem 1
  and ``sum_i (L1^2)_ii S_i`` of docs/theory.md section 4) is valid, hence
  *certified* once its inequalities are re-verified.
"""

from __future__ import annotations

import numpy as np

from .._validation import positive_scalar
from ..evaluate.inequalities import (
    check_lemma1,
    lemma1_trace,
    paper_bound,
    require,
    theorem8_checks,
    trace_bound,
)
from ..evaluate.posteriori import a_posteriori_certificate
from ..linalg.are import control_gain, observer_gain, solve_care, solve_fare
from ..model.graph import DENSE_EIG_LIMIT
from .details import DirectedRiccatiDetails, RiccatiDetails, RiccatiFollowersDetails
from .result import Design

__all__ = ["cp_star", "paper_homogeneous_design", "paper_heterogeneous_design",
           "directed_homogeneous_design", "directed_riccati_gains",
           "follower_riccati", "theorem2_bounds"]


def cp_star(l1, lM):
    """Remark 4's choice ``c_p* = 2 / ((l_1 + l_M)(l_1^2 + l_M^2))``."""
    return 2.0 / ((l1 + lM) * (l1**2 + lM**2))


def theorem8_gains(agent, P, Q, c_p):
    """``F = -c_p R2^{-1} B^T P`` and ``G = -Q C1^T R1^{-1}``."""
    F = control_gain(agent.B, agent.R2, P, c_p)
    G = observer_gain(agent.C1, agent.R1, Q)
    return F, G


def theorem8_certificate(problem, P, Q, F, G, c_p, method):
    """Every hypothesis of Theorem 8 / Lemma 9 re-verified (raises if one fails)."""
    return require(method, "the Theorem 8 solution",
                   theorem8_checks(problem, P, Q, F, G, c_p))


def lemma9_sum(problem, P, Q):
    """Lemma 9's sum with ``P_i = P`` (``None`` for huge graphs)."""
    a, g = problem.agent, problem.graph
    if g.n_followers > DENSE_EIG_LIMIT:
        return None
    lam = np.asarray(g.eigenvalues)
    return trace_bound(a, P, Q, float(g.n_followers), float(np.sum(lam**4)))


def paper_homogeneous_design(problem, *, c_p=None, delta=1e-3, eta=1e-3):
    """Theorem 8 with Remark 4 (the paper's homogeneous recipe).

    Parameters
    ----------
    problem : HomogeneousProblem
    c_p : float, optional
        Coupling gain, ``0 < c_p < 2 / l_M^3``; default ``c_p*`` (Remark 4).
    delta, eta : float
        Regularisation of the two Riccati equations (paper: ``1e-3``).

    Returns
    -------
    Design
        ``bound = "claimed"``; ``data`` holds ``P, Q, c_p, r_p, case,
        delta, eta, lambda_min, lambda_max``; ``bounds`` holds ``"paper"``
        (the Theorem 8 gamma) and ``"lemma9"`` (Lemma 9's sum with
        ``P_i = P``).

    Raises
    ------
    ParameterError
        ``c_p``, ``delta`` or ``eta`` out of range.
    RiccatiError
        A Riccati equation has no stabilizing solution.
    CertificateError
        The returned solution fails the floating-point checks.

    Examples
    --------
    >>> import h2lmi
    >>> d = h2lmi.paper_homogeneous_design(h2lmi.builtin_problem("paper-homogeneous"))
    >>> round(d.gamma, 4), d.bound          # the paper prints 288.2621
    (288.2621, 'claimed')
    """
    ag, gr = problem.agent, problem.graph
    A, B, E, C1, C2 = ag.A, ag.B, ag.E, ag.C1, ag.C2
    l1, lM = gr.lambda_min, gr.lambda_max
    cstar = cp_star(l1, lM)
    c = cstar if c_p is None else positive_scalar("c_p", c_p, upper=2 / lM**3)
    delta = positive_scalar("delta", delta)
    eta = positive_scalar("eta", eta)
    case = 1 if c < cstar else 2
    l_case = l1 if case == 1 else lM
    r_p = 2 * c * l_case - c**2 * l_case**4
    I = np.eye(ag.n)
    P = solve_care(A, B, lM**4 * C2.T @ C2 + delta * I, ag.R2 / r_p, name="P").X
    Q = solve_fare(A, C1, E @ E.T / l1**2 + eta * I, ag.R1, name="Q").X
    F, G = theorem8_gains(ag, P, Q, c)
    cert = theorem8_certificate(problem, P, Q, F, G, c, "riccati")
    gamma = paper_bound(problem, P, Q)
    bounds = {"paper": gamma}
    if (s := lemma9_sum(problem, P, Q)) is not None:
        bounds["lemma9"] = s
    return Design(
        method="riccati", kind="homogeneous", F=F, G=G, gamma=gamma,
        bound="claimed", certificate=cert, bounds=bounds,
        data=RiccatiDetails(P, Q, c, cstar, r_p, case, delta, eta, l1, lM))


def directed_riccati_gains(problem, delta=1e-3, eta=1e-3):
    """``(F, G, P, Q, c, min Re lambda)`` of :func:`directed_homogeneous_design`
    (no certificate)."""
    ag = problem.agent
    I = np.eye(ag.n)
    P = solve_care(ag.A, ag.B, ag.C2.T @ ag.C2 + delta * I, ag.R2, name="P").X
    Q = solve_fare(ag.A, ag.C1, ag.E @ ag.E.T + eta * I, ag.R1, name="Q").X
    re_min = float(problem.graph.complex_eigenvalues.real.min())
    c = 1.0 / (2.0 * re_min)
    F, G = theorem8_gains(ag, P, Q, c)
    return F, G, P, Q, c, re_min


def directed_homogeneous_design(problem, *, delta=1e-3, eta=1e-3):
    """The Riccati recipe on a directed follower graph (docs/theory.md
    section 11).

    ``P`` and ``Q`` solve the single-agent control and filter Riccati
    equations ``A^T P + P A - P B R2^{-1} B^T P + C2^T C2 + delta I = 0`` and
    ``A Q + Q A^T - Q C1^T R1^{-1} C1 Q + E E^T + eta I = 0``; ``G = -Q C1^T
    R1^{-1}`` and ``F = -c R2^{-1} B^T P`` with the coupling gain ``c = 1 /
    (2 min_i Re lambda_i)`` over the (complex) eigenvalues of ``L1``: then
    ``(A + lambda B F)^* P + P (A + lambda B F) = -(C2^T C2 + delta I) - (2 c
    Re lambda - 1) P B R2^{-1} B^T P < 0``, so every mode is stable (Li,
    Duan, Chen and Huang's consensus-region argument for directed graphs).
    The paper's Theorem 8 bound needs real eigenvalues and is not defined
    here: ``gamma`` is the a-posteriori certificate of these gains on the
    full error system (:func:`h2lmi.evaluate.posteriori.a_posteriori_certificate`),
    re-verified.
    """

    delta = positive_scalar("delta", delta)
    eta = positive_scalar("eta", eta)
    F, G, P, Q, c, re_min = directed_riccati_gains(problem, delta, eta)
    post = a_posteriori_certificate(problem, F, G)
    return Design(
        method="riccati", kind="homogeneous", F=F, G=G, gamma=post.gamma,
        bound="certified", certificate=post.certificate,
        bounds={"a_posteriori": post.gamma},
        data=DirectedRiccatiDetails(P, Q, c, re_min, delta, eta, post.rel_gap))


def follower_riccati(agent, *, delta=1e-3, eta=1e-3, name="follower"):
    """Remark 1's Riccati solutions for one follower.

    Returns
    -------
    F, G, P, Q : ndarrays
    S : float
        ``tr(C1 Q P Q C1^T R1^{-1}) + tr(C2 Q C2^T)`` (Lemma 1's bound).
    checks : list of Check
        Lemma 1's hypotheses, re-verified (not yet required to pass).
    """
    delta = positive_scalar("delta", delta)
    eta = positive_scalar("eta", eta)
    A, B, E, C1, C2 = agent.A, agent.B, agent.E, agent.C1, agent.C2
    I = np.eye(agent.n)
    P = solve_care(A, B, C2.T @ C2 + delta * I, agent.R2, name=f"{name}: P").X
    Q = solve_fare(A, C1, E @ E.T + eta * I, agent.R1, name=f"{name}: Q").X
    F = control_gain(B, agent.R2, P)
    G = observer_gain(C1, agent.R1, Q)
    return F, G, P, Q, lemma1_trace(agent, P, Q), check_lemma1(agent, P, Q, F, G,
                                                               name=name)


def theorem2_bounds(graph, S):
    """Theorem 2 (``M l_M^2 max S_i``), Theorem 1 (``l_M^2 sum S_i``) and the
    exact weighting of docs/theory.md section 4 (``sum (L1^2)_ii S_i``)."""
    S = np.asarray(S, float)
    lM = graph.lambda_max
    return {"theorem2": graph.n_followers * lM**2 * float(S.max()),
            "theorem1": lM**2 * float(S.sum()),
            "weighted": float(np.dot(graph.diag_L1_squared, S))}


def paper_heterogeneous_design(problem, *, delta=1e-3, eta=1e-3):
    """Theorem 2 with Remark 1 (the paper's heterogeneous recipe).

    Parameters
    ----------
    problem : HeterogeneousProblem
    delta, eta : float
        Regularisation of the Riccati equations (paper: ``1e-3``).

    Returns
    -------
    Design
        ``gamma = M l_M^2 max_i S_i`` (Theorem 2), ``bound = "certified"``;
        ``bounds`` also holds ``"theorem1" = l_M^2 sum_i S_i`` and
        ``"weighted" = sum_i (L1^2)_ii S_i``; ``data`` holds the tuples
        ``P, Q, S`` and ``delta, eta, lambda_max``.

    Raises
    ------
    RiccatiError
        A follower's Riccati equation has no stabilizing solution.
    CertificateError
        A solution fails the floating-point checks.

    Examples
    --------
    >>> import h2lmi
    >>> p = h2lmi.builtin_problem("paper-heterogeneous")
    >>> d = h2lmi.paper_heterogeneous_design(p)
    >>> round(d.gamma, 2), d.bound
    (114.59, 'certified')
    """
    Fs, Gs, Ps, Qs, Ss, checks = [], [], [], [], [], []
    for i, ag in enumerate(problem.followers):
        F, G, P, Q, S, chk = follower_riccati(ag, delta=delta, eta=eta,
                                              name=f"follower {i + 1}")
        Fs.append(F), Gs.append(G), Ps.append(P), Qs.append(Q), Ss.append(S)
        checks += chk
    cert = require("riccati", "the Theorem 2 solution", checks)
    bounds = theorem2_bounds(problem.graph, Ss)
    return Design(
        method="riccati", kind="heterogeneous", F=tuple(Fs), G=tuple(Gs),
        gamma=bounds["theorem2"], bound="certified", certificate=cert,
        bounds=bounds,
        data=RiccatiFollowersDetails(tuple(Ps), tuple(Qs), np.array(Ss),
                                     float(delta), float(eta),
                                     problem.graph.lambda_max))
