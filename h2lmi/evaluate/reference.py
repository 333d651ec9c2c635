"""Extended-precision references (need the optional ``mpmath``).

Used to arbitrate when two double-precision evaluations disagree, and as
the independent truth of tests: the mode systems of docs/theory.md (or each
follower's loop) are solved in ``dps``-digit arithmetic through their
Kronecker form, and Riccati equations by Newton's method in ``dps`` digits
(:func:`mp_care`), which converges quadratically from any stabilizing
start, so the double-precision start only saves iterations.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..protocols import get_protocol

__all__ = ["mp_loop_cost", "mp_cost", "mp_full_cost", "mp_care", "mp_agent_optimum"]


def _mp():
    try:
        import mpmath
    except ImportError:
        raise ImportError("h2lmi.evaluate.reference needs mpmath (pip install "
                          "mpmath; it "
                          "is part of the test extra)") from None
    return mpmath


def mp_loop_cost(A, E, C, *, dps=40):
    """``tr(C X C^T)`` with ``A X + X A^T + E E^T = 0``, in ``dps`` digits.

    Returns
    -------
    mpmath.mpf
    """
    mp = _mp()
    with mp.workdps(dps):
        A_ = mp.matrix(np.asarray(A, float).tolist())
        W = mp.matrix((np.asarray(E, float) @ np.asarray(E, float).T).tolist())
        X = _mp_kron_solve(mp, A_.T, W)      # A X + X A^T + W = 0
        C_ = mp.matrix(np.asarray(C, float).tolist())
        Y = C_ * X * C_.T
        return sum(Y[i, i] for i in range(Y.rows))


def mp_cost(problem, F, G, *, protocol="paper", dps=40):
    """Extended-precision ``J(F, G)`` (homogeneous: by modes; heterogeneous:
    by followers with the weights ``(L1^2)_ii``). The closed loop must be
    stable (not checked). Returns a float.

    The paper's homogeneous protocol is evaluated entirely in ``dps``
    digits from the exact double data: the eigenvalues of ``L1`` by
    mpmath's symmetric eigensolver, the mode systems of docs/theory.md
    section 1 written again here (:func:`_mp_paper_mode`), each solved
    through its Kronecker form. Other protocols use their double-precision
    mode systems (so their rounding, up to ``1e-9`` relative at gains
    ``~1e7``, stays in the reference)."""

    proto = get_protocol(protocol, problem.kind)
    if problem.kind == "homogeneous" and proto.name == "paper":
        mp = _mp()
        with mp.workdps(dps):
            lam = mp.eigsy(mp.matrix(problem.graph.L1_dense().tolist()),
                           eigvals_only=True)
            return float(sum(_mp_paper_mode(mp, problem.agent, F, G, lam[i])
                             for i in range(len(lam))))
    if problem.kind == "homogeneous":
        A, E, C = proto.mode_systems(problem, F, G)
        C = np.broadcast_to(C, (A.shape[0],) + np.shape(C)[-2:])
        return float(sum(mp_loop_cost(A[k], E[k], C[k], dps=dps)
                         for k in range(A.shape[0])))
    w = np.asarray(problem.graph.diag_L1_squared)
    loops = proto.follower_systems(problem, F, G)
    return float(sum(w[i] * mp_loop_cost(A, E, C, dps=dps)
                     for i, (A, E, C) in enumerate(loops)))


def _mp_paper_mode(mp, agent, F, G, lam):
    """The cost of one mode of the paper's homogeneous protocol in the
    current precision: ``x' = A x + B F w + l E d``, ``w' = -l G C1 x +
    (A + G C1 + l B F) w - l^2 G D1 d``, ``z = C2 x + D2 F w``."""
    M = lambda X: mp.matrix(np.asarray(X, float).tolist())  # noqa: E731
    A, B, E, C1, D1, C2, D2 = (M(x) for x in (agent.A, agent.B, agent.E, agent.C1,
                                              agent.D1, agent.C2, agent.D2))
    Fm, Gm = M(F), M(G)
    n, q, p = A.rows, E.cols, C2.rows
    BF, GC, GD, DF = B * Fm, Gm * C1, Gm * D1, D2 * Fm
    Am, Em, Cm = mp.zeros(2 * n, 2 * n), mp.zeros(2 * n, q), mp.zeros(p, 2 * n)
    for i in range(n):
        for j in range(n):
            Am[i, j], Am[i, n + j] = A[i, j], BF[i, j]
            Am[n + i, j] = -lam * GC[i, j]
            Am[n + i, n + j] = A[i, j] + GC[i, j] + lam * BF[i, j]
        for j in range(q):
            Em[i, j], Em[n + i, j] = lam * E[i, j], -lam**2 * GD[i, j]
    for i in range(p):
        for j in range(n):
            Cm[i, j], Cm[i, n + j] = C2[i, j], DF[i, j]
    X = _mp_kron_solve(mp, Am.T, Em * Em.T)      # Am X + X Am^T + Em Em^T = 0
    Y = Cm * X * Cm.T
    return sum(Y[i, i] for i in range(p))


def _mp_paper(k, In, L1, A, B, E, C1, D1, C2, D2, F, G):
    """The paper's homogeneous error system (docs/theory.md section 1)."""
    Ao = np.block([[k(In, A), k(In, B @ F)],
                   [-k(L1, G @ C1), k(In, A + G @ C1) + k(L1, B @ F)]])
    return Ao, np.vstack([k(L1, E), -k(L1 @ L1, G @ D1)]), \
        np.hstack([k(In, C2), k(In, D2 @ F)])


def _mp_li2017(k, In, L1, A, B, E, C1, D1, C2, D2, K, cL):
    """Li & Duan's error system (:mod:`h2lmi.protocols.li2017`)."""
    Ao = np.block([[k(In, A), k(L1, B @ K)],
                   [-k(In, cL @ C1), k(In, A + B @ K) + k(L1, cL @ C1)]])
    return Ao, np.vstack([k(L1, E), -k(L1, cL @ D1)]), \
        np.hstack([k(In, C2), k(L1, D2 @ K)])


def _mp_heterogeneous(problem, F, G, obj):
    """The reachable ``(e, delta)`` part of the heterogeneous error system
    (compact_heter_containment), written again from the equations in
    ``mp`` arithmetic from the exact double data: per follower ``e' = (A +
    G C1) e + (E + G D1) d``, ``delta' = -B F e + (A + B F) delta + E d``,
    and ``eps = (L1 (x) I_p) (-D2 F e + (C2 + D2 F) delta)``."""
    fol = problem.followers
    ns = [a.n for a in fol]
    N, q = sum(ns), sum(a.q for a in fol)
    p = fol[0].C2.shape[0]
    M = len(fol)
    Ao = obj(np.zeros((2 * N, 2 * N)))
    Eo = obj(np.zeros((2 * N, q)))
    Cb = obj(np.zeros((M * p, 2 * N)))
    r = c = 0
    for i, a in enumerate(fol):
        A, B, E, C1, D1, C2, D2 = (obj(np.asarray(x, float)) for x in (
            a.A, a.B, a.E, a.C1, a.D1, a.C2, a.D2))
        Fi, Gi = obj(np.asarray(F[i], float)), obj(np.asarray(G[i], float))
        n, qi = a.n, a.q
        e, d = slice(r, r + n), slice(N + r, N + r + n)
        Ao[e, e] = A + Gi @ C1
        Ao[d, e] = -(B @ Fi)
        Ao[d, d] = A + B @ Fi
        Eo[e, c:c + qi] = E + Gi @ D1
        Eo[d, c:c + qi] = E
        Cb[i * p:(i + 1) * p, e] = -(D2 @ Fi)
        Cb[i * p:(i + 1) * p, d] = C2 + D2 @ Fi
        r, c = r + n, c + qi
    Lp = np.kron(obj(problem.graph.L1_dense()), obj(np.eye(p)))
    return Ao, Eo, Lp @ Cb


#: The homogeneous error systems, written again from the equations, not
#: through the code they check.
_MP_SYSTEMS = {"paper": _mp_paper, "li2017": _mp_li2017}


def _mp_homogeneous_system(mp, problem, F, G, protocol):
    """The full homogeneous error system formed in ``mp`` arithmetic from the
    exact double data (``A, B, ..., L1, F, G``): object arrays of ``mpf``
    through numpy's ``kron`` and ``@``."""
    obj = np.vectorize(mp.mpf, otypes=[object])
    a = problem.agent
    mats = [obj(np.asarray(x, float)) for x in
            (a.A, a.B, a.E, a.C1, a.D1, a.C2, a.D2, F, G)]
    L1 = obj(problem.graph.L1_dense())
    return _MP_SYSTEMS[protocol](np.kron, obj(np.eye(L1.shape[0])), L1, *mats)


def mp_full_cost(problem, F, G, *, protocol="paper", dps=40, max_states=80):
    """Extended-precision ``J`` of the FULL error system, as printed in the
    paper: independent of the mode / follower decomposition that
    :func:`mp_cost` and the structured evaluation share, so it can arbitrate
    between them.

    The system is formed in ``dps`` digits from the exact double data
    (:func:`_mp_homogeneous_system`, :func:`_mp_heterogeneous`), so ``J`` is
    that of the given gains, not of a rounded system (high-gain loops
    amplify the rounding of the system's matrices: 3e-9 relative on the
    paper's example at ``||F|| ~ 2e7``). ``A X + X A^T + E E^T = 0`` is
    solved by mixed-precision iterative refinement: scipy's
    double-precision Bartels-Stewart solve of each residual, residuals in
    ``dps`` digits, until the correction stops decreasing. The closed loop
    must be stable (not checked).

    Raises
    ------
    ValueError
        More than ``max_states`` reachable states (the dense solve is meant
        for small checks).
    ArithmeticError
        The refinement does not reach ``10^(10 - dps)`` relative (the
        Lyapunov operator is too ill-conditioned for a double-precision
        solve to be a contraction).
    """


    mp = _mp()
    proto = get_protocol(protocol, problem.kind)
    with mp.workdps(dps):
        if problem.kind == "homogeneous":
            Ao, Eo, Co = _mp_homogeneous_system(mp, problem, F, G, proto.name)
        elif proto.name == "paper":
            Ao, Eo, Co = _mp_heterogeneous(problem, F, G,
                                           np.vectorize(mp.mpf, otypes=[object]))
        else:
            Ao, Eo, Co, keep = proto.error_system(problem, F, G)
            Ao, Eo, Co = Ao[:keep, :keep], Eo[:keep], Co[:, :keep]
        N = Ao.shape[0]
        if N > max_states:
            raise ValueError(f"mp_full_cost: {N} states > max_states = "
                             f"{max_states}")
        A = np.array(Ao, dtype=float)
        A_, E_, C_ = (mp.matrix(np.asarray(x, dtype=object).tolist())
                      for x in (Ao, Eo, Co))
        W = E_ * E_.T
        Wd = np.array(W.tolist(), dtype=float)
        X0 = sla.solve_continuous_lyapunov(A, -Wd)
        X = mp.matrix(((X0 + X0.T) / 2).tolist())   # exactly symmetric
        prev, floor = np.inf, 10.0 ** (5 - dps)
        for _ in range(300):
            R = A_ * X + X * A_.T + W
            D = sla.solve_continuous_lyapunov(A, -np.array(R.tolist(), dtype=float))
            D = (D + D.T) / 2
            X = X + mp.matrix(D.tolist())
            step = np.abs(D).max() / max(float(mp.mnorm(X, 1)), 1e-300)
            if step >= prev or step <= floor:   # at the mp floor, or diverging
                prev = min(prev, step)
                break
            prev = step
        if not prev <= 10.0 ** (10 - dps):
            raise ArithmeticError(f"mp_full_cost: iterative refinement stalled "
                                  f"at {prev:.1e} relative")
        Y = C_ * X * C_.T
        return float(sum(Y[i, i] for i in range(Y.rows)))


def _mp_kron_solve(mp, Acl, W):
    """``Acl^T X + X Acl + W = 0`` in mpmath (Kronecker form)."""
    n = Acl.rows
    K = mp.zeros(n * n, n * n)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                K[i * n + j, k * n + j] += Acl[k, i]
                K[i * n + j, i * n + k] += Acl[k, j]
    x = mp.lu_solve(K, mp.matrix([-W[i, j] for i in range(n) for j in range(n)]))
    X = mp.matrix(n, n)
    for i in range(n):
        for j in range(n):
            X[i, j] = x[i * n + j]
    return X


def mp_care(A, B, Q, R, X0, *, dps=60, steps=40):
    """Stabilizing solution of ``A^T X + X A - X B R^{-1} B^T X + Q = 0`` by
    Newton's method in ``dps`` digits, from a stabilizing ``X0``.

    Returns
    -------
    mpmath.matrix
        Stops when the Newton step is below ``10^(-dps + 5)`` relative.
    """
    mp = _mp()
    with mp.workdps(dps):
        A_, B_, Q_, R_ = (mp.matrix(np.asarray(x, float).tolist())
                          for x in (A, B, Q, R))
        X = mp.matrix(np.asarray(X0, float).tolist())
        S = B_ * mp.inverse(R_) * B_.T
        tol = mp.mpf(10) ** (-dps + 5)
        for _ in range(steps):
            res = A_.T * X + X * A_ - X * S * X + Q_
            D = _mp_kron_solve(mp, A_ - S * X, res)
            X = X + D
            if mp.mnorm(D, 1) <= tol * mp.mnorm(X, 1):
                break
        return X


def mp_agent_optimum(agent, *, dps=60):
    """The single-agent H2 optimum ``J0*`` in ``dps`` digits (returns an
    ``mpmath.mpf``): Newton-refined Riccati solutions of the control and
    filter equations and ``tr(C2 Q C2^T) + tr(C1 Q P Q C1^T R1^{-1})``.
    The double-precision starts come from scipy, not from h2lmi."""

    mp = _mp()
    a = agent
    P0 = sla.solve_continuous_are(a.A, a.B, a.C2.T @ a.C2, a.R2)
    Q0 = sla.solve_continuous_are(a.A.T, a.C1.T, a.E @ a.E.T, a.R1)
    P = mp_care(a.A, a.B, a.C2.T @ a.C2, a.R2, P0, dps=dps)
    Q = mp_care(a.A.T, a.C1.T, a.E @ a.E.T, a.R1, Q0, dps=dps)
    with mp.workdps(dps):
        C1, C2, R1 = (mp.matrix(np.asarray(x, float).tolist())
                      for x in (a.C1, a.C2, a.R1))
        T1 = C2 * Q * C2.T
        T2 = C1 * Q * P * Q * C1.T * mp.inverse(R1)
        return (sum(T1[i, i] for i in range(T1.rows))
                + sum(T2[i, i] for i in range(T2.rows)))
