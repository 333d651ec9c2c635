"""What a protocol provides, and the pieces its systems share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .._validation import frozen
from ..errors import GraphError

__all__ = ["Protocol", "ClosedLoop", "LocalController", "observer_loop",
           "require_leaders", "signal_names"]


def signal_names(prefix, size):
    """``prefix[1] .. prefix[size]`` (1-based, as in the paper)."""
    return [f"{prefix}[{k + 1}]" for k in range(size)]


@dataclass(frozen=True, eq=False)
class LocalController:
    """One follower's protocol as a linear system ``s' = A s + B e``,
    ``u = C s + D e``.

    Attributes
    ----------
    A, B, C, D : ndarray
    states : tuple of (str, int)
        Names and sizes of the state blocks (``("w", n)``, ...).
    inputs : tuple of (str, int)
        Names and sizes of the input blocks, in order; each is documented by
        the protocol that built the controller (e.g. ``zeta``, the relative
        measurements ``sum_j a_ij (y_i - y_j)``).
    follower : int
        1-based follower number.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    inputs: tuple
    follower: int

    def __post_init__(self):
        for k in ("A", "B", "C", "D"):
            object.__setattr__(self, k, frozen(getattr(self, k)))

    def to_statespace(self):
        """The controller as a :class:`control.StateSpace` named
        ``controller i`` whose signals are named ``zeta[1]``, ``psi[2]``,
        ``u[1]`` ... after the blocks."""
        import control

        def names(blocks):
            return [n for name, size in blocks for n in signal_names(name, size)]

        return control.StateSpace(
            self.A, self.B, self.C, self.D, inputs=names(self.inputs),
            outputs=signal_names("u", self.C.shape[0]), states=names(self.states),
            name=f"controller {self.follower}")


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """``s' = A s + E d`` with named slices of ``s`` and output maps.

    Attributes
    ----------
    A, E : ndarray
    blocks : dict
        Name (``x_f``, ``w_f``, ``v_f``, ``x_l``) -> slice of the state.
    outputs : dict
        Name (``z_f``, ``z_l``, ``eps``) -> matrix acting on ``s`` (no
        feedthrough from ``d``).
    n_followers, n_leaders : int
    """

    A: np.ndarray
    E: np.ndarray
    blocks: dict
    outputs: dict
    n_followers: int
    n_leaders: int


@dataclass(frozen=True, eq=False)
class Protocol:
    """A distributed protocol: the systems its gains ``(F, G)`` define.

    Attributes
    ----------
    name : str
    kinds : tuple of str
        Problem kinds it applies to.
    summary : str
    mode_systems : callable ``(problem, F, G) -> (A, E, C)``
        Homogeneous problems: the ``M`` decoupled mode systems
        (docs/theory.md section 1), ``A`` of shape ``(M, 2n, 2n)``, ``E``
        ``(M, 2n, q)``, ``C`` ``(p, 2n)`` or ``(M, p, 2n)``; mode ``i``
        belongs to eigenvalue ``l_i`` of ``L1`` (ascending).
    follower_systems : callable ``(problem, F, G) -> list``, or None
        Heterogeneous problems: each follower's loop ``(A_i, E_i, C_i)``,
        weighted by ``(L1^2)_ii`` in the cost (docs/theory.md section 4).
    error_system : callable ``(problem, F, G) -> (A_o, E_o, C_o, keep)``
        The full error system as printed (dense; for checking). Only the
        first ``keep`` states are reachable from the disturbance.
    closed_loop : callable ``(problem, F, G, E=None) -> ClosedLoop``
        Followers, protocol states and leaders in original coordinates.
    controllers : callable ``(problem, F, G) -> tuple of LocalController``
        Each follower's protocol as a system from what it receives (its
        relative measurements) to its input ``u_i``.
    observer_form : bool
        The mode loops are Lemma-1 observer loops with a shared
        observer-error equation (docs/theory.md section 2): the structured
        cost may share one observer Gramian over the modes, and the
        a-priori certificates of docs/theory.md section 9 apply.
    """

    name: str
    kinds: tuple
    summary: str
    mode_systems: Callable
    error_system: Callable
    closed_loop: Callable
    controllers: Callable
    follower_systems: Callable | None = None
    observer_form: bool = False

    def __repr__(self):
        return f"Protocol({self.name!r})"

    def error_statespace(self, problem, F, G):
        """The full error system (:attr:`error_system`) as a
        :class:`control.StateSpace` from the disturbances ``d_i[k]`` to the
        containment errors ``eps_i[k]`` (the rows of ``(L1 (x) I) z_f + (L2
        (x) I) z_l``), so ``control.norm(sys, 2) ** 2`` is the cost ``J``.

        States are named after the blocks of the printed error system
        (``xi_x``, ``xi_w``; ``e``, ``delta`` for heterogeneous problems,
        whose reference block ``xi`` receives neither the disturbance nor
        anything from ``(e, delta)`` and is left out: it does not change the
        transfer function, and its zero Gramian block makes
        ``control.norm(..., 2)`` return ``inf`` when rounding leaves an
        eigenvalue of the Gramian at ``-1e-17``).
        """
        import control

        Ao, Eo, Co, keep = self.error_system(problem, F, G)
        Ao, Eo, Co = Ao[:keep, :keep], Eo[:keep], Co[:, :keep]
        if problem.kind == "homogeneous":
            a = problem.agent
            qs, ps = [a.q] * problem.n_followers, [a.p] * problem.n_followers
            n = Ao.shape[0] // 2
            states = signal_names("xi_x", n) + signal_names("xi_w", n)
        else:
            qs = [f.q for f in problem.followers]
            ps = [problem.leader.R.shape[0]] * problem.n_followers
            nx = sum(f.n for f in problem.followers)
            states = signal_names("e", nx) + signal_names("delta", nx)
        return control.StateSpace(
            Ao, Eo, Co, np.zeros((Co.shape[0], Eo.shape[1])),
            inputs=_per_follower("d", qs), outputs=_per_follower("eps", ps),
            states=states, name=f"{self.name} error system")

    def controller_statespaces(self, problem, F, G):
        """Each follower's protocol as a :class:`control.StateSpace`
        (:attr:`controllers`, :meth:`LocalController.to_statespace`)."""
        return tuple(c.to_statespace() for c in self.controllers(problem, F, G))


def _per_follower(prefix, sizes):
    return [f"{prefix}_{i + 1}[{k + 1}]" for i, size in enumerate(sizes)
            for k in range(size)]


def require_leaders(problem):
    """The leader block ``L2`` must be known to simulate."""
    if problem.graph.L2 is None:
        raise GraphError("simulation needs the leader block L2 of the Laplacian "
                         "(give the graph as a Laplacian, adjacency or edge list)")


def observer_loop(problem, F, Aw, Gobs, Ed):
    """Homogeneous closed loop with states ``(x_f, w_f, x_l)`` for a protocol
    whose observer states obey ``w' = Aw w - (L1 (x) Gobs C1) x_f -
    (L2 (x) Gobs C1) x_l - (L1 (x) Gobs D1) d`` and whose input is
    ``u_i = F w_i``.

    ``Aw`` is the ``Mn x Mn`` observer matrix and ``Gobs`` the ``n x r``
    observer gain (``G`` of the paper, ``c L`` of Li & Duan).
    """
    g, a = problem.graph, problem.agent
    L1, L2 = g.L1_dense(), g.L2.toarray()
    M, K, n, p = g.n_followers, g.n_leaders, a.n, a.p
    kron, Z = np.kron, np.zeros
    IM, IK = np.eye(M), np.eye(K)
    GC1, GD1 = Gobs @ a.C1, Gobs @ a.D1
    Acl = np.block([
        [kron(IM, a.A), kron(IM, a.B @ F), Z((M * n, K * n))],
        [-kron(L1, GC1), Aw, -kron(L2, GC1)],
        [Z((K * n, 2 * M * n)), kron(IK, a.A)]])
    Ecl = np.vstack([kron(IM, Ed), -kron(L1, GD1), Z((K * n, M * Ed.shape[1]))])
    N = 2 * M * n + K * n
    zf = np.zeros((M * p, N))
    zf[:, :M * n] = kron(IM, a.C2)
    zf[:, M * n:2 * M * n] = kron(IM, a.D2 @ F)
    zl = np.zeros((K * p, N))
    zl[:, 2 * M * n:] = kron(IK, a.C2)
    blocks = {"x_f": slice(0, M * n), "w_f": slice(M * n, 2 * M * n),
              "x_l": slice(2 * M * n, N)}
    eps = kron(L1, np.eye(p)) @ zf + kron(L2, np.eye(p)) @ zl
    return ClosedLoop(Acl, Ecl, blocks, {"z_f": zf, "z_l": zl, "eps": eps}, M, K)
