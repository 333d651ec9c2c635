"""The spectrum enclosure ``[l_1, l_M]`` and the moments ``tr(L1^k)`` a
mode-dependent certificate needs, for one graph or several."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import frozen
from ..errors import ParameterError
from ..linalg.spectrum import eigenvalues_below, low_fill
from ..model.graph import DENSE_EIG_LIMIT, Graph

__all__ = ["Spectrum", "spectra_of", "SPECTRUM_WIDENING"]


#: Relative widening of the spectrum enclosure (100x the eigensolvers'
#: tolerance of 1e-10).
SPECTRUM_WIDENING = 1e-8


_EPS = np.finfo(float).eps


# --------------------------------------------------------------- spectrum
@dataclass(frozen=True, eq=False)
class Spectrum:
    """What a certificate uses from one graph.

    Attributes
    ----------
    n_followers : int
    lambda_min, lambda_max : float
        An enclosure of the spectrum of ``L1`` (the computed extreme
        eigenvalues widened by :data:`SPECTRUM_WIDENING` relative and by the
        rounding of a dense eigensolver).
    moments : tuple of float
        ``tr(L1^k)``, ``k = 0..4``.
    moment_error : float
        Relative bound on the rounding of the moments.
    eigenvalues : ndarray or None
        All eigenvalues when the graph is small enough to have them (used
        only for extra checks, never by the bound).
    enclosure : {"eigenvalues", "inertia", "lanczos"}
        How ``[lambda_min, lambda_max]`` is known to contain the spectrum:
        from all eigenvalues (dense or banded solver); proved by Sylvester's
        law of inertia on sparse ``L D L^T`` factors of ``L1 - sigma I`` at
        both ends (low-fill graphs); or Lanczos estimates widened by
        :data:`SPECTRUM_WIDENING` (graphs where a sparse factorisation is
        too expensive: Lanczos converged to 1e-10, but a missed extreme
        eigenvalue is not excluded by a proof).
    """

    n_followers: int
    lambda_min: float
    lambda_max: float
    moments: tuple
    moment_error: float
    eigenvalues: np.ndarray | None = None
    enclosure: str = "eigenvalues"

    @classmethod
    def of(cls, graph, *, eigenvalues=None):
        """The spectrum data of a :class:`~h2lmi.model.graph.Graph` (no dense
        matrix; all eigenvalues only when ``eigenvalues`` is True, or by
        default when ``M <= DENSE_EIG_LIMIT``)."""

        M = graph.n_followers
        l1, lM = graph.lambda_min, graph.lambda_max
        lo = l1 * (1 - SPECTRUM_WIDENING) - 64 * M * _EPS * lM
        hi = lM * (1 + SPECTRUM_WIDENING)
        if eigenvalues is None:
            eigenvalues = M <= DENSE_EIG_LIMIT
        lam = np.asarray(graph.eigenvalues) if eigenvalues else None
        how = "eigenvalues"
        if lam is None:
            lo, hi, how = _proved_enclosure(graph.L1, lo, hi)
        err = 8 * (graph.L1.nnz + M + 8) * _EPS
        return cls(M, float(lo), float(hi), tuple(float(m) for m in graph.moments()),
                   float(err), None if lam is None else frozen(lam), how)

    def to_dict(self):
        """JSON-friendly summary."""
        return {"M": self.n_followers, "lambda_min": self.lambda_min,
                "lambda_max": self.lambda_max, "moments": list(self.moments),
                "enclosure": self.enclosure}


def _proved_enclosure(L1, lo, hi):
    """``(lo, hi, how)``: the estimates proved by inertia counts on low-fill
    graphs (lowered / raised until the counts prove them), else unchanged
    with ``how = "lanczos"``."""

    M = L1.shape[0]
    if not low_fill(L1):
        return lo, hi, "lanczos"
    # the counts hold for L1 + Delta, ||Delta|| <= c eps ||L1||: keep that far
    slack = 64 * M * _EPS * hi
    for _ in range(30):
        below = eigenvalues_below(L1, lo)
        if below is None:
            return lo, hi, "lanczos"
        if below == 0:
            break
        lo = lo / 2                     # Lanczos missed an eigenvalue below
    else:
        return lo, hi, "lanczos"
    for _ in range(30):
        below = eigenvalues_below(L1, hi)
        if below is None:
            return lo, hi, "lanczos"
        if below == M:
            break
        hi = hi * 1.5
    else:
        return lo, hi, "lanczos"
    return max(lo - slack, 0.0), hi + slack, "inertia"


def spectra_of(problem, graphs=None):
    """The :class:`Spectrum` of ``problem``'s graph, or of each graph (or
    ready spectrum) of a family ``graphs``."""

    if graphs is None:
        return [Spectrum.of(problem.graph)]
    if isinstance(graphs, (Graph, Spectrum)):
        graphs = [graphs]
    try:
        graphs = list(graphs)
    except TypeError:
        raise ParameterError("graphs must be a Graph or a sequence of Graphs") from None
    if not graphs:
        raise ParameterError("graphs must not be empty")
    out = []
    for g in graphs:
        if isinstance(g, Spectrum):
            out.append(g)
        elif isinstance(g, Graph):
            out.append(Spectrum.of(g))
        else:
            raise ParameterError(f"graphs must be h2lmi.Graph objects, got "
                                 f"{type(g).__name__}")
    return out
