"""Algebraic Riccati equations, refined, with a forward error bound.

:func:`solve_care` wraps :func:`scipy.linalg.solve_continuous_are`, then

1. refines the solution by Newton's method on the residual (defect
   correction: ``Acl^T D + D Acl = -res(X)``, ``X <- X + D``) until the
   correction stops shrinking; on badly scaled data (tiny noise, a
   closed-loop pole near the imaginary axis) scipy's solution can be off in
   the third digit while its residual looks small, and two or three Newton
   steps recover full accuracy (no step is taken once the residual is at
   its own rounding level: it would only fit noise);
2. bounds the forward error in the Loewner order: the exact solution is
   ``X* = X + dX`` with ``Acl^T dX + dX Acl = -res_true`` to first order,
   and ``res_true`` lies between ``-D`` and ``D`` for the diagonal matrix
   ``D`` of absolute row sums of the computed residual plus a componentwise
   bound on its rounding error (Gershgorin). The Lyapunov operator's
   inverse is monotone, so ``-Y <= dX <= Y`` with
   ``Acl^T Y + Y Acl + D = 0``; the reported bound is ``2 Y`` (the factor
   covers the quadratic term of the Riccati map and the rounding of ``Y``).
   Working with ``D`` row by row keeps the bound meaningful when ``X`` has
   entries of very different sizes (``||X|| = 1e8`` beside ``1e-4``);
3. refuses (:class:`~h2lmi.errors.RiccatiError`) a solution with a
   closed-loop pole within :func:`stability_margin` of the imaginary axis:
   a filter Riccati "solution" with a pole at ``-1e-13`` (noise that never
   reaches a marginal mode) is no stabilizing solution to working accuracy.

The bound is reported, not used to refuse: it is pessimistic when ``X`` is
very ill-conditioned (a design's weights of 1e8), and a design's solution is
re-verified afterwards anyway. :func:`h2lmi.evaluate.optimal.lower_bound` subtracts
its effect.

:func:`solve_care` (the control equation) and :func:`solve_fare` (the filter
equation) are the one function per equation; each returns a
:class:`RiccatiSolution`: the matrix ``X`` with its bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import RiccatiError
from .checks import spectral_abscissa, sym

__all__ = ["RiccatiSolution", "solve_care", "solve_fare",
           "care_residual", "stability_margin", "ARE_RTOL", "control_gain",
           "observer_gain"]

#: Relative backward error (residual) accepted for a Riccati solution.
ARE_RTOL = 1e-8
#: Newton refinement steps at most.
NEWTON_STEPS = 8
_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class RiccatiSolution:
    """The stabilizing solution of ``A^T X + X A - X S X + Q = 0``
    (``S = B R^{-1} B^T``) with what was verified about it.

    Attributes
    ----------
    X : ndarray
        The refined solution (symmetric).
    error_matrix : ndarray
        ``Y >= 0`` with ``-Y <= X* - X <= Y`` (Loewner order) for the exact
        stabilizing solution ``X*`` (see the module docstring).
    error : float
        ``||Y||_2``.
    residual : float
        Relative residual (:func:`care_residual`).
    abscissa : float
        Spectral abscissa of the closed loop ``A - S X``.
    newton_steps : int
        Refinement steps taken.
    """

    X: np.ndarray
    error_matrix: np.ndarray
    error: float
    residual: float
    abscissa: float
    newton_steps: int

    @property
    def rel_error(self):
        """``error / ||X||_2``."""
        return self.error / max(np.linalg.norm(self.X, 2), np.finfo(float).tiny)


def _residual(A, Bs, Q, X):
    """``A^T X + X A - K K^T + Q`` with ``K = X Bs`` (``S = Bs Bs^T``): the
    quadratic term from the factor, so cancellation inside ``X S`` is not
    multiplied by ``X`` again."""
    K = X @ Bs
    return sym(A.T @ X + X @ A - K @ K.T + Q)


def _rounding(A, Bs, Q, X):
    """Componentwise bound on the rounding error of :func:`_residual`
    (standard model, ``gamma_k = k eps / (1 - k eps)``)."""
    n, m = Bs.shape
    aA, aX = np.abs(A), np.abs(X)
    K = np.abs(X @ Bs)
    dK = (n + 1) * _EPS * (aX @ np.abs(Bs))          # error of K = X Bs
    quad = K @ K.T * (1 + (m + 1) * _EPS) + dK @ K.T + K @ dK.T + dK @ dK.T
    G = (n + 1) * _EPS * (aA.T @ aX + aX @ aA) + (m + 1) * _EPS * K @ K.T \
        + dK @ K.T + K @ dK.T + dK @ dK.T
    # the four-term sum
    G = G + 4 * _EPS * (aA.T @ aX + aX @ aA + quad + np.abs(Q))
    return (G + G.T) / 2


def _error_matrix(Acl, res, rounding):
    """``2 Y`` with ``Acl^T Y + Y Acl + D = 0``, ``D`` the diagonal of the
    absolute row sums of ``|res| + rounding`` (``inf`` when ``Y`` cannot be
    computed or is not positive semidefinite)."""
    n = Acl.shape[0]
    d = np.abs(res).sum(axis=1) + np.abs(rounding).sum(axis=1)
    d = np.maximum(d, np.finfo(float).tiny)
    try:
        Y = sla.solve_continuous_lyapunov(Acl.T, -np.diag(d))
    except (np.linalg.LinAlgError, ValueError):
        return np.full((n, n), np.inf)
    Y = sym(Y)
    if not np.all(np.isfinite(Y)):
        return np.full((n, n), np.inf)
    lam, V = np.linalg.eigh(Y)
    if lam[0] < -1e-6 * max(lam[-1], 0.0):
        return np.full((n, n), np.inf)
    # the computed Y's own error: shift by its residual's size
    zres = np.linalg.norm(Acl.T @ Y + Y @ Acl + np.diag(d), 2)
    # (L^-1(I) <= Y / min(d), so the error of Y is below zres ||Y|| / min(d))
    lam = np.maximum(lam, 0.0) + zres * np.linalg.norm(Y, 2) / d.min()
    return 2 * (V * lam) @ V.T


def stability_margin(A, S, Q):
    """``sqrt(eps) (||A|| + sqrt(||S|| ||Q||))``: how close to the imaginary
    axis a closed-loop pole may come before it is indistinguishable from
    one on the axis. An eigenvalue of the Hamiltonian on the axis (a mode
    the noise does not reach) is a Jordan block, which rounding splits by
    about ``sqrt(eps ||H||)``; ``sqrt(||S|| ||Q||)`` is the part of ``||H||``
    that a change of state units cannot change."""
    return float(np.sqrt(_EPS) * (np.linalg.norm(A, 2) + np.sqrt(
        np.linalg.norm(S, 2) * np.linalg.norm(Q, 2))))


def _newton(A, Bs, Q, X):
    """Newton steps on the residual while it exceeds its own rounding level
    (beyond that a step only fits rounding noise) and keeps decreasing.

    Returns ``(X, residual, rounding bound, steps)``."""
    def excess(res, rnd):
        return float(np.max(np.abs(res) / np.maximum(rnd, np.finfo(float).tiny)))

    res, rnd = _residual(A, Bs, Q, X), _rounding(A, Bs, Q, X)
    ratio = excess(res, rnd)
    steps = 0
    while ratio > 1 and steps < NEWTON_STEPS:
        Acl = A - Bs @ (Bs.T @ X)
        if not spectral_abscissa(Acl) < 0:
            break
        try:
            D = sla.solve_continuous_lyapunov(Acl.T, -res)
        except (np.linalg.LinAlgError, ValueError):
            break
        if not np.all(np.isfinite(D)):
            break
        Xn = sym(X + D)
        resn, rndn = _residual(A, Bs, Q, Xn), _rounding(A, Bs, Q, Xn)
        rn = excess(resn, rndn)
        if not rn < ratio:
            break
        X, res, rnd, ratio = Xn, resn, rndn, rn
        steps += 1
    return X, res, rnd, steps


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


def solve_care(A, B, Q, R, *, name="P"):
    """Stabilizing solution of ``A^T X + X A - X B R^{-1} B^T X + Q = 0``,
    refined and with a forward error bound.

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
    RiccatiSolution

    Raises
    ------
    RiccatiError
        scipy fails; the solution is not finite or not symmetric; its
        residual exceeds ``ARE_RTOL``; or a closed-loop pole is within
        :func:`stability_margin` of the imaginary axis (no stabilizing
        solution to working accuracy).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    Q = sym(np.asarray(Q, float))
    R = sym(np.asarray(R, float))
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
    X = sym(X)
    try:
        Lr = np.linalg.cholesky(R)
    except np.linalg.LinAlgError:
        raise RiccatiError(f"the Riccati equation for {name}: R is not "
                           f"positive definite") from None
    Bs = sla.solve_triangular(Lr, B.T, lower=True).T      # S = Bs Bs^T
    S = Bs @ Bs.T
    X, res, rnd, steps = _newton(A, Bs, Q, X)
    rel_res = care_residual(A, B, Q, R, X)
    if rel_res > ARE_RTOL:
        raise RiccatiError(f"the Riccati solution for {name} has relative "
                           f"residual {rel_res:.1e} > {ARE_RTOL:.0e}")
    Acl = A - Bs @ (Bs.T @ X)
    alpha = float(spectral_abscissa(Acl))
    margin = stability_margin(A, S, Q)
    if not alpha < -margin:
        raise RiccatiError(
            f"no stabilizing solution of the Riccati equation for {name} to "
            f"working accuracy: the closed loop has a pole at real part "
            f"{alpha:.3e}, within sqrt(eps) ||H|| = {margin:.1e} of the "
            f"imaginary axis (a marginal mode that the noise does not reach "
            f"or the output does not see?)")
    Y = _error_matrix(Acl, res, rnd)
    error = float(np.linalg.norm(Y, 2)) if np.all(np.isfinite(Y)) else np.inf
    return RiccatiSolution(X, Y, error, rel_res, alpha, steps)


def solve_fare(A, C, W, R, *, name="Q"):
    """Stabilizing solution of ``A Y + Y A^T - Y C^T R^{-1} C Y + W = 0``, the
    dual of :func:`solve_care` (``A - Y C^T R^{-1} C`` Hurwitz), as a
    :class:`RiccatiSolution` with its error bound."""
    return solve_care(np.asarray(A, float).T, np.asarray(C, float).T, W, R,
                      name=name)


def control_gain(B, R, P, scale=1.0):
    """The state-feedback gain ``F = -scale R^{-1} B^T P`` of a control
    Riccati solution ``P`` (``scale`` is the paper's coupling ``c_p``)."""
    return -scale * np.linalg.solve(R, B.T @ P)


def observer_gain(C, R, Q):
    """The output-injection gain ``G = -Q C^T R^{-1}`` of a filter Riccati
    solution ``Q``."""
    return -Q @ C.T @ np.linalg.inv(R)
