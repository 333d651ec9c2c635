"""Fast ``J(F, G)`` and its gradient for an optimiser (homogeneous problems).

Every mode of the paper's protocol is an observer loop (docs/theory.md
section 1; cost ``l_i^4`` times that loop's), written here, as in
:mod:`h2lmi.evaluate.loops`, in the coordinates ``(v, e)`` = (controller
state, observer error):

    v' = Ac_i v + Kv e + Ev d,    Ac_i = A + l_i B F,  Kv = -G C1,  Ev = -G D1
    e' = Ae e + E2 d,             Ae = A + G C1,       E2 = E + G D1
    z  = Cv_i v + Ce_i e,         Cv_i = C2 / l_i + D2 F,  Ce_i = C2 / l_i

so its controllability Gramian ``X`` and observability Gramian ``Y`` are
three ``n x n`` Sylvester solves each, in block order, and every one of
them has the coefficients ``Ac_i`` and ``Ae``. With the eigen-decompositions
``Ac_i = V_i diag(a_i) V_i^{-1}`` and ``Ae = U diag(s) U^{-1}`` each
Sylvester solve is an elementwise division: no ``2n x 2n`` Kronecker system
is formed. Several gain pairs are evaluated at once (a leading batch axis:
the starts of ``descent`` advance in lockstep), because for the small loops
of this field the cost of numpy calls, not of arithmetic, dominates. A
pair's numbers in a batch can differ in the last bit from the same pair
alone (the batched LAPACK calls, e.g. the inverse of the eigenvector
matrices; benchmarks/descent_time.py ``--limits`` counts them).

Why these coordinates: in the coordinates ``(v + e, e)`` (the tracking
error and the observer error) the output matrices of a high-gain loop
are both of the size of ``D2 F`` and the cost's three parts cancel: the
value was then off by more than the decrease a step is asked for, and the
searches stalled at points that moved with the last bit
(benchmarks/kernel_spread.py).

This is what ``descent`` optimises on. It is not a certified evaluation:
its accuracy is that of the eigenvectors (``cond(V) * eps``), so gains whose
eigenvector matrices are worse conditioned than :data:`COND_LIMIT` are
flagged (``ok`` False) and the caller uses the Kronecker evaluation
(:func:`h2lmi.evaluate.kron.cost_and_gradient`). The design's reported
``J`` and its certificate are always recomputed by :mod:`h2lmi.evaluate.h2`
and :mod:`h2lmi.evaluate.posteriori` (tests/test_descent.py compares the
two evaluations; benchmarks/descent_time.py times them).

The gradient is Levine-Athans' ``dJ = <2 Y X, dA> + <2 Y E, dE> + <2 C X,
dC>`` written out in these blocks: with ``dAc = l B dF``, ``dKv = -dG C1``,
``dAe = dG C1``, ``dEv = -dG D1``, ``dE2 = dG D1`` and ``dCv = D2 dF``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CascadeModes", "COND_LIMIT"]

#: Largest ``||V||_1 ||V^{-1}||_1`` of an eigenvector matrix trusted here.
COND_LIMIT = 1e8


def _T(X):
    return np.swapaxes(X, -1, -2)


def _sylvester(left, right, W):
    """``X`` with ``S X + X T + W = 0`` for ``S = Vl diag(a) Vli`` and
    ``T = Vr diag(b) Vri`` given as ``left = (Vl, Vli, a)``, ``right =
    (Vr, Vri, b)``: ``X = Vl Z Vri``, ``Z = -(Vli W Vr) / (a_i + b_j)``.
    Real part (the exact solution is real for real data)."""
    Vl, Vli, a = left
    Vr, Vri, b = right
    Z = (Vli @ W @ Vr) / -(a[..., :, None] + b[..., None, :])
    return (Vl @ Z @ Vri).real


def _sym(X):
    return (X + _T(X)) / 2


class CascadeModes:
    """The mode loops of one or several gain pairs ``(F, G)``: stability,
    ``J`` and, on demand, the gradient.

    Parameters
    ----------
    problem : HomogeneousProblem
    F : (m, n) or (S, m, n) ndarray
    G : (n, r) or (S, n, r) ndarray

    Attributes
    ----------
    stable : bool or (S,) bool ndarray
        ``Ae`` and every ``Ac_i`` Hurwitz (from the eigenvalues computed here).
    ok : bool or (S,) bool ndarray
        Stable and every eigenvector matrix better conditioned than
        :data:`COND_LIMIT`. :meth:`cost` and :meth:`gradient` need all
        entries ok: :meth:`take` the ok ones first.
    """

    def __init__(self, problem, F, G):
        F, G = np.asarray(F, float), np.asarray(G, float)
        self._single = F.ndim == 2
        if self._single:
            F, G = F[None], G[None]
        ag = problem.agent
        self._ag = ag
        self._F, self._G = F, G
        lam = np.asarray(problem.graph.eigenvalues, dtype=float)
        self._l = lam[:, None, None]
        BF = ag.B @ F                                    # (S, n, n)
        Ae = ag.A + G @ ag.C1                            # (S, n, n)
        Ac = ag.A + self._l * BF[:, None]                # (S, M, n, n)
        self._BF = BF
        ev, vec = np.linalg.eig(np.concatenate([Ae[:, None], Ac], axis=1))
        stable = ev.real.max(axis=(1, 2)) < 0
        ok = stable.copy()
        veci = np.zeros_like(vec)
        if ok.any():
            try:
                veci[ok] = np.linalg.inv(vec[ok])
            except np.linalg.LinAlgError:     # an exactly defective loop
                for k in np.flatnonzero(ok):
                    try:
                        veci[k] = np.linalg.inv(vec[k])
                    except np.linalg.LinAlgError:
                        ok[k] = False
            cond = (np.abs(vec).sum(axis=-2).max(axis=-1)
                    * np.abs(veci).sum(axis=-2).max(axis=-1)).max(axis=1)
            ok &= np.isfinite(cond) & (cond < COND_LIMIT)
        self._ev, self._vec, self._veci = ev, vec, veci
        self._X = None
        self.stable = bool(stable[0]) if self._single else stable
        self.ok = bool(ok[0]) if self._single else ok

    def take(self, index):
        """The gain pairs ``index`` (a sequence of batch positions) only."""
        index = np.asarray(index, dtype=int)
        out = object.__new__(CascadeModes)
        out.__dict__.update(self.__dict__)
        out._single = False
        for name in ("_F", "_G", "_BF", "_ev", "_vec", "_veci"):
            setattr(out, name, getattr(self, name)[index])
        out._X = None if self._X is None else tuple(x[index] for x in self._X)
        out.stable = np.atleast_1d(self.stable)[index]
        out.ok = np.atleast_1d(self.ok)[index]
        return out

    def _bases(self):
        """``(Ac, Ac^T, Ae, Ae^T)`` as ``(V, V^{-1}, eigenvalues)``."""
        ev, vec, veci = self._ev, self._vec, self._veci
        vect, vecit = _T(vec), _T(veci)
        # Ac = V diag(a) Vi, Ac^T = Vi^T diag(a) V^T; likewise Ae with U
        return ((vec[:, 1:], veci[:, 1:], ev[:, 1:]),
                (vecit[:, 1:], vect[:, 1:], ev[:, 1:]),
                (vec[:, :1], veci[:, :1], ev[:, :1]),
                (vecit[:, :1], vect[:, :1], ev[:, :1]))

    def _gramian(self):
        if self._X is not None:
            return self._X
        if not np.all(self.ok):
            raise ValueError("CascadeModes: take() the ok gains first")
        ac, act, ae, aet = self._bases()
        Kv, Ev, E2 = self._inputs()
        # Ae Xee + Xee Ae^T + E2 E2^T = 0                  (S, 1, n, n)
        Xee = _sym(_sylvester(ae, aet, E2 @ _T(E2)))
        # Ac Xve + Xve Ae^T + Kv Xee + Ev E2^T = 0
        Xve = _sylvester(ac, aet, Kv @ Xee + Ev @ _T(E2))
        KXt = Kv @ _T(Xve)
        Xvv = _sym(_sylvester(ac, act, KXt + _T(KXt) + Ev @ _T(Ev)))
        self._X = (Xvv, Xve, Xee)
        return self._X

    def _inputs(self):
        """``(Kv, Ev, E2)``, each ``(S, 1, n, .)`` (the same for every mode)."""
        ag, G = self._ag, self._G
        GD = G @ ag.D1
        return (-(G @ ag.C1)[:, None], -GD[:, None], (ag.E + GD)[:, None])

    def _outputs(self):
        DF = self._ag.D2 @ self._F                       # (S, p, n)
        Ce = self._ag.C2 / self._l                       # (M, p, n)
        Cv = Ce + DF[:, None]                            # (S, M, p, n)
        return Cv, np.broadcast_to(Ce, Cv.shape)

    def cost(self):
        """``J = sum_i l_i^4 tr(C_i X_i C_i^T)`` (a float, or ``(S,)``)."""
        Xvv, Xve, Xee = self._gramian()
        Cv, Ce = self._outputs()
        tr = (np.einsum("smij,smij->sm", Cv @ Xvv, Cv)
              + 2 * np.einsum("smij,smij->sm", Cv @ Xve, Ce)
              + np.einsum("smij,smij->sm", Ce @ Xee, Ce))
        J = (self._l[:, 0, 0] ** 4 * tr).sum(axis=1)
        return float(J[0]) if self._single else J

    def gradient(self):
        """``(dJ/dF, dJ/dG)``, each with the batch axis when the gains had one."""
        ag, l = self._ag, self._l
        B, C1, D1, D2 = ag.B, ag.C1, ag.D1, ag.D2
        ac, act, ae, aet = self._bases()
        Xvv, Xve, Xee = self._gramian()
        Kv, Ev, E2 = self._inputs()
        Cv, Ce = self._outputs()
        # Ac^T Yvv + Yvv Ac + Cv^T Cv = 0
        Yvv = _sym(_sylvester(act, ac, _T(Cv) @ Cv))
        # Ac^T Yve + Yve Ae + Yvv Kv + Cv^T Ce = 0
        Yve = _sylvester(act, ae, Yvv @ Kv + _T(Cv) @ Ce)
        # Ae^T Yee + Yee Ae + Kv^T Yve + Yve^T Kv + Ce^T Ce = 0
        KY = _T(Kv) @ Yve
        Yee = _sym(_sylvester(aet, ae, KY + _T(KY) + _T(Ce) @ Ce))
        Xev = _T(Xve)
        w = l ** 4                                       # the mode weights
        Gvv = Yvv @ Xvv + Yve @ Xev                      # (Y X) blocks
        Gve = Yvv @ Xve + Yve @ Xee
        Gee = _T(Yve) @ Xve + Yee @ Xee
        CXv = Cv @ Xvv + Ce @ Xev                        # (C X) block
        YEv = Yvv @ Ev + Yve @ E2                        # (Y E) blocks
        YEe = _T(Yve) @ Ev + Yee @ E2
        dF = 2 * (w * (B.T @ (l * Gvv) + D2.T @ CXv)).sum(axis=1)
        dG = 2 * (w * ((Gee - Gve) @ C1.T + (YEe - YEv) @ D1.T)).sum(axis=1)
        return (dF[0], dG[0]) if self._single else (dF, dG)
