"""Method ``descent``: minimise the exact H2 cost ``J(F, G)`` itself.

Homogeneous problems: ``J = sum_i J_i`` over the mode systems of docs/theory.md
section 1, and each ``J_i = tr(C X_i C^T)`` has the Levine-Athans gradient
``dJ_i = <2 Y_i X_i, dA_i> + <2 Y_i E_i, dE_i> + <2 C X_i, dC>`` with
``X_i`` the controllability Gramian and ``Y_i`` the observability Gramian
(adjoint) of mode ``i``: two Lyapunov solves per mode, batched over the
modes. A BFGS iteration with an Armijo backtracking line search descends
on ``J``; steps that make any mode unstable (``J = inf``) or push a gain
beyond the gain-norm cap are rejected by backtracking. The infimum can need
growing gains, so the result says when the cap is active. The function
here takes its starting gains; the registered method
(:func:`h2lmi.methods.registry.descent_method`) supplies the designs of
other methods, and :func:`riccati_starts` adds Riccati-based scalings.

Heterogeneous problems: ``J = sum_i (L1^2)_ii J_i(F_i, G_i)`` and each
follower's observer-based H2-optimal gains minimise their own term, so they
are globally optimal (docs/theory.md section 4): ``descent`` returns them and says
so.

Either way the reported ``gamma`` is an a-posteriori certificate
(:mod:`h2lmi.evaluate.posteriori`): re-verified, within about 1e-7 of ``J``.
"""

from __future__ import annotations

import time

import numpy as np

from .._validation import positive_int, positive_scalar
from ..errors import CertificateError, H2LMIError, NumericalError, ParameterError
from ..evaluate.optimal import agent_optimum, lower_bound
from ..evaluate.posteriori import a_posteriori_certificate
from ..linalg.checks import first_unstable
from ..linalg.lyap import solve_lyapunov_pair_batched
from ..protocols.paper import mode_systems
from .details import DescentDetails, OptimalFollowersDetails
from .result import Design

__all__ = ["cost_and_gradient", "descent_homogeneous", "descent_heterogeneous",
           "riccati_starts", "bfgs"]


def cost_and_gradient(problem, F, G):
    """Exact ``J(F, G)`` and its gradient (homogeneous problems).

    Returns
    -------
    J : float
        ``inf`` when a mode is unstable (the gradient is then ``None``).
    dF : (m, n) ndarray
    dG : (n, r) ndarray
    """
    ag = problem.agent
    n = ag.n
    F, G = np.asarray(F, float), np.asarray(G, float)
    A, E, C = mode_systems(problem, F, G)
    if first_unstable(A) is not None:
        return np.inf, None, None
    lam = np.asarray(problem.graph.eigenvalues)
    X, Y = solve_lyapunov_pair_batched(A, E @ np.swapaxes(E, -1, -2), C.T @ C)
    J = float(np.einsum("kii->", C @ X @ C.T))
    Gam = 2 * Y @ X                       # d J / d A_i
    YE = 2 * Y @ E                        # d J / d E_i
    CX = 2 * C @ X                        # d J / d C (per mode)
    B, C1, D1, D2 = ag.B, ag.C1, ag.D1, ag.D2
    l = lam[:, None, None]
    dF = (B.T @ (Gam[:, :n, n:] + l * Gam[:, n:, n:])).sum(axis=0) \
        + D2.T @ CX[:, :, n:].sum(axis=0)
    dG = ((Gam[:, n:, n:] - l * Gam[:, n:, :n]) @ C1.T
          - l**2 * YE[:, n:, :] @ D1.T).sum(axis=0)
    return J, dF, dG


def bfgs(fg, x0, *, cap=np.inf, norms=None, maxiter=1000, ftol=1e-12, gtol=1e-9,
         H0=None):
    """BFGS with an Armijo backtracking line search and step rejection.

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
    H0 : ndarray, optional
        Initial inverse-Hessian approximation (the ``H`` of an earlier run
        from ``x0``, to resume it); default a scaled identity.

    Returns
    -------
    dict
        ``x, f, g, iterations, history, stop_reason, cap_hit, H``.
    """
    x = np.asarray(x0, float).copy()
    f, g = fg(x)
    if not np.isfinite(f):
        raise NumericalError("descent: the starting point is not stabilizing")
    if H0 is not None:
        H = np.array(H0, dtype=float)
    else:
        H = (np.eye(x.size) / max(np.linalg.norm(g), 1e-300)
             * max(np.linalg.norm(x), 1.0))
    history = [f]
    stop, cap_hit, small = "maxiter", False, 0
    it = 0
    for it in range(1, maxiter + 1):
        p = -H @ g
        slope = g @ p
        if not slope < 0:  # lost descent direction: restart from steepest descent
            H = (np.eye(x.size) * max(np.linalg.norm(x), 1.0)
                 / max(np.linalg.norm(g), 1e-300))
            p = -H @ g
            slope = g @ p
        t, accepted, capped = 1.0, False, False
        while t > 1e-14:
            xn = x + t * p
            if norms is not None and max(norms(xn)) > cap:
                capped = True
                t *= 0.5
                continue
            fn, gn = fg(xn)
            if np.isfinite(fn) and fn <= f + 1e-4 * t * slope:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            stop = "gain cap reached" if capped else "line search failed"
            cap_hit = capped
            break
        cap_hit = cap_hit or capped
        s, y = xn - x, gn - g
        sy = s @ y
        if sy > 1e-300:
            if it == 1 and H0 is None:
                H = np.eye(x.size) * sy / (y @ y)
            rho = 1.0 / sy
            V = np.eye(x.size) - rho * np.outer(s, y)
            H = V @ H @ V.T + rho * np.outer(s, s)
        decrease = f - fn
        x, f, g = xn, fn, gn
        history.append(f)
        small = small + 1 if decrease <= ftol * abs(f) else 0
        if small >= 3:
            stop = "converged (no decrease)"
            break
        if np.linalg.norm(g) * max(np.linalg.norm(x), 1.0) <= gtol * abs(f):
            stop = "converged (gradient)"
            break
    return {"x": x, "f": f, "g": g, "iterations": it, "history": history,
            "stop_reason": stop, "cap_hit": cap_hit, "H": H}


def riccati_starts(problem):
    """The Riccati-based starting gains ``F = -R2^{-1} B^T P0 / l``,
    ``G = -Q0 C1^T R1^{-1}`` (``l`` from ``l_1`` to ``l_M`` and
    ``sqrt(mean l_i^2)``) as ``(name, F, G)``; none when the single-agent
    Riccati equations have no stabilizing solution."""
    gr = problem.graph
    try:
        opt = agent_optimum(problem.agent)
    except H2LMIError:
        return []
    lam = np.asarray(gr.eigenvalues)
    ells = sorted(set(np.geomspace(gr.lambda_min, gr.lambda_max, 4).tolist()
                      + [float(np.sqrt(np.mean(lam**2)))]))
    return [(f"are/l={ell:.4g}", opt.F / ell, opt.G) for ell in ells]


class _GainVector:
    """``(F, G)`` as one vector ``x`` for BFGS, with ``J`` and its gradient."""

    def __init__(self, problem):
        self.problem = problem
        ag = problem.agent
        self.shapes = ((ag.m, ag.n), (ag.n, ag.r))
        self.split = ag.m * ag.n
        self.size = self.split + ag.n * ag.r

    def pack(self, name, F, G):
        x = np.concatenate([np.asarray(F, float).ravel(), np.asarray(G, float).ravel()])
        if x.size != self.size:
            raise ParameterError(f"descent: start {name!r} has gains of the wrong "
                                 f"size ({x.size} numbers, need {self.size})")
        return x

    def unpack(self, x):
        return (x[:self.split].reshape(self.shapes[0]),
                x[self.split:].reshape(self.shapes[1]))

    def fg(self, x):
        J, dF, dG = cost_and_gradient(self.problem, *self.unpack(x))
        if not np.isfinite(J):
            return np.inf, None
        return J, np.concatenate([dF.ravel(), dG.ravel()])

    def norms(self, x):
        F, G = self.unpack(x)
        return (np.linalg.norm(F), np.linalg.norm(G))


#: BFGS iterations every start gets before the schedule keeps the best
#: :data:`KEEP` (benchmarks/descent_time.py).
PROBE = None
KEEP = 3


def _run_starts(gv, cands, gain_cap, maxiter, probe, keep):
    """``[(name, bfgs result)]``: every start probed, the best continued."""
    run = lambda x0, n, H0=None: bfgs(gv.fg, x0, cap=gain_cap,  # noqa: E731
                                      norms=gv.norms, maxiter=n, H0=H0)
    if probe is None or probe >= maxiter:
        return [(name, run(x0, maxiter)) for _, name, x0 in cands]
    probed = [(name, run(x0, probe)) for _, name, x0 in cands]
    ranked = sorted(range(len(probed)), key=lambda i: probed[i][1]["f"])
    for i in ranked[:keep]:
        name, res = probed[i]
        if res["stop_reason"] != "maxiter":
            continue                     # converged or stuck: nothing to resume
        more = run(res["x"], maxiter - res["iterations"], res["H"])
        more["history"] = res["history"] + more["history"][1:]
        more["iterations"] += res["iterations"]
        more["cap_hit"] = more["cap_hit"] or res["cap_hit"]
        probed[i] = (name, more)
    for i in ranked[keep:]:
        name, res = probed[i]
        if res["stop_reason"] == "maxiter":
            probed[i] = (name, dict(res, stop_reason=f"probe ({probe} iterations), "
                                                    f"not continued"))
    return probed


def _best_certified(problem, gv, results, rel_gap):
    """The best run whose a-posteriori certificate verifies (the very best can
    end so close to instability that its Gramian inequality fails in floating
    point; then the next best is reported, and the skip recorded); returns
    ``(start name, run, certificate, skipped runs)``."""
    skipped, first_error = [], None
    for name, res in sorted(results, key=lambda nr: nr[1]["f"]):
        try:
            post = a_posteriori_certificate(problem, *gv.unpack(res["x"]),
                                            rel_gap=rel_gap)
            return name, res, post, skipped
        except CertificateError as exc:
            skipped.append({"start": name, "J": res["f"], "error": str(exc)})
            first_error = first_error or exc
    raise first_error


def descent_homogeneous(problem, initial, *, max_starts=None, gain_cap=1e4,
                        maxiter=1000, rel_gap=1e-7, probe=PROBE, keep=KEEP):
    """Method ``descent`` for homogeneous problems (see module docstring).

    Parameters
    ----------
    problem : HomogeneousProblem
    initial : sequence of (name, F, G)
        The starting gains (the registered method ``descent`` passes the
        designs of other methods and :func:`riccati_starts`); unstable ones
        and ones above ``gain_cap`` are skipped.
    max_starts : int, optional
        Run from only this many of the lowest-cost candidates (default: all;
        the lowest starting cost is a poor predictor of the final one).
    gain_cap : float
        Bound on ``||F||_F`` and ``||G||_F``.
    maxiter : int
        BFGS iterations per start.
    rel_gap : float
        Target gap of the a-posteriori certificate.
    probe, keep : int or None
        Run every start for ``probe`` BFGS iterations, then continue only
        the ``keep`` lowest to ``maxiter`` (resuming their quasi-Newton
        matrices); ``probe=None`` runs every start to the end
        (benchmarks/descent_time.py compares both).

    Returns
    -------
    Design
        ``gamma`` the a-posteriori certificate (``bound = "certified"``);
        ``data`` holds ``iterations``, ``history``, ``stop_reason``,
        ``best_start``, ``starts`` (each start's J before and after),
        ``cap_active``, ``gain_cap``, ``gradient_norm`` and ``lower_bound``
        (the result's ``ratio_to_lower_bound`` is ``J / lower_bound``).
    """
    gain_cap = positive_scalar("gain_cap", gain_cap)
    maxiter = positive_int("maxiter", maxiter, minimum=0)
    rel_gap = positive_scalar("rel_gap", rel_gap, upper=1.0)
    if max_starts is not None:
        max_starts = positive_int("max_starts", max_starts)
    gv = _GainVector(problem)
    t0 = time.perf_counter()
    cands = []
    for name, F0, G0 in initial:
        x0 = gv.pack(name, F0, G0)
        if max(gv.norms(x0)) > gain_cap:
            continue
        J0 = gv.fg(x0)[0]
        if np.isfinite(J0):
            cands.append((J0, name, x0))
    cands.sort(key=lambda c: c[0])
    cands = cands[:None if max_starts is None else max(1, int(max_starts))]
    results = _run_starts(gv, cands, gain_cap, maxiter, probe, keep)
    runs = [{"start": name, "J_start": res["history"][0], "J": res["f"],
             "iterations": res["iterations"], "stop_reason": res["stop_reason"]}
            for name, res in results]
    if not results:
        raise NumericalError("descent: no stabilizing starting point (every "
                             "starting design failed or is unstable)")
    name, res, post, skipped = _best_certified(problem, gv, results, rel_gap)
    F, G = gv.unpack(res["x"])
    cap_active = bool(res["cap_hit"] or max(gv.norms(res["x"])) >= 0.999 * gain_cap)
    return Design(
        "descent", "homogeneous", F, G, post.gamma, "certified", post.certificate,
        {"a_posteriori": post.gamma},
        DescentDetails(res["iterations"], tuple(res["history"]), res["stop_reason"],
                       name, tuple(runs), cap_active, gain_cap,
                       float(np.linalg.norm(res["g"])), lower_bound(problem),
                       post.rel_gap, tuple(skipped), time.perf_counter() - t0))


def descent_heterogeneous(problem, *, rel_gap=1e-7):
    """Method ``descent`` for heterogeneous problems: the per-follower
    observer-based H2-optimal gains, which are globally optimal (docs/theory.md
    section 4), with an a-posteriori certificate."""
    opts = [agent_optimum(a, name=a.name) for a in problem.followers]
    F, G = tuple(o.F for o in opts), tuple(o.G for o in opts)
    post = a_posteriori_certificate(problem, F, G, rel_gap=rel_gap)
    return Design(
        "descent", "heterogeneous", F, G, post.gamma, "certified", post.certificate,
        {"a_posteriori": post.gamma},
        OptimalFollowersDetails(
            True, 0, "per-follower H2-optimal gains are globally optimal for this "
                     "protocol (J = sum_i (L1^2)_ii J_i); no descent needed",
            lower_bound(problem), post.rel_gap))
