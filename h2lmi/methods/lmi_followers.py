"""Per-follower LMI designs: the heterogeneous methods (Theorem 2's inequalities
follower by follower) and the single-system Lemma 1 tuner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..evaluate.inequalities import (
    check_lemma1,
    lemma1_weights,
    require,
)
from ..linalg.affine import bmat
from ..linalg.are import control_gain
from ..linalg.checks import Certificate
from ..linalg.sdp import SolverSettings
from .alternation import Alternation
from .details import FollowersLMIDetails, summarise_reasons
from .formulation import Formulation
from .lmi_designs import inv_sym
from .result import Design
from .riccati import (
    follower_riccati,
    theorem2_bounds,
)

__all__ = ["Lemma1Formulation", "Lemma1Design", "lemma1_lmi",
           "lmi_heterogeneous_design", "lmi_free_heterogeneous_design",
           "certified_heterogeneous_design"]


@dataclass(frozen=True, eq=False)
class Lemma1Formulation(Formulation):
    """One system's Lemma 1 inequality: a free gain ``F = Z X^{-1}``
    (``gain="free"``) or Theorem 2's ``F = -R2^{-1} B^T P``
    (``"riccati"``)."""

    agent: object
    gain: str
    start: tuple
    wP: float
    wQ: float
    E_scale: float = 1.0
    what: str = "Lemma 1 LMI"
    name: str = "system"

    def _lmi(self, bmat, v, X, Z):
        if self.gain == "free":
            C = v.C2 @ X + v.D2 @ Z
            return bmat([[v.A @ X + X @ v.A.T + v.B @ Z + Z.T @ v.B.T, C.T],
                         [C, -np.eye(v.p)]])
        BRB = v.B @ np.linalg.solve(v.R2, v.B.T)
        return bmat([[v.A @ X + X @ v.A.T - BRB, X @ v.C2.T],
                     [v.C2 @ X, -np.eye(v.p)]])

    def p_step(self, prog, v, X, x, e0):
        Z = x * prog.variable((v.m, v.n)) if self.gain == "free" else None
        L = self._lmi(bmat, v, X, Z)
        return ({"Z": Z} if Z is not None else {}), [(L + L.T) / 2]

    def start_lmis(self, v, X0, e0):
        return [self._lmi(np.block, v, X0, (self.start[2] @ v.T) @ X0)]

    def recover(self, v, Xv, ev, Q):
        P = inv_sym(Xv)
        F = ev["Z"] @ P if self.gain == "free" else control_gain(v.B, v.R2, P)
        return P, F, {}

    def verify(self, P, Q, F, G, extra):
        return check_lemma1(self.agent, P, Q, F, G, name=self.name)


# ----------------------------------------------------------- single system
@dataclass(frozen=True, eq=False)
class Lemma1Design:
    """Result of :func:`lemma1_lmi`.

    Attributes
    ----------
    F, G, P, Q : ndarray
    S : float
        Lemma 1's bound ``tr(C1 Q P Q C1^T R1^{-1}) + tr(C2 Q C2^T)``,
        certified: ``J(F, G) < S``.
    certificate : Certificate
    info : dict
        The alternation record.
    """

    F: np.ndarray
    G: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    S: float
    certificate: Certificate
    info: dict


def lemma1_lmi(agent, *, gain="free", start=None, delta=1e-3, eta=1e-3,
               settings=None, name="system", **solver):
    """Lemma 1 LMI tuner for one system: minimise ``S`` over ``P``, ``Q``
    (and ``F``).

    Parameters
    ----------
    agent : Agent
        The system ``(A, B, E, C1, D1, C2, D2)``.
    gain : {"free", "riccati"}
        ``"free"``: any ``F = Z X^{-1}``; ``"riccati"``: Theorem 2's
        structure ``F = -R2^{-1} B^T P``.
    start : tuple (P, Q, F), optional
        A starting point satisfying Lemma 1 strictly; default Remark 1's
        Riccati solutions with ``delta``, ``eta``.
    settings, **solver
        See :class:`~h2lmi.linalg.sdp.SolverSettings`.

    Returns
    -------
    Lemma1Design
        ``F``, ``G``, ``P``, ``Q``, the certified bound ``S`` on the
        system's H2 cost and its ``certificate``.

    Raises
    ------
    ParameterError
        An unknown ``gain`` or solver option.
    RiccatiError
        The default start's Riccati equations have no stabilizing solution.

    Examples
    --------
    >>> import h2lmi
    >>> agent = h2lmi.builtin_problem("paper-homogeneous").agent
    >>> d = h2lmi.lemma1_lmi(agent)
    >>> d.certificate.passed, bool(d.S > 0)
    (True, True)
    """
    if gain not in ("free", "riccati"):
        raise ParameterError(f"gain must be 'free' or 'riccati', got {gain!r}")
    st = SolverSettings.from_options(settings, **solver)
    if start is None:
        F0, _, P0, Q0, _, _ = follower_riccati(agent, delta=delta, eta=eta,
                                               name=name)
    else:
        P0, Q0, F0 = start
    form = Lemma1Formulation(agent, gain, (P0, Q0, F0, {}), *lemma1_weights(),
                             what=f"{name} (Lemma 1 LMI)", name=name)
    alt = Alternation(agent, form, settings=st)
    res = alt.run()
    return Lemma1Design(res.F, res.G, res.P, res.Q, res.gamma, res.certificate,
                        res.info())


# ----------------------------------------------------------- heterogeneous
def _per_follower(problem, method, gain, delta, eta, settings):
    designs, cache = [], {}
    for i, ag in enumerate(problem.followers):
        key = b"".join(getattr(ag, k).tobytes() + str(getattr(ag, k).shape).encode()
                       for k in ("A", "B", "E", "C1", "D1", "C2", "D2"))
        if key not in cache:
            cache[key] = lemma1_lmi(ag, gain=gain, delta=delta, eta=eta,
                                    settings=settings, name=f"follower {i + 1}")
        designs.append(cache[key])
    S = np.array([d.S for d in designs])
    cert = Certificate(tuple(c for d in designs for c in d.certificate.checks))
    require(method, "the per-follower Lemma 1 solutions", cert.checks)
    return designs, S, cert


def _het_design(problem, method, gain, gamma_key, delta, eta, settings):
    designs, S, cert = _per_follower(problem, method, gain, delta, eta, settings)
    bounds = theorem2_bounds(problem.graph, S)
    reasons = tuple(d.info["stop_reason"] for d in designs)
    data = FollowersLMIDetails(
        tuple(d.P for d in designs), tuple(d.Q for d in designs), S,
        problem.graph.lambda_max, tuple(d.info["iterations"] for d in designs),
        reasons, summarise_reasons(reasons),
        tuple(s for d in designs for s in d.info["solver_statuses"]))
    return Design(method, "heterogeneous", tuple(d.F for d in designs),
                  tuple(d.G for d in designs), bounds[gamma_key], "certified",
                  cert, bounds, data)


def lmi_heterogeneous_design(problem, *, delta=1e-3, eta=1e-3, settings=None,
                             **solver):
    """Method ``lmi`` (heterogeneous): Theorem 2 as LMIs, ``S_i`` minimised
    per follower; ``gamma = M l_M^2 max_i S_i`` (certified)."""
    return _het_design(problem, "lmi", "riccati", "theorem2", delta, eta,
                       SolverSettings.from_options(settings, **solver))


def lmi_free_heterogeneous_design(problem, *, delta=1e-3, eta=1e-3, settings=None,
                                  **solver):
    """Method ``lmi-free`` (heterogeneous): free ``F_i``;
    ``gamma = M l_M^2 max_i S_i`` (certified)."""
    return _het_design(problem, "lmi-free", "free", "theorem2", delta, eta,
                       SolverSettings.from_options(settings, **solver))


def certified_heterogeneous_design(problem, *, delta=1e-3, eta=1e-3,
                                   settings=None, **solver):
    """Method ``certified`` (heterogeneous): ``gamma = sum_i (L1^2)_ii S_i``
    (docs/theory.md section 4) with free ``F_i``, each ``S_i`` minimised from the
    Riccati solutions (``delta``, ``eta``)."""
    return _het_design(problem, "certified", "free", "weighted", delta, eta,
                       SolverSettings.from_options(settings, **solver))
