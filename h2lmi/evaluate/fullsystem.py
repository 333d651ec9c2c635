"""The H2 norm of a protocol's full error system via python-control.

This is the independent reference for :mod:`h2lmi.evaluate.h2`: it takes the
``2Mn``-state system (compact_containment_dynamic) or the heterogeneous
system (compact_heter_containment) exactly as printed in the paper (from
:mod:`h2lmi.protocols`) and asks python-control for its H2 norm
(``system_norm(sys, 2, method="scipy")``).
It is meant for checking, not for speed.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import NumericalError
from ..linalg.checks import decided_unstable
from ..protocols import get_protocol
from .h2cost import H2Cost

__all__ = ["full_cost", "system_h2"]


def full_cost(problem, F, G, *, protocol="paper"):
    """``J`` of a protocol's full error system via python-control (reference).

    The error system is the protocol's (:mod:`h2lmi.protocols`), as printed
    in the paper. For heterogeneous problems the ``xi`` block of
    (compact_heter_containment) receives no disturbance and nothing from
    ``(e, delta)``: it is exactly unreachable from ``d`` (``xi(t) = 0`` in
    the impulse response) and is removed before the norm is taken.
    Otherwise its exactly singular Gramian block makes python-control's
    positivity test on the Gramian fail at random (rounding-level negative
    eigenvalues), returning ``inf`` for a stable system. The ``xi`` block
    still enters the stability test.

    Returns
    -------
    H2Cost
        ``J = inf`` and ``stable = False`` when ``A_o`` has an eigenvalue
        with non-negative real part (within rounding).
    """
    Ao, Eo, Co, keep = get_protocol(protocol, problem.kind).error_system(
        problem, F, G)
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
    if (bad := decided_unstable(Ao, "the full error system")) is not None:
        return H2Cost(np.inf, False, "full",
                      detail=f"error system not Hurwitz (spectral abscissa "
                             f"{bad[1]:.3g})")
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
