"""H2 costs of stacks of observer loops, to a stated accuracy.

Every structured evaluation of the paper's protocols ends here. Loop ``k``
is block triangular (docs/theory.md section 1),

    v' = Ac v + K e + Ev d,     e' = Ae e + Ee d,     z = Cv v + Ce e,

written in the coordinates ``(v, e)`` = (controller state, observer error).
In these coordinates the cost ``tr(Cv Xvv Cv^T) + 2 tr(Cv Xve Ce^T) +
tr(Ce Xee Ce^T)`` has no cancelling parts: in the coordinates
``(v + e, e)`` the parts of a high-gain loop are ``1e9`` (``||F|| ~ 2e3``)
to ``1e19`` (``||F|| ~ 2e7``) times ``J`` and cancel (docs/theory.md
section 1).

What limits the accuracy is the Gramians: a double-precision solve is
normwise accurate, but the output matrix of a high-gain loop (``||Cv||
~ ||F||``) reads the Gramian where it is small. So each loop's Gramian is
refined as one block triangular equation (residual in an extended
arithmetic, correction in double), in two tiers:

1. ``numpy.longdouble`` with one correction, where it has extra bits
   (x86: 11).
2. Double-double (:mod:`h2lmi.linalg.doubledouble`) for the loops whose
   estimate is too large, iterated until the corrections stop
   contracting. Where ``longdouble`` has no extra bits (most ARM and
   Windows builds) every loop is evaluated this way.

The error estimate of each loop has three terms, each with a safety
factor (docs/theory.md section 1): what the iteration left (the last
correction's effect on ``J``, times the contraction rate after a single
correction; :data:`ESTIMATE_FACTOR`), the residual's rounding (the system solved for
random-sign perturbations of that size, :data:`ROUNDING_FACTOR`), and the
storage of the Gramian with the trace's rounding (``eps tr(|C| |X|
|C|^T)``, :data:`TRACE_FACTOR`: at high gains this limits ``longdouble``).
benchmarks/exact_accuracy.py measures the true error (against 40-digit
arithmetic) against the estimate over high-gain and random loops.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import NumericalError
from ..linalg.doubledouble import DD
from ..linalg.doubledouble import EPS as EPS_DD
from ..linalg.lyap import as_double, refine_sylvester, sylvester_solver

__all__ = ["EXACT_RTOL", "ESTIMATE_FACTOR", "ROUNDING_FACTOR", "TRACE_FACTOR",
           "LoopCosts", "observer_loop_costs",
           "stack_costs", "arithmetic"]

#: ``J`` is "exact" when its estimated relative error is at most this.
EXACT_RTOL = 1e-9
#: Safety factors of the error estimate: on the first-order contraction
#: remainder, and on the random-sign estimate of the residual's rounding
#: (:func:`_rounding_samples`); benchmarks/exact_accuracy.py measures the
#: true error against the estimate.
ESTIMATE_FACTOR = 30.0
ROUNDING_FACTOR = 8.0
#: Storing the Gramian in an arithmetic of unit roundoff ``eps/2`` and
#: forming ``tr(C X C^T)`` from it moves ``J`` by up to about ``eps tr(|C|
#: |X| |C|^T)``, which at high gains is 1e10 times ``eps J`` (``C X C^T``
#: cancels); this factor on that bound leaves a margin over the measured
#: effect (benchmarks/exact_accuracy.py).
TRACE_FACTOR = 2.0
#: Double-double refinement: at most this many corrections, stopping once
#: the relative correction is below ``DD_TOL``.
DD_STEPS, DD_TOL = 8, 1e-30
#: A first correction larger than this (relative) means the double solve
#: barely contracts: longdouble results are not trusted, double-double ones
#: only while it contracts at all.
TRUST_RATE = 1e-3

_EPS = np.finfo(float).eps
_EPS_LD = float(np.finfo(np.longdouble).eps)
#: Whether ``numpy.longdouble`` carries extra bits on this build.
LONGDOUBLE_EXTRA = _EPS_LD <= 1e-3 * _EPS


def arithmetic(name):
    """The conversion of exact double data into an extended arithmetic:
    ``"longdouble"`` or ``"dd"``."""
    if name == "dd":
        return DD.of
    return lambda x: np.asarray(x, dtype=np.longdouble)


@dataclass(frozen=True, eq=False)
class LoopCosts:
    """Costs of a stack of loops and their estimated errors.

    Attributes
    ----------
    J : ndarray
        Per loop (unweighted).
    error : ndarray
        Estimated absolute error of each ``J``.
    refined : int
        How many loops were evaluated in double-double.
    """

    J: np.ndarray
    error: np.ndarray
    refined: int


def _t(X):
    """Transposes of a stack (the last two axes), in either arithmetic."""
    return X.T if isinstance(X, DD) else np.swapaxes(X, -1, -2)


def _sym(X):
    return (X + _t(X)) * 0.5


def _trace_of(C, X, D):
    """``tr(C X D^T)`` over a stack, as the sum of ``(C X) * D`` (one matrix
    product fewer), in either arithmetic."""
    P = (C @ X) * D
    return P.sum(-1).sum(-1) if isinstance(P, DD) else P.sum(axis=(-2, -1))


def _abs_trace(Cv, Ce, Xee, Xve, Xvv):
    """``tr(|Cv| |Xvv| |Cv|^T) + 2 tr(|Cv| |Xve| |Ce|^T) + tr(|Ce| |Xee| |Ce|^T)``
    in double: what bounds the rounding of the cost's trace."""
    a = lambda x: np.abs(as_double(x))  # noqa: E731
    Cv, Ce = a(Cv), a(Ce)
    return (_trace_of(Cv, a(Xvv), Cv) + 2 * _trace_of(Cv, a(Xve), Ce)
            + _trace_of(Ce, a(Xee), Ce))


def _effect(Cv, Ce, Dee, Dve, Dvv):
    """``|tr(Cv Dvv Cv^T)| + 2 |tr(Cv Dve Ce^T)| + |tr(Ce Dee Ce^T)|`` in
    double: how much corrections of the Gramians move ``J``."""
    return (np.abs(_trace_of(Cv, Dvv, Cv)) + 2 * np.abs(_trace_of(Cv, Dve, Ce))
            + np.abs(_trace_of(Ce, Dee, Ce)))


def _solvers(Ac, K, Ae, method):
    """The double-precision data of a loop and its three Sylvester solvers
    (observer error, cross term, controller), factorised once."""
    Ac, K, Ae = (as_double(x) for x in (Ac, K, Ae))
    return (Ac, K, Ae, sylvester_solver(Ae, _t(Ae), method=method),
            sylvester_solver(Ac, _t(Ae), method=method),
            sylvester_solver(Ac, _t(Ac), method=method))


def _chain(solvers, Ws):
    """Double-precision Gramian blocks ``(Xee, Xve, Xvv)`` of ``A X + X A^T
    + W = 0`` for the block triangular ``A = [[Ac, K], [0, Ae]]``, for each
    ``W = (Wvv, Wve, Wee)`` of ``Ws``: block back-substitution, observer
    error first (``solvers`` from :func:`_solvers`)."""
    _, K, _, see, sve, svv = solvers
    Xee = [_sym(X) for X in see(*(W[2] for W in Ws))]
    Xve = sve(*(K @ Xe + W[1] for Xe, W in zip(Xee, Ws)))
    KX = [K @ _t(X) for X in Xve]
    Xvv = svv(*(P + _t(P) + W[0] for P, W in zip(KX, Ws)))
    return [(e, v, _sym(w)) for e, v, w in zip(Xee, Xve, Xvv)]


#: Random-sign perturbations per rounding estimate (:func:`_rounding_samples`).
ROUNDING_SAMPLES = 2


def _rounding_samples(dbl, X, W, eps):
    """Perturbations of the residual of the whole system of the size of its
    rounding (and of the rounding of forming its data) in an arithmetic of
    unit roundoff ``eps``: ``eps`` times the residual's terms in absolute
    value, with random signs (symmetric where the block is; a fixed seed,
    so the estimate is the same on every run). Rounding errors behave like
    such perturbations; a worst-case bound, which adds up every term's
    magnitude, would send every high-gain loop to double-double."""
    Ac, K, Ae = (np.abs(x) for x in dbl)
    Xee, Xve, Xvv = (np.abs(x) for x in X)
    Wvv, Wve, Wee = (np.abs(w) for w in W)
    T = _t
    # |Xvv|, |Xee| are symmetric: |X| |A|^T is the transpose of |A| |X|
    Pvv, Pee = Ac @ Xvv + K @ T(Xve), Ae @ Xee
    B = (Pvv + T(Pvv) + Wvv, Ac @ Xve + Xve @ T(Ae) + K @ Xee + Wve,
         Pee + T(Pee) + Wee)
    rng = np.random.default_rng(20261222)
    out = []
    for _ in range(ROUNDING_SAMPLES):
        S = [rng.integers(0, 2, size=b.shape).astype(float) * 2 - 1 for b in B]
        S[0], S[2] = (np.triu(x) + T(np.triu(x, 1)) for x in (S[0], S[2]))
        out.append(tuple(eps * b * sgn for b, sgn in zip(B, S)))
    return out


def _refined_gramians(Ac, K, Ae, Ev, Ee, steps, tol, method, eps):
    """The loop's Gramian blocks ``(Xee, Xve, Xvv)``, refined as ONE
    equation: each residual of the whole block triangular system is formed
    in the data's arithmetic and its correction solved by :func:`_chain`
    in double. (Refining the three solves one by one would miss how an
    error of ``Xee`` moves the others through the coupling ``K``: with a
    large ``G`` it dominates.) Returns the blocks, the first and last
    corrections (double), the first step's relative correction, and
    ``floor``: the solutions of the system for the perturbations of
    :func:`_rounding_samples`, how far (to first order) the rounding of the
    residual moves the refined Gramian."""
    solvers = _solvers(Ac, K, Ae, method)
    W = (Ev @ _t(Ev), Ev @ _t(Ee), Ee @ _t(Ee))
    Wd = tuple(as_double(w) for w in W)
    X, = _chain(solvers, [Wd])
    X = [DD.of(x) if isinstance(Ac, DD) else x.astype(np.longdouble) for x in X]
    first = last = rate = floor = None
    previous = np.inf
    for _ in range(steps):
        Xee, Xve, Xvv = X
        KX = K @ _t(Xve)
        R = (Ac @ Xvv + Xvv @ _t(Ac) + KX + _t(KX) + W[0],
             Ac @ Xve + Xve @ _t(Ae) + K @ Xee + W[1],
             Ae @ Xee + Xee @ _t(Ae) + W[2])
        Rd = tuple(as_double(r) for r in R)
        if floor is None:
            samples = _rounding_samples(solvers[:3], [as_double(x) for x in X], Wd,
                                        eps)
            D, *floor = _chain(solvers, [Rd, *samples])
        else:
            D, = _chain(solvers, [Rd])
        X = [x + d for x, d in zip(X, D)]
        # relative to the whole Gramian: a block that is (nearly) zero, as
        # the cross term of a loop whose noise does not reach it, has
        # corrections as large as itself
        rel = _relative(D, X)
        if first is None:
            first, rate = D, rel
        last = D
        worst = float(np.max(rel, initial=0.0))
        if worst <= tol or worst > previous / 2:
            break
        previous = worst
    return X, first, last, rate, floor


def _relative(D, X):
    """Per loop, ``max |D| / max |X|`` over the blocks of the Gramian."""
    axes = (-2, -1)
    big = lambda Ys: functools.reduce(  # noqa: E731
        np.maximum, [np.abs(as_double(Y)).max(axis=axes) for Y in Ys])
    return big(D) / np.maximum(big(X), np.finfo(float).tiny)


def _triangular(mats, dd, method):
    """``(J, error)`` per loop of one stack, all in one arithmetic."""
    Ac, K, Ae, Ev, Ee, Cv, Ce = mats
    steps, tol = (DD_STEPS, DD_TOL) if dd else (1, 0.0)
    eps = EPS_DD if dd else _EPS_LD
    (Xee, Xve, Xvv), first, last, rate, floor = _refined_gramians(
        Ac, K, Ae, Ev, Ee, steps, tol, method, eps)
    t1, t2, t3 = (_trace_of(Cv, Xvv, Cv), _trace_of(Cv, Xve, Ce),
                  _trace_of(Ce, Xee, Ce))
    J = as_double(t1 + t2 + t2 + t3)
    Cvf, Cef = as_double(Cv), as_double(Ce)
    effect = _effect(Cvf, Cef, *(last if dd else first))
    rounding = functools.reduce(np.maximum, [
        np.abs(_trace_of(Cvf, fvv, Cvf) + 2 * _trace_of(Cvf, fv, Cef)
               + _trace_of(Cef, fe, Cef)) for fe, fv, fvv in floor])
    # what the last correction left (its contraction), the residual's
    # rounding, the storage of the Gramian and the rounding of the traces
    remainder = effect if dd else effect * rate
    error = (ESTIMATE_FACTOR * remainder + ROUNDING_FACTOR * rounding
             + TRACE_FACTOR * eps * _abs_trace(Cv, Ce, Xee, Xve, Xvv))
    return _checked(J, error, rate, dd)


def _checked(J, error, rate, dd):
    """Refuse what the refinement cannot vouch for: a double solve that
    does not contract (double-double), a negative cost beyond its error."""
    J, error = np.broadcast_arrays(np.asarray(J, float), np.asarray(error, float))
    rate = np.broadcast_to(rate, J.shape)
    if dd and np.any(rate >= 0.5):
        raise NumericalError(f"the H2 evaluation's Lyapunov equations are too "
                             f"ill-conditioned to refine (relative correction "
                             f"{rate.max():.1e}); the closed loop is close to "
                             f"instability")
    lost = (J < -error) | ~np.isfinite(J)
    if not dd:
        # a longdouble result whose double solve barely contracted, or
        # that lost the sign, is retried in double-double
        error = np.where((rate > TRUST_RATE) | lost, np.inf, error)
        return np.where(np.isfinite(J), np.maximum(J, 0.0), 0.0), error
    if np.any(lost):
        raise NumericalError("the H2 evaluation lost the sign of the cost; the "
                             "closed loop is close to instability")
    return np.maximum(J, 0.0), error


def _select(weighted, budget):
    """Indices of the largest entries of ``weighted`` whose removal leaves
    at most ``budget``."""
    order = np.argsort(weighted)[::-1]
    rest = np.cumsum(weighted[order][::-1])[::-1]     # sum from position on
    keep = np.flatnonzero(rest > budget)
    return np.sort(order[:keep.max() + 1]) if keep.size else np.array([], int)


def observer_loop_costs(build, weights, *, method="auto", rtol=EXACT_RTOL,
                        extra_error=None):
    """Costs ``J_k`` of a stack of observer loops, with errors, accurate
    enough for their weighted total ``sum_k w_k J_k``.

    Parameters
    ----------
    build : callable
        ``build(convert, index)`` returns ``(Ac, K, Ae, Ev, Ee, Cv, Ce)``
        for the loops ``index`` (an index array, or ``None`` for all),
        formed from the exact double data after ``convert`` (see
        :func:`arithmetic`) with numpy operators only, so that forming them
        loses nothing. ``Ae``, ``K``, ``Ev``, ``Ee`` may have a leading
        axis of length one (shared by all loops).
    weights : (k,) ndarray
        Nonnegative weights of the loops in the total.
    method : {"auto", "kron", "schur"}
        The double-precision solver (:func:`h2lmi.linalg.lyap.solve_sylvester_batched`).
    rtol : float
        Loops are refined in double-double until the estimated error of the
        weighted total, plus ``extra_error``, is below ``rtol`` times it
        (when that is possible).
    extra_error : callable, optional
        ``extra_error(weighted_J)``: an error of the total from elsewhere
        (the eigenvalues' rounding), given the weighted per-loop costs.

    Returns
    -------
    LoopCosts
        Per-loop costs (unweighted) and their estimated absolute errors.
    """
    weights = np.asarray(weights, float)
    first = "longdouble" if LONGDOUBLE_EXTRA else "dd"
    J, err = _triangular(build(arithmetic(first), None), first == "dd", method)
    refined = 0 if first == "longdouble" else J.size
    total = float(weights @ J)
    extra = extra_error(weights * J) if extra_error is not None else 0.0
    if first == "longdouble" and weights @ err + extra > rtol * total:
        idx = _select(weights * err, max(0.1 * rtol * total - extra, 0.0))
        Jd, ed = _triangular(build(arithmetic("dd"), idx), True, method)
        J, err = J.copy(), err.copy()
        J[idx], err[idx] = Jd, ed
        refined = idx.size
    return LoopCosts(J, err, refined)


def stack_costs(A, E, C, *, method="auto"):
    """Costs ``tr(C X_k C^T)``, ``A_k X_k + X_k A_k^T + E_k E_k^T = 0``, of a
    stack of stable loops, with errors.

    Data given as :class:`~h2lmi.linalg.doubledouble.DD` were formed in
    double-double from the exact data: the solves are refined in
    double-double to its floor. Data given in double were rounded when
    formed: the solves are refined (one ``longdouble`` correction, or
    double-double where ``longdouble`` has no extra bits), but the error
    estimate is the first correction's effect on ``J``, since the rounding
    of the data moves ``J`` about as much.

    Returns
    -------
    J, error : ndarrays
        Per loop.
    """
    exact = isinstance(A, DD)
    dd = exact or not LONGDOUBLE_EXTRA
    if not exact:
        conv = arithmetic("dd" if dd else "longdouble")
        C = np.broadcast_to(np.asarray(C, float), np.shape(A)[:-2] + np.shape(C)[-2:])
        A, E, C = conv(A), conv(E), conv(np.ascontiguousarray(C))
    r = refine_sylvester(A, _t(A), E @ _t(E), steps=DD_STEPS if dd else 1,
                         tol=DD_TOL, method=method)
    J = _trace_of(C, _sym(r.X), C)
    Cf = as_double(C)
    first = np.abs(_trace_of(Cf, r.first, Cf))
    if exact:
        error = ESTIMATE_FACTOR * (first * EPS_DD / _EPS
                                   + np.abs(_trace_of(Cf, r.last, Cf)))
    else:
        error = ESTIMATE_FACTOR * first
    Ca = np.abs(Cf)
    error = error + TRACE_FACTOR * (EPS_DD if dd else _EPS_LD) * _trace_of(
        Ca, np.abs(as_double(r.X)), Ca)
    return _checked(as_double(J), error, r.rate, dd)
