"""What the LMI alternation works on: an agent in balanced coordinates
(:class:`AgentView`), the interface a formulation provides (:class:`Formulation`:
its P step, start, recovery and verification), one step and the result."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NumericalError
from ..linalg.checks import sym

__all__ = ["AgentView", "sym_psd_sqrt", "Step", "AlternationResult", "Formulation"]


@dataclass(frozen=True, eq=False)
class AgentView:
    """An agent's matrices in balanced state coordinates ``x = T xt``.

    ``A_t = T^{-1} A T``, ``B_t = T^{-1} B``, ``E_t = T^{-1} E``,
    ``C1_t = C1 T``, ``C2_t = C2 T`` (``D1``, ``D2``, ``R1``, ``R2``
    unchanged). ``P = T^{-T} P_t T^{-1}``, ``Q = T Q_t T^T``,
    ``F = F_t T^{-1}``, ``G = T G_t``. Not an :class:`~h2lmi.model.Agent`:
    the transformed data is not re-validated.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C1: np.ndarray
    D1: np.ndarray
    C2: np.ndarray
    D2: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    T: np.ndarray
    Tinv: np.ndarray

    n = property(lambda self: self.A.shape[0])
    m = property(lambda self: self.B.shape[1])
    r = property(lambda self: self.C1.shape[0])
    p = property(lambda self: self.C2.shape[0])

    @classmethod
    def balanced(cls, agent, X0, Q0):
        """Coordinates in which ``X0 = P0^{-1}`` and ``Q0`` are diagonal and
        balanced (``X_t0 = diag(mu^{-1/2})``, ``Q_t0 = diag(mu^{1/2})``), the
        analogue of a balanced realisation for the two Gramian-like
        matrices of the problem."""
        L = np.linalg.cholesky(sym(X0))
        Li = np.linalg.inv(L)
        mu, V = np.linalg.eigh(sym(Li @ Q0 @ Li.T))
        if mu[0] <= 0:
            raise NumericalError("Q is not positive definite")
        T = L @ V * mu**0.25
        Ti = np.linalg.inv(T)
        return cls(Ti @ agent.A @ T, Ti @ agent.B, Ti @ agent.E, agent.C1 @ T,
                   agent.D1, agent.C2 @ T, agent.D2, agent.R1, agent.R2, T, Ti)

    def to_t(self, P, Q, F):
        """``(P, Q, F)`` in the balanced coordinates."""
        T, Ti = self.T, self.Tinv
        return sym(T.T @ P @ T), sym(Ti @ Q @ Ti.T), F @ T

    def from_t(self, Pt, Ft):
        """``P`` and ``F`` back in the original coordinates."""
        return sym(self.Tinv.T @ Pt @ self.Tinv), Ft @ self.Tinv

    def Q_from_t(self, Qt):
        """``Q`` back in the original coordinates."""
        return sym(self.T @ Qt @ self.T.T)


def sym_psd_sqrt(P):
    """Symmetric square root of a symmetric positive definite matrix."""
    w, V = np.linalg.eigh((P + P.T) / 2)
    if w[0] <= 0:
        raise NumericalError("P is not positive definite")
    return (V * np.sqrt(w)) @ V.T


@dataclass(frozen=True, eq=False)
class Step:
    """One verified iterate of an alternation: ``label`` is ``"start"``,
    ``"P k"`` or ``"Q k"``; ``gamma`` the recomputed bound; ``F``, ``G`` the
    gains of that iterate."""

    label: str
    gamma: float
    F: np.ndarray
    G: np.ndarray


@dataclass(frozen=True, eq=False)
class AlternationResult:
    """Best verified iterate of an :class:`Alternation`.

    Attributes
    ----------
    P, Q, F, G : ndarray
    gamma : float
        The bound recomputed in floating point from ``P`` and ``Q``.
    extra : dict
        Method-specific values of the best iterate (e.g. ``c_p``).
    certificate : Certificate
        The re-verification of the best iterate.
    steps : tuple of Step
        The start and every verified step, in order.
    iterations : int
        Completed P/Q alternations.
    stop_reason : str
    statuses : tuple of str
        Solver statuses of every solve.
    margins : dict
        The LMI strictness margins used (relative to the LMIs' scale).
    seconds : float
        Wall time of the whole alternation (problem construction included).
    solve_seconds : tuple of float
        Wall time of each conic solve.
    log : tuple of str
        Per step, what the retry ladder tried and what was verified.
    """

    P: np.ndarray
    Q: np.ndarray
    F: np.ndarray
    G: np.ndarray
    gamma: float
    extra: dict
    certificate: object
    steps: tuple
    iterations: int
    stop_reason: str
    statuses: tuple
    margins: dict
    seconds: float = 0.0
    solve_seconds: tuple = ()
    log: tuple = ()

    @property
    def history(self):
        """The bound after the start and after every verified step."""
        return tuple(s.gamma for s in self.steps)

    @property
    def decrease(self):
        """Relative decrease of the bound from the starting point."""
        return (self.history[0] - self.gamma) / self.history[0]

    def info(self):
        """A JSON-friendly summary for a Design's ``data``."""
        return {"iterations": self.iterations, "history": list(self.history),
                "decrease": self.decrease, "stop_reason": self.stop_reason,
                "solver_statuses": list(self.statuses), "margins": dict(self.margins),
                "lmi_seconds": self.seconds, "solve_seconds": list(self.solve_seconds),
                "lmi_steps": len(self.steps) - 1, "ladder_log": list(self.log)}


class Formulation:
    """What one LMI design minimises, for :class:`Alternation`.

    A formulation names the P-step LMIs of its method (with its gain
    structure) and how to verify an iterate; the alternation supplies the
    Q step (the filter inequality), the scaling, the margins, the retry
    ladder and the bookkeeping. Subclasses set the attributes and implement
    the four methods.

    Attributes
    ----------
    start : tuple
        ``(P0, Q0, F0, extra0)``: a starting point satisfying the method's
        inequalities strictly (verified before anything else).
    wP, wQ : float
        The bound minimised is ``wP tr(C1 Q P Q C1^T R1^{-1}) +
        wQ tr(C2 Q C2^T)`` (:func:`h2lmi.evaluate.inequalities.trace_bound`),
        recomputed in the original coordinates for every iterate.
    E_scale : float
        The filter inequality uses ``E_scale^2 E E^T``.
    what : str
        Name used in messages.
    """

    start: tuple
    wP: float
    wQ: float
    E_scale: float = 1.0
    what: str = "LMI"

    def p_step(self, prog, ag, X, x, extra0):
        """``(extra_exprs, lmis)``: the P-step LMIs (symmetric
        :class:`~h2lmi.linalg.affine.Affine` expressions required to be
        negative definite, in the order of :meth:`start_lmis`) and a dict of
        further variables' expressions; other constraints are added to
        ``prog`` (a :class:`~h2lmi.linalg.affine.Program`, which also
        declares the variables). ``ag`` is an :class:`AgentView` (balanced
        coordinates: build everything from its matrices), ``X`` the (scaled)
        expression standing for ``P^{-1}``, ``x`` its scale, ``extra0`` the
        start's extra values (to scale further variables with)."""
        raise NotImplementedError

    def start_lmis(self, ag, X0, extra0):
        """The P-step LMIs at the starting point (list of ndarrays; they set
        the margins' scale)."""
        raise NotImplementedError

    def recover(self, ag, X_value, extra_values, Qt):
        """``(P, F, extra)`` from a P-step solution, in the coordinates of
        ``ag``."""
        raise NotImplementedError

    def verify(self, P, Q, F, G, extra):
        """The method's inequalities as a list of
        :class:`~h2lmi.linalg.checks.Check`, in the original coordinates
        (every iterate is mapped back before it is verified)."""
        raise NotImplementedError
