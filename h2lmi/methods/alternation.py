"""The LMI alternation engine (Clarabel): minimise a trace bound over
P, Q (and c_p); the formulations are in :mod:`h2lmi.methods.lmi_designs`.

All bounds of the paper have the shape ``wP tr(C1 Q P Q C1^T R1^{-1}) +
wQ tr(C2 Q C2^T)`` subject to Riccati inequalities in ``P`` (with the gain
structure of the method) and a filter inequality in ``Q``. With
``X = P^{-1}`` the ``P`` inequalities are LMIs (docs/theory.md section 5) and, for
fixed ``Q``, the trace term is an LMI in ``(W, X)``; for fixed ``P`` the
objective is a convex quadratic in ``Q`` and the filter inequality becomes
an LMI after linearising ``-Q C1^T R1^{-1} C1 Q`` around the current
``Q_k`` (the linearisation bounds the true left side from above, so every
iterate stays feasible). :class:`Alternation` alternates the two convex
steps from a verified starting point until the bound stops decreasing.
Each step is written with :mod:`h2lmi.linalg.affine` and handed to Clarabel
as assembled conic data (:mod:`h2lmi.linalg.conic`; another solver of the
settings gets the same data through cvxpy): no modelling layer compiles
anything.

Nothing a solver returns is trusted: every iterate is re-verified in
floating point with :mod:`h2lmi.evaluate.inequalities` (original, non-Schur
inequalities, Cholesky tests, Hurwitz tests, the bound recomputed from ``P``
and ``Q``) and the best *verified* iterate is returned. Clarabel statuses other than
``optimal`` -- and ``optimal_inaccurate`` solutions that fail
re-verification -- end the alternation; when not a single LMI step
succeeded a :class:`~h2lmi.errors.SolverError` is raised.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import NumericalError, SolverError
from ..evaluate.inequalities import require, strictness_margin, trace_bound
from ..linalg.affine import Program, bmat, trace
from ..linalg.are import observer_gain
from ..linalg.checks import Certificate, sym
from ..linalg.conic import conic_solution
from ..linalg.sdp import SolverSettings
from .formulation import AgentView, AlternationResult, Formulation, Step, sym_psd_sqrt

#: The feasibility rung's levels: the bound forced this far below its
#: current value, the most demanding first (a coarse bisection on the bound).
FEASIBILITY_LEVELS = (0.5, 0.2, 0.05, 0.01)

#: The filter inequality's margin in the Q step is at least this many times
#: the margin its re-verification demands (100 n eps times the sum of its
#: terms' norms), not only ``rel_margin`` times its norm: when the terms
#: nearly cancel (``J`` of 1e8 and more), a Q step on the boundary of the
#: smaller margin cannot pass re-verification (benchmarks/lmi_robustness.py
#: counts the designs left without a verified LMI step).
VERIFIABLE_MARGIN = 10.0

#: The ladder's SCS rescue rung is tried only for agents with at most this
#: many states: above, it was not seen to verify a step, and skipping it
#: changes no design and saves its time (benchmarks/lmi_ladder.py
#: ``--scs-size``).
SCS_RESCUE_MAX_N = 3

__all__ = ["Alternation", "FEASIBILITY_LEVELS", "VERIFIABLE_MARGIN", "SCS_RESCUE_MAX_N"]


@dataclass(eq=False)
class Alternation:
    """Alternate a convex P step and a convex Q step for one bound.

    Parameters
    ----------
    agent : Agent
        Supplies ``A, C1, E, C2, R1`` for the Q step.
    formulation : Formulation
        The method's P-step LMIs, start, recovery and verification.
    settings : SolverSettings
    """

    agent: object
    formulation: Formulation
    settings: SolverSettings = field(default_factory=SolverSettings)

    @property
    def what(self):
        return self.formulation.what

    def run(self):
        """Alternate until the bound stops decreasing.

        Returns
        -------
        AlternationResult

        Raises
        ------
        CertificateError
            The starting point itself fails re-verification.
        NumericalError
            The starting point is not strictly feasible for the LMIs.
        SolverError
            No LMI step could be verified and ``settings.fallback == "raise"``.
        """

        t0 = time.perf_counter()
        ag0 = self.agent
        P, Q, F, extra = self.formulation.start
        G = observer_gain(ag0.C1, ag0.R1, Q)
        cert = require(self.what, "the starting point",
                       self.formulation.verify(P, Q, F, G, extra))
        view = AgentView.balanced(ag0, np.linalg.inv(P), Q)
        Pt, Qt, Ft = view.to_t(P, Q, F)
        pprog = self._p_data(view, (Pt, Qt, Ft, extra))
        qprog = self._q_data(view, (Pt, Qt, Ft, extra))
        state = _Iterate(P, Q, F, G, Pt, Qt, dict(extra))
        track = _Track(self._bound(P, Q), state, cert)
        stop, it, prev = "max_alternations", 0, track.best_gamma
        for it in range(1, self.settings.max_alternations + 1):
            p_ok = self._p_step(it, view, pprog, state, track)
            q_ok = self._q_step(it, view, qprog, state, track)
            if not (p_ok or q_ok):
                stop = f"alternation {it}: neither step could be verified"
                break
            g = self._bound(state.P, state.Q)
            if prev - g <= self.settings.rtol * abs(prev):
                stop = "converged" if g <= prev else "bound stopped decreasing"
                break
            prev = g
        if len(track.steps) == 1:
            msg = (f"{self.what}: no LMI step could be verified; tried "
                   + " | ".join(track.log))
            if self.settings.fallback == "raise":
                raise SolverError(msg)
            stop = "no LMI step could be verified: the design is the verified " \
                   "starting point"
        b = track.best
        return AlternationResult(
            b.P, b.Q, b.F, b.G, track.best_gamma, dict(b.extra), track.best_cert,
            tuple(track.steps), it, stop, tuple(track.statuses),
            {"P_step_relative": float(min(m for _, m in pprog.lmis)),
             "Q_step_relative": float(qprog.mQ)},
            time.perf_counter() - t0, tuple(track.solve_seconds), tuple(track.log))

    def _bound(self, P, Q):
        f = self.formulation
        return trace_bound(self.agent, P, Q, f.wP, f.wQ)

    def _scales(self, ag, start_t):
        """``(x, q, w, g0)``: the norms of ``X0 = P0^{-1}``, ``Q0``,
        ``W0 = R1^{-1/2} C1 Q0 P0 Q0 C1^T R1^{-1/2}`` and the start's bound."""
        P0, Q0 = start_t[0], start_t[1]
        R1h = np.linalg.inv(sym_psd_sqrt(ag.R1))
        W0 = R1h @ ag.C1 @ Q0 @ P0 @ Q0 @ ag.C1.T @ R1h
        tiny = np.finfo(float).tiny
        return (np.linalg.norm(sym(np.linalg.inv(P0)), 2), np.linalg.norm(Q0, 2),
                max(np.linalg.norm(W0, 2), tiny),
                max(trace_bound(ag, P0, Q0, self.formulation.wP,
                                self.formulation.wQ), tiny))

    def _margin(self, M0, what, terms=None):
        """``(scale, margin)`` of a start LMI ``M0 < 0``: its norm and the
        relative margin, at most half the start's own relative slack. With
        ``terms`` (the inequality's terms at the start, whose sum is ``M0``)
        the margin is at least :data:`VERIFIABLE_MARGIN` times the one
        re-verification demands of them
        (:func:`~h2lmi.evaluate.inequalities.strictness_margin`)."""
        s = max(np.linalg.norm(M0, 2), np.finfo(float).tiny)
        slack = -np.linalg.eigvalsh(sym(M0))[-1] / s
        if not slack > 0:
            raise NumericalError(f"{self.what}: the starting point is not "
                                 f"strictly feasible for the {what} "
                                 f"(relative slack {slack:.3g})")
        base = self.settings.rel_margin
        if terms is not None:
            base = max(base, VERIFIABLE_MARGIN * strictness_margin(terms) / s)
        return s, min(base, slack / 2)

    def _p_data(self, ag, start_t):
        """What the P programs share: the variables' scales and each LMI's
        norm and margin at the start (:class:`_PData`)."""
        P0, _, _, extra0 = start_t
        X0 = sym(np.linalg.inv(P0))
        x, _, w, _ = self._scales(ag, start_t)
        lmis = tuple(self._margin(L0, "P inequalities")
                     for L0 in self.formulation.start_lmis(ag, X0, extra0))
        _, mX = self._margin(-X0, "P > 0 constraint")
        return _PData(x, w, np.sqrt(w * x), extra0, lmis, mX,
                      np.linalg.inv(sym_psd_sqrt(ag.R1)))

    def _p_program(self, ag, d, C1Qs, factor, bound):
        """The P step ``min tr(Wh)`` (``bound``: ``tr(Wh) <= bound``, a
        feasibility problem) s.t. the method's P-LMIs and ``[[Wh, C1 Q
        R1^{-1/2}], [., Xh]] >= 0``, in balanced coordinates (``ag``) and
        scaled variables ``X = x Xh``, ``W = w Wh``: every LMI is divided by
        its norm at the start, so the solver works on O(1) numbers whatever
        the problem's scale; margins are ``factor`` times their base.
        Returns the program and ``decode(x) -> (Xh, extra values)``."""
        n, r = ag.n, ag.r
        prog = Program()
        Xh = prog.variable((n, n), symmetric=True)
        Wh = prog.variable((r, r), symmetric=True)
        extra, lmis = self.formulation.p_step(prog, ag, d.x * Xh, d.x, d.extra0)
        for L, (sL, mL) in zip(lmis, d.lmis):
            prog.psd(-(L / sL) - factor * mL * np.eye(L.shape[0]))
        prog.psd(Xh - factor * d.mX * np.eye(n))
        prog.psd(bmat([[Wh, C1Qs], [C1Qs.T, Xh]]))
        if bound is None:
            prog.minimise(trace(Wh))
        else:
            prog.nonneg(bound - trace(Wh))

        def decode(xv):
            return (sym(prog.value(Xh, xv)),
                    {k: prog.value(v, xv) for k, v in extra.items()})
        return prog.conic(), decode

    def _q_data(self, ag, start_t):
        """What the Q programs share (:class:`_QData`)."""
        A, C1, E = ag.A, ag.C1, ag.E
        S = C1.T @ np.linalg.solve(ag.R1, C1)
        _, Q0, _, _ = start_t
        _, q, _, g0 = self._scales(ag, start_t)
        EE = self.formulation.E_scale**2 * E @ E.T
        lin0 = A @ Q0 + Q0 @ A.T - Q0 @ S @ Q0 + EE
        sQ, mQ = self._margin(lin0, "filter inequality",
                              [A @ Q0, Q0 @ A.T, -Q0 @ S @ Q0, EE])
        _, mQp = self._margin(-Q0, "Q > 0 constraint")
        return _QData(q, g0, S, EE, sQ, mQ, mQp,
                      np.linalg.inv(sym_psd_sqrt(ag.R1)) @ C1)

    def _q_program(self, ag, d, Qk, Ph, factor, bound):
        """The Q step ``min wP ||R1^{-1/2} C1 Q P^{1/2}||^2 + wQ tr(C2 Q
        C2^T)`` (``bound``: that at most ``bound``) s.t. the filter
        inequality linearised at the current ``Qk`` (an upper bound of the
        true left side: iterates stay feasible), with ``Q = q Qh`` and the
        objective divided by the start's bound. Returns the program and
        ``decode(x) -> Qh``."""
        n, f = ag.n, self.formulation
        prog = Program()
        Qh = prog.variable((n, n), symmetric=True)
        Qv = d.q * Qh
        QkS = Qk @ d.S
        lin = ag.A @ Qv + Qv @ ag.A.T - QkS @ Qv - Qv @ QkS.T + sym(QkS @ Qk) + d.EE
        prog.psd(-(lin + lin.T) / (2 * d.sQ) - factor * d.mQ * np.eye(n))
        prog.psd(Qh - factor * d.mQp * np.eye(n))
        M = d.R1hC1 @ Qv @ Ph
        linear = f.wQ * trace(ag.C2 @ Qv @ ag.C2.T) / d.g0
        if bound is None:
            prog.minimise(linear, (M, f.wP / d.g0))
        else:
            prog.quadratic_at_most(M, f.wP / d.g0, linear, bound)
        return prog.conic(), lambda xv: sym(prog.value(Qh, xv))

    def _verdict(self, checks, value):
        """A ladder candidate's result: the value when every check passed."""
        if all(c.passed for c in checks):
            return True, (*value, Certificate(tuple(checks))), ""
        failed = ", ".join(c.name for c in checks if not c.passed)
        return False, None, f"fails re-verification ({failed})"

    def _p_step(self, it, view, d, s, track):
        """One P step with ``Q`` fixed; updates ``s`` when verified (a P step
        that cannot be verified is skipped, not fatal)."""
        C1Qs = d.R1h @ view.C1 @ s.Qt / d.c1scale
        trW = float(np.trace(d.R1h @ view.C1 @ s.Qt @ s.Pt @ s.Qt @ view.C1.T
                             @ d.R1h)) / d.w

        def build(factor, frac):
            bound = None if frac is None else (1 - frac) * trW
            return self._p_program(view, d, C1Qs, factor, bound)

        def candidate(values):
            Xh, extra = values
            Pt_n, Ft_n, extra_n = self.formulation.recover(view, d.x * Xh, extra, s.Qt)
            Pn, Fn = view.from_t(Pt_n, Ft_n)
            return self._verdict(self.formulation.verify(Pn, s.Q, Fn, s.G, extra_n),
                                 (Pt_n, Pn, Fn, extra_n))

        value = self._ladder(f"P {it}", "P step", build, candidate, track)
        if value is None:
            return False
        s.Pt, s.P, s.F, s.extra, cert = value
        track.record(f"P {it}", self._bound(s.P, s.Q), s, cert)
        return True

    def _q_step(self, it, view, d, s, track):
        """One Q step with ``P`` fixed; updates ``s`` when verified."""
        Ph = sym_psd_sqrt(s.Pt)
        objQ = self._bound(s.P, s.Q) / d.g0

        def build(factor, frac):
            bound = None if frac is None else (1 - frac) * objQ
            return self._q_program(view, d, s.Qt, Ph, factor, bound)

        def candidate(Qh):
            Qt_n = d.q * Qh
            Qn = view.Q_from_t(Qt_n)
            Gn = observer_gain(self.agent.C1, self.agent.R1, Qn)
            return self._verdict(self.formulation.verify(s.P, Qn, s.F, Gn, s.extra),
                                 (Qt_n, Qn, Gn))

        value = self._ladder(f"Q {it}", "Q step", build, candidate, track)
        if value is None:
            return False
        s.Qt, s.Q, s.G, cert = value
        track.record(f"Q {it}", self._bound(s.P, s.Q), s, cert)
        return True

    def _try(self, tag, st, step, program, candidate, track, tries):
        """One solve of the ladder and its re-verification: ``(value or None,
        None when the solver returned a solution, else its status or
        "failed")``; logged in ``tries``. ``program = (conic problem,
        decode)``."""
        prob, decode = program
        ts = time.perf_counter()
        try:
            sol = conic_solution(prob, st, f"{self.what}: {step}", cone_point=False)
        except SolverError as exc:
            tries.append(f"{tag}: {str(exc).split(': ', 2)[-1]}")
            return None, exc.status or "failed"
        finally:
            track.solve_seconds.append(time.perf_counter() - ts)
        track.statuses.append(sol.status)
        try:
            ok, value, detail = candidate(decode(sol.x))
        except (np.linalg.LinAlgError, NumericalError) as exc:
            ok, value, detail = False, None, f"unusable solution ({exc})"
        tries.append(f"{tag}: verified" if ok else f"{tag}: '{sol.status}', {detail}")
        return (value if ok else None), None

    def _feasibility_rung(self, rung, st, step, build, factor, candidate, track,
                          tries):
        """The feasibility rung: the bound forced :data:`FEASIBILITY_LEVELS`
        below its current value, the most demanding level that verifies
        wins. The least demanding level is solved first, and the others
        (whose feasible sets are subsets of its) only when its solution
        verified: when the solver calls it infeasible, so are they; when it
        fails or its solution does not verify, none of them was seen to
        verify (benchmarks/lmi_ladder.py ``--outcomes``). Otherwise the
        others follow in order, and the first level's result is kept for
        last."""
        *demanding, least = FEASIBILITY_LEVELS
        kept, outcome = self._try(f"{rung} ({least:.0%} lower)", st, step,
                                  build(factor, least), candidate, track, tries)
        if self._skip_demanding_levels(kept, outcome):
            tries.append(f"{rung}: the more demanding levels skipped")
            return None
        for frac in demanding:
            value = self._try(f"{rung} ({frac:.0%} lower)", st, step,
                              build(factor, frac), candidate, track, tries)[0]
            if value is not None:
                return value
        return kept

    @staticmethod
    def _skip_demanding_levels(kept, outcome):
        """After the feasibility rung's probe (``kept`` its verified value or
        None, ``outcome`` as :meth:`_try` returns it): skip the more
        demanding levels unless the probe verified."""
        return kept is None

    def _ladder(self, label, step, build, candidate, track):
        """Solve one step down the retry ladder; returns the verified value
        or ``None``, and logs what was tried in ``track``.

        ``build(factor, frac)`` assembles the step's program with the
        margins ``factor`` times their base: the minimisation for ``frac is
        None``, else the feasibility problem with the objective bounded
        ``(1 - frac)`` times its current value; ``candidate(values)`` maps
        the decoded solution to the original coordinates and re-verifies it,
        returning ``(ok, value, detail)``.
        """
        tries, failed = [], False
        try:
            for k, (rung, st, factor, mode) in enumerate(self.settings.ladder()):
                if mode == "rescue" and len(track.steps) > 1:
                    continue        # the design already has a verified step
                if mode == "rescue" and self.agent.n > SCS_RESCUE_MAX_N:
                    tries.append(f"{rung}: skipped (n = {self.agent.n} > "
                                 f"{SCS_RESCUE_MAX_N}, where it never verified)")
                    continue
                if failed and mode == "retry":
                    tries.append(f"{rung}: skipped (the solver failed on the "
                                 f"first rung)")
                    continue
                if mode == "feasibility":
                    value = self._feasibility_rung(rung, st, step, build, factor,
                                                   candidate, track, tries)
                else:
                    value, outcome = self._try(rung, st, step, build(factor, None),
                                               candidate, track, tries)
                    failed = failed or (k == 0 and outcome == "failed")
                if value is not None:
                    return value
            return None
        finally:
            track.log.append(f"{label}: " + "; ".join(tries))


@dataclass(frozen=True, eq=False)
class _PData:
    """The P programs' fixed data: scales of ``X`` and ``W``, the ``C1 Q``
    block's scale, the start's extra values, ``(norm, margin)`` of each
    P-LMI at the start, the ``P > 0`` margin and ``R1^{-1/2}``."""

    x: float
    w: float
    c1scale: float
    extra0: dict
    lmis: tuple
    mX: float
    R1h: np.ndarray


@dataclass(frozen=True, eq=False)
class _QData:
    """The Q programs' fixed data: the scale of ``Q``, the start's bound,
    ``S = C1^T R1^{-1} C1``, the filter's noise term, the filter
    inequality's norm and margin at the start, the ``Q > 0`` margin and
    ``R1^{-1/2} C1``."""

    q: float
    g0: float
    S: np.ndarray
    EE: np.ndarray
    sQ: float
    mQ: float
    mQp: float
    R1hC1: np.ndarray


@dataclass(eq=False)
class _Iterate:
    """The current iterate, original (``P, Q, F, G``) and balanced
    (``Pt, Qt``) coordinates."""

    P: np.ndarray
    Q: np.ndarray
    F: np.ndarray
    G: np.ndarray
    Pt: np.ndarray
    Qt: np.ndarray
    extra: dict


class _Track:
    """The verified steps, the best one, solver statuses and the ladder log."""

    def __init__(self, gamma, start, cert):
        self.steps = [Step("start", gamma, start.F, start.G)]
        self.best_gamma, self.best, self.best_cert = gamma, replace(start), cert
        self.statuses, self.log, self.solve_seconds = [], [], []

    def record(self, label, gamma, state, cert):
        self.steps.append(Step(label, gamma, state.F, state.G))
        if gamma < self.best_gamma:
            self.best_gamma, self.best_cert = gamma, cert
            self.best = replace(state, extra=dict(state.extra))
