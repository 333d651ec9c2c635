"""Fast ``J(F, G)`` and its gradient for an optimiser (homogeneous problems).

In the coordinates of docs/theory.md section 1 every mode of the paper's
protocol is the cascade

    x' = Ac_i x + K_i e + E d,      Ac_i = A + l_i B F,  K_i = -l_i B F
    e' = Ae e + E2 d,               Ae = A + G C1,       E2 = E + G D1
    z  = Cx_i x + Ce e,             Cx_i = C2 / l_i + D2 F,  Ce = -D2 F

(cost ``l_i^4`` times that loop's), so its controllability Gramian ``X`` and
observability Gramian ``Y`` are three ``n x n`` Sylvester solves each, in
block order, and every one of them has the coefficients ``Ac_i`` and
``Ae``. With the eigen-decompositions ``Ac_i = V_i diag(a_i) V_i^{-1}`` and
``Ae = U diag(s) U^{-1}`` each Sylvester solve is an elementwise division:
no ``2n x 2n`` Kronecker system is formed. Several gain pairs are evaluated
at once (a leading batch axis: the starts of ``descent`` advance in
lockstep), because for the small loops of this field the cost of numpy
calls, not of arithmetic, dominates. A pair's numbers in a batch can differ
in the last bit from the same pair alone (the batched LAPACK calls, e.g.
the inverse of the eigenvector matrices: 22 of 282 starting pairs on the
families spec, benchmarks/descent_time.py ``--limits``).

This is what ``descent`` optimises on. It is not a certified evaluation:
its accuracy is that of the eigenvectors (``cond(V) * eps``), so gains whose
eigenvector matrices are worse conditioned than :data:`COND_LIMIT` are
flagged (``ok`` False) and the caller uses the Kronecker evaluation
(:func:`h2lmi.methods.descent.cost_and_gradient`). The design's reported
``J`` and its certificate are always recomputed by :mod:`h2lmi.evaluate.h2`
and :mod:`h2lmi.evaluate.posteriori` (tests/test_descent.py compares the
two evaluations; benchmarks/descent_time.py times them).

The gradient is Levine-Athans' ``dJ = <2 Y X, dA> + <2 Y E, dE> + <2 C X,
dC>`` written out in these blocks: with ``dAc = l B dF``, ``dK = -l B dF``,
``dAe = dG C1``, ``dE2 = dG D1``, ``dCx = D2 dF`` and ``dCe = -D2 dF``.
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
        ag, l = self._ag, self._l
        ac, act, ae, aet = self._bases()
        E = ag.E
        E2 = E + self._G @ ag.D1                         # (S, n, q)
        K = -l * self._BF[:, None]                       # (S, M, n, n)
        # Ae Xee + Xee Ae^T + E2 E2^T = 0                  (S, 1, n, n)
        Xee = _sym(_sylvester(ae, aet, (E2 @ _T(E2))[:, None]))
        # Ac Xxe + Xxe Ae^T + K Xee + E E2^T = 0
        Xxe = _sylvester(ac, aet, K @ Xee + (E @ _T(E2))[:, None])
        KXt = K @ _T(Xxe)
        Xxx = _sym(_sylvester(ac, act, KXt + _T(KXt) + E @ E.T))
        self._X = (Xxx, Xxe, Xee)
        return self._X

    def _outputs(self):
        DF = self._ag.D2 @ self._F                       # (S, p, n)
        Cx = self._ag.C2 / self._l + DF[:, None]         # (S, M, p, n)
        return Cx, np.broadcast_to(-DF[:, None], Cx.shape)

    def cost(self):
        """``J = sum_i l_i^4 tr(C_i X_i C_i^T)`` (a float, or ``(S,)``)."""
        Xxx, Xxe, Xee = self._gramian()
        Cx, Ce = self._outputs()
        tr = (np.einsum("smij,smij->sm", Cx @ Xxx, Cx)
              + 2 * np.einsum("smij,smij->sm", Cx @ Xxe, Ce)
              + np.einsum("smij,smij->sm", Ce @ Xee, Ce))
        J = (self._l[:, 0, 0] ** 4 * tr).sum(axis=1)
        return float(J[0]) if self._single else J

    def gradient(self):
        """``(dJ/dF, dJ/dG)``, each with the batch axis when the gains had one."""
        ag, l = self._ag, self._l
        B, C1, D1, D2 = ag.B, ag.C1, ag.D1, ag.D2
        ac, act, ae, aet = self._bases()
        Xxx, Xxe, Xee = self._gramian()
        E2 = ag.E + self._G @ D1
        Cx, Ce = self._outputs()
        K = -l * self._BF[:, None]
        # Ac^T Yxx + Yxx Ac + Cx^T Cx = 0
        Yxx = _sym(_sylvester(act, ac, _T(Cx) @ Cx))
        # Ac^T Yxe + Yxe Ae + Yxx K + Cx^T Ce = 0
        Yxe = _sylvester(act, ae, Yxx @ K + _T(Cx) @ Ce)
        # Ae^T Yee + Yee Ae + K^T Yxe + Yxe^T K + Ce^T Ce = 0
        KY = _T(K) @ Yxe
        Yee = _sym(_sylvester(aet, ae, KY + _T(KY) + _T(Ce) @ Ce))
        Xex = _T(Xxe)
        w = l ** 4                                       # the mode weights
        Gxx = Yxx @ Xxx + Yxe @ Xex                      # (Y X) blocks
        Gxe = Yxx @ Xxe + Yxe @ Xee
        Gee = _T(Yxe) @ Xxe + Yee @ Xee
        CXx = Cx @ Xxx + Ce @ Xex                        # (C X) blocks
        CXe = Cx @ Xxe + Ce @ Xee
        YEe = _T(Yxe) @ ag.E + Yee @ E2[:, None]         # (Y E) block
        dF = 2 * (w * (B.T @ (l * (Gxx - Gxe)) + D2.T @ (CXx - CXe))).sum(axis=1)
        dG = 2 * (w * (Gee @ C1.T + YEe @ D1.T)).sum(axis=1)
        return (dF[0], dG[0]) if self._single else (dF, dG)
