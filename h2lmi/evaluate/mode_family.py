"""The mode systems of given gains as a family in ``l`` (the valid reduction
or the full ``2n``-state mode system) and the matrix polynomials a
mode-dependent certificate must prove positive."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..linalg.checks import (
    STABILITY_RTOL,
    all_hurwitz,
)

__all__ = ["ModeFamily", "mode_polynomial", "stable_on_interval", "GRID_POINTS"]


#: Points of the grid of ``[l_1, l_M]`` on which ``A + l B F`` must be
#: Hurwitz (:func:`stable_on_interval`) and the mode inequality is checked
#: for information.
GRID_POINTS = 257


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
