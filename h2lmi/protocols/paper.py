"""The paper's observer-based protocols.

Homogeneous (containment_dynamicprotocol): follower ``i`` runs an observer
``w_i`` driven by the relative measurements of its neighbours and applies
``u_i = F w_i``; with ``L1 = U diag(l_i) U^T`` the error system
(compact_containment_dynamic) is orthogonally equivalent to ``M`` mode
systems (docs/theory.md section 1)::

    [xi_x; xi_w]' = [[A, B F], [-l G C1, A + G C1 + l B F]] [xi_x; xi_w]
                    + [l E; -l^2 G D1] d,       z = [C2, D2 F] [xi_x; xi_w].

Heterogeneous (heter_dynamicprotocol): the cost is a weighted sum of each
follower's own observer loop ``[[A_i, B_i F_i], [-G_i C1_i, A_i + B_i F_i +
G_i C1_i]]`` with weights ``(L1^2)_ii`` (docs/theory.md section 4).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .._validation import as_matrix
from ..linalg.checks import STABILITY_RTOL, hurwitz, hurwitz_margin, spectral_abscissa
from ..linalg.doubledouble import DD
from ..linalg.doubledouble import kron as dd_kron
from .base import ClosedLoop, LocalController, Protocol, observer_loop, require_leaders

__all__ = ["PAPER", "mode_systems", "modes_hurwitz", "follower_systems", "error_system",
           "homogeneous_error_system", "heterogeneous_error_system", "closed_loop",
           "controllers"]


def mode_systems(problem, F, G):
    """The ``M`` mode systems of docs/theory.md section 1 as stacked arrays.

    ``F`` and ``G`` may carry a leading batch axis (``(S, m, n)``,
    ``(S, n, r)``: several gain pairs at once); every array returned then
    has it too, and each pair's matrices are the same numbers as its own
    call's.

    Returns
    -------
    A : (M, 2n, 2n), E : (M, 2n, q), C : (p, 2n)
        Mode ``i`` is ``x' = A_i x + E_i d``, ``z = C x`` with eigenvalue
        ``l_i`` of ``L1`` (in ascending order).
    """
    ag = problem.agent
    lam = np.asarray(problem.graph.eigenvalues)[:, None, None]
    F, G = np.asarray(F, float), np.asarray(G, float)
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    n = ag.n
    M = lam.shape[0]
    batch = F.shape[:-2]
    BF, GC = (B @ F)[..., None, :, :], (G @ C1)[..., None, :, :]
    Am = np.empty(batch + (M, 2 * n, 2 * n))
    Am[..., :n, :n] = A
    Am[..., :n, n:] = BF
    Am[..., n:, :n] = -lam * GC
    Am[..., n:, n:] = A + GC + lam * BF
    Em = np.concatenate([np.broadcast_to(lam * E, batch + (M,) + E.shape),
                         -lam**2 * (G @ D1)[..., None, :, :]], axis=-2)
    Cm = np.concatenate([np.broadcast_to(C2, batch + C2.shape), D2 @ F], axis=-1)
    return Am, Em, Cm


#: :func:`modes_hurwitz` decides from the triangular blocks unless the
#: spectral abscissa is within this times ``1 + ||A_i||_F`` of the Hurwitz
#: threshold; there it asks the ``2n x 2n`` matrix itself.
BLOCK_DECISION_BAND = 1e-8


def modes_hurwitz(problem, F, G, A_modes):
    """Which mode matrices ``A_modes`` (of :func:`mode_systems` for the
    gains ``F``, ``G``, batched alike) are Hurwitz, by the rule of
    :func:`h2lmi.linalg.checks.hurwitz`, from ``n x n`` eigenvalue problems.

    In the coordinates ``(l x, l x - w)`` each mode system is block
    triangular (docs/theory.md section 1), so its eigenvalues are those of
    ``A + G C1`` (once per gain pair) and of ``A + l_i B F``, faster than
    the ``2n x 2n`` eigenvalues (benchmarks/certified_time.py). Where the
    abscissa so found is within :data:`BLOCK_DECISION_BAND` (relative) of the threshold
    ``-STABILITY_RTOL (1 + ||A_i||_F)``, the ``2n x 2n`` matrix decides, as
    :func:`~h2lmi.linalg.checks.hurwitz` of ``A_modes`` would: the two can
    differ only by the rounding of the eigenvalues, and this keeps every
    decision the full test's but where that rounding exceeds the band.

    Returns
    -------
    (..., M) bool ndarray
    """
    ag = problem.agent
    lam = np.asarray(problem.graph.eigenvalues, dtype=float)[:, None, None]
    F, G = np.asarray(F, float), np.asarray(G, float)
    Ae = ag.A + G @ ag.C1                                  # (..., n, n)
    Ac = ag.A + lam * (ag.B @ F)[..., None, :, :]          # (..., M, n, n)
    alpha = np.maximum(spectral_abscissa(Ac), spectral_abscissa(Ae)[..., None])
    margin = hurwitz_margin(A_modes)
    stable = alpha < -margin
    unsure = np.abs(alpha + margin) <= BLOCK_DECISION_BAND / STABILITY_RTOL * margin
    if unsure.any():
        stable[unsure] = hurwitz(A_modes[unsure])
    return stable


def follower_systems(problem, F, G):
    """Each follower's observer loop (decoupled_containment_dynamic).

    Returns
    -------
    list of (A_i, E_i, C_i)
    """
    out = []
    for a, f, g in zip(problem.followers, F, G):
        f, g = np.asarray(f, float), np.asarray(g, float)
        out.append((np.block([[a.A, a.B @ f], [-g @ a.C1, a.A + a.B @ f + g @ a.C1]]),
                    np.vstack([a.E, -g @ a.D1]), np.hstack([a.C2, a.D2 @ f])))
    return out


def homogeneous_error_system(problem, F, G, *, double_double=False):
    """Matrices ``(A_o, E_o, C_o)`` of (compact_containment_dynamic).

    States ``(xi_x, xi_w)`` of size ``2 M n``, input ``d`` of size ``M q``,
    output ``eps`` of size ``M p``. With ``double_double`` every product is
    formed in double-double from the exact double data
    (:class:`h2lmi.linalg.doubledouble.DD` matrices, for refinement).
    """
    ag = problem.agent
    conv, kron, block = ((DD.of, dd_kron, DD.block) if double_double
                         else (lambda x: np.asarray(x, float), np.kron, np.block))
    L1 = conv(problem.graph.L1_dense())
    I = np.eye(L1.shape[0])
    A, B, E, C1, D1, C2, D2, F, G = (conv(x) for x in (
        ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2, F, G))
    BF, GC = B @ F, G @ C1
    Ao = block([[kron(I, A), kron(I, BF)],
                [-kron(L1, GC), kron(I, A + GC) + kron(L1, BF)]])
    Eo = block([[kron(L1, E)], [-kron(L1 @ L1, G @ D1)]])
    Co = block([[kron(I, C2), kron(I, D2 @ F)]])
    return Ao, Eo, Co


def heterogeneous_error_system(problem, F, G):
    """Matrices ``(A_o, E_o, C_o)`` of (compact_heter_containment).

    States ``(e, delta, xi)``; ``A, B, C1, C2, D1, D2, E, F, G, Pi`` are the
    block-diagonal stacks over the followers.
    """
    st = problem.stacked()
    A, B, C1, D1, C2, D2, E, Pi = (st[k] for k in ("A", "B", "C1", "D1", "C2", "D2",
                                                   "E", "Pi"))
    Fb = sla.block_diag(*[np.asarray(f, float) for f in F])
    Gb = sla.block_diag(*[np.asarray(g, float) for g in G])
    S, R = problem.leader.S, problem.leader.R
    L1 = problem.graph.L1_dense()
    M = L1.shape[0]
    nx, nv = A.shape[0], M * S.shape[0]
    p = R.shape[0]
    Z = np.zeros
    Ao = np.block([
        [A + Gb @ C1, Z((nx, nx)), Z((nx, nv))],
        [-B @ Fb, A + B @ Fb, Pi],
        [Z((nv, nx)), Z((nv, nx)),
         np.kron(np.eye(M), S) - np.kron(L1, np.eye(S.shape[0]))],
    ])
    Eo = np.vstack([E + Gb @ D1, E, Z((nv, E.shape[1]))])
    Lp = np.kron(L1, np.eye(p))
    Co = np.hstack([-Lp @ D2 @ Fb, Lp @ (C2 + D2 @ Fb), np.kron(np.eye(M), R)])
    return Ao, Eo, Co


def error_system(problem, F, G):
    """``(A_o, E_o, C_o, keep)``: the full error system of either kind.

    For heterogeneous problems the ``xi`` block of (compact_heter_containment)
    receives no disturbance and nothing from ``(e, delta)``: only the first
    ``keep`` states (``e, delta``) carry the impulse response. The ``xi``
    block still enters the stability test.
    """
    if problem.kind == "homogeneous":
        Ao, Eo, Co = homogeneous_error_system(problem, F, G)
        return Ao, Eo, Co, Ao.shape[0]
    Ao, Eo, Co = heterogeneous_error_system(problem, F, G)
    keep = 2 * sum(a.n for a in problem.followers)
    assert not np.any(Eo[keep:]) and not np.any(Ao[keep:, :keep])
    return Ao, Eo, Co, keep


def _heterogeneous_loop(problem, F, G, E):
    g = problem.graph
    L1, L2 = g.L1_dense(), g.L2.toarray()
    M, K = g.n_followers, g.n_leaders
    kron, Z = np.kron, np.zeros
    fol = problem.followers
    S, R = problem.leader.S, problem.leader.R
    nl, p = S.shape[0], R.shape[0]
    bd = lambda mats: sla.block_diag(*mats)  # noqa: E731
    st = problem.stacked()
    A, B, C1, D1, C2, D2, Pi, Gam = (st[k] for k in (
        "A", "B", "C1", "D1", "C2", "D2", "Pi", "Gamma"))
    if E is None:
        Ed = st["E"]
    else:
        Es = E if isinstance(E, (tuple, list)) else (E,) * M
        Ed = bd([as_matrix(f"E[{i}]", e, rows=f.n, cols=f.q) for i, (e, f) in
                 enumerate(zip(Es, fol))])
    Fb = bd([np.asarray(f, float) for f in F])
    Gb = bd([np.asarray(x, float) for x in G])
    nx, nv = A.shape[0], M * nl
    IM, IK = np.eye(M), np.eye(K)
    # u = F w + (Gamma - F Pi) v
    Bu_w, Bu_v = B @ Fb, B @ (Gam - Fb @ Pi)
    Acl = np.block([
        [A, Bu_w, Bu_v, Z((nx, K * nl))],
        [-Gb @ C1, A + Bu_w + Gb @ C1, Bu_v, Z((nx, K * nl))],
        [Z((nv, 2 * nx)), kron(IM, S) - kron(L1, np.eye(nl)),
         -kron(L2, np.eye(nl))],
        [Z((K * nl, 2 * nx + nv)), kron(IK, S)]])
    Ecl = np.vstack([Ed, -Gb @ D1, Z((nv + K * nl, Ed.shape[1]))])
    N = Acl.shape[0]
    zf = np.hstack([C2, D2 @ Fb, D2 @ (Gam - Fb @ Pi), Z((M * p, K * nl))])
    zl = np.hstack([Z((K * p, 2 * nx + nv)), kron(IK, R)])
    blocks = {"x_f": slice(0, nx), "w_f": slice(nx, 2 * nx),
              "v_f": slice(2 * nx, 2 * nx + nv), "x_l": slice(2 * nx + nv, N)}
    eps = kron(L1, np.eye(p)) @ zf + kron(L2, np.eye(p)) @ zl
    return ClosedLoop(Acl, Ecl, blocks, {"z_f": zf, "z_l": zl, "eps": eps}, M, K)


def closed_loop(problem, F, G, E=None):
    """The closed loop in original coordinates.

    Homogeneous: states ``(x_f, w_f, x_l)`` of (containment_followersdynamic),
    (containment_dynamicprotocol_compact) and the leaders. Heterogeneous:
    ``(x_f, w_f, v_f, x_l)`` of (hcompact_systems) and
    (heter_dynamicprotocol_compact). Outputs ``z_f``, ``z_l`` and ``eps``;
    ``E`` replaces the disturbance matrix.
    """
    require_leaders(problem)
    if problem.kind == "heterogeneous":
        return _heterogeneous_loop(problem, F, G, E)
    a = problem.agent
    Ed = a.E if E is None else as_matrix("E", E, rows=a.n, cols=a.q)
    F, G = np.asarray(F, float), np.asarray(G, float)
    L1 = problem.graph.L1_dense()
    IM = np.eye(L1.shape[0])
    Aw = np.kron(IM, a.A + G @ a.C1) + np.kron(L1, a.B @ F)
    return observer_loop(problem, F, Aw, G, Ed)


def controllers(problem, F, G):
    """Each follower's protocol as a :class:`~h2lmi.protocols.base.LocalController`.

    Homogeneous (containment_dynamicprotocol): state ``w_i``, inputs
    ``zeta_i = sum_j a_ij (y_i - y_j)`` (relative measurements, leaders
    included) and ``psi_i = sum_{j in F} a_ij (w_i - w_j) + sum_{j in L}
    a_ij w_i`` (relative protocol states)::

        w_i' = (A + G C1) w_i - G zeta_i + B F psi_i,   u_i = F w_i.

    Heterogeneous (heter_dynamicprotocol): states ``(w_i, v_i)``, inputs the
    follower's own measurement ``y_i`` and ``rho_i = sum_{j in F} a_ij (v_j -
    v_i) + sum_{j in L} a_ij (x_j - v_i)`` (relative reference states)::

        w_i' = (A_i + B_i F_i + G_i C1_i) w_i + B_i (Gamma_i - F_i Pi_i) v_i - G_i y_i
        v_i' = S v_i + rho_i
        u_i  = F_i w_i + (Gamma_i - F_i Pi_i) v_i.
    """
    M = problem.n_followers
    if problem.kind == "homogeneous":
        a = problem.agent
        F, G = np.asarray(F, float), np.asarray(G, float)
        Ac, Bc = a.A + G @ a.C1, np.hstack([-G, a.B @ F])
        return tuple(LocalController(Ac, Bc, F, np.zeros((a.m, a.r + a.n)),
                                     states=(("w", a.n),),
                                     inputs=(("zeta", a.r), ("psi", a.n)),
                                     follower=i + 1) for i in range(M))
    S = problem.leader.S
    nl = S.shape[0]
    out = []
    for i, (f, Fi, Gi) in enumerate(zip(problem.followers, F, G)):
        Fi, Gi = np.asarray(Fi, float), np.asarray(Gi, float)
        Pi, Gam = problem.regulation[i]
        ff = Gam - Fi @ Pi
        A = np.block([[f.A + f.B @ Fi + Gi @ f.C1, f.B @ ff],
                      [np.zeros((nl, f.n)), S]])
        B = np.block([[-Gi, np.zeros((f.n, nl))],
                      [np.zeros((nl, f.r)), np.eye(nl)]])
        out.append(LocalController(A, B, np.hstack([Fi, ff]),
                                   np.zeros((f.m, f.r + nl)),
                                   states=(("w", f.n), ("v", nl)),
                                   inputs=(("y", f.r), ("rho", nl)), follower=i + 1))
    return tuple(out)


PAPER = Protocol(
    "paper", ("homogeneous", "heterogeneous"),
    "the paper's observer-based protocols (containment_dynamicprotocol, "
    "heter_dynamicprotocol)",
    mode_systems=mode_systems, error_system=error_system,
    closed_loop=closed_loop, controllers=controllers,
    follower_systems=follower_systems, observer_form=True)
