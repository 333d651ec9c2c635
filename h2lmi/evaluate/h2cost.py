"""The result type of an exact H2 evaluation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .loops import EXACT_RTOL

__all__ = ["H2Cost"]


@dataclass(frozen=True, eq=False)
class H2Cost:
    """The exact H2 cost ``J = ||T||_H2^2`` of a protocol.

    Attributes
    ----------
    J : float
        The cost; ``inf`` when the closed loop is not internally stable
        (as MATLAB's ``norm(sys, 2)``), never a finite wrong number.
    stable : bool
        Internal stability of the error system.
    method : str
        ``"modes"``, ``"followers"`` or ``"full"``.
    contributions : ndarray or None
        Per-mode costs ``J_i`` (homogeneous, in the order of the eigenvalues
        of ``L1``) or weighted per-follower costs ``(L1^2)_ii J_i``
        (heterogeneous); ``None`` for ``"full"``.
    detail : str
        Where instability was found, or solver notes.
    rel_error : float
        The estimated relative error of ``J`` (at least the double
        precision ``eps``); ``nan`` where it is not estimated (the
        python-control reference, ``method="full"``). A finite ``J`` of
        the structured evaluation always has ``rel_error <= 1e-9``
        (:data:`h2lmi.evaluate.loops.EXACT_RTOL`): beyond that h2lmi
        raises instead of returning it.
    """

    J: float
    stable: bool
    method: str
    contributions: np.ndarray | None = None
    detail: str = ""
    rel_error: float = float("nan")

    @property
    def exact(self):
        """True when ``J`` is known to ``1e-9`` relative (or is ``inf`` for
        an unstable loop); False for an unestimated ``J``."""
        if not self.stable:
            return True
        return bool(self.rel_error <= EXACT_RTOL)

    @property
    def h2_norm(self):
        """``||T||_H2 = sqrt(J)``."""
        return float(np.sqrt(self.J))
