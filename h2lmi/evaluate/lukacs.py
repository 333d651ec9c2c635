"""Positivity of matrix polynomials on an interval: Lukacs forms.

A symmetric matrix polynomial ``N(t)`` of degree ``D`` is positive
semidefinite on ``[a, b]`` exactly when (matrix Lukacs theorem) ``N(t) =
(t - a) S(t) + (b - t) T(t)`` (odd ``D``) or ``S(t) + (t - a)(b - t) T(t)``
(even ``D``) with ``S``, ``T`` sums of squares ``V(t)^T Z V(t)``, ``V(t) =
[I; t I; ...; t^s I]``, ``Z >= 0``: linear equations between the
coefficients and Gram matrices ``Z`` (docs/theory.md, "Mode-dependent
certificates").

This module has the form (:func:`lukacs_coefficients`), its equations as
sparse rows of a conic program (:func:`gram_coefficient_rows`), and the
floating-point proof from returned Gram matrices (:func:`project_grams`,
:func:`prove_positive`), which trusts nothing the solver returned.
"""

from __future__ import annotations

import numpy as np

from ..linalg.checks import sym
from ..linalg.conic import triu_index
from .inequalities import MARGIN_FACTOR

__all__ = ["gram_sizes", "lukacs_weights", "lukacs_coefficients",
           "gram_coefficient_rows", "prove_positive", "project_grams",
           "grid_minimum", "coeffs_n"]

_EPS = np.finfo(float).eps


def gram_sizes(degree):
    """Orders ``s`` of the sums of squares of a Lukacs representation of a
    polynomial of ``degree`` (odd ``2s+1``: two of order ``s``; even ``2s``:
    ``s`` and ``s - 1``)."""
    if degree % 2:
        return [(degree - 1) // 2] * 2
    return [degree // 2] + ([degree // 2 - 1] if degree >= 2 else [])


def lukacs_weights(degree, a, b):
    """How each Gram matrix's sum of squares enters a Lukacs form of
    ``degree`` on ``[a, b]``: per Gram matrix, ``(shift, factor)`` pairs with
    ``coeffs[p + shift] += factor * S_p`` (``S_p`` the ``t^p`` coefficient of
    ``V(t)^T Z V(t)``). Odd degree: ``(t - a) S(t) + (b - t) T(t)``; even:
    ``S(t) + (t - a)(b - t) T(t)``."""
    if degree % 2:
        return [[(1, 1.0), (0, -a)], [(0, b), (1, -1.0)]]
    return [[(0, 1.0)], [(2, -1.0), (1, a + b), (0, -a * b)]][:len(gram_sizes(degree))]


def lukacs_coefficients(grams, degree, n, a, b):
    """Coefficients of the Lukacs form (:func:`lukacs_weights`) with Gram
    matrices ``grams``, ``S(t) = V(t)^T Z V(t)``, ``V(t) = [I; t I; ...;
    t^s I]``. Works on numpy arrays; ``coeffs[p]`` multiplies ``t^p``."""
    def sos(Z):
        s = Z.shape[0] // n - 1
        blk = lambda i, j: Z[i * n:(i + 1) * n, j * n:(j + 1) * n]  # noqa: E731
        return [sum(blk(i, p - i) for i in range(max(0, p - s), min(p, s) + 1))
                for p in range(2 * s + 1)]

    out = [0] * (degree + 1)
    for Z, weights in zip(grams, lukacs_weights(degree, a, b)):
        for p, c in enumerate(sos(Z)):
            for shift, factor in weights:
                out[p + shift] = out[p + shift] + factor * c
    return out


def _dense(coeffs, n):
    return np.asarray([np.asarray(c, float) if np.ndim(c) == 2
                       else np.full((n, n), float(c)) for c in coeffs])


def prove_positive(coeffs, grams, a, b, *, terms=None, perturbation=None):
    """Prove ``N(t) = sum_p coeffs[p] t^p > 0`` on ``[a, b]`` (``0 < a < b``)
    from Gram matrices of its Lukacs form, in floating point.

    ``N(t) = L(t) + R(t)`` with ``L`` the Lukacs form of ``grams`` and ``R``
    the residual of the coefficient identity. ``L(t) >= mu I`` with
    ``mu = (b - a) min_i lambda_min(Z_i)`` (odd degree) or
    ``lambda_min(Z_S)`` (even, ``Z_T >= 0``), since ``V(t)^T V(t) >= I``;
    ``||R(t)|| <= sum_p ||R_p|| b^p``. Proved when ``mu`` exceeds the residual
    bound plus a rounding margin (``MARGIN_FACTOR n eps`` times the
    coefficients' and Gram matrices' sizes; ``terms`` gives the sizes of the
    terms the coefficients were summed from). ``perturbation[p]`` bounds
    ``||N_p - coeffs[p]||`` for the exact polynomial ``N`` whose positivity is
    claimed (e.g. the error of a change of coordinates).

    Returns
    -------
    ok : bool
    mu : float
        The certified lower bound on the smallest eigenvalue (before the
        residual).
    residual : float
        The bound on ``||R(t)||`` plus the margin.
    """
    n = coeffs_n(coeffs)
    degree = len(coeffs) - 1
    C = _dense(coeffs, n)
    Rep = _dense(lukacs_coefficients(grams, degree, n, a, b), n)
    R = C - Rep
    tp = b ** np.arange(degree + 1)
    lam = []
    for Z in grams:
        Z = sym(np.asarray(Z, float))
        lam.append(float(np.linalg.eigvalsh(Z)[0])
                   - MARGIN_FACTOR * Z.shape[0] * _EPS * np.linalg.norm(Z, 2))
    if degree % 2:
        mu = (b - a) * min(lam)
    else:
        mu = lam[0] if len(lam) == 1 or lam[1] >= 0 else -np.inf
    size = (np.linalg.norm(C, 2, axis=(-2, -1)) + np.linalg.norm(Rep, 2, axis=(-2, -1)))
    if terms is not None:
        size = size + np.asarray(terms, float)
    res = float(np.linalg.norm(R, 2, axis=(-2, -1)) @ tp
                + MARGIN_FACTOR * n * _EPS * (size @ tp))
    if perturbation is not None:
        res += float(np.asarray(perturbation, float) @ tp)
    return bool(mu > res), float(mu), res


def project_grams(coeffs, grams, a, b):
    """Gram matrices that reproduce ``coeffs`` exactly (to rounding): the
    solver's ``grams`` plus a correction of the coefficient identity's
    residual ``R(t)``. Even degree: ``R`` goes into ``S`` (of degree ``>= D``).
    Odd degree: ``R(t) = (t - a) Q(t) + R(a)`` and
    ``R(a) = R(a) ((t - a) + (b - t)) / (b - a)``, so ``S += Q + R(a) / (b -
    a)``, ``T += R(a) / (b - a)``. A polynomial correction enters a Gram
    matrix spread evenly over its anti-diagonal blocks. The correction moves
    the smallest eigenvalues by at most its norm, so a solver residual well
    below the Gram matrices' floor costs nothing, while the proof of
    :func:`prove_positive` no longer depends on how accurately the solver
    met the equalities."""
    n = coeffs_n(coeffs)
    degree = len(coeffs) - 1
    grams = [sym(np.asarray(Z, float)) for Z in grams]
    R = _dense(coeffs, n) - _dense(lukacs_coefficients(grams, degree, n, a, b), n)
    R = (R + np.swapaxes(R, -1, -2)) / 2

    def spread(Z, poly):
        s = Z.shape[0] // n - 1
        Z = Z.copy()
        for p, c in enumerate(poly):
            idx = [(i, p - i) for i in range(max(0, p - s), min(p, s) + 1)]
            for i, j in idx:
                Z[i * n:(i + 1) * n, j * n:(j + 1) * n] += c / len(idx)
        return sym(Z)

    if degree % 2 == 0:
        return [spread(grams[0], R)] + grams[1:]
    # synthetic division of R by (t - a): R = (t - a) Q + R(a)
    Q = np.zeros_like(R[:-1])
    acc = np.zeros((n, n))
    for p in range(degree, 0, -1):
        acc = R[p] + a * acc
        Q[p - 1] = acc
    Ra = R[0] + a * acc
    c = Ra / (b - a)
    Q[0] = Q[0] + c
    return [spread(grams[0], Q), spread(grams[1], [c])]


def coeffs_n(coeffs):
    """The matrix size of a coefficient list."""
    return next(np.shape(c)[-1] for c in coeffs if np.ndim(c) == 2)


def grid_minimum(coeffs, a, b, points=257, extra=()):
    """``min lambda_min(N(t))`` over a grid of ``[a, b]`` and ``extra``
    points, relative to ``max ||N(t)||`` (information, not a proof)."""
    n = coeffs_n(coeffs)
    C = _dense(coeffs, n)
    t = np.concatenate([np.linspace(a, b, points), np.asarray(extra, float)])
    N = np.einsum("ip,pab->iab", t[:, None] ** np.arange(C.shape[0]), C)
    lam = np.linalg.eigvalsh(N)[:, 0]
    return float(lam.min() / max(np.linalg.norm(N, 2, axis=(-2, -1)).max(), 1e-300))


def gram_coefficient_rows(n, degree, a, b):
    """The Lukacs form's coefficients as linear maps of its Gram matrices'
    upper triangles (:func:`h2lmi.linalg.conic.triu_index` order).

    Returns
    -------
    sizes : list of int
        The Gram matrices' orders ``n (s + 1)``.
    rows : list
        ``rows[p]``: ``(gram, r, c, factor)`` tuples: entry ``r`` of the
        upper triangle of coefficient ``p`` gets ``factor`` times entry ``c``
        of Gram matrix ``gram``.
    """
    ru, cu = np.triu_indices(n)
    pos = triu_index(n)[ru, cu]
    orders = gram_sizes(degree)
    rows = [[] for _ in range(degree + 1)]
    for g, (s, weights) in enumerate(zip(orders, lukacs_weights(degree, a, b))):
        idx = triu_index(n * (s + 1))
        for p in range(2 * s + 1):
            blocks = range(max(0, p - s), min(p, s) + 1)
            r = np.concatenate([pos for _ in blocks])
            c = np.concatenate([idx[i * n + ru, (p - i) * n + cu] for i in blocks])
            for shift, factor in weights:
                rows[p + shift].append((g, r, c, factor))
    return [n * (s + 1) for s in orders], rows

