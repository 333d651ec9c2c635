"""The regulator equations of a heterogeneous follower, ``A Pi + B Gamma =
Pi S`` and ``C2 Pi + D2 Gamma = R``, solved and checked to a stated
residual."""

from __future__ import annotations

import numpy as np

from .._validation import frozen
from ..errors import (
    RegulatorEquationError,
    ShapeError,
)

__all__ = ["solve_regulator_equations"]


def solve_regulator_equations(agent, leader, *, rtol=1e-8):
    """Solve ``A Pi + B Gamma = Pi S`` and ``C2 Pi + D2 Gamma = R``.

    A linear least-squares problem in ``(Pi, Gamma)`` (minimum-norm solution
    when it is not unique), accepted only when the residual is below
    ``rtol`` relative to the data.

    Parameters
    ----------
    agent : Agent
        The follower ``(A, B, C2, D2)``.
    leader : Leader
        The exosystem ``(S, R)``.
    rtol : float
        Largest accepted residual, relative to the norms of the data.

    Returns
    -------
    Pi : (n, nl) ndarray
    Gamma : (m, nl) ndarray

    Raises
    ------
    RegulatorEquationError
        The equations have no solution (residual too large).
    ShapeError
        The follower's performance output does not match the leader's.

    Examples
    --------
    A double integrator tracking a ramp (its position, zero control effort):

    >>> import numpy as np, h2lmi
    >>> agent = h2lmi.Agent(A=[[0, 1], [0, 0]], B=[[0], [1]], E=[[0, 0], [1, 0]],
    ...                     C1=[[1, 0]], D1=[[0, 0.1]], C2=[[1, 0], [0, 0]],
    ...                     D2=[[0], [1]])
    >>> leader = h2lmi.Leader(S=[[0, 1], [0, 0]], R=[[1, 0], [0, 0]])
    >>> Pi, Gamma = h2lmi.solve_regulator_equations(agent, leader)
    >>> bool(np.allclose(Pi, np.eye(2))), bool(np.allclose(Gamma, 0))
    (True, True)
    """
    A, B, C2, D2 = agent.A, agent.B, agent.C2, agent.D2
    S, R = leader.S, leader.R
    n, m, p = agent.n, agent.m, agent.p
    nl = leader.dim
    if p != leader.p:
        raise ShapeError(f"{agent.name}: performance output has {p} rows but "
                         f"the leader output R has {leader.p}")
    I_l = np.eye(nl)
    # row-major vec: vec(A X) = kron(A, I) vec(X), vec(X S) = kron(I, S^T) vec(X)
    top = np.hstack([np.kron(A, I_l) - np.kron(np.eye(n), S.T), np.kron(B, I_l)])
    bot = np.hstack([np.kron(C2, I_l), np.kron(D2, I_l)])
    K = np.vstack([top, bot])
    rhs = np.concatenate([np.zeros(n * nl), R.ravel()])
    sol, *_ = np.linalg.lstsq(K, rhs, rcond=None)
    res = np.linalg.norm(K @ sol - rhs)
    scale = np.linalg.norm(K, 2) * np.linalg.norm(sol) + np.linalg.norm(R)
    if not res <= rtol * scale:
        raise RegulatorEquationError(
            f"{agent.name}: the regulator equations A Pi + B Gamma = Pi S, "
            f"C2 Pi + D2 Gamma = R have no solution (least-squares residual "
            f"{res:.3g}, relative {res / scale:.2e})")
    Pi = sol[: n * nl].reshape(n, nl)
    Gamma = sol[n * nl:].reshape(m, nl)
    return frozen(Pi), frozen(Gamma)
