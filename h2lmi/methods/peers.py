"""The peer protocols the paper compares against: ``li2017`` and ``qin2018``.

``li2017`` (homogeneous): Li & Duan's observer-type containment protocol
(:mod:`h2lmi.protocols.li2017`) with ``K`` an LQR gain (``A + B K``
Hurwitz), ``L = -Y C1^T R_L^{-1}`` from
``A Y + Y A^T - Y C1^T R_L^{-1} C1 Y + Q_L = 0`` and ``c = 1 / l_1``; a
design stores ``F = K`` and ``G = c L``.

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

from .._validation import as_matrix, positive_scalar
from ..errors import CertificateError
from ..evaluate.h2 import h2_cost
from ..evaluate.posteriori import a_posteriori_certificate
from ..linalg.are import control_gain, observer_gain, solve_care, solve_fare
from ..linalg.checks import Certificate, check_hurwitz
from .details import Li2017Details, Qin2018Details
from .result import Design

__all__ = ["li2017_design", "qin2018_design"]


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
    P = solve_care(ag.A, ag.B, Q_K, R_K, name="li2017: K").X
    K = control_gain(ag.B, R_K, P)
    Y = solve_fare(ag.A, ag.C1, Q_L, R_L, name="li2017: L").X
    L = observer_gain(ag.C1, R_L, Y)
    cL = c * L
    post = _posteriori(problem, K, cL, "li2017", "li2017")
    checks = post.certificate.checks + (
        check_hurwitz("A + B K Hurwitz", ag.A + ag.B @ K),
        check_hurwitz("A + c l_i L C1 Hurwitz, all modes",
                      ag.A[None] + np.asarray(gr.eigenvalues)[:, None, None]
                      * (cL @ ag.C1)[None]))
    # the paper's own protocol with the gains of this recipe
    paper_J = {"F = K, G = L": h2_cost(problem, K, L).J,
               "F = K, G = c L": h2_cost(problem, K, cL).J}
    return Design("li2017", "homogeneous", K, cL, post.gamma, "certified",
                  Certificate(checks), {"a_posteriori": post.gamma},
                  Li2017Details(K, L, c, Q_K, R_K, Q_L, R_L, paper_J),
                  protocol="li2017")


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
        P = solve_care(a.A, a.B, Qw, Rw, name=f"qin2018: {a.name}: P").X
        Qf = solve_fare(a.A, a.C1, Ww, Vw, name=f"qin2018: {a.name}: Q").X
        Fs.append(control_gain(a.B, Rw, P))
        Gs.append(observer_gain(a.C1, Vw, Qf))
    F, G = tuple(Fs), tuple(Gs)
    post = _posteriori(problem, F, G, "paper", "qin2018")
    return Design("qin2018", "heterogeneous", F, G, post.gamma, "certified",
                  post.certificate, {"a_posteriori": post.gamma},
                  Qin2018Details({k: ("callable" if callable(v) else v) for k, v in
                                  {"Q": Q, "R": R, "W": W, "V": V}.items()}))
