"""Method ``descent``: minimise the exact H2 cost ``J(F, G)`` itself.

Homogeneous problems: ``J = sum_i J_i`` over the mode systems of docs/theory.md
section 1, and each ``J_i = tr(C X_i C^T)`` has the Levine-Athans gradient
``dJ_i = <2 Y_i X_i, dA_i> + <2 Y_i E_i, dE_i> + <2 C X_i, dC>`` with
``X_i`` the controllability Gramian and ``Y_i`` the observability Gramian
(adjoint) of mode ``i``. The optimiser evaluates both through the cascade
form of each mode (:class:`h2lmi.evaluate.cascade.CascadeModes`: ``n x n``
Sylvester solves by eigen-decomposition, batched over modes and over
starts), falling back on the ``2n x 2n`` Kronecker solve of
:func:`~h2lmi.evaluate.kron.cost_and_gradient` where eigenvectors are
ill-conditioned. A BFGS iteration with a backtracking line search descends on
``J`` from every start, all starts advanced in lockstep
(:func:`~h2lmi.methods.bfgs.bfgs_many`); steps that make any mode unstable
(``J = inf``) or push a gain beyond the gain-norm cap are rejected by
backtracking. The infimum can need growing gains, so the result
says when the cap is active. The function here takes its starting gains;
the registered method (:func:`h2lmi.methods.registry.descent_method`)
supplies the designs of other methods, and
:func:`~h2lmi.methods.descent_starts.riccati_starts` adds Riccati-based
scalings. The reported ``J`` is recomputed by the exact
evaluation (:mod:`h2lmi.evaluate.h2`), never taken from the optimiser.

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
from ..evaluate.gradient import cost_and_gradients_lazy
from ..evaluate.h2 import h2_cost
from ..evaluate.mode_family import stable_on_interval
from ..evaluate.optimal import agent_optimum, lower_bound
from ..evaluate.posteriori import a_posteriori_certificate
from .bfgs import bfgs_many
from .details import DescentDetails, OptimalFollowersDetails
from .result import Design

__all__ = ["descent_homogeneous", "descent_heterogeneous", "PROBE_ITERATIONS",
           "KEEP", "FTOL", "LB_RTOL", "INTERVAL_MARGIN"]


class _GainVector:
    """``(F, G)`` as one vector ``x`` for BFGS, with ``J`` and its gradient."""

    def __init__(self, problem, evaluation="cascade", interval=None, margin=None):
        self.problem = problem
        self.evaluation = evaluation
        self.interval = interval
        self.margin = margin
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

    def fg_lazy(self, xs):
        """``(fs, gradients)`` for a list of points (the ``fg_many`` of
        :func:`~h2lmi.methods.bfgs.bfgs_many`, gradients on request): one
        batched cascade evaluation, the Kronecker one for points whose eigenvectors are
        ill-conditioned (or all, with ``evaluation="kron"``);
        ``gradients(index)`` computes the gradients of those points only,
        from the Gramians of the same evaluation (:class:`KronModes` solves
        its adjoint equations then). The gradient of a rejected line-search
        trial is never computed, and rejected trials are a large share of
        the points (benchmarks/descent_time.py ``--gradients``,
        benchmarks/certified_time.py ``--variants eager,kron``)."""
        pairs = [self.unpack(x) for x in xs]
        fs, pair_gradients = cost_and_gradients_lazy(
            self.problem, np.stack([F for F, _ in pairs]),
            np.stack([G for _, G in pairs]), method=self.evaluation)
        if self.interval is not None:
            for k in np.flatnonzero(np.isfinite(fs)):
                if not stable_on_interval(self.problem.agent, pairs[k][0],
                                          *self.interval, margin=self.margin):
                    fs[k] = np.inf

        def gradients(index):
            index = [int(k) for k in index]
            wanted = [k for k in index if np.isfinite(fs[k])]
            found = dict(zip(wanted, pair_gradients(wanted)))
            return [None if k not in found else
                    np.concatenate([found[k][0].ravel(), found[k][1].ravel()])
                    for k in index]
        return fs, gradients

    def precise(self, x):
        """``J`` at an admissible ``x`` from :func:`h2lmi.evaluate.h2.h2_cost`
        (refined to its stated accuracy; ``inf`` when not evaluable): what a
        run uses once the fast evaluation's rounding stops its line search
        (:func:`bfgs`, ``precise``)."""
        F, G = self.unpack(x)
        try:
            cost = h2_cost(self.problem, F, G)
        except H2LMIError:
            return np.inf
        return float(cost.J) if cost.stable else np.inf

    def project(self, x, cap):
        """``x`` with ``F`` and ``G`` each scaled onto the ball of radius
        ``cap`` where they are outside it."""
        x = x.copy()
        for part in (slice(0, self.split), slice(self.split, None)):
            r = np.linalg.norm(x[part])
            if r > cap:
                x[part] *= cap / r * (1 - 1e-12)
        return x

    def norms(self, x):
        F, G = self.unpack(x)
        return (np.linalg.norm(F), np.linalg.norm(G))


#: BFGS iterations every start gets before the schedule keeps the best
#: :data:`KEEP` (benchmarks/descent_time.py).
PROBE_ITERATIONS = None
KEEP = 3
#: Relative-decrease stopping tolerance of each BFGS run.
FTOL = 1e-12
#: The registered method stops every run once one is within this of the
#: lower bound (``lb_rtol`` of :func:`descent_homogeneous`): no gains can
#: be better by more than this, and the remaining rounds would buy nothing
#: a user can publish (benchmarks/descent_time.py ``--target``).
LB_RTOL = 5e-5
#: The stability margin ``certified`` asks of ``interval_margin=`` when the
#: interval-stable descent's gains do not certify: those runs can end on the
#: stability boundary between the grid points, where no certificate exists;
#: a larger margin left no start, and as the default of ``interval=`` it
#: steers descent to much worse minima (benchmarks/apriori_certificates.py,
#: benchmarks/results/apriori_families.txt).
INTERVAL_MARGIN = 1e-3


def _run_starts(gv, cands, gain_cap, maxiter, probe, keep, options):
    """``[(name, bfgs result)]``: every start probed, the best continued
    (all runs of a stage in lockstep, :func:`~h2lmi.methods.bfgs.bfgs_many`)."""
    options = dict(options, cap=gain_cap, norms=gv.norms, project=gv.project,
                   precise=gv.precise if options.pop("precise", False) else None)
    run = lambda starts: bfgs_many(gv.fg_lazy, starts, **options)  # noqa: E731
    names = [name for _, name, _ in cands]
    if probe is None or probe >= maxiter:
        return list(zip(names, run([{"x0": x0, "maxiter": maxiter}
                                    for _, _, x0 in cands])))
    probed = list(zip(names, run([{"x0": x0, "maxiter": probe}
                                  for _, _, x0 in cands])))
    ranked = sorted(range(len(probed)), key=lambda i: probed[i][1]["f"])
    go_on = [i for i in ranked[:keep] if probed[i][1]["stop_reason"] == "maxiter"]
    if options.get("target") is not None and probed \
            and probed[ranked[0]][1]["f"] <= options["target"]:
        go_on = []                    # a probe reached the target: done
    more = run([{"x0": probed[i][1]["x"], "H0": probed[i][1]["H"],
                 "maxiter": maxiter - probed[i][1]["iterations"]} for i in go_on])
    for i, res in zip(go_on, more):
        name, first = probed[i]
        res["history"] = first["history"] + res["history"][1:]
        res["iterations"] += first["iterations"]
        res["evaluations"] += first["evaluations"]
        res["cap_hit"] = res["cap_hit"] or first["cap_hit"]
        probed[i] = (name, res)
    for i in ranked[keep:]:
        name, res = probed[i]
        if res["stop_reason"] == "maxiter":
            probed[i] = (name, dict(res, stop_reason=f"probe ({probe} iterations), "
                                                    f"not continued"))
    return probed


def _exact_ends(gv, cands, results):
    """``[(name, run, exact J)]``: each run ranked by the exact ``J`` of
    its end (:meth:`_GainVector.precise`), not by the fast evaluation's; a
    run whose end is not below its start's exact ``J`` (the fast
    evaluation's rounding misled it: at high gains its value can be off by
    more than the decrease a step is asked for, benchmarks/README.md
    "Designs across kernels") gives its start back, so that the result is
    never worse than any start."""
    out = []
    for (_, _, x0), (name, res) in zip(cands, results):
        J = gv.precise(res["x"])
        if np.any(res["x"] != x0):
            J0 = gv.precise(x0)
            if J0 <= J:
                fs, grads = gv.fg_lazy([x0])
                res = dict(res, x=x0, f=float(fs[0]), g=grads([0])[0],
                           stop_reason=res["stop_reason"] + "; its start kept "
                           "(exact J not lower at the end)")
                J = J0
        out.append((name, res, J))
    return out


def _best_certified(problem, gv, results, rel_gap):
    """The best run (by exact ``J``, :func:`_exact_ends`) whose a-posteriori
    certificate verifies (the very best can end so close to instability
    that its Gramian inequality fails in floating point; then the next best
    is reported, and the skip recorded); returns ``(start name, run,
    certificate, skipped runs)``."""
    skipped, first_error = [], None
    for name, res, _ in sorted(results, key=lambda r: r[2]):
        try:
            post = a_posteriori_certificate(problem, *gv.unpack(res["x"]),
                                            rel_gap=rel_gap)
            return name, res, post, skipped
        except CertificateError as exc:
            skipped.append({"start": name, "J": res["f"], "error": str(exc)})
            first_error = first_error or exc
    raise first_error


def descent_homogeneous(problem, initial, *, max_starts=None, gain_cap=1e4,
                        maxiter=1000, rel_gap=1e-7, probe=PROBE_ITERATIONS, keep=KEEP,
                        ftol=FTOL, line_search="interpolate", evaluation="cascade",
                        interval=None, interval_margin=None, lb_rtol=None,
                        precise=False):
    """Method ``descent`` for homogeneous problems (see module docstring).

    Parameters
    ----------
    problem : HomogeneousProblem
    initial : sequence of (name, F, G)
        The starting gains (the registered method ``descent`` passes the
        designs of other methods and
        :func:`~h2lmi.methods.descent_starts.riccati_starts`); unstable ones and
        ones above ``gain_cap`` are skipped.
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
    ftol, line_search : float, str
        Stopping tolerance and line search of each run (:func:`bfgs`).
    evaluation : {"cascade", "kron"}
        What the optimiser evaluates: the batched cascade
        (:class:`~h2lmi.evaluate.cascade.CascadeModes`) or the Kronecker
        solve of :func:`~h2lmi.evaluate.kron.cost_and_gradient` for every
        point (the previous version's; ``line_search="halve",
        evaluation="kron"`` repeat its iterates). The result's ``gamma`` and
        ``J`` do not depend on it beyond the iterates it leads to.
    interval : (float, float), optional
        Also keep ``A + l B F`` Hurwitz on a grid of this interval, not only
        at the eigenvalues of ``L1`` (a step leaving it is rejected like an
        unstable one): the necessary condition of an a-priori certificate
        on ``[l_1, l_M]``, which ``certified`` asks of its refinement.
    interval_margin : float, optional
        With ``interval``: ask for a spectral abscissa of ``A + l B F`` below
        ``-interval_margin (1 + ||A + l B F||_F)`` on the interval's grids
        (:func:`h2lmi.evaluate.mode_family.stable_on_interval`); starts without
        it are skipped like unstable ones.
    lb_rtol : float, optional
        Stop every run as soon as one reaches ``J <= (1 + lb_rtol) LB``
        with ``LB`` the lower bound (:func:`h2lmi.evaluate.optimal.lower_bound`,
        the best gains mode by mode): no gains have a lower J, so the result
        is then within ``lb_rtol`` of the optimum (the registered method
        passes :data:`LB_RTOL`; ``None`` or 0: run to the end).
    precise : bool
        When the line search of a run fails along steepest descent, go on
        with ``J`` from :func:`h2lmi.evaluate.h2.h2_cost` instead of the
        batched cascade (:func:`bfgs`, ``precise``): at high gains the
        cascade's rounding, not the function, can stop a run. More of the
        families spec's designs then agree across BLAS kernels, at several
        times the cost (benchmarks/README.md, "Designs across
        kernels"); off by default.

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
    if interval is not None:
        try:
            lo, hi = (positive_scalar("interval", v) for v in interval)
        except (TypeError, ValueError):
            raise ParameterError(f"interval must be (low, high), got "
                                 f"{interval!r}") from None
        if not lo <= hi:
            raise ParameterError(f"interval must be (low, high), got {interval!r}")
        interval = (lo, hi)
    if interval_margin is not None:
        interval_margin = positive_scalar("interval_margin", interval_margin)
    if not isinstance(precise, bool):
        raise ParameterError(f"precise must be True or False, got {precise!r}")
    lb = lower_bound(problem)
    target = None
    if lb_rtol is not None:
        lb_rtol = positive_scalar("lb_rtol", lb_rtol, allow_zero=True, upper=1.0)
        if lb_rtol > 0 and np.isfinite(lb) and lb > 0:
            target = lb * (1 + lb_rtol)
    gv = _GainVector(problem, evaluation, interval,
                     None if interval is None else interval_margin)
    t0 = time.perf_counter()
    packed = [(name, gv.pack(name, F0, G0)) for name, F0, G0 in initial]
    packed = [(name, x0) for name, x0 in packed if max(gv.norms(x0)) <= gain_cap]
    J0s = gv.fg_lazy([x0 for _, x0 in packed])[0] if packed else []
    cands = sorted(((J0, name, x0) for (name, x0), J0 in zip(packed, J0s)
                    if np.isfinite(J0)), key=lambda c: c[0])
    cands = cands[:None if max_starts is None else max(1, int(max_starts))]
    results = _run_starts(gv, cands, gain_cap, maxiter, probe, keep,
                          dict(ftol=ftol, line_search=line_search, target=target,
                               precise=precise))
    runs = [{"start": name, "J_start": res["history"][0], "J": res["f"],
             "iterations": res["iterations"], "stop_reason": res["stop_reason"]}
            for name, res in results]
    if not results:
        raise NumericalError("descent: no stabilizing starting point (every "
                             "starting design failed or is unstable)")
    name, res, post, skipped = _best_certified(problem, gv,
                                               _exact_ends(gv, cands, results),
                                               rel_gap)
    F, G = gv.unpack(res["x"])
    cap_active = bool(res["cap_hit"] or max(gv.norms(res["x"])) >= 0.999 * gain_cap)
    return Design(
        "descent", "homogeneous", F, G, post.gamma, "certified", post.certificate,
        {"a_posteriori": post.gamma},
        DescentDetails(res["iterations"], tuple(res["history"]), res["stop_reason"],
                       name, tuple(runs), cap_active, gain_cap,
                       float(np.linalg.norm(res["g"])), lb,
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
