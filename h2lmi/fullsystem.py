"""The full error systems of the paper and their H2 norm via python-control.

This is the independent reference for :mod:`h2lmi.h2`: it builds the
``2Mn``-state system (compact_containment_dynamic) or the heterogeneous
system (compact_heter_containment) exactly as printed in the paper and asks
python-control for its H2 norm (``system_norm(sys, 2, method="scipy")``).
It is meant for checking, not for speed.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla

from .errors import NumericalError
from .h2 import H2Cost, STABILITY_RTOL

__all__ = ["homogeneous_error_system", "heterogeneous_error_system",
           "full_cost", "system_h2"]


def homogeneous_error_system(problem, F, G):
    """Matrices ``(A_o, E_o, C_o)`` of (compact_containment_dynamic).

    States ``(xi_x, xi_w)`` of size ``2 M n``, input ``d`` of size ``M q``,
    output ``eps`` of size ``M p``.
    """
    ag = problem.agent
    F, G = np.asarray(F, float), np.asarray(G, float)
    L1 = problem.graph.L1_dense()
    I = np.eye(L1.shape[0])
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    Ao = np.block([[np.kron(I, A), np.kron(I, B @ F)],
                   [-np.kron(L1, G @ C1),
                    np.kron(I, A + G @ C1) + np.kron(L1, B @ F)]])
    Eo = np.vstack([np.kron(L1, E), -np.kron(L1 @ L1, G @ D1)])
    Co = np.hstack([np.kron(I, C2), np.kron(I, D2 @ F)])
    return Ao, Eo, Co


def heterogeneous_error_system(problem, F, G):
    """Matrices ``(A_o, E_o, C_o)`` of (compact_heter_containment).

    States ``(e, delta, xi)``; ``A, B, C1, C2, D1, D2, E, F, G, Pi`` are the
    block-diagonal stacks over the followers.
    """
    st = problem.stacked()
    A, B, C1, D1, C2, D2, E, Pi = (st[k] for k in ("A", "B", "C1", "D1", "C2", "D2",
                                                   "E", "Pi"))
    Fb = sla.block_diag(*[np.asarray(f, float) for f in F])
    Gb = sla.block_diag(*[np.asarray(g, float) for g in G])
    S, R = problem.leader.S, problem.leader.R
    L1 = problem.graph.L1_dense()
    M = L1.shape[0]
    nx, nv = A.shape[0], M * S.shape[0]
    p = R.shape[0]
    Z = np.zeros
    Ao = np.block([
        [A + Gb @ C1, Z((nx, nx)), Z((nx, nv))],
        [-B @ Fb, A + B @ Fb, Pi],
        [Z((nv, nx)), Z((nv, nx)),
         np.kron(np.eye(M), S) - np.kron(L1, np.eye(S.shape[0]))],
    ])
    Eo = np.vstack([E + Gb @ D1, E, Z((nv, E.shape[1]))])
    Lp = np.kron(L1, np.eye(p))
    Co = np.hstack([-Lp @ D2 @ Fb, Lp @ (C2 + D2 @ Fb), np.kron(np.eye(M), R)])
    return Ao, Eo, Co


def full_cost(problem, F, G):
    """``J`` of the paper's full error system via python-control (reference).

    For heterogeneous problems the ``xi`` block of (compact_heter_containment)
    receives no disturbance and nothing from ``(e, delta)``: it is exactly
    unreachable from ``d`` (``xi(t) = 0`` in the impulse response) and is
    removed before the norm is taken. Otherwise its exactly singular Gramian
    block makes python-control's positivity test on the Gramian fail at
    random (rounding-level negative eigenvalues), returning ``inf`` for a
    stable system. The ``xi`` block still enters the stability test.

    Returns
    -------
    H2Cost
        ``J = inf`` and ``stable = False`` when ``A_o`` has an eigenvalue
        with non-negative real part (within rounding).
    """
    if problem.kind == "homogeneous":
        Ao, Eo, Co = homogeneous_error_system(problem, F, G)
        keep = Ao.shape[0]
    else:
        Ao, Eo, Co = heterogeneous_error_system(problem, F, G)
        keep = 2 * sum(a.n for a in problem.followers)  # the (e, delta) states
        assert not np.any(Eo[keep:]) and not np.any(Ao[keep:, :keep])
    return system_h2(Ao, Eo, Co, keep=keep)


def system_h2(Ao, Eo, Co, *, keep=None):
    """``J = ||C (sI - A)^{-1} E||_2^2`` through python-control.

    Parameters
    ----------
    Ao, Eo, Co : ndarrays
    keep : int, optional
        Only the first ``keep`` states carry the impulse response (the rest
        must be unreachable from the input); all states enter the stability
        test.

    Raises
    ------
    NumericalError
        The Gramian computed by python-control is indefinite beyond rounding
        (python-control's own ``system_norm`` returns ``inf`` on any negative
        Gramian eigenvalue; when the negativity is at rounding level, ``J``
        is taken from ``control.lyap`` exactly as ``system_norm`` computes
        it, and ``detail`` says so).
    """
    import control

    keep = Ao.shape[0] if keep is None else keep
    alpha = float(np.linalg.eigvals(Ao).real.max())
    if alpha >= -STABILITY_RTOL * (1.0 + np.linalg.norm(Ao)):
        return H2Cost(np.inf, False, "full",
                      detail=f"error system not Hurwitz (spectral abscissa "
                             f"{alpha:.3g})")
    A, E, C = Ao[:keep, :keep], Eo[:keep], Co[:, :keep]
    sys = control.ss(A, E, C, np.zeros((C.shape[0], E.shape[1])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nrm = control.system_norm(sys, p=2, method="scipy", print_warning=False)
    if np.isfinite(nrm):
        return H2Cost(float(nrm) ** 2, True, "full")
    # system_norm rejects a Gramian with any negative eigenvalue, which
    # rounding produces whenever the Gramian is (nearly) singular. Redo its
    # computation and accept only rounding-level negativity.
    X = control.lyap(A, E @ E.T, method="scipy")
    ev = np.linalg.eigvalsh((X + X.T) / 2)
    if ev[0] < -1e-12 * max(ev[-1], np.finfo(float).tiny):
        raise NumericalError(f"python-control's Gramian of the error system is "
                             f"indefinite (eigenvalues {ev[0]:.3g} ... "
                             f"{ev[-1]:.3g}); the reference H2 norm is unreliable")
    return H2Cost(float(np.trace(C @ X @ C.T)), True, "full",
                  detail=f"system_norm returned inf on rounding-level negative "
                         f"Gramian eigenvalues ({ev[0]:.2e} vs {ev[-1]:.2e}); "
                         f"J from control.lyap(method='scipy') as system_norm "
                         f"computes it")
