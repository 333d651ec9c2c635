"""The peer protocols the paper compares against: ``li2017`` and ``qin2018``.

``li2017`` (homogeneous; Li & Duan, *Cooperative Control of Multi-Agent
Systems*, observer-type containment protocol)::

    v_i' = (A + B K) v_i + c L sum_j a_ij [C1 (v_i - v_j) - (y_i - y_j)]
    u_i  = K v_i                      (leaders carry no observer state)

with ``K`` an LQR gain (``A + B K`` Hurwitz), ``L = -Y C1^T R_L^{-1}`` from
``A Y + Y A^T - Y C1^T R_L^{-1} C1 Y + Q_L = 0`` and ``c = 1 / l_1``. In
the error coordinates ``xi_x = (L1 x) + (L2 x_l)`` the closed loop is

    xi_x' = (I (x) A) xi_x + (L1 (x) B K) v + (L1 (x) E) d
    v'    = (I (x) (A + B K) + c L1 (x) L C1) v - c (I (x) L C1) xi_x
            - c (L1 (x) L D1) d
    eps   = (I (x) C2) xi_x + (L1 (x) D2 K) v,

which splits by the eigenvalues ``l_i`` of ``L1`` into ``M`` mode systems
``[[A, l B K], [-cL C1, A + B K + l cL C1]]`` with input
``[l E; -l cL D1]`` and output ``[C2, l D2 K]``; only ``K`` and ``cL = c L``
enter, so a ``li2017`` design stores ``F = K`` and ``G = c L``.

``qin2018`` (heterogeneous; Qin et al. 2018) uses the paper's own protocol
structure (heter_dynamicprotocol) with the peer's gain choice: Riccati
gains with identity weights, ``F_i = -R^{-1} B_i^T P_i`` and
``G_i = -Q_i C1_i^T V^{-1}``.

The paper does not state the peers' gain parameters; every weight is a
parameter here, and ``benchmarks/peer_search.py`` searches the natural
choices for the printed ``||T||`` values.
"""

from __future__ import annotations

import numpy as np

from ._validation import as_matrix, positive_scalar
from .are import control_are, filter_are
from .checks import Certificate, check_hurwitz
from .design import Design
from .errors import ShapeError
from .h2 import stack_cost

__all__ = ["li2017_mode_systems", "li2017_error_system", "li2017_cost",
           "li2017_design", "qin2018_design"]


def _gains(problem, K, cL):
    ag = problem.agent
    K = np.asarray(K, float)
    cL = np.asarray(cL, float)
    if K.shape != (ag.m, ag.n) or cL.shape != (ag.n, ag.r):
        raise ShapeError(f"li2017 gains need K of shape {(ag.m, ag.n)} and c L "
                         f"of shape {(ag.n, ag.r)}, got {K.shape} and {cL.shape}")
    return K, cL


def li2017_mode_systems(problem, K, cL):
    """Mode systems of the ``li2017`` error system (module docstring).

    Returns
    -------
    A : (M, 2n, 2n), E : (M, 2n, q), C : (M, p, 2n)
    """
    ag = problem.agent
    K, cL = _gains(problem, K, cL)
    lam = np.asarray(problem.graph.eigenvalues)[:, None, None]
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    n, M = ag.n, lam.shape[0]
    Am = np.empty((M, 2 * n, 2 * n))
    Am[:, :n, :n] = A
    Am[:, :n, n:] = lam * (B @ K)
    Am[:, n:, :n] = -(cL @ C1)
    Am[:, n:, n:] = A + B @ K + lam * (cL @ C1)
    Em = np.concatenate([lam * E, -lam * (cL @ D1)], axis=1)
    Cm = np.concatenate([np.broadcast_to(C2, (M,) + C2.shape), lam * (D2 @ K)],
                        axis=2)
    return Am, Em, Cm


def li2017_error_system(problem, K, cL):
    """``(A_o, E_o, C_o)`` of the full ``li2017`` error system (``2 M n``
    states, module docstring)."""
    ag = problem.agent
    K, cL = _gains(problem, K, cL)
    L1 = problem.graph.L1_dense()
    I = np.eye(L1.shape[0])
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    Ao = np.block([[np.kron(I, A), np.kron(L1, B @ K)],
                   [-np.kron(I, cL @ C1),
                    np.kron(I, A + B @ K) + np.kron(L1, cL @ C1)]])
    Eo = np.vstack([np.kron(L1, E), -np.kron(L1, cL @ D1)])
    Co = np.hstack([np.kron(I, C2), np.kron(L1, D2 @ K)])
    return Ao, Eo, Co


def li2017_cost(problem, K, cL, *, method="structured"):
    """Exact H2 cost of the ``li2017`` protocol.

    ``method="structured"`` sums the mode systems; ``"full"`` takes the
    ``2 M n``-state error system through python-control.
    """
    if problem.kind != "homogeneous":
        raise ShapeError("li2017 is a homogeneous protocol")
    if method == "structured":
        return stack_cost(*li2017_mode_systems(problem, K, cL))
    if method == "full":
        from .fullsystem import system_h2
        return system_h2(*li2017_error_system(problem, K, cL))
    raise ValueError(f"unknown method {method!r}")


def _weight(name, value, default, agent):
    """A weight: None (identity), a positive scalar (times identity), a
    matrix, or a callable ``value(agent) -> matrix`` (per-follower weights
    such as ``lambda a: a.C2.T @ a.C2``)."""
    if value is None:
        return default
    if callable(value):
        value = value(agent)
    if np.isscalar(value):
        return positive_scalar(name, value) * np.eye(default.shape[0])
    return as_matrix(name, value, rows=default.shape[0], cols=default.shape[0])


def _posteriori(problem, F, G, protocol, method):
    from .errors import CertificateError
    from .posteriori import a_posteriori_certificate
    try:
        return a_posteriori_certificate(problem, F, G, protocol=protocol)
    except CertificateError as exc:
        raise CertificateError(f"{method}: {exc}") from None


def li2017_design(problem, *, c=None, Q_K=None, R_K=None, Q_L=None, R_L=None):
    """Method ``li2017``: Li & Duan's observer-type containment protocol.

    Parameters
    ----------
    problem : HomogeneousProblem
    c : float, optional
        Coupling gain (default ``1 / l_1``; the protocol is stable for
        ``c >= 1 / (2 l_1)``).
    Q_K, R_K : float, array or callable, optional
        LQR weights for ``K`` (default identities; a scalar multiplies the
        identity; a callable receives the agent).
    Q_L, R_L : float, array or callable, optional
        Weights of the observer Riccati equation for ``L`` (default
        identities).

    Returns
    -------
    Design
        ``protocol = "li2017"``, ``F = K``, ``G = c L``; ``gamma`` is the
        a-posteriori certificate of the resulting loop (certified);
        ``data`` holds ``K, L, c``, the weights, and ``paper_protocol_J``:
        the exact cost of the paper's protocol (containment_dynamicprotocol)
        with these gains (``F = K`` and ``G = L`` or ``c L``; ``inf`` when
        that loop is unstable).
    """
    ag, gr = problem.agent, problem.graph
    n, m, r = ag.n, ag.m, ag.r
    c = 1.0 / gr.lambda_min if c is None else positive_scalar("c", c)
    Q_K = _weight("Q_K", Q_K, np.eye(n), ag)
    R_K = _weight("R_K", R_K, np.eye(m), ag)
    Q_L = _weight("Q_L", Q_L, np.eye(n), ag)
    R_L = _weight("R_L", R_L, np.eye(r), ag)
    P = control_are(ag.A, ag.B, Q_K, R_K, name="li2017: K")
    K = -np.linalg.solve(R_K, ag.B.T @ P)
    Y = filter_are(ag.A, ag.C1, Q_L, R_L, name="li2017: L")
    L = -Y @ ag.C1.T @ np.linalg.inv(R_L)
    cL = c * L
    post = _posteriori(problem, K, cL, "li2017", "li2017")
    checks = post.certificate.checks + (
        check_hurwitz("A + B K Hurwitz", ag.A + ag.B @ K),
        check_hurwitz("A + c l_i L C1 Hurwitz, all modes",
                      ag.A[None] + np.asarray(gr.eigenvalues)[:, None, None]
                      * (cL @ ag.C1)[None]))
    # the paper's own protocol with the gains of this recipe
    from .h2 import h2_cost
    paper_J = {"F = K, G = L": h2_cost(problem, K, L).J,
               "F = K, G = c L": h2_cost(problem, K, cL).J}
    return Design("li2017", "homogeneous", K, cL, post.gamma, "certified",
                  Certificate(checks), {"a_posteriori": post.gamma},
                  {"K": K, "L": L, "c": c, "Q_K": Q_K, "R_K": R_K, "Q_L": Q_L,
                   "R_L": R_L, "paper_protocol_J": paper_J}, protocol="li2017")


def qin2018_design(problem, *, Q=None, R=None, W=None, V=None):
    """Method ``qin2018``: the paper's heterogeneous protocol with Qin et
    al.'s gain choice (Riccati gains with identity weights by default).

    ``F_i = -R^{-1} B_i^T P_i`` with
    ``A_i^T P_i + P_i A_i - P_i B_i R^{-1} B_i^T P_i + Q = 0`` and
    ``G_i = -Q_i C1_i^T V^{-1}`` with
    ``A_i Q_i + Q_i A_i^T - Q_i C1_i^T V^{-1} C1_i Q_i + W = 0``; scalar
    weights multiply identities of each follower's size, and a callable
    weight receives each follower (e.g. ``Q=lambda a: a.C2.T @ a.C2``).

    Returns
    -------
    Design
        ``gamma`` is the a-posteriori certificate (certified).
    """
    Fs, Gs = [], []
    for a in problem.followers:
        Qw = _weight("Q", Q, np.eye(a.n), a)
        Rw = _weight("R", R, np.eye(a.m), a)
        Ww = _weight("W", W, np.eye(a.n), a)
        Vw = _weight("V", V, np.eye(a.r), a)
        P = control_are(a.A, a.B, Qw, Rw, name=f"qin2018: {a.name}: P")
        Qf = filter_are(a.A, a.C1, Ww, Vw, name=f"qin2018: {a.name}: Q")
        Fs.append(-np.linalg.solve(Rw, a.B.T @ P))
        Gs.append(-Qf @ a.C1.T @ np.linalg.inv(Vw))
    F, G = tuple(Fs), tuple(Gs)
    post = _posteriori(problem, F, G, "paper", "qin2018")
    return Design("qin2018", "heterogeneous", F, G, post.gamma, "certified",
                  post.certificate, {"a_posteriori": post.gamma},
                  {"weights": {k: ("callable" if callable(v) else v) for k, v in
                               {"Q": Q, "R": R, "W": W, "V": V}.items()}})
