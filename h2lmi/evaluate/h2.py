"""Exact H2 cost of a protocol, computed from the problem's structure.

Homogeneous problems (docs/theory.md section 1): with ``L1 = U diag(l_i) U^T`` the
error system (compact_containment_dynamic) is orthogonally equivalent to
``M`` decoupled mode systems, and each mode is a Lemma-1 observer loop with
scaled data (docs/theory.md section 2). In the coordinates ``(l x, e = l x - w)``
every mode loop is block triangular,

    x' = (A + l B F) x - l B F e + l^2 E d
    e' = (A + G C1) e + l^2 (E + G D1) d
    z  = (C2 / l + D2 F) x - D2 F e,

so the observer-error Gramian is shared by all modes and each mode costs one
``n x n`` Sylvester and one ``n x n`` Lyapunov solve (batched over modes).

Heterogeneous problems (docs/theory.md section 4): ``J = sum_i (L1^2)_ii J_i`` with
``J_i`` the cost of follower i's own observer loop.

Other protocols (:mod:`h2lmi.protocols`) are evaluated from their mode
systems. The independent check through the full error system and
python-control is :mod:`h2lmi.evaluate.fullsystem`; :func:`h2_cost` switches between
the two.
"""

from __future__ import annotations

import numpy as np

from .._validation import gains, problem_kind
from ..errors import NumericalError, ParameterError, ShapeError
from ..linalg.checks import first_unstable as _first_unstable
from ..linalg.lyap import solve_lyapunov_batched, solve_sylvester_batched
from ..model.problem import Gains, Problem
from ..protocols import get_protocol
from .directed import directed_cost
from .fullsystem import full_cost
from .h2cost import H2Cost

__all__ = ["H2Cost", "h2_cost", "homogeneous_cost", "heterogeneous_cost",
           "observer_loop_costs", "stack_cost"]


def observer_loop_costs(Ac, K, Ae, E1, E2, Cx, Ce, *, method="auto", refine=1):
    """H2 costs of a stack of block-triangular observer loops.

    Each loop is ``x' = Ac x + K e + E1 d``, ``e' = Ae e + E2 d``,
    ``z = Cx x + Ce e`` (all arrays batched over a leading axis; ``Ae``,
    ``E2`` and ``Ce`` may have a leading axis of length one and are then
    shared, so the observer-error Gramian is solved once).

    ``refine`` steps of mixed-precision refinement are applied to every
    solve, with the right-hand sides and traces formed in
    ``numpy.longdouble`` (:func:`h2lmi.linalg.lyap.solve_sylvester_batched`):
    high-gain loops lose digits otherwise (2e-7 relative at ``||F|| = 4e3``
    on the paper's example, 1e-11 with one step).

    Returns
    -------
    J : (k,) ndarray
        ``tr(C X C^T)`` with ``X`` the controllability Gramian. The loops
        must be stable (not checked here).
    """
    ld = np.longdouble if refine else float
    Ac, K, Ae, E1, E2, Cx, Ce = (np.asarray(x, dtype=ld)
                                 for x in (Ac, K, Ae, E1, E2, Cx, Ce))
    T = lambda X: np.swapaxes(X, -1, -2)  # noqa: E731
    Xee = solve_lyapunov_batched(Ae, E2 @ T(E2), method=method, refine=refine)
    Xxe = solve_sylvester_batched(Ac, T(Ae), K @ Xee + E1 @ T(E2),
                                  method=method, refine=refine)
    KXt = K @ T(Xxe)
    W = KXt + T(KXt) + E1 @ T(E1)
    Xxx = solve_lyapunov_batched(Ac, W, method=method, refine=refine)
    tr = lambda X: np.einsum("...ii->...", X)  # noqa: E731
    J = (tr(Cx @ Xxx @ T(Cx)) + 2 * tr(Cx @ Xxe @ T(Ce)) + tr(Ce @ Xee @ T(Ce)))
    J = np.broadcast_to(J, (np.broadcast_shapes(Ac.shape[:-2], Ae.shape[:-2])))
    # residual check of the x-block Lyapunov equation (the largest solve)
    Acf, Xf, Wf = Ac.astype(float), Xxx.astype(float), W.astype(float)
    res = Acf @ Xf + Xf @ T(Acf) + Wf
    scale = (2 * np.linalg.norm(Acf, axis=(-2, -1)) * np.linalg.norm(Xf, axis=(-2, -1))
             + np.linalg.norm(Wf, axis=(-2, -1)) + np.finfo(float).tiny)
    rel = np.linalg.norm(res, axis=(-2, -1)) / scale
    J = np.array(J, dtype=float)
    if np.any(rel > 1e-8) or np.any(J < -1e-12 * np.abs(J).max(initial=1.0)):
        raise NumericalError(f"the Lyapunov equations of the H2 evaluation are "
                             f"too ill-conditioned (relative residual "
                             f"{rel.max():.1e}); the closed loop is close to "
                             f"instability")
    return np.maximum(J, 0.0)


def stack_cost(A, E, C, *, label="modes", lyapunov="auto"):
    """H2 cost of a stack of loops ``x' = A_k x + E_k d, z = C_k x``, summed.

    ``C`` may be one matrix for all loops. Unstable loops give ``inf``.
    """
    if (bad := _first_unstable(A)) is not None:
        return H2Cost(np.inf, False, label,
                      detail=f"loop {bad[0] + 1} is not Hurwitz (spectral "
                             f"abscissa {bad[1]:.3g})")
    X = solve_lyapunov_batched(A, E @ np.swapaxes(E, -1, -2), method=lyapunov)
    C = np.broadcast_to(C, A.shape[:-2] + np.shape(C)[-2:])
    J = np.einsum("kii->k", C @ X @ np.swapaxes(C, -1, -2))
    return H2Cost(float(J.sum()), True, label, contributions=J)


def homogeneous_cost(problem, F, G, *, lyapunov="auto"):
    """Exact ``J(F, G)`` of protocol (containment_dynamicprotocol), by modes.

    Parameters
    ----------
    problem : HomogeneousProblem
    F : (m, n) array_like
    G : (n, r) array_like
    lyapunov : {"auto", "kron", "schur"}
        The batched Lyapunov / Sylvester algorithm
        (:func:`h2lmi.linalg.lyap.solve_sylvester_batched`).

    Returns
    -------
    H2Cost
        ``contributions[i]`` is the cost of mode ``i`` (eigenvalue
        ``problem.graph.eigenvalues[i]``).
    """
    ag = problem.agent
    F, G = gains(problem, F, G)
    lam = np.asarray(problem.graph.eigenvalues)
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    Ae = A + G @ C1
    BF = B @ F
    Ac = A[None] + lam[:, None, None] * BF[None]
    if (bad := _first_unstable(Ae)) is not None:
        return H2Cost(np.inf, False, "modes",
                      detail=f"A + G C1 is not Hurwitz (spectral abscissa "
                             f"{bad[1]:.3g})")
    if (bad := _first_unstable(Ac)) is not None:
        return H2Cost(np.inf, False, "modes",
                      detail=f"A + l_i B F is not Hurwitz for l_i = "
                             f"{lam[bad[0]]:.6g} (spectral abscissa {bad[1]:.3g})")
    J = observer_loop_costs(Ac, -lam[:, None, None] * BF[None], Ae[None],
                            E[None], (E + G @ D1)[None],
                            C2[None] / lam[:, None, None] + (D2 @ F)[None],
                            -(D2 @ F)[None], method=lyapunov)
    J = lam**4 * J
    return H2Cost(float(J.sum()), True, "modes", contributions=J)


def heterogeneous_cost(problem, F, G, *, lyapunov="auto"):
    """Exact ``J(F, G)`` of protocol (heter_dynamicprotocol), by followers.

    Parameters
    ----------
    problem : HeterogeneousProblem
    F, G : sequences of arrays
        ``F[i]`` of shape ``(m_i, n_i)``, ``G[i]`` of shape ``(n_i, r_i)``.

    Returns
    -------
    H2Cost
        ``contributions[i] = (L1^2)_ii J_i(F_i, G_i)``.
    """
    fol = problem.followers
    M = len(fol)
    if len(F) != M or len(G) != M:
        raise ShapeError(f"need one F and one G per follower ({M}), got "
                         f"{len(F)} and {len(G)}")
    F, G = gains(problem, F, G)
    w = np.asarray(problem.graph.diag_L1_squared)
    # J_i depends on (model, F_i, G_i) only: followers sharing all three
    # objects (one model's gains used for all its followers) are solved once
    first, rep = {}, np.empty(M, dtype=int)
    for i, a in enumerate(fol):
        rep[i] = first.setdefault((id(a), id(F[i]), id(G[i])), i)
    distinct = np.zeros(M)
    groups = {}
    for i in first.values():
        a = fol[i]
        groups.setdefault((a.n, a.m, a.q, a.r, a.p), []).append(i)
    for idx in groups.values():
        ags = [fol[i] for i in idx]
        def st(f, ags=ags, idx=idx):
            return np.stack([f(a, F[i], G[i]) for a, i in zip(ags, idx)])
        Ac = st(lambda a, f, g: a.A + a.B @ f)
        Ae = st(lambda a, f, g: a.A + g @ a.C1)
        for name, mats in (("A_i + B_i F_i", Ac), ("A_i + G_i C1_i", Ae)):
            if (bad := _first_unstable(mats)) is not None:
                return H2Cost(np.inf, False, "followers",
                              detail=f"{name} is not Hurwitz for follower "
                                     f"{idx[bad[0]] + 1} (spectral abscissa "
                                     f"{bad[1]:.3g})")
        J = observer_loop_costs(
            Ac, st(lambda a, f, g: -a.B @ f), Ae,
            st(lambda a, f, g: a.E), st(lambda a, f, g: a.E + g @ a.D1),
            st(lambda a, f, g: a.C2 + a.D2 @ f), st(lambda a, f, g: -a.D2 @ f),
            method=lyapunov)
        distinct[idx] = J
    out = w * distinct[rep]
    return H2Cost(float(out.sum()), True, "followers", contributions=out)


def h2_cost(problem: Problem, F: Gains, G: Gains, *, method: str = "structured",
            protocol: str = "paper") -> H2Cost:
    """Exact H2 cost ``J(F, G)`` of a protocol on ``problem``.

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    F, G : gains
        Matrices (homogeneous) or one matrix per follower (heterogeneous).
        For ``protocol="li2017"``: ``F = K`` and ``G = c L`` of
        :mod:`h2lmi.methods.peers`.
    method : {"structured", "full"}
        ``"structured"``: per mode / per follower (fast, default; on a
        directed graph the block triangular Schur solve of
        :mod:`h2lmi.evaluate.directed`);
        ``"full"``: the complete error system through python-control's
        ``system_norm(..., method="scipy")`` (independent reference).
    protocol : {"paper", "li2017"}
        The paper's protocols (containment_dynamicprotocol /
        heter_dynamicprotocol) or Li & Duan's observer-type protocol.

    Returns
    -------
    H2Cost
        ``J = inf`` (``stable = False``) when the closed loop is not
        internally stable.

    Raises
    ------
    ParameterError
        Unknown method or protocol, or a protocol that does not apply to the
        problem's kind.
    ShapeError, NonFiniteError
        Gains of the wrong number, shape or type.
    NumericalError
        The Lyapunov equations are too ill-conditioned to give ``J`` to
        working accuracy (never a wrong number).

    Examples
    --------
    >>> import h2lmi
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> r = h2lmi.design(p, "riccati")
    >>> a = h2lmi.h2_cost(p, r.F, r.G)                   # by modes
    >>> b = h2lmi.h2_cost(p, r.F, r.G, method="full")    # python-control
    >>> a.method, b.method, abs(a.J - b.J) < 1e-9 * a.J
    ('modes', 'full', True)
    """
    if method not in ("structured", "full"):
        raise ParameterError(f"unknown method {method!r} (use 'structured' or "
                             f"'full')")
    proto = get_protocol(protocol, problem_kind(problem, "h2_cost"))
    F, G = gains(problem, F, G)
    if method == "full":
        return full_cost(problem, F, G, protocol=proto)
    if problem.graph.directed:
        if not proto.observer_form:   # the cascade needs the observer form
            raise ParameterError(f"protocol {protocol!r} has no structured "
                                 f"evaluation on a directed graph (use "
                                 f"method='full')")
        return directed_cost(problem, F, G)
    if not proto.observer_form:
        return stack_cost(*proto.mode_systems(problem, F, G))
    if problem.kind == "homogeneous":
        return homogeneous_cost(problem, F, G)
    return heterogeneous_cost(problem, F, G)
