"""Extended-precision reference H2 costs (needs the optional ``mpmath``).

Used to arbitrate when two double-precision evaluations disagree: the
mode systems of math.md section 1 (or each follower's loop) are solved in
``dps``-digit arithmetic through their Kronecker form.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mp_loop_cost", "mp_cost"]


def _mp():
    try:
        import mpmath
    except ImportError:
        raise ImportError("h2lmi.reference needs mpmath (pip install mpmath; it "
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
        N = A.shape[0]
        A_ = mp.matrix(np.asarray(A, float).tolist())
        W = mp.matrix((np.asarray(E, float) @ np.asarray(E, float).T).tolist())
        K = mp.zeros(N * N, N * N)
        for i in range(N):
            for j in range(N):
                for k in range(N):
                    K[i * N + j, k * N + j] += A_[i, k]
                    K[i * N + j, i * N + k] += A_[j, k]
        x = mp.lu_solve(K, mp.matrix([-W[i, j] for i in range(N) for j in range(N)]))
        X = mp.matrix(N, N)
        for i in range(N):
            for j in range(N):
                X[i, j] = x[i * N + j]
        C_ = mp.matrix(np.asarray(C, float).tolist())
        Y = C_ * X * C_.T
        return sum(Y[i, i] for i in range(Y.rows))


def mp_cost(problem, F, G, *, protocol="paper", dps=40):
    """Extended-precision ``J(F, G)`` (homogeneous: by modes; heterogeneous:
    by followers with the weights ``(L1^2)_ii``). The closed loop must be
    stable (not checked). Returns a float."""
    from .posteriori import follower_systems, mode_systems

    if problem.kind == "homogeneous":
        if protocol == "li2017":
            from .peers import li2017_mode_systems
            A, E, C = li2017_mode_systems(problem, F, G)
        else:
            A, E, C = mode_systems(problem, F, G)
        C = np.broadcast_to(C, (A.shape[0],) + np.shape(C)[-2:])
        return float(sum(mp_loop_cost(A[k], E[k], C[k], dps=dps)
                         for k in range(A.shape[0])))
    w = np.asarray(problem.graph.diag_L1_squared)
    return float(sum(w[i] * mp_loop_cost(A, E, C, dps=dps)
                     for i, (A, E, C) in enumerate(follower_systems(problem, F, G))))
