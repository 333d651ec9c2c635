"""The filter part of a mode-dependent certificate: a verified ``Qt > 0`` with
the filter inequality and ``Qt C1^T = -G R1`` for the observer gain ``G`` (the
candidate if it verifies, else a small semidefinite program over the free
part of ``Qt``)."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..errors import CertificateError, SolverError
from ..linalg.affine import Program, trace
from ..linalg.checks import (
    Check,
    check_positive_definite,
    first_unstable,
    sym,
)
from ..linalg.conic import (
    conic_solution,
)
from .inequalities import inequality_check

__all__ = ["filter_part", "NotApplicable"]


def filter_part(agent, G, Qt_candidate, settings):
    """A verified ``Qt`` with ``Qt C1^T = -G R1`` for ``G``: the candidate
    if it verifies, else the solution of ``min tr(C2 Qt C2^T)`` over
    ``Qt = Q0 + W N W^T`` (``W`` a basis of ``ker C1``).

    Returns ``(Qt, checks)`` or raises ``NotApplicable`` / ``CertificateError``.
    """
    A, C1, E, R1 = agent.A, agent.C1, agent.E, agent.R1
    H = -G @ R1
    CH = C1 @ H
    asym = np.linalg.norm(CH - CH.T) / max(np.linalg.norm(C1) * np.linalg.norm(H),
                                           1e-300)
    if asym > 1e-9:
        raise NotApplicable(f"G is not of the form -Qt C1^T R1^-1 (C1 G R1 is "
                             f"not symmetric: relative asymmetry {asym:.1e}); "
                             f"the reduction needs an observer gain of that form")
    Acl = A + G @ C1
    if first_unstable(Acl) is not None:
        raise NotApplicable("A + G C1 is not Hurwitz")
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


class NotApplicable(Exception):
    pass
