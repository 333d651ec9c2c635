"""Semidefinite programs through cvxpy: solver settings and one solve.

:class:`SolverSettings` holds the solver, its tolerances, the strictness
margins and the retry ladder every LMI design and certificate uses;
:func:`solve` runs one cvxpy problem and turns solver failures (exceptions,
panics, statuses other than optimal) into :class:`~h2lmi.errors.SolverError`.
A returned solution is never trusted: callers re-verify it in floating point.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import warnings
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import ParameterError, SolverError

__all__ = ["SolverSettings", "solve", "solver_panics", "TRANSLATED_SOLVERS"]


#: Solvers whose options :meth:`SolverSettings.solver_options` translates.
TRANSLATED_SOLVERS = ("CLARABEL", "SCS", "CVXOPT")
#: The settings that are translated into a solver's own options.
SOLVER_TOLERANCES = ("tol_gap_abs", "tol_gap_rel", "tol_feas", "max_iter")


@dataclass(frozen=True)
class SolverSettings:
    """Conic solver and alternation settings.

    Attributes
    ----------
    solver : str
        cvxpy solver name (``"CLARABEL"``; ``"SCS"`` for cross-checks;
        another conic solver cvxpy has installed runs with its own
        tolerances: the four below are translated for Clarabel, SCS and
        CVXOPT only, and other values than their defaults are refused for
        any other solver rather than dropped).
    tol_gap_abs, tol_gap_rel, tol_feas : float
        Clarabel's termination tolerances (SCS: ``eps`` = ``tol_feas``;
        CVXOPT: ``abstol``, ``reltol``, ``feastol``).
    max_iter : int
        Clarabel's iteration limit per solve (SCS: 100 times it; CVXOPT
        ``max_iters``).
    certificate_max_iter : int
        Clarabel's iteration limit on the a-priori certificate programs
        (:mod:`h2lmi.evaluate.apriori`): programs that need more iterations
        rarely verify, so a lower limit verifies as many, sooner
        (benchmarks/apriori_programs.py).
    solver_threads : int
        Clarabel's ``max_threads`` (``0``: Clarabel's own choice, every
        core). One thread by default: the programs here are small enough
        that threads cost more than they save, a sweep's workers then do not
        compete for the cores, and the threaded factorisation would round
        differently (benchmarks/solver_threads.py).
    rel_margin : float
        Strictness of the LMIs: ``LMI <= -rel_margin * scale * I`` with
        ``scale`` the 2-norm of the LMI at the starting point.
    max_alternations : int
        Limit on P/Q alternations.
    rtol : float
        Stop when an alternation decreases the bound by less than
        ``rtol`` relative.
    retry : bool
        When a step's solution fails (solver error, bad status, or a
        solution that fails re-verification), retry it down a ladder:
        tighter tolerances, margins x10 and x100, SCS (only while no step of
        the design has verified, and only for agents with at most
        :data:`~h2lmi.methods.alternation.SCS_RESCUE_MAX_N` states: it is
        slow and rarely helps otherwise), then
        feasibility problems with the objective bounded 50, 20, 5 and 1 %
        below its current value (a coarse bisection on the bound: interior
        solutions verify where boundary optima do not; the most demanding
        level that verifies wins; the 1 % level is solved first, and the
        others only when its solution verified). After Clarabel failed
        outright on a step's first rung, the tighter-tolerance and margins
        x10 rungs are skipped (:meth:`ladder`).
    fallback : {"start", "raise"}
        When no LMI step at all can be verified: return the verified
        starting point (a certificate never worse than the constructive or
        Riccati one; ``data["lmi_steps"] == 0`` and ``stop_reason`` lists
        what was tried), or raise :class:`~h2lmi.errors.SolverError`.
    """

    solver: str = "CLARABEL"
    tol_gap_abs: float = 1e-8
    tol_gap_rel: float = 1e-8
    tol_feas: float = 1e-8
    max_iter: int = 200
    certificate_max_iter: int = 100
    solver_threads: int = 1
    rel_margin: float = 1e-7
    max_alternations: int = 50
    rtol: float = 1e-6
    retry: bool = True
    fallback: str = "start"

    def __post_init__(self):
        if not isinstance(self.solver, str):
            raise ParameterError(f"solver must be a cvxpy solver name, got "
                                 f"{self.solver!r}")
        if not _is_installed(self.solver.upper()):
            raise ParameterError(f"solver {self.solver!r} is not installed (installed "
                                 f"conic solvers: "
                                 f"{', '.join(sorted(_installed_solvers()))})")
        object.__setattr__(self, "solver", self.solver.upper())
        if self.fallback not in ("start", "raise"):
            raise ParameterError("fallback must be 'start' or 'raise'")
        for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "rel_margin", "rtol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a positive number, got {v!r}")
        for name in ("max_iter", "certificate_max_iter", "max_alternations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"{name} must be a positive integer, got {v!r}")
        v = self.solver_threads
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ParameterError(f"solver_threads must be a non-negative integer, "
                                 f"got {v!r}")
        if self.solver not in TRANSLATED_SOLVERS:
            changed = [f.name for f in fields(self) if f.name in SOLVER_TOLERANCES
                       and getattr(self, f.name) != f.default]
            if changed:
                raise ParameterError(
                    f"{', '.join(changed)}: h2lmi translates its tolerances for "
                    f"{', '.join(TRANSLATED_SOLVERS)} only; solver {self.solver} "
                    f"runs with its own (leave them at their defaults)")

    def ladder(self):
        """The retry ladder: ``(label, settings, margin factor, mode)`` rungs,
        mode ``"min"`` (minimise), ``"feasibility"`` (bisection levels),
        ``"retry"`` (minimise, but not after the solver failed outright on
        the first rung) or ``"rescue"`` (minimise, only while the design
        has no verified LMI step: the SCS rung, slow next to Clarabel and
        rarely needed).

        The ``"retry"`` rungs (Clarabel again with tighter tolerances, and
        with margins x10) are skipped after Clarabel failed outright on the
        first rung, where they were not seen to verify a step; SCS, a
        different algorithm, is not (benchmarks/lmi_ladder.py ``--outcomes``)."""
        rungs = [(self.solver.lower(), self, 1.0, "min")]
        if not self.retry:
            return rungs
        if self.solver in TRANSLATED_SOLVERS:     # others: their own tolerances
            tight = replace(self, tol_gap_abs=min(self.tol_gap_abs, 1e-10),
                            tol_gap_rel=min(self.tol_gap_rel, 1e-10),
                            tol_feas=min(self.tol_feas, 1e-10),
                            max_iter=max(self.max_iter, 1000))
            rungs.append((f"{self.solver.lower()}, tolerances 1e-10", tight, 1.0,
                          "retry"))
        rungs += [("margins x10", self, 10.0, "retry"),
                  ("margins x100", self, 100.0, "min")]
        if self.solver != "SCS" and _has_scs():
            # SCS_RUNG_ITERATIONS first-order iterations (max_iter counts
            # them in hundreds for SCS)
            scs = replace(self, solver="SCS", tol_feas=1e-9,
                          max_iter=SCS_RUNG_ITERATIONS // 100)
            rungs.append(("scs", scs, 1.0, "rescue"))
        rungs.append(("feasibility below the bound", self, 10.0, "feasibility"))
        return rungs

    def solver_options(self):
        """Keyword options for ``Problem.solve``."""
        if self.solver == "CLARABEL":
            return {"tol_gap_abs": self.tol_gap_abs, "tol_gap_rel": self.tol_gap_rel,
                    "tol_feas": self.tol_feas, "max_iter": self.max_iter,
                    "max_threads": int(self.solver_threads)}
        if self.solver == "SCS":
            return {"eps": self.tol_feas, "max_iters": 100 * self.max_iter}
        if self.solver == "CVXOPT":
            return {"abstol": self.tol_gap_abs, "reltol": self.tol_gap_rel,
                    "feastol": self.tol_feas, "max_iters": self.max_iter}
        return {}                     # its own defaults (refused to change above)

    @classmethod
    def from_options(cls, settings=None, **overrides):
        """Settings from an existing object and keyword overrides."""
        base = settings if settings is not None else cls()
        if not isinstance(base, cls):
            raise ParameterError("settings must be an h2lmi.SolverSettings")
        overrides = {k: v for k, v in overrides.items() if v is not None}
        try:
            return replace(base, **overrides)
        except TypeError as exc:
            raise ParameterError(str(exc)) from None


#: Iterations of the SCS rung of the retry ladder: more were slower and
#: rescued no more steps (benchmarks/lmi_ladder.py).
SCS_RUNG_ITERATIONS = 2000


@functools.cache
def _installed_solvers():
    """cvxpy's installed solvers (asking cvxpy tries ~30 imports: once per
    process)."""
    import cvxpy as cp
    return frozenset(cp.installed_solvers())


def _has_scs():
    """Whether SCS is there for the ladder's rescue rung."""
    return _is_installed("SCS")


#: Solvers found by their Python module, without importing cvxpy (a slow
#: import: the LMI steps and certificates go to Clarabel directly, and cvxpy
#: is imported only when another solver is used).
_MODULES = {"CLARABEL": "clarabel", "SCS": "scs"}


def _is_installed(name):
    """Whether the solver ``name`` is available."""
    if name in _MODULES:
        if importlib.util.find_spec(_MODULES[name]) is not None:
            return True
    return name in _installed_solvers()


@contextlib.contextmanager
def solver_panics(what, solver):
    """Turn a solver's panic into :class:`~h2lmi.errors.SolverError`.

    Clarabel (Rust) reports internal failures such as "Eigval error" as
    pyo3's ``PanicException``, a ``BaseException``: a solver failure like
    any other, so that the retry ladder goes on (and pickling to a sweep's
    parent process does not fail). Every other exception passes."""
    try:
        yield
    except BaseException as exc:
        if type(exc).__name__ != "PanicException":
            raise
        raise SolverError(f"{what}: {solver} panicked "
                          f"({' '.join(str(exc).split())[:200]})") from None


def solve(problem, settings, what):
    """Solve a cvxpy problem and return its status.

    Raises
    ------
    SolverError
        The solver raised, or returned a status other than ``optimal`` /
        ``optimal_inaccurate`` (the latter is only usable after
        re-verification, which the caller does).
    """
    import cvxpy as cp

    try:
        with warnings.catch_warnings(), solver_panics(what, settings.solver):
            # the status is handled (and the solution re-verified) by callers
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=settings.solver, **settings.solver_options())
    except cp.error.SolverError as exc:
        raise SolverError(f"{what}: {settings.solver} failed ({exc})") from None
    status = problem.status
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise SolverError(f"{what}: {settings.solver} returned status "
                          f"'{status}'", status=status)
    return status
