"""What a protocol provides, and the pieces its systems share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import GraphError

__all__ = ["Protocol", "ClosedLoop", "observer_loop", "require_leaders"]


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
    follower_systems: Callable | None = None
    observer_form: bool = False

    def __repr__(self):
        return f"Protocol({self.name!r})"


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
