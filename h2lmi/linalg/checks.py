"""Floating-point checks: definiteness, Hurwitz stability, PBH rank tests.

Everything that h2lmi reports as verified goes through one of these
functions, and each returns a :class:`Check` recording the measured value,
the threshold it was compared with and the verdict, so a result can show
exactly what was checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import NumericalError

__all__ = [
    "Check",
    "STABILITY_RTOL",
    "hurwitz",
    "hurwitz_margin",
    "all_hurwitz",
    "first_unstable",
    "decided_unstable",
    "Certificate",
    "check_negative_definite",
    "check_positive_definite",
    "check_hurwitz",
    "spectral_abscissa",
    "uncontrollable_modes",
    "sym",
]


@dataclass(frozen=True)
class Check:
    """One verified (or failed) floating-point condition.

    Attributes
    ----------
    name : str
        What was checked, e.g. ``"P > 0"``.
    value : float
        The measured quantity (a largest eigenvalue, a spectral abscissa...).
    threshold : float
        The bound ``value`` must stay strictly below (``value < threshold``).
    passed : bool
        Verdict.
    detail : str
        Free text (how the value was computed).
    """

    name: str
    value: float
    threshold: float
    passed: bool
    detail: str = ""

    def __post_init__(self):
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "passed", bool(self.passed))

    def to_dict(self):
        """JSON-friendly representation."""
        return {"name": self.name, "value": float(self.value),
                "threshold": float(self.threshold), "passed": bool(self.passed),
                "detail": self.detail}


@dataclass(frozen=True)
class Certificate:
    """A collection of :class:`Check` objects; ``passed`` when all pass."""

    checks: tuple

    @property
    def passed(self):
        """True when every check passed."""
        return all(c.passed for c in self.checks)

    def failed(self):
        """The checks that did not pass."""
        return tuple(c for c in self.checks if not c.passed)

    def __add__(self, other):
        return Certificate(self.checks + tuple(other.checks))

    def to_list(self):
        """JSON-friendly representation."""
        return [c.to_dict() for c in self.checks]


def sym(X):
    """The symmetric part ``(X + X^T) / 2``."""
    return (X + X.T) / 2


def check_positive_definite(name, X, *, rtol=1e-12):
    """Check ``X > 0`` by a Cholesky factorisation of ``X - margin I``.

    The margin is ``rtol * ||X||_2``; the reported value is the smallest
    eigenvalue of the symmetric part (for information).
    """
    X = sym(np.asarray(X, dtype=float))
    scale = max(np.linalg.norm(X, 2), np.finfo(float).tiny)
    margin = rtol * scale
    try:
        np.linalg.cholesky(X - margin * np.eye(X.shape[0]))
        ok = True
    except np.linalg.LinAlgError:
        ok = False
    lam_min = float(np.linalg.eigvalsh(X)[0]) if X.size else 0.0
    # value < threshold convention: -lambda_min < -margin
    return Check(name, -lam_min, -margin, ok and lam_min > margin,
                 "Cholesky of X - margin*I; value = -lambda_min(X)")


def check_negative_definite(name, X, *, margin):
    """Check ``lambda_max(sym(X)) < -margin``."""
    X = sym(np.asarray(X, dtype=float))
    lam_max = float(np.linalg.eigvalsh(X)[-1])
    return Check(name, lam_max, -margin, lam_max < -margin,
                 "largest eigenvalue of the symmetric part")


def spectral_abscissa(A):
    """Largest real part of the eigenvalues of ``A`` (batched over leading
    axes; real or complex)."""
    A = np.asarray(A)
    A = A.astype(np.result_type(A.dtype, float), copy=False)
    if A.shape[-1] == 0:
        return np.full(A.shape[:-2], -np.inf)
    return np.linalg.eigvals(A).real.max(axis=-1)


#: A matrix counts as Hurwitz when its spectral abscissa is below
#: ``-STABILITY_RTOL * (1 + ||A||)`` (eigenvalues within rounding of the
#: imaginary axis count as unstable, as in MATLAB's ``norm(sys, 2)``).
STABILITY_RTOL = 1e-12


def hurwitz_margin(A, rtol=STABILITY_RTOL):
    """The Hurwitz margins ``rtol (1 + ||A||_F)`` of the stack ``A`` (shape
    ``A.shape[:-2]``): a matrix is Hurwitz when its spectral abscissa is
    below minus its margin."""
    A = np.asarray(A)
    A = A.astype(np.result_type(A.dtype, float), copy=False)
    return rtol * (1.0 + np.linalg.norm(A, axis=(-2, -1)))


def _abscissa_and_margin(A, rtol):
    """Spectral abscissae and Hurwitz margins (:func:`hurwitz_margin`) of
    the stack ``A`` (at least 1-d, the stack's leading shape; real or
    complex)."""
    A = np.asarray(A)
    A = A.astype(np.result_type(A.dtype, float), copy=False)
    return (np.atleast_1d(spectral_abscissa(A)),
            np.atleast_1d(hurwitz_margin(A, rtol)))


def hurwitz(A, *, rtol=STABILITY_RTOL):
    """Which matrices of the stack ``A`` (shape ``(..., n, n)``) are Hurwitz
    by the :data:`STABILITY_RTOL` rule: a boolean array of shape ``A.shape[:-2]``
    (at least 1-d)."""
    alpha, margin = _abscissa_and_margin(A, rtol)
    return alpha < -margin


#: :func:`all_hurwitz` tests this many matrices per LAPACK batch.
HURWITZ_CHUNK = 64


def all_hurwitz(A, *, rtol=STABILITY_RTOL, chunk=HURWITZ_CHUNK):
    """Whether every matrix of the stack ``A`` (shape ``(K, n, n)``) is
    Hurwitz by the rule of :func:`hurwitz`, stopping at the first chunk
    with one that is not.

    The chunks are taken coarse to fine (every ``K // chunk``-th matrix
    first), so a stack that samples a parameter interval in order, with an
    unstable band anywhere in it, is usually refused after one chunk. The
    answer is ``hurwitz(A).all()``: each matrix's eigenvalues are computed on
    their own, whatever else is in its batch (tests/test_apriori.py).
    """
    A = np.asarray(A, dtype=float)
    K = A.shape[0]
    stride = max(1, K // max(1, chunk))
    order = np.concatenate([np.arange(s, K, stride) for s in range(stride)])
    for start in range(0, K, chunk):
        if not hurwitz(A[order[start:start + chunk]], rtol=rtol).all():
            return False
    return True


def first_unstable(A):
    """``(index, spectral abscissa)`` of the first non-Hurwitz matrix in the
    stack ``A`` (shape ``(..., n, n)``, flattened order; the
    :data:`STABILITY_RTOL` rule), or ``None`` when all are Hurwitz."""
    alpha, margin = (x.ravel() for x in _abscissa_and_margin(A, STABILITY_RTOL))
    bad = np.flatnonzero(~(alpha < -margin))
    return None if bad.size == 0 else (int(bad[0]), float(alpha[bad[0]]))


def decided_unstable(A, what):
    """Internal stability of the stack ``A`` as an exact cost needs it:
    ``None`` when every matrix is Hurwitz by the :data:`STABILITY_RTOL`
    rule, ``(index, spectral abscissa)`` of the first whose computed
    abscissa is at least zero (not stable: the cost is infinite).

    Raises
    ------
    NumericalError
        The first matrix that fails the rule has a negative abscissa inside
        its rounding margin ``STABILITY_RTOL (1 + ||A||_F)``: double
        precision cannot tell whether it is stable (high-gain loops, ``||A||
        ~ 1e11``, whose slow eigenvalues are well inside the left half
        plane), so neither a finite nor an infinite cost is reported.
    """
    if (bad := first_unstable(A)) is None:
        return None
    k, alpha = bad
    if alpha >= 0 or not np.isfinite(alpha):
        return bad
    A = np.asarray(A)
    margin = float(hurwitz_margin(A.reshape((-1,) + A.shape[-2:])[k]))
    raise NumericalError(
        f"{what}: stability cannot be decided in double precision (spectral "
        f"abscissa {alpha:.3g} is within the rounding margin {margin:.2g} "
        f"of the axis for a matrix of norm {margin / STABILITY_RTOL - 1:.2g}); "
        f"the gains are too high")


def check_hurwitz(name, A, *, rtol=STABILITY_RTOL):
    """Check that every matrix in ``A`` (shape ``(..., n, n)``) is Hurwitz.

    A matrix counts as Hurwitz when its spectral abscissa is below
    ``-rtol * (1 + ||A||)``: eigenvalues within rounding of the imaginary
    axis are treated as unstable, as MATLAB's ``norm(sys, 2)`` does.
    """
    alpha, margins = _abscissa_and_margin(A, rtol)
    worst = int(np.argmax(alpha + margins))
    return Check(name, float(alpha[worst]), float(-margins[worst]),
                 bool(np.all(alpha < -margins)),
                 "spectral abscissa" + (f" (worst of {alpha.size})"
                                        if alpha.size > 1 else ""))


def uncontrollable_modes(A, B, *, rtol=1e-8, region="closed-right"):
    """Eigenvalues of ``A`` that fail the PBH rank test for ``(A, B)``.

    Parameters
    ----------
    A : (n, n) array
    B : (n, m) array
    rtol : float
        A mode ``lam`` is uncontrollable when the smallest singular value of
        ``[A - lam I, B]`` is below ``rtol * (||A|| + ||B|| + 1)``.
    region : {"closed-right", "imaginary-axis", "all"}
        Which eigenvalues to test: ``Re lam >= -tol`` (stabilizability),
        ``|Re lam| <= tol`` or every eigenvalue (controllability).

    Returns
    -------
    list of complex
        The offending eigenvalues (empty when the test passes). Use
        ``uncontrollable_modes(A.T, C.T)`` for detectability/observability.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    if n == 0:
        return []
    scale = np.linalg.norm(A, 2) + np.linalg.norm(B, 2) + 1.0
    tol = rtol * scale
    bad = []
    for lam in sla.eigvals(A):
        if region == "closed-right" and lam.real < -tol:
            continue
        if region == "imaginary-axis" and abs(lam.real) > tol:
            continue
        M = np.hstack([A - lam * np.eye(n), B.astype(complex)])
        smin = sla.svdvals(M)[-1] if M.shape[0] <= M.shape[1] else 0.0
        if smin <= tol:
            bad.append(complex(lam))
    return bad
