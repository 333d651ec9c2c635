"""BFGS for the gain searches: a backtracking line search that rejects
inadmissible points (``f = inf``: an unstable loop), a norm cap with
projected trials, resets at stalls, an optional precise re-evaluation, and
a lockstep form that evaluates the pending points of several starts in one
call. Generic in ``x``; :mod:`h2lmi.methods.descent` and
:mod:`h2lmi.methods.descent_directed` supply ``J`` and its gradient.
"""

from __future__ import annotations

import numpy as np

from ..errors import NumericalError

__all__ = ["bfgs", "bfgs_many", "RESTART_PROGRESS"]


#: Progress (relative) a BFGS run must make after a reset at a stall to
#: earn another reset (:func:`bfgs`, ``ftol``).
RESTART_PROGRESS = 1e-9


def bfgs(fg, x0, *, cap=np.inf, norms=None, maxiter=1000, ftol=1e-12, gtol=1e-9,
         H0=None, line_search="interpolate", max_trials=40, target=None,
         project=None, precise=None):
    """BFGS with a backtracking line search and step rejection.

    Parameters
    ----------
    fg : callable
        ``fg(x) -> (f, g)``; ``f = inf`` marks an inadmissible point
        (unstable loop), which the line search backtracks from.
    x0 : ndarray
        An admissible starting point.
    cap : float
        Admissible points satisfy ``max(norms(x)) <= cap``.
    norms : callable
        ``norms(x) -> sequence of floats`` (the gain norms).
    project : callable, optional
        ``project(x, cap)``: the admissible point nearest ``x`` (descent:
        each gain scaled onto the cap). A line-search trial beyond the cap
        is projected, and the Armijo condition is asked of the projected
        step, so that a run whose infimum lies beyond the cap slides along
        it to a constrained minimum instead of stopping where it first
        touched it (benchmarks/kernel_spread.py); without it such trials
        are halved.
    precise : callable, optional
        ``precise(x) -> f`` with a smaller rounding error than ``fg`` (and
        more costly). When the line search fails along steepest descent the
        run re-evaluates ``f`` there with it and goes on using it for every
        trial: the failure can be ``fg``'s rounding, larger at high gains than
        the decrease a step is asked for (benchmarks/kernel_spread.py).
    maxiter : int
        Iterations.
    ftol : float
        Three consecutive steps that each decreased ``f`` by at most ``ftol
        * |f|`` are a stall: the quasi-Newton matrix is reset to a scaled
        identity and the run goes on, unless it has gained no more than
        :data:`RESTART_PROGRESS` (relative) since the last reset; then it
        stops ("converged (no decrease)"). Without the reset, runs on the
        families spec stopped in high-gain valleys at points that moved
        with the last bit (benchmarks/kernel_spread.py).
    gtol : float
        Stop when ``||g|| max(||x||, 1) <= gtol |f|``.
    H0 : ndarray, optional
        Initial inverse-Hessian approximation (the ``H`` of an earlier run
        from ``x0``, to resume it); default a scaled identity.
    line_search : {"interpolate", "halve"}
        Backtracking from the unit step until the Armijo condition holds:
        ``"interpolate"`` shortens to the minimiser of the quadratic
        interpolant (kept in ``[0.1, 0.5]`` of the last trial; halving from
        inadmissible points), at most ``max_trials`` trials, and when they
        run out resets the quasi-Newton matrix to a scaled identity once
        before giving up; ``"halve"`` halves down to ``1e-14`` and gives up
        at once (the previous rule, which ``certified``'s refinement keeps
        with the Kronecker evaluation: benchmarks/certified_time.py).
        ``descent`` uses ``"interpolate"`` (benchmarks/descent_time.py).
    max_trials : int
        Line-search trials per iteration with ``"interpolate"``.
    target : float, optional
        Stop once ``f <= target`` (at the start or after a step; ``descent``
        passes its lower bound times ``1 + lb_rtol``: no point is below the
        bound, so no more than that margin is left to gain).

    Returns
    -------
    dict
        ``x, f, g, iterations, evaluations, history, stop_reason, cap_hit, H``.

    See Also
    --------
    bfgs_many : the same iteration for several starts in lockstep.
    """
    run = _bfgs_steps(x0, cap=cap, norms=norms, maxiter=maxiter, ftol=ftol,
                      gtol=gtol, H0=H0, line_search=line_search,
                      max_trials=max_trials, target=target, project=project,
                      precise=precise)
    grad = None
    try:
        request = next(run)
        while True:
            if request is None:
                value, grad = grad, None
            else:
                value, grad = fg(request)
            request = run.send(value)
    except StopIteration as done:
        return done.value


def bfgs_many(fg_many, x0s, **options):
    """:func:`bfgs` from several starts, advanced in lockstep so that every
    round evaluates all pending points in one call (for small loops the
    cost of an evaluation is mostly per call, not per point).

    Parameters
    ----------
    fg_many : callable
        ``fg_many(xs) -> (fs, gs)`` for a list of points: their values
        (``inf`` inadmissible) and gradients (``None`` where inadmissible);
        ``gs`` may instead be a callable ``gs(index) -> gradients at the
        points xs[index]``, asked once per round for the points whose
        gradient a run needs (a rejected line-search trial needs none).
    x0s : sequence of ndarray or dict
        Starting points, or dicts ``{"x0": ..., **options}`` with options of
        their own (``H0``, ``maxiter``).
    **options
        As for :func:`bfgs`.

    Returns
    -------
    list of dict
        One :func:`bfgs` result per start, in order: the same iterates as
        :func:`bfgs` from each start alone when ``fg_many`` evaluates a
        point in a batch as ``fg`` does alone
        (:class:`~h2lmi.evaluate.kron.KronModes` does, to the bit; the
        batched cascade can differ in the last bit, which moves some long
        runs: benchmarks/README.md, "What bounds descent"), except that
        once one run has reached ``target`` (an option) the others stop
        where they stand, at the end of that round (stop reason "another
        start reached the target"). An inadmissible start raises
        :class:`~h2lmi.errors.NumericalError` as in :func:`bfgs`.
    """
    results, requests = [None] * len(x0s), {}
    runs = []
    for x0 in x0s:
        own = dict(options, **x0) if isinstance(x0, dict) else dict(options, x0=x0)
        runs.append(_bfgs_steps(own.pop("x0"), **own))

    def send(k, value):
        """Run ``k``'s next request (``None``: the gradient of its last
        point) after ``value``; the run leaves ``requests`` when it ends."""
        try:
            request = runs[k].send(value)
        except StopIteration as done:
            results[k] = done.value
            requests.pop(k, None)
            return False
        requests[k] = request
        return request is None

    target = options.get("target")
    for k in range(len(runs)):
        send(k, None)                         # the first request: x0
    while requests:
        order = list(requests)
        fs, gs = fg_many([requests[k] for k in order])
        want = [j for j, (k, f) in enumerate(zip(order, fs)) if send(k, f)]
        if want:
            grads = gs(want) if callable(gs) else [gs[j] for j in want]
            for j, g in zip(want, grads):
                send(order[j], g)
        if target is not None and any(r is not None and r["f"] <= target
                                      for r in results):
            for k in list(requests):
                try:
                    runs[k].throw(_OtherReached)
                except StopIteration as done:
                    results[k] = done.value
            break
    return results


class _OtherReached(Exception):
    """Thrown into the runs of :func:`bfgs_many` that are still going when
    one has reached the target."""


def _backtrack(x, f, p, slope, cap, norms, interpolate, max_trials, project=None,
               g=None, precise=None):
    """The line search of :func:`_bfgs_steps` (a generator of the same
    protocol): returns ``(x_new, f_new, capped, evaluations)``, ``x_new``
    None when no trial satisfied the Armijo condition; ``precise(x)``, when
    given, replaces every finite value received."""
    t, capped, trials, used = 1.0, False, 0, 0
    while t > 1e-14 and trials < max_trials:
        trials += 1
        xn = x + t * p
        decrease = t * slope
        if norms is not None and max(norms(xn)) > cap:
            capped = True
            if project is None:
                t *= 0.5
                continue
            xn = project(xn, cap)
            decrease = g @ (xn - x)
            if not decrease < 0:
                t *= 0.5
                continue
        fn = yield xn
        used += 1
        if precise is not None and np.isfinite(fn):
            fn = precise(xn)
        if np.isfinite(fn) and fn <= f + 1e-4 * decrease:
            return xn, fn, capped, used
        if interpolate and np.isfinite(fn):  # quadratic interpolant's minimiser
            curv = fn - f - slope * t
            tq = -slope * t * t / (2 * curv) if curv > 0 else 0.5 * t
            t = min(max(tq, 0.1 * t), 0.5 * t)
        else:
            t *= 0.5
    return None, None, capped, used


def _bfgs_steps(x0, *, cap=np.inf, norms=None, maxiter=1000, ftol=1e-12, gtol=1e-9,
                H0=None, line_search="interpolate", max_trials=40, target=None,
                project=None, precise=None):
    """The iteration of :func:`bfgs` as a generator: it yields a point to
    be evaluated and receives ``f`` there, or yields ``None`` and receives
    the gradient at the last point it yielded; it returns the result (also
    when :class:`_OtherReached` is thrown in: at its last accepted point).
    After the line search has failed along steepest descent, the run goes
    on with ``f`` from ``precise`` (when given) until it fails there too."""
    x = np.asarray(x0, float).copy()
    f = yield x
    if not np.isfinite(f):
        raise NumericalError("descent: the starting point is not stabilizing")
    g = yield None
    evaluations = 1

    def identity():
        return (np.eye(x.size) * max(np.linalg.norm(x), 1.0)
                / max(np.linalg.norm(g), 1e-300))

    H = np.array(H0, dtype=float) if H0 is not None else identity()
    fresh = H0 is None            # H is the scaled identity
    history = [f]
    stop, cap_hit, small = "maxiter", False, 0
    interpolate = {"interpolate": True, "halve": False}[line_search]
    max_trials = max_trials if interpolate else np.inf
    it, refining, restart_f = 0, False, None   # restart_f: f at the last reset
    reached = target is not None and f <= target
    stop = "reached the target" if reached else stop
    try:
        for it in range(1, 0 if reached else maxiter + 1):
            p = -H @ g
            if not g @ p < 0:  # lost descent direction: restart from steepest descent
                H, fresh = identity(), True
                p = -H @ g
            xn, fn, capped, used = yield from _backtrack(
                x, f, p, g @ p, cap, norms, interpolate, max_trials, project, g,
                precise if refining else None)
            evaluations += used
            if xn is None:
                if interpolate and not fresh:   # retry once along steepest descent
                    H, fresh = identity(), True
                    continue
                fp = precise(x) if precise is not None and not refining else np.inf
                if np.isfinite(fp):       # rounding, not the function, stopped it
                    refining, f, H, fresh = True, fp, identity(), True
                    continue
                stop = "gain cap reached" if capped else "line search failed"
                cap_hit = capped
                break
            gn = yield None
            cap_hit = cap_hit or capped
            H, fresh = _bfgs_update(H, xn - x, gn - g, fresh and H0 is None and it == 1,
                                    fresh)
            small = small + 1 if f - fn <= ftol * abs(fn) else 0
            x, f, g = xn, fn, gn
            history.append(f)
            reached = target is not None and f <= target
            what = _after_step(f, x, g, small, reached, restart_f, gtol)
            if what == "reset":                   # a stall: reset, go on
                restart_f, small = f, 0
                H, fresh = identity(), True
            elif what is not None:
                stop = what
                break
    except _OtherReached:              # the iteration under way is dropped
        it, stop = it - 1, "another start reached the target"
    return {"x": x, "f": f, "g": g, "iterations": it, "evaluations": evaluations,
            "history": history, "stop_reason": stop, "cap_hit": cap_hit, "H": H}


def _after_step(f, x, g, small, reached, restart_f, gtol):
    """What follows an accepted step of :func:`_bfgs_steps`: a stop reason,
    ``"reset"`` (``small`` steps in a row without decrease, and progress
    since the last reset at ``restart_f``) or ``None`` (go on)."""
    if reached:
        return "reached the target"
    if small >= 3:
        if restart_f is None or restart_f - f > RESTART_PROGRESS * abs(f):
            return "reset"
        return "converged (no decrease)"
    if np.linalg.norm(g) * max(np.linalg.norm(x), 1.0) <= gtol * abs(f):
        return "converged (gradient)"
    return None


def _bfgs_update(H, s, y, first, fresh):
    """The BFGS update of the inverse Hessian ``H`` by the step ``s`` and
    the gradient change ``y`` (skipped without positive curvature), scaled
    by ``s^T y / y^T y`` first when ``first``; returns ``(H, fresh)``."""
    sy = s @ y
    if not sy > 1e-300:
        return H, fresh
    if first:
        H = np.eye(s.size) * sy / (y @ y)
    rho = 1.0 / sy
    V = np.eye(s.size) - rho * np.outer(s, y)
    return V @ H @ V.T + rho * np.outer(s, s), False
