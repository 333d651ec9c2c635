"""Algebraic Riccati equations with residual and stability checks.

Thin wrappers around :func:`scipy.linalg.solve_continuous_are` that
symmetrise the data, verify the returned solution (residual, symmetry,
stabilizing property) and raise :class:`~h2lmi.errors.RiccatiError` with a
precise message instead of returning a wrong matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .checks import spectral_abscissa
from .errors import RiccatiError

__all__ = ["control_are", "filter_are", "care_residual"]

#: Relative residual accepted for a Riccati solution.
ARE_RTOL = 1e-8


def _sym(X):
    return (X + X.T) / 2


def care_residual(A, B, Q, R, X):
    """Relative residual of ``A^T X + X A - X B R^{-1} B^T X + Q = 0``.

    Returns
    -------
    float
        ``||res||_F / (2 ||A|| ||X|| + ||X B R^{-1} B^T X|| + ||Q|| + tiny)``.
    """
    K = np.linalg.solve(R, B.T @ X)
    quad = X @ B @ K
    res = A.T @ X + X @ A - quad + Q
    scale = (2 * np.linalg.norm(A) * np.linalg.norm(X) + np.linalg.norm(quad)
             + np.linalg.norm(Q) + np.finfo(float).tiny)
    return float(np.linalg.norm(res) / scale)


def control_are(A, B, Q, R, *, name="P"):
    """Stabilizing solution of ``A^T X + X A - X B R^{-1} B^T X + Q = 0``.

    Parameters
    ----------
    A : (n, n) array
    B : (n, m) array
    Q : (n, n) symmetric array
    R : (m, m) symmetric positive definite array
    name : str
        Used in error messages.

    Returns
    -------
    X : (n, n) ndarray
        Symmetric solution with ``A - B R^{-1} B^T X`` Hurwitz.

    Raises
    ------
    RiccatiError
        When scipy fails, or the solution is not symmetric, not stabilizing
        or has a relative residual above ``1e-8``.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    Q = _sym(np.asarray(Q, float))
    R = _sym(np.asarray(R, float))
    try:
        X = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise RiccatiError(f"no stabilizing solution of the Riccati equation "
                           f"for {name}: {exc}") from None
    if not np.all(np.isfinite(X)):
        raise RiccatiError(f"the Riccati solution for {name} is not finite")
    asym = np.linalg.norm(X - X.T) / max(np.linalg.norm(X), np.finfo(float).tiny)
    if asym > 1e-8:
        raise RiccatiError(f"the Riccati solution for {name} is not symmetric "
                           f"(relative asymmetry {asym:.1e})")
    X = _sym(X)
    res = care_residual(A, B, Q, R, X)
    if res > ARE_RTOL:
        raise RiccatiError(f"the Riccati solution for {name} has relative "
                           f"residual {res:.1e} > {ARE_RTOL:.0e}")
    Acl = A - B @ np.linalg.solve(R, B.T @ X)
    alpha = float(spectral_abscissa(Acl))
    if not alpha < 0:
        raise RiccatiError(f"the Riccati solution for {name} is not "
                           f"stabilizing (closed-loop spectral abscissa "
                           f"{alpha:.3e})")
    return X


def filter_are(A, C, W, R, *, name="Q"):
    """Stabilizing solution of ``A Y + Y A^T - Y C^T R^{-1} C Y + W = 0``.

    The dual of :func:`control_are`; ``A - Y C^T R^{-1} C`` is Hurwitz.
    """
    return control_are(np.asarray(A, float).T, np.asarray(C, float).T, W, R,
                       name=name)
