"""A-posteriori H2 certificates for any gains.

For a stable loop ``x' = A x + E d, z = C x`` and any ``X > 0`` with
``A X + X A^T + E E^T < 0``, the controllability Gramian ``X_c`` satisfies
``X_c < X``, hence ``||T||_2^2 = tr(C X_c C^T) <= tr(C X C^T)``. Taking
``X`` the Gramian of a slightly inflated input, ``E E^T + eps I``, makes the
bound tight (within ``rel_gap`` of the exact cost) and the inequality
strict by ``eps``; both are re-verified in floating point. Applied mode by
mode (homogeneous, docs/theory.md section 1) or follower by follower
(heterogeneous, with the weights ``(L1^2)_ii``), this certifies a bound
for any protocol gains, whatever method produced them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import gains, problem_kind
from ..errors import CertificateError
from ..linalg.checks import Certificate, Check, check_hurwitz, first_unstable
from ..linalg.lyap import solve_lyapunov_batched
from ..model.problem import Gains, Problem
from ..protocols import get_protocol
from .inequalities import MARGIN_FACTOR

__all__ = ["Posteriori", "a_posteriori_certificate"]


@dataclass(frozen=True, eq=False)
class Posteriori:
    """An a-posteriori certificate ``J <= gamma``.

    Attributes
    ----------
    gamma : float
        The certified bound ``sum_i w_i tr(C_i X_i C_i^T)``.
    J : float
        The exact cost, from the same mode / follower systems.
    eps : float
        The inflation ``eps`` relative to ``max_i ||E_i E_i^T||``.
    certificate : Certificate
        ``X_i > 0`` (Cholesky), the strict Lyapunov inequalities (worst
        mode), Hurwitz tests.
    """

    gamma: float
    J: float
    eps: float
    certificate: Certificate

    @property
    def rel_gap(self):
        """``gamma / J - 1`` (0 when both vanish)."""
        if self.J > 0:
            return self.gamma / self.J - 1.0
        return 0.0 if self.gamma == 0 else float("inf")


def _certify_stack(A, E, C, weights, rel_gap, what):
    """Certificate for a stack of loops with common shapes; returns
    (gamma, J, eps, checks).

    The Gramians are refined in mixed precision and the certificate
    matrices ``X_i`` are kept in ``numpy.longdouble``; the inequality
    ``A X + X A^T + E E^T`` is formed in ``longdouble`` from the double
    data, so its rounding margin is ``MARGIN_FACTOR n eps_ld`` times the
    terms (plus double rounding of the small result), far smaller than in
    double: high-gain loops then verify with an inflation near ``rel_gap``.
    """
    ld = np.longdouble
    if C.ndim == 2:
        C = np.broadcast_to(C, (A.shape[0],) + C.shape)
    Ct = np.swapaxes(C, -1, -2)
    EE = E @ np.swapaxes(E, -1, -2)
    n = A.shape[-1]
    X = solve_lyapunov_batched(A, EE.astype(ld), refine=1)
    XI = solve_lyapunov_batched(A, np.broadcast_to(np.eye(n, dtype=ld), A.shape),
                                refine=1)
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(XI))):
        raise CertificateError(f"a-posteriori certificate ({what}): the Gramians "
                               f"are not finite (the loops are too ill-conditioned)")
    Al, EEl, Cl, Ctl = (x.astype(ld) for x in (A, EE, C, Ct))
    J_i = np.einsum("kii->k", Cl @ X @ Ctl)
    JI_i = np.einsum("kii->k", Cl @ XI @ Ctl)
    w = np.asarray(weights, dtype=ld)
    J = float(w @ J_i)
    scale = max(float(np.linalg.norm(EE, 2, axis=(-2, -1)).max()), 1e-300)
    # eps relative to ||E E^T||: gamma - J = eps * scale * sum w_i tr(C XI C^T)
    eps = rel_gap * J / max(scale * float(w @ JI_i), 1e-300) if J > 0 else rel_gap
    eps_ld = float(np.finfo(ld).eps)
    hurwitz = check_hurwitz(f"{what}: A_i Hurwitz, all", A)
    for _ in range(8):
        Xe = X + ld(eps * scale) * XI
        worst = _worst_lyapunov(Al, Xe, EEl, eps_ld, what)
        if worst[0] < worst[1]:
            break
        eps *= 10
    # the bound is tr(C X C^T) of the exact longdouble X: add a bound on the
    # rounding of its computation (each diagonal entry of C X C^T is a sum of
    # 2 n products: at most 2 n eps_ld times the same sum in absolute values;
    # with high gains C is large where X is small, and the sum cancels)
    trace_abs = np.einsum("kii->k", np.abs(Cl) @ np.abs(Xe) @ np.abs(Ctl))
    gamma = float(w @ np.einsum("kii->k", Cl @ Xe @ Ctl)
                  + 4 * n * ld(eps_ld) * (w @ trace_abs))
    gamma = float(gamma * (1 + 2 * np.finfo(float).eps))   # its rounding to double
    lyap_ok = worst[0] < worst[1]
    Xd = [((x + x.T) / 2).astype(float) for x in Xe]
    lam_min = float(min(np.linalg.eigvalsh(x)[0] for x in Xd))
    # rounding of a double eigenvalue: n eps ||X||, with a factor 10
    rounding = 10 * n * np.finfo(float).eps * max(np.linalg.norm(x, 2) for x in Xd)
    # X_i > 0 follows from the two checks below: X_i - Xc_i solves a Lyapunov
    # equation with the positive definite right side -(A X + X A^T + E E^T)
    # and A_i Hurwitz, so X_i > Xc_i >= 0 (a double-precision Cholesky of the
    # nearly singular Gramian of a high-gain loop would fail spuriously); the
    # double lambda_min must agree with that up to its rounding
    checks = [Check(f"{what}: X_i > 0, all", -lam_min, rounding,
                    lyap_ok and hurwitz.passed and -lam_min < rounding,
                    "implied by the strict Lyapunov inequality and A_i Hurwitz; "
                    "value = -min lambda_min(X_i) in double, threshold its "
                    "rounding error 10 n eps ||X_i||"),
              Check(f"{what}: A_i X_i + X_i A_i^T + E_i E_i^T < 0, all", worst[0],
                    worst[1], lyap_ok,
                    "largest eigenvalue, worst loop (formed in longdouble)"),
              hurwitz]
    return gamma, J, eps, checks


def _worst_lyapunov(Al, Xe, EEl, eps_ld, what):
    """``(largest eigenvalue, -rounding margin)`` of ``A X + X A^T + E E^T``
    (formed in longdouble) over the stack, for the loop closest to failing
    ``eigenvalue < -margin``."""
    n = Al.shape[-1]
    worst = None
    for k in range(Al.shape[0]):
        terms = [Al[k] @ Xe[k], Xe[k] @ Al[k].T, EEl[k]]
        lhs = (terms[0] + terms[1] + terms[2]).astype(float)
        if not np.all(np.isfinite(lhs)):
            raise CertificateError(f"a-posteriori certificate ({what}): the "
                                   f"inflated Gramian overflows; no bound")
        try:
            lam = float(np.linalg.eigvalsh((lhs + lhs.T) / 2)[-1])
        except np.linalg.LinAlgError as exc:
            raise CertificateError(f"a-posteriori certificate ({what}): "
                                   f"{exc}") from None
        tsum = sum(np.linalg.norm(t.astype(float), 2) for t in terms)
        margin = (MARGIN_FACTOR * n * (eps_ld * tsum
                                       + np.finfo(float).eps
                                       * np.linalg.norm(lhs, 2)))
        val = (lam, -margin)
        if worst is None or val[0] - val[1] > worst[0] - worst[1]:
            worst = val
    return worst


#: Largest full error system (states) certified on a directed graph: the
#: certificate is formed and checked in extended precision without BLAS.
DIRECTED_STATES_LIMIT = 1200


def _certify_directed(problem, proto, F, G, rel_gap):
    """The certificate on the full ``2 M n``-state error system (a directed
    graph has no independent modes)."""
    Ao, Eo, Co, keep = proto.error_system(problem, F, G)
    if Ao.shape[0] > DIRECTED_STATES_LIMIT:
        raise CertificateError(
            f"a-posteriori certificate: on a directed graph it is checked on the "
            f"full error system, here {Ao.shape[0]} states (limit "
            f"{DIRECTED_STATES_LIMIT}); h2_cost evaluates J exactly at any size")
    if first_unstable(Ao) is not None:
        raise CertificateError("a-posteriori certificate: the closed loop is "
                               "not stable, J = inf")
    return _certify_stack(Ao[None], Eo[None], Co, np.ones(1), rel_gap,
                          "full error system")


def a_posteriori_certificate(problem: Problem, F: Gains, G: Gains, *,
                             rel_gap: float = 1e-7,
                             protocol: str = "paper") -> Posteriori:
    """Certify ``J(F, G) <= gamma`` for any gains, mode by mode.

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    F, G : gains (one per follower for heterogeneous problems)
    rel_gap : float
        Target ``gamma / J - 1``; the inflation grows tenfold (up to eight
        times) when the strict inequality cannot be verified at that size.
    protocol : {"paper", "li2017"}
        Whose mode systems to certify (``li2017``: ``F = K``, ``G = c L``).

    Returns
    -------
    Posteriori

    Raises
    ------
    CertificateError
        The closed loop is not stable (no finite bound exists), or the
        inequalities cannot be verified.
    ShapeError, ParameterError
        Gains of the wrong shape or type; not a problem; unknown protocol.

    Examples
    --------
    >>> import h2lmi
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> r = h2lmi.design(p, "riccati")
    >>> post = h2lmi.a_posteriori_certificate(p, r.F, r.G)
    >>> post.certificate.passed, post.J <= post.gamma <= post.J * (1 + 1e-6)
    (True, True)
    """
    proto = get_protocol(protocol, problem_kind(problem, "a_posteriori_certificate"))
    F, G = gains(problem, F, G)
    if problem.kind == "homogeneous" and problem.graph.directed:
        gamma, J, eps, checks = _certify_directed(problem, proto, F, G, rel_gap)
    elif problem.kind == "homogeneous":
        A, E, C = proto.mode_systems(problem, F, G)
        if first_unstable(A) is not None:
            raise CertificateError("a-posteriori certificate: the closed loop is "
                                   "not stable, J = inf")
        gamma, J, eps, checks = _certify_stack(A, E, C, np.ones(A.shape[0]),
                                               rel_gap, "modes")
    else:
        w = np.asarray(problem.graph.diag_L1_squared)
        gamma = J = 0.0
        eps = 0.0
        checks = []
        for i, (A, E, C) in enumerate(proto.follower_systems(problem, F, G)):
            if first_unstable(A) is not None:
                raise CertificateError(f"a-posteriori certificate: follower "
                                       f"{i + 1}'s loop is not stable, J = inf")
            g, j, e, chk = _certify_stack(A[None], E[None], C, w[i:i + 1], rel_gap,
                                          f"follower {i + 1}")
            gamma, J, eps, checks = gamma + g, J + j, max(eps, e), checks + chk
    cert = Certificate(tuple(checks))
    if not cert.passed:
        failed = ", ".join(c.name for c in cert.failed())
        raise CertificateError(f"a-posteriori certificate fails re-verification: "
                               f"{failed}")
    return Posteriori(gamma, J, eps, cert)
