"""Agents, leaders and containment problems (immutable, validated).

An :class:`Agent` is the follower model of the paper,

    x' = A x + B u + E d,   y = C1 x + D1 d,   z = C2 x + D2 u,

a :class:`HomogeneousProblem` is one agent model shared by all followers
plus a :class:`~h2lmi.model.graph.Graph`, and a :class:`HeterogeneousProblem` is a
leader ``(S, R)``, one agent model per follower and a graph. Construction
validates shapes, finiteness and every standing assumption of the paper
(Lemma 1, Theorem 2, Theorem 8), raising a specific exception from
:mod:`h2lmi.errors`; a problem object that exists is a problem the theory
applies to.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import scipy.linalg as sla

from .._validation import DEFAULT_RTOL, as_matrix, tolerance
from ..errors import (
    CrossTermError,
    DetectabilityError,
    GraphError,
    LeaderModelError,
    RegularityError,
    ShapeError,
    StabilizabilityError,
)
from ..linalg.checks import uncontrollable_modes
from .graph import Graph
from .regulator import solve_regulator_equations

__all__ = ["Agent", "Leader", "HomogeneousProblem", "HeterogeneousProblem", "Problem",
           "Gains",
           "solve_regulator_equations"]

_FIELDS = ("A", "B", "E", "C1", "D1", "C2", "D2")


def _fmt_modes(modes):
    return ", ".join(f"{z.real:.4g}" + (f"{z.imag:+.4g}j" if abs(z.imag) > 0 else "")
                     for z in modes[:4])


@dataclass(frozen=True, eq=False)
class Agent:
    """One follower model ``(A, B, E, C1, D1, C2, D2)``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    E : (n, q) array_like
        Disturbance input matrix.
    C1 : (r, n) array_like
        Measured output matrix.
    D1 : (r, q) array_like
        Measurement noise feedthrough.
    C2 : (p, n) array_like
        Performance output matrix.
    D2 : (p, m) array_like
        Control weight in the performance output.
    name : str
        Used in error messages (``"agent"``, ``"follower 3"``...).
    rtol : float
        Relative tolerance of the structural checks.

    Raises
    ------
    ShapeError, NonFiniteError
        Malformed matrices.
    CrossTermError
        ``D1 E^T != 0`` or ``D2^T C2 != 0``.
    RegularityError
        ``D1 D1^T`` or ``D2^T D2`` not positive definite.
    StabilizabilityError, DetectabilityError
        ``(A, B)`` not stabilizable or ``(C1, A)`` not detectable.

    Notes
    -----
    General ``R1 = D1 D1^T > 0`` and ``R2 = D2^T D2 > 0`` are supported
    (Lemma 1); they are available as :attr:`R1` and :attr:`R2`.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C1: np.ndarray
    D1: np.ndarray
    C2: np.ndarray
    D2: np.ndarray
    name: str = field(default="agent", compare=False)
    rtol: float = field(default=DEFAULT_RTOL, compare=False, repr=False)

    def __post_init__(self):
        nm = self.name
        if not isinstance(nm, str):
            raise ShapeError(f"agent name must be a string, got {nm!r}")
        object.__setattr__(self, "rtol", tolerance(f"{nm}: rtol", self.rtol))
        A = as_matrix(f"{nm}: A", self.A, square=True)
        n = A.shape[0]
        if n == 0:
            raise ShapeError(f"{nm}: A must be at least 1 x 1")
        B = as_matrix(f"{nm}: B", self.B, rows=n)
        E = as_matrix(f"{nm}: E", self.E, rows=n)
        C1 = as_matrix(f"{nm}: C1", self.C1, cols=n)
        D1 = as_matrix(f"{nm}: D1", self.D1, rows=C1.shape[0], cols=E.shape[1])
        C2 = as_matrix(f"{nm}: C2", self.C2, cols=n)
        D2 = as_matrix(f"{nm}: D2", self.D2, rows=C2.shape[0], cols=B.shape[1])
        for k, v in zip(_FIELDS, (A, B, E, C1, D1, C2, D2)):
            object.__setattr__(self, k, v)
        if B.shape[1] == 0 or C1.shape[0] == 0 or E.shape[1] == 0:
            raise ShapeError(f"{nm}: B, C1 and E need at least one column/row "
                             f"(m, r, q >= 1)")
        self._check_assumptions()

    def _check_assumptions(self):
        nm, t = self.name, self.rtol
        nrm = np.linalg.norm
        cross = nrm(self.D1 @ self.E.T, 2)
        if cross > t * max(nrm(self.D1, 2) * nrm(self.E, 2), 1e-300):
            raise CrossTermError(f"{nm}: D1 E^T != 0 (norm {cross:.3g}); the "
                                 f"measurement and process noise must not be "
                                 f"correlated")
        cross = nrm(self.D2.T @ self.C2, 2)
        if cross > t * max(nrm(self.D2, 2) * nrm(self.C2, 2), 1e-300):
            raise CrossTermError(f"{nm}: D2^T C2 != 0 (norm {cross:.3g}); the "
                                 f"performance output must not couple state "
                                 f"and input")
        for label, R in (("D1 D1^T", self.D1 @ self.D1.T),
                         ("D2^T D2", self.D2.T @ self.D2)):
            lam = np.linalg.eigvalsh((R + R.T) / 2)
            if lam[0] <= t * max(lam[-1], 1e-300) * 10:
                raise RegularityError(f"{nm}: {label} is not positive definite "
                                      f"(smallest eigenvalue {lam[0]:.3g})")
        bad = uncontrollable_modes(self.A, self.B)
        if bad:
            raise StabilizabilityError(f"{nm}: (A, B) is not stabilizable: "
                                       f"uncontrollable mode(s) at "
                                       f"{_fmt_modes(bad)}")
        bad = uncontrollable_modes(self.A.T, self.C1.T)
        if bad:
            raise DetectabilityError(f"{nm}: (C1, A) is not detectable: "
                                     f"unobservable mode(s) at {_fmt_modes(bad)}")

    @property
    def R1(self):
        """``D1 D1^T`` (symmetrised)."""
        R = self.D1 @ self.D1.T
        return (R + R.T) / 2

    @property
    def R2(self):
        """``D2^T D2`` (symmetrised)."""
        R = self.D2.T @ self.D2
        return (R + R.T) / 2

    # ------------------------------------------------------------------ dims
    @property
    def n(self):
        """State dimension."""
        return self.A.shape[0]

    @property
    def m(self):
        """Input dimension."""
        return self.B.shape[1]

    @property
    def q(self):
        """Disturbance dimension."""
        return self.E.shape[1]

    @property
    def r(self):
        """Measured-output dimension."""
        return self.C1.shape[0]

    @property
    def p(self):
        """Performance-output dimension."""
        return self.C2.shape[0]

    def replace(self, **changes):
        """A new, re-validated agent with some matrices replaced."""
        name = changes.pop("name", self.name)
        data = {k: getattr(self, k) for k in _FIELDS}
        data.update(changes)
        return Agent(**data, name=name, rtol=self.rtol)

    def to_dict(self):
        """Schema representation (nested lists)."""
        return {k: getattr(self, k).tolist() for k in _FIELDS}

    @classmethod
    def from_statespace(cls, sys, *, E, D1, C2, D2, name="agent", rtol=DEFAULT_RTOL):
        """An agent from a :class:`control.StateSpace` ``(A, B, C1, 0)``.

        Parameters
        ----------
        sys : control.StateSpace
            Continuous-time plant from ``u`` to the measured output ``y``:
            its ``A``, ``B`` and ``C`` are the agent's ``A``, ``B`` and
            ``C1``; its ``D`` must be zero (``y`` does not depend on ``u``
            in the paper's model).
        E, D1, C2, D2 : array_like
            Disturbance input, measurement noise feedthrough and performance
            output, as in :class:`Agent`.
        name, rtol
            As in :class:`Agent`.

        Raises
        ------
        ShapeError
            ``sys`` is not a continuous-time ``control.StateSpace`` or has a
            nonzero ``D``; every check of :class:`Agent` applies as well.

        Examples
        --------
        >>> import control, numpy as np
        >>> from h2lmi import Agent
        >>> sys = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
        >>> ag = Agent.from_statespace(sys, E=[[0, 0], [1, 0]], D1=[[0, 1]],
        ...                            C2=[[1, 0], [0, 0]], D2=[[0], [1]])
        >>> ag.n, ag.m, ag.r, ag.q, ag.p
        (2, 1, 1, 2, 2)
        """
        try:
            import control
        except ImportError:  # pragma: no cover  (a dependency of h2lmi)
            raise ShapeError("Agent.from_statespace needs python-control") from None
        if not isinstance(sys, control.StateSpace):
            raise ShapeError(f"{name}: from_statespace needs a control.StateSpace, "
                             f"got {type(sys).__name__} (convert a transfer "
                             f"function with control.ss first; E, C2 refer to "
                             f"its state coordinates)")
        if sys.isdtime(strict=True):
            raise ShapeError(f"{name}: the plant is discrete-time (dt = {sys.dt}); "
                             f"the paper's agents are continuous-time")
        D = np.asarray(sys.D, float)
        if D.size and np.any(D != 0):
            raise ShapeError(f"{name}: the plant has a feedthrough D != 0 from u "
                             f"to y; the paper's measured output is y = C1 x + "
                             f"D1 d")
        return cls(np.asarray(sys.A, float), np.asarray(sys.B, float), E,
                   np.asarray(sys.C, float), D1, C2, D2, name=name, rtol=rtol)

    def to_statespace(self):
        """The agent as a :class:`control.StateSpace` with inputs ``(u, d)``
        and outputs ``(y, z)``: ``x' = A x + B u + E d``, ``y = C1 x + D1
        d``, ``z = C2 x + D2 u`` (signals ``u[1]``, ``d[1]``, ``y[1]``,
        ``z[1]`` ...)."""
        import control

        def names(prefix, k):
            return [f"{prefix}[{i + 1}]" for i in range(k)]

        B = np.hstack([self.B, self.E])
        C = np.vstack([self.C1, self.C2])
        D = np.block([[np.zeros((self.r, self.m)), self.D1],
                      [self.D2, np.zeros((self.p, self.q))]])
        return control.StateSpace(self.A, B, C, D,
                                  inputs=names("u", self.m) + names("d", self.q),
                                  outputs=names("y", self.r) + names("z", self.p),
                                  states=names("x", self.n), name=self.name)


@dataclass(frozen=True, eq=False)
class Leader:
    """The autonomous leader model ``x' = S x, z = R x``.

    Raises
    ------
    LeaderModelError
        An eigenvalue of ``S`` is off the imaginary axis, or ``(R, S)`` is not
        observable.
    """

    S: np.ndarray
    R: np.ndarray
    rtol: float = field(default=DEFAULT_RTOL, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "rtol", tolerance("leader: rtol", self.rtol))
        S = as_matrix("leader: S", self.S, square=True)
        R = as_matrix("leader: R", self.R, cols=S.shape[0])
        if S.shape[0] == 0 or R.shape[0] == 0:
            raise ShapeError("leader: S and R must be non-empty")
        object.__setattr__(self, "S", S)
        object.__setattr__(self, "R", R)
        eig = np.linalg.eigvals(S)
        tol = 1e-8 * max(1.0, np.linalg.norm(S, 2))
        off = eig[np.abs(eig.real) > tol]
        if off.size:
            raise LeaderModelError(f"leader: the eigenvalues of S must lie on "
                                   f"the imaginary axis; found "
                                   f"{_fmt_modes(list(off))}")
        bad = uncontrollable_modes(S.T, R.T, region="all")
        if bad:
            raise LeaderModelError(f"leader: (R, S) is not observable: "
                                   f"unobservable mode(s) at {_fmt_modes(bad)}")

    @property
    def dim(self):
        """Leader state dimension."""
        return self.S.shape[0]

    @property
    def p(self):
        """Output dimension."""
        return self.R.shape[0]

    def to_dict(self):
        """Schema representation."""
        return {"S": self.S.tolist(), "R": self.R.tolist()}


@dataclass(frozen=True, eq=False)
class HomogeneousProblem:
    """State containment with identical followers (paper, Section 3).

    Parameters
    ----------
    agent : Agent
        The model shared by all followers (and leaders: ``x' = A x``).
    graph : Graph
    name : str
    scenario : h2lmi.model.scenario.Scenario, optional
        Initial states and noise for simulations.
    """

    agent: Agent
    graph: Graph
    name: str = ""
    scenario: object = field(default=None, compare=False, repr=False)
    kind: ClassVar[str] = "homogeneous"

    def __post_init__(self):
        if not isinstance(self.agent, Agent):
            raise ShapeError("agent must be an h2lmi.Agent")
        if not isinstance(self.graph, Graph):
            raise ShapeError("graph must be an h2lmi.Graph")

    @property
    def n_followers(self):
        """``M``."""
        return self.graph.n_followers

    def to_dict(self):
        """Schema representation."""
        d = {"kind": self.kind}
        if self.name:
            d["name"] = self.name
        d["agent"] = self.agent.to_dict()
        d["graph"] = self.graph.to_dict()
        if self.scenario is not None:
            d["simulation"] = self.scenario.to_dict()
        return d


@dataclass(frozen=True, eq=False)
class HeterogeneousProblem:
    """Output containment with heterogeneous followers (paper, Section 4).

    Parameters
    ----------
    leader : Leader
    followers : sequence of Agent
        One model per follower, in node order; all share the performance
        output dimension ``p`` of the leader.
    graph : Graph
    name : str
    scenario : h2lmi.model.scenario.Scenario, optional
        Initial states and noise for simulations.

    Attributes
    ----------
    regulation : tuple of (Pi_i, Gamma_i)
        Solutions of the regulator equations, one pair per follower,
        computed on construction.

    Raises
    ------
    RegulatorEquationError
        The regulator equations of some follower have no solution.
    ShapeError
        Number of followers differs from the graph's, or output sizes differ.
    """

    leader: Leader
    followers: tuple
    graph: Graph
    name: str = ""
    scenario: object = field(default=None, compare=False, repr=False)
    regulation: tuple = field(init=False, repr=False)
    kind: ClassVar[str] = "heterogeneous"

    def __post_init__(self):
        if not isinstance(self.leader, Leader):
            raise ShapeError("leader must be an h2lmi.Leader")
        if not isinstance(self.graph, Graph):
            raise ShapeError("graph must be an h2lmi.Graph")
        if self.graph.directed:
            raise GraphError("directed follower graphs are supported for "
                             "homogeneous problems only (the heterogeneous "
                             "decomposition of docs/theory.md section 4 uses a "
                             "symmetric L1)")
        followers = tuple(self.followers)
        if not all(isinstance(f, Agent) for f in followers):
            raise ShapeError("followers must be h2lmi.Agent objects")
        object.__setattr__(self, "followers", followers)
        if len(followers) != self.graph.n_followers:
            raise ShapeError(f"{len(followers)} follower models but the graph "
                             f"has {self.graph.n_followers} followers")
        solved = {}  # a model shared by many followers is solved once
        for f in followers:
            if id(f) not in solved:
                solved[id(f)] = solve_regulator_equations(f, self.leader)
        object.__setattr__(self, "regulation",
                           tuple(solved[id(f)] for f in followers))

    @property
    def n_followers(self):
        """``M``."""
        return self.graph.n_followers

    def stacked(self):
        """Block-diagonal stacks over the followers, as in (hcompact_systems).

        Returns
        -------
        dict
            ``A, B, E, C1, D1, C2, D2`` and the regulator solutions ``Pi``,
            ``Gamma`` as block-diagonal arrays.
        """
        out = {k: sla.block_diag(*[getattr(f, k) for f in self.followers])
               for k in _FIELDS}
        out["Pi"] = sla.block_diag(*[pg[0] for pg in self.regulation])
        out["Gamma"] = sla.block_diag(*[pg[1] for pg in self.regulation])
        return out

    def to_dict(self):
        """Schema representation."""
        d = {"kind": self.kind}
        if self.name:
            d["name"] = self.name
        d["leader"] = self.leader.to_dict()
        d["followers"] = [f.to_dict() for f in self.followers]
        d["graph"] = self.graph.to_dict()
        if self.scenario is not None:
            d["simulation"] = self.scenario.to_dict()
        return d


#: Either kind of problem (for type hints).
Problem = HomogeneousProblem | HeterogeneousProblem

#: Protocol gains: one matrix (homogeneous) or one matrix per follower
#: (heterogeneous), anything ``numpy.asarray`` accepts.
Gains = np.ndarray | Sequence[np.ndarray]
