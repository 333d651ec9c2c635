"""The Kalman route of method ``certified``: the valid reduction's exact value
as a function of ``F`` for the Kalman-type ``G`` (docs/theory.md section 2),
minimised over ``F`` on nodes of the spectrum."""

from __future__ import annotations

import numpy as np

from ..errors import (
    CertificateError,
    RiccatiError,
)
from ..evaluate.enclosure import spectra_of
from ..linalg.are import control_gain, observer_gain, solve_care, solve_fare
from ..linalg.checks import first_unstable
from ..linalg.lyap import solve_lyapunov_batched
from .bfgs import bfgs

__all__ = ["ETA_LADDER", "regularised_kalman_gain", "spectral_nodes",
           "reduction_cost", "optimise_reduction", "KALMAN_GAIN_CAP", "kalman_gains"]


#: Filter regularisations tried, relative to max(||E E^T||, ||A|| ||Q0||).
ETA_LADDER = (1e-9, 1e-7, 1e-5, 1e-3)


def regularised_kalman_gain(agent, eta_rel):
    """``(G, Qe)`` of the filter Riccati equation with ``E E^T + eta I``."""
    EE = agent.E @ agent.E.T
    base = max(np.linalg.norm(EE, 2), 1e-300)
    try:
        Q0 = solve_fare(agent.A, agent.C1, EE, agent.R1, name="Q0").X
        base = max(base, np.linalg.norm(agent.A, 2) * np.linalg.norm(Q0, 2))
    except RiccatiError:
        pass
    eta = eta_rel * base
    Qe = solve_fare(agent.A, agent.C1, EE + eta * np.eye(agent.n), agent.R1,
                    name="Qt").X
    G = observer_gain(agent.C1, agent.R1, Qe)
    return G, Qe


def spectral_nodes(spectrum):
    """Nodes and weights standing for the eigenvalues of ``L1`` in the
    reduction's cost: all eigenvalues (weight 1) when known, otherwise the
    two-node Gauss rule of the moments (exact for polynomials of degree 3
    in ``l``) plus ``l_1`` and ``l_M`` with zero weight (so stability is
    enforced at the ends)."""
    if spectrum.eigenvalues is not None:
        lam = np.asarray(spectrum.eigenvalues, float)
        return lam, np.ones_like(lam)
    m = np.asarray(spectrum.moments[:4], float)
    s = spectrum.lambda_max
    mu = m / s ** np.arange(4)                    # moments of t = l / l_M
    a0 = mu[1] / mu[0]
    b1 = max(mu[2] / mu[0] - a0**2, 0.0)
    if b1 <= 1e-14 * a0**2:
        nodes, weights = np.array([a0]), np.array([mu[0]])
    else:
        a1 = (mu[3] - 2 * a0 * mu[2] + a0**2 * mu[1]) / (mu[0] * b1)
        J = np.array([[a0, np.sqrt(b1)], [np.sqrt(b1), a1]])
        nodes, V = np.linalg.eigh(J)
        weights = mu[0] * V[0] ** 2
    nodes = np.concatenate([nodes * s, [spectrum.lambda_min, spectrum.lambda_max]])
    return nodes, np.concatenate([weights, [0.0, 0.0]])


def reduction_cost(agent, gain_weight, F, lam, w):
    """``f(F) = sum_i w_i l_i^4 tr(W P_i)`` (``W = gain_weight``, the
    observer gain's ``G R1 G^T``) and its gradient.

    ``P_i`` solves ``(A + l_i B F)^T P + P (A + l_i B F) + C2^T C2 / l_i^2 +
    F^T R2 F = 0``; ``inf`` (and ``None``) when some ``A + l_i B F`` is not
    Hurwitz."""
    A, B, C2, R2 = agent.A, agent.B, agent.C2, agent.R2
    Ai = A[None] + lam[:, None, None] * (B @ F)[None]
    if first_unstable(Ai) is not None:
        return np.inf, None
    Wp = (C2.T @ C2)[None] / lam[:, None, None] ** 2 + (F.T @ R2 @ F)[None]
    P = solve_lyapunov_batched(np.swapaxes(Ai, 1, 2), Wp)
    X = solve_lyapunov_batched(Ai, np.broadcast_to(gain_weight, Ai.shape))
    c = w * lam**4
    f = float(c @ np.einsum("ij,kji->k", gain_weight, P))
    PX = P @ X
    grad = (2 * np.einsum("k,kij->ij", c * lam, B.T[None] @ PX)
            + 2 * np.einsum("k,kij->ij", c, (R2 @ F)[None] @ X))
    return f, grad


def optimise_reduction(agent, gain_weight, node_sets, *, gain_cap=1e4, maxiter=500):
    """``F`` minimising the sum over ``node_sets`` (``(l, w)`` pairs) of the
    reduction's cost, by BFGS from ``F = -R2^-1 B^T P0 / ell`` for several
    ``ell`` (``P0`` the control Riccati solution); returns ``(F, f, info)``."""

    m, n = agent.m, agent.n

    def fg(x):
        F = x.reshape(m, n)
        tot, grad = 0.0, np.zeros((m, n))
        for lam, w in node_sets:
            f, g = reduction_cost(agent, gain_weight, F, lam, w)
            if not np.isfinite(f):
                return np.inf, None
            tot, grad = tot + f, grad + g
        return tot, grad.ravel()

    P0 = solve_care(agent.A, agent.B, agent.C2.T @ agent.C2 + 1e-12 * np.eye(n)
                     * max(np.linalg.norm(agent.C2, 2) ** 2, 1e-300), agent.R2,
                     name="P0").X
    F0 = control_gain(agent.B, agent.R2, P0)
    lam_all = np.concatenate([lam[w > 0] if np.any(w > 0) else lam
                              for lam, w in node_sets])
    ells = sorted(set(np.geomspace(lam_all.min(), lam_all.max(), 5).tolist()
                      + [float(np.sqrt(np.mean(lam_all**2)))]))
    starts = []
    for ell in ells:
        x0 = (F0 / ell).ravel()
        f0 = fg(x0)[0]
        if np.isfinite(f0) and np.linalg.norm(x0) <= gain_cap:
            starts.append((f0, ell, x0))
    if not starts:
        raise CertificateError("certified: no stabilizing start F = -R2^-1 B^T "
                               "P0 / l for the reduction")
    starts.sort(key=lambda s: s[0])
    best = None
    for _, ell, x0 in starts[:2]:
        res = bfgs(fg, x0, cap=gain_cap, norms=lambda x: (np.linalg.norm(x),),
                   maxiter=maxiter, ftol=1e-13, gtol=1e-10, line_search="halve")
        if best is None or res["f"] < best[1]["f"]:
            best = (ell, res)
    ell, res = best
    return res["x"].reshape(m, n), res["f"], {
        "iterations": res["iterations"], "stop_reason": res["stop_reason"],
        "start_ell": ell, "history": res["history"]}


#: Gain cap of the reduction's optimisation of F (Kalman route).
KALMAN_GAIN_CAP = 1e4


def kalman_gains(problem):
    """The Kalman route's gains without their certificate: ``G`` of the
    (least regularised solvable) filter Riccati equation and ``F``
    minimising the reduction's exact cost over the eigenvalues of ``L1``
    (the gains ``certified`` starts from; a cheap start for ``descent``).

    Raises
    ------
    CertificateError or RiccatiError
        No filter regularisation of :data:`ETA_LADDER` gives a stabilizing
        ``F``.
    """

    agent = problem.agent
    node_sets = [spectral_nodes(s) for s in spectra_of(problem, None)]
    last = None
    for eta_rel in ETA_LADDER:
        try:
            G, _ = regularised_kalman_gain(agent, eta_rel)
            gain_weight = (G @ agent.R1 @ G.T + (G @ agent.R1 @ G.T).T) / 2
            F, _, _ = optimise_reduction(agent, gain_weight, node_sets,
                                         gain_cap=KALMAN_GAIN_CAP)
            return F, G
        except (CertificateError, RiccatiError) as exc:
            last = exc
    raise last
