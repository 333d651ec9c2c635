"""The result type of an exact H2 evaluation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    """

    J: float
    stable: bool
    method: str
    contributions: np.ndarray | None = None
    detail: str = ""

    @property
    def h2_norm(self):
        """``||T||_H2 = sqrt(J)``."""
        return float(np.sqrt(self.J))
