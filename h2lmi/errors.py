"""Exceptions raised by h2lmi.

Two families, mirrored by the command-line exit codes:

* :class:`InputError` (exit code 2): the data given to h2lmi is malformed or
  violates a standing assumption of the theory (shapes, NaN/Inf, D1 E^T != 0,
  a graph breaking Assumption 1, unsolvable regulator equations, ...).
* :class:`NumericalError` (exit code 3): the data is acceptable but a
  computation failed (no stabilizing Riccati solution, a conic solver failed,
  a certificate did not survive floating-point re-verification).

Every exception derives from :class:`H2LMIError`, so ``except H2LMIError``
catches everything the package raises on purpose.
"""

from __future__ import annotations

__all__ = [
    "H2LMIError",
    "InputError",
    "ShapeError",
    "NonFiniteError",
    "ParameterError",
    "ProblemFileError",
    "AssumptionError",
    "CrossTermError",
    "RegularityError",
    "StabilizabilityError",
    "DetectabilityError",
    "LeaderModelError",
    "RegulatorEquationError",
    "GraphError",
    "NumericalError",
    "RiccatiError",
    "SolverError",
    "CertificateError",
    "MethodFailedError",
    "os_error_text",
    "ExecutorError",
]


class H2LMIError(Exception):
    """Base class of every exception raised on purpose by h2lmi."""

    exit_code = 1


# --------------------------------------------------------------------- input
class InputError(H2LMIError, ValueError):
    """The input is malformed or violates an assumption (CLI exit code 2)."""

    exit_code = 2


class ShapeError(InputError):
    """A matrix has the wrong number of dimensions or incompatible sizes."""


class NonFiniteError(InputError):
    """A matrix contains NaN or Inf entries."""


class ParameterError(InputError):
    """A design parameter (c_p, delta, eta, ...) is outside its valid range."""


class ProblemFileError(InputError):
    """A problem file cannot be read or does not follow the schema."""


class AssumptionError(InputError):
    """A standing assumption of the paper (Lemma 1, Theorem 2/8) fails."""


class CrossTermError(AssumptionError):
    """``D1 E^T != 0`` or ``D2^T C2 != 0``."""


class RegularityError(AssumptionError):
    """``D1 D1^T`` or ``D2^T D2`` is not positive definite."""


class StabilizabilityError(AssumptionError):
    """``(A, B)`` is not stabilizable."""


class DetectabilityError(AssumptionError):
    """``(C1, A)`` is not detectable."""


class LeaderModelError(AssumptionError):
    """The leader ``(S, R)`` violates its assumptions.

    The eigenvalues of ``S`` must lie on the imaginary axis and ``(R, S)``
    must be observable.
    """


class RegulatorEquationError(AssumptionError):
    """The regulator equations ``A Pi + B Gamma = Pi S, C2 Pi + D2 Gamma = R``
    have no solution for some follower."""


class GraphError(InputError):
    """The communication graph violates Assumption 1 (or is malformed).

    Attributes
    ----------
    violations : tuple of (str, str)
        ``(code, message)`` pairs, one per violation found. Codes are
        ``"leader-receives"``, ``"leader-isolated"``, ``"follower-directed"``,
        ``"follower-disconnected"``, ``"follower-unreachable"`` (directed
        graphs), ``"self-loop"``, ``"negative-weight"``, ``"not-laplacian"``,
        ``"no-leader-link"``, ``"malformed"``.
    """

    def __init__(self, violations):
        if isinstance(violations, str):
            violations = [("malformed", violations)]
        self.violations = tuple(violations)
        text = "; ".join(msg for _, msg in self.violations)
        super().__init__(f"graph violates Assumption 1: {text}"
                         if any(c != "malformed" for c, _ in self.violations)
                         else f"malformed graph: {text}")

    @property
    def codes(self):
        """The violation codes, in the order found."""
        return tuple(code for code, _ in self.violations)


# ----------------------------------------------------------------- numerical
class NumericalError(H2LMIError, ArithmeticError):
    """A computation failed on acceptable input (CLI exit code 3)."""

    exit_code = 3


class RiccatiError(NumericalError):
    """No stabilizing solution of an algebraic Riccati equation was found,
    or the returned solution failed its residual check."""


class SolverError(NumericalError):
    """A conic (LMI) solver failed or returned an unusable status.

    ``status`` is the solver's status when it returned one (cvxpy's names,
    e.g. ``"infeasible_inaccurate"``), else None.
    """

    def __init__(self, message, *, status=None):
        super().__init__(message)
        self.status = status


class CertificateError(NumericalError):
    """A claimed certificate failed floating-point re-verification."""


class MethodFailedError(NumericalError):
    """The result of a method that failed was asked for (a
    :class:`~h2lmi.studies.compare.Comparison` row); the message is the
    method's own error."""


# ------------------------------------------------------------------ executor
class ExecutorError(H2LMIError):
    """The machinery a sweep runs on failed (a Dask cluster that cannot
    start, no workers left): CLI exit code 3."""

    exit_code = 3


def os_error_text(exc):
    """The reason of an ``OSError`` for a message: its ``strerror`` (``No
    such file or directory``), or its text when it has none (pyarrow's and
    scipy's file errors)."""
    if getattr(exc, "strerror", None):
        return exc.strerror
    for kind, text in ((FileNotFoundError, "No such file or directory"),
                       (IsADirectoryError, "Is a directory"),
                       (PermissionError, "Permission denied")):
        if isinstance(exc, kind):
            return text
    return str(exc) or type(exc).__name__
