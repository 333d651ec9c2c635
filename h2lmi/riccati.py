"""The paper's Riccati recipes: Theorem 8 / Remark 4 and Theorem 2 / Remark 1.

These are the baselines every other method is measured against. They are
implemented exactly as printed (with the typos of math.md section 8
corrected) and generalised to ``R1 = D1 D1^T`` and ``R2 = D2^T D2`` other
than the identity, as Lemma 1 allows.

* Homogeneous (Theorem 8): ``F = -c_p R2^{-1} B^T P``,
  ``G = -Q C1^T R1^{-1}`` with

      A^T P + P A - r_p P B R2^{-1} B^T P + l_M^4 C2^T C2 + delta I = 0,
      A Q + Q A^T - Q C1^T R1^{-1} C1 Q + E E^T / l_1^2 + eta I = 0,

  ``r_p = 2 c_p l - c_p^2 l^4`` at ``l = l_1`` (case 1, ``c_p < c_p*``) or
  ``l = l_M`` (case 2, ``c_p* <= c_p < 2 / l_M^3``), and the bound
  ``gamma = M (tr(C1 Q P Q C1^T R1^{-1}) + l_M^4 tr(C2 Q C2^T))``.
  The bound rests on Theorem 7, which is not valid in general (math.md
  section 3), so it is reported as *claimed*.
* Heterogeneous (Theorem 2): per follower ``F_i = -R2^{-1} B_i^T P_i``,
  ``G_i = -Q_i C1_i^T R1^{-1}`` and ``S_i`` the Lemma-1 trace; the bound
  ``M l_M^2 max_i S_i`` (and the sharper ``l_M^2 sum_i S_i`` of Theorem 1
  and ``sum_i (L1^2)_ii S_i`` of math.md section 4) is valid, hence
  *certified* once its inequalities are re-verified.
"""

from __future__ import annotations

import numpy as np

from ._validation import positive_scalar
from .are import control_are, filter_are
from .checks import (Certificate, check_hurwitz, check_negative_definite,
                     check_positive_definite)
from .design import Design
from .errors import CertificateError
from .graph import DENSE_EIG_LIMIT

__all__ = ["cp_star", "paper_homogeneous_design", "paper_heterogeneous_design",
           "follower_riccati", "strictness_margin",
           "MARGIN_FACTOR"]

#: Strict inequalities are verified as ``lambda_max < -margin`` with
#: ``margin = MARGIN_FACTOR * n * eps * scale`` and ``scale`` the sum of the
#: 2-norms of the terms of the inequality: a hundred times the rounding error
#: of forming the sum and of the symmetric eigensolver (about ``n eps scale``).
MARGIN_FACTOR = 100.0


def strictness_margin(terms):
    """The margin used to verify ``sum(terms) < 0`` (see :data:`MARGIN_FACTOR`)."""
    n = terms[0].shape[0]
    scale = sum(np.linalg.norm(t, 2) for t in terms)
    return MARGIN_FACTOR * n * np.finfo(float).eps * scale


def cp_star(l1, lM):
    """Remark 4's choice ``c_p* = 2 / ((l_1 + l_M)(l_1^2 + l_M^2))``."""
    return 2.0 / ((l1 + lM) * (l1**2 + lM**2))


def _ineq_check(name, terms):
    """Check ``sum(terms) < 0`` with a margin relative to the terms' size."""
    return check_negative_definite(name, sum(terms),
                                   margin=strictness_margin(terms))


def _tr(X):
    return float(np.trace(X))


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
    """
    ag, gr = problem.agent, problem.graph
    A, B, E, C1, C2 = ag.A, ag.B, ag.E, ag.C1, ag.C2
    R1, R2 = ag.R1, ag.R2
    n, M = ag.n, gr.n_followers
    l1, lM = gr.lambda_min, gr.lambda_max
    cstar = cp_star(l1, lM)
    c = cstar if c_p is None else positive_scalar("c_p", c_p, upper=2 / lM**3)
    delta = positive_scalar("delta", delta)
    eta = positive_scalar("eta", eta)
    case = 1 if c < cstar else 2
    l_case = l1 if case == 1 else lM
    r_p = 2 * c * l_case - c**2 * l_case**4
    I = np.eye(n)
    P = control_are(A, B, lM**4 * C2.T @ C2 + delta * I, R2 / r_p, name="P")
    Q = filter_are(A, C1, E @ E.T / l1**2 + eta * I, R1, name="Q")
    F = -c * np.linalg.solve(R2, B.T @ P)
    G = -Q @ C1.T @ np.linalg.inv(R1)
    trPQ = _tr(C1 @ Q @ P @ Q @ C1.T @ np.linalg.inv(R1))
    trQ = _tr(C2 @ Q @ C2.T)
    gamma = M * (trPQ + lM**4 * trQ)
    lam = np.asarray(gr.eigenvalues) if M <= DENSE_EIG_LIMIT else np.array([l1, lM])
    lemma9 = float(np.sum(trPQ + lam**4 * trQ)) if M <= DENSE_EIG_LIMIT else None

    PBRBP = P @ B @ np.linalg.solve(R2, B.T @ P)
    coef = c**2 * l_case**4 - 2 * c * l_case
    checks = [
        check_positive_definite("P > 0", P),
        check_positive_definite("Q > 0", Q),
        _ineq_check(f"(thm8_c{2 if case == 1 else 1}_p) at l = "
                    f"{'l_1' if case == 1 else 'l_M'}",
                    [A.T @ P, P @ A, coef * PBRBP, lM**4 * C2.T @ C2]),
        _ineq_check("(thm8_c1_q)", [A @ Q, Q @ A.T,
                                   -Q @ C1.T @ np.linalg.solve(R1, C1 @ Q),
                                   E @ E.T / l1**2]),
    ]
    # Lemma 9's mode inequalities with P_i = P (all modes, or the endpoints
    # for huge graphs: the left side is convex in l there, see math.md s. 5)
    worst = None
    for li in lam:
        Acl = A + li * B @ F
        Cz = li**2 * (C2 + ag.D2 @ F)
        chk = _ineq_check("(Lemma9_P), all modes", [Acl.T @ P, P @ Acl,
                                                    Cz.T @ Cz])
        if worst is None or chk.value - chk.threshold > worst.value - worst.threshold:
            worst = chk
    checks.append(worst)
    checks.append(check_hurwitz("A + G C1 Hurwitz", A + G @ C1))
    checks.append(check_hurwitz("A + l_i B F Hurwitz, all modes",
                                A[None] + lam[:, None, None] * (B @ F)[None]))
    cert = Certificate(tuple(checks))
    if not cert.passed:
        failed = ", ".join(f"{c.name} ({c.value:.3g} !< {c.threshold:.3g})"
                           for c in cert.failed())
        raise CertificateError(f"riccati: the Theorem 8 solution fails "
                               f"re-verification: {failed}")
    bounds = {"paper": gamma}
    if lemma9 is not None:
        bounds["lemma9"] = lemma9
    return Design(
        method="riccati", kind="homogeneous", F=F, G=G, gamma=gamma,
        bound="claimed", certificate=cert, bounds=bounds,
        data={"P": P, "Q": Q, "c_p": c, "c_p_star": cstar, "r_p": r_p,
              "case": case, "delta": delta, "eta": eta,
              "lambda_min": l1, "lambda_max": lM})


def follower_riccati(agent, *, delta=1e-3, eta=1e-3, name="follower"):
    """Remark 1's Riccati solutions for one follower.

    Returns
    -------
    F, G, P, Q : ndarrays
    S : float
        ``tr(C1 Q P Q C1^T R1^{-1}) + tr(C2 Q C2^T)`` (Lemma 1's bound).
    checks : list of Check
    """
    A, B, E, C1, C2 = agent.A, agent.B, agent.E, agent.C1, agent.C2
    R1, R2 = agent.R1, agent.R2
    I = np.eye(agent.n)
    P = control_are(A, B, C2.T @ C2 + delta * I, R2, name=f"{name}: P")
    Q = filter_are(A, C1, E @ E.T + eta * I, R1, name=f"{name}: Q")
    F = -np.linalg.solve(R2, B.T @ P)
    G = -Q @ C1.T @ np.linalg.inv(R1)
    S = _tr(C1 @ Q @ P @ Q @ C1.T @ np.linalg.inv(R1)) + _tr(C2 @ Q @ C2.T)
    Acl = A + B @ F
    checks = [
        check_positive_definite(f"{name}: P > 0", P),
        check_positive_definite(f"{name}: Q > 0", Q),
        _ineq_check(f"{name}: (riccati_F)", [Acl.T @ P, P @ Acl, C2.T @ C2,
                                            F.T @ R2 @ F]),
        _ineq_check(f"{name}: (thm2_q)", [A @ Q, Q @ A.T,
                                         -Q @ C1.T @ np.linalg.solve(R1, C1 @ Q),
                                         E @ E.T]),
        check_hurwitz(f"{name}: A + B F Hurwitz", Acl),
        check_hurwitz(f"{name}: A + G C1 Hurwitz", A + G @ C1),
    ]
    return F, G, P, Q, S, checks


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
    """
    delta = positive_scalar("delta", delta)
    eta = positive_scalar("eta", eta)
    gr = problem.graph
    M, lM = gr.n_followers, gr.lambda_max
    Fs, Gs, Ps, Qs, Ss, checks = [], [], [], [], [], []
    for i, ag in enumerate(problem.followers):
        F, G, P, Q, S, chk = follower_riccati(ag, delta=delta, eta=eta,
                                              name=f"follower {i + 1}")
        Fs.append(F), Gs.append(G), Ps.append(P), Qs.append(Q), Ss.append(S)
        checks += chk
    cert = Certificate(tuple(checks))
    if not cert.passed:
        failed = ", ".join(c.name for c in cert.failed())
        raise CertificateError(f"riccati: the Theorem 2 solution fails "
                               f"re-verification: {failed}")
    S = np.array(Ss)
    gamma = M * lM**2 * float(S.max())
    bounds = {"theorem2": gamma, "theorem1": lM**2 * float(S.sum()),
              "weighted": float(np.dot(gr.diag_L1_squared, S))}
    return Design(
        method="riccati", kind="heterogeneous", F=tuple(Fs), G=tuple(Gs),
        gamma=gamma, bound="certified", certificate=cert, bounds=bounds,
        data={"P": tuple(Ps), "Q": tuple(Qs), "S": S, "delta": delta,
              "eta": eta, "lambda_max": lM})
