"""Exact H2 cost of a protocol, computed from the problem's structure.

Homogeneous problems (docs/theory.md section 1): with ``L1 = U diag(l_i) U^T`` the
error system (compact_containment_dynamic) is orthogonally equivalent to
``M`` decoupled mode systems, and each mode is a Lemma-1 observer loop with
scaled data (docs/theory.md section 2). In the coordinates of the controller
state ``v = w`` and the observer error ``e = l x - w``, divided by ``l^2``
(the inputs' common factor: ``J_i = l^4 ||z||^2``), every mode loop is
block triangular,

    v' = (A + l B F) v - G C1 e - G D1 d
    e' = (A + G C1) e + (E + G D1) d,
    z  = (C2 / l + D2 F) v + (C2 / l) e,

so the observer-error Gramian is shared by all modes and each mode costs one
``n x n`` Sylvester and one ``n x n`` Lyapunov solve (batched over modes),
refined in extended arithmetic until ``J`` is known to ``EXACT_RTOL``
(:mod:`h2lmi.evaluate.loops`).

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
from ..linalg.checks import decided_unstable
from ..model.problem import Gains, Problem
from ..protocols import get_protocol
from .directed import directed_cost
from .fullsystem import full_cost
from .h2cost import H2Cost
from .loops import EXACT_RTOL, observer_loop_costs, stack_costs

__all__ = ["H2Cost", "h2_cost", "homogeneous_cost", "heterogeneous_cost",
           "stack_cost", "EIGEN_SENSITIVITY"]


#: The eigenvalues of ``L1`` from a backward stable eigensolver are within
#: about ``eps * l_M`` of the exact ones; each mode's ``J_i`` moves by at
#: most ``EIGEN_SENSITIVITY * J_i * dl / l_i`` (measured: the largest
#: ``|d log J_i / d log l|`` over high-gain and random loops,
#: benchmarks/exact_accuracy.py).
EIGEN_SENSITIVITY = 64.0


def _exact(J, error, method, **fields):
    """The :class:`H2Cost` of a total ``J`` with estimated absolute
    ``error``; raises when that error exceeds :data:`EXACT_RTOL`."""
    rel = float(error) / max(abs(J), np.finfo(float).tiny)
    if rel > EXACT_RTOL:
        raise NumericalError(
            f"the exact H2 cost is known only to about {rel:.0e} relative "
            f"(J = {J:.6g}; h2lmi reports J only to {EXACT_RTOL:.0e}): the "
            f"gains are too high or a loop too close to instability for "
            f"double-double refinement")
    return H2Cost(float(J), True, method, rel_error=max(rel, np.finfo(float).eps),
                  **fields)


def stack_cost(A, E, C, *, label="modes", lyapunov="auto"):
    """H2 cost of a stack of loops ``x' = A_k x + E_k d, z = C_k x``, summed.

    ``C`` may be one matrix for all loops. Unstable loops give ``inf``.
    """
    if (bad := decided_unstable(A, "h2_cost")) is not None:
        return H2Cost(np.inf, False, label,
                      detail=f"loop {bad[0] + 1} is not Hurwitz (spectral "
                             f"abscissa {bad[1]:.3g})")
    J, error = stack_costs(A, E, C, method=lyapunov)
    return _exact(J.sum(), error.sum(), label, contributions=J)


def _mode_loops(problem, F, G, lam):
    """The mode loops of docs/theory.md section 1 in the coordinates of
    :mod:`h2lmi.evaluate.loops` (scaled by ``1 / l``: the mode's cost is
    ``l^4`` times the loop's)."""
    ag = problem.agent

    def build(conv, index):
        l = conv((lam if index is None else lam[index])[:, None, None])
        A, B, E, C1, D1, C2, D2, Fx, Gx = (conv(x) for x in (
            ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2, F, G))
        GC, GD = Gx @ C1, Gx @ D1
        C2l = C2 / l
        return (A + l * (B @ Fx), (-GC)[None], (A + GC)[None], (-GD)[None],
                (E + GD)[None], C2l + D2 @ Fx, C2l)
    return build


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
        ``problem.graph.eigenvalues[i]``); ``rel_error`` the estimated
        relative error (:mod:`h2lmi.evaluate.loops`).

    Raises
    ------
    NumericalError
        When ``J`` cannot be computed to :data:`EXACT_RTOL`.
    """
    F, G = gains(problem, F, G)
    return _homogeneous_cost(problem, F, G, lyapunov)


def _homogeneous_cost(problem, F, G, lyapunov="auto"):
    """:func:`homogeneous_cost` of validated gains."""
    ag = problem.agent
    lam = np.asarray(problem.graph.eigenvalues)
    Ae = ag.A + G @ ag.C1
    if (bad := decided_unstable(Ae, "h2_cost: A + G C1")) is not None:
        return H2Cost(np.inf, False, "modes",
                      detail=f"A + G C1 is not Hurwitz (spectral abscissa "
                             f"{bad[1]:.3g})")
    Ac = ag.A[None] + lam[:, None, None] * (ag.B @ F)[None]
    if (bad := decided_unstable(Ac, "h2_cost: A + l_i B F")) is not None:
        return H2Cost(np.inf, False, "modes",
                      detail=f"A + l_i B F is not Hurwitz for l_i = "
                             f"{lam[bad[0]]:.6g} (spectral abscissa {bad[1]:.3g})")
    dl = np.finfo(float).eps * lam[-1]

    def eigen_error(Jw):
        return EIGEN_SENSITIVITY * dl * float(np.sum(Jw / lam))

    w = lam**4
    costs = observer_loop_costs(_mode_loops(problem, F, G, lam), w,
                                method=lyapunov, extra_error=eigen_error)
    J = w * costs.J
    return _exact(J.sum(), w @ costs.error + eigen_error(J), "modes",
                  contributions=J)


def _follower_loops(fol, F, G, idx):
    """Followers ``idx`` (of equal dimensions) as loops of
    :mod:`h2lmi.evaluate.loops`."""

    def build(conv, index):
        pick = idx if index is None else [idx[k] for k in index]

        def st(f):
            return np.stack([f(fol[i], F[i], G[i]) for i in pick])
        A, B, E, C1, D1, C2, D2, Fx, Gx = (conv(st(f)) for f in (
            lambda a, f, g: a.A, lambda a, f, g: a.B, lambda a, f, g: a.E,
            lambda a, f, g: a.C1, lambda a, f, g: a.D1, lambda a, f, g: a.C2,
            lambda a, f, g: a.D2, lambda a, f, g: f, lambda a, f, g: g))
        GC, GD = Gx @ C1, Gx @ D1
        return A + B @ Fx, -GC, A + GC, -GD, E + GD, C2 + D2 @ Fx, C2
    return build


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
        ``contributions[i] = (L1^2)_ii J_i(F_i, G_i)``; ``rel_error`` the
        estimated relative error.

    Raises
    ------
    NumericalError
        When ``J`` cannot be computed to :data:`EXACT_RTOL`.
    """
    M = len(problem.followers)
    if len(F) != M or len(G) != M:
        raise ShapeError(f"need one F and one G per follower ({M}), got "
                         f"{len(F)} and {len(G)}")
    F, G = gains(problem, F, G)
    return _heterogeneous_cost(problem, F, G, lyapunov)


def _heterogeneous_cost(problem, F, G, lyapunov="auto"):
    """:func:`heterogeneous_cost` of validated gains."""
    fol = problem.followers
    M = len(fol)
    w = np.asarray(problem.graph.diag_L1_squared)
    # J_i depends on (model, F_i, G_i) only: followers sharing all three
    # objects (one model's gains used for all its followers) are solved once
    first, rep = {}, np.empty(M, dtype=int)
    for i, a in enumerate(fol):
        rep[i] = first.setdefault((id(a), id(F[i]), id(G[i])), i)
    groups = {}
    for i in first.values():
        a = fol[i]
        groups.setdefault((a.n, a.m, a.q, a.r, a.p), []).append(i)
    weight = np.bincount(rep, weights=w, minlength=M)   # summed over copies
    unit, error = np.zeros(M), 0.0
    for idx in groups.values():
        for name, f in (("A_i + B_i F_i", lambda a, i: a.A + a.B @ F[i]),
                        ("A_i + G_i C1_i", lambda a, i: a.A + G[i] @ a.C1)):
            mats = np.stack([f(fol[i], i) for i in idx])
            if (bad := decided_unstable(mats, f"h2_cost: {name}")) is not None:
                return H2Cost(np.inf, False, "followers",
                              detail=f"{name} is not Hurwitz for follower "
                                     f"{idx[bad[0]] + 1} (spectral abscissa "
                                     f"{bad[1]:.3g})")
        costs = observer_loop_costs(_follower_loops(fol, F, G, idx), weight[idx],
                                    method=lyapunov)
        unit[idx] = costs.J
        error += float(weight[idx] @ costs.error)
    out = w * unit[rep]
    return _exact(out.sum(), error, "followers", contributions=out)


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
    if problem.kind == "homogeneous":             # F, G validated above
        return _homogeneous_cost(problem, F, G)
    return _heterogeneous_cost(problem, F, G)
