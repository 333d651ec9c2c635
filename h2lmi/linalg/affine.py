"""Affine matrix expressions and the conic programs built from them.

The LMI steps of :mod:`h2lmi.methods.alternation` are small semidefinite
programs whose data change at every step. Modelled in cvxpy, each of them
costs a compilation that takes longer than Clarabel's solve; here the same
constraints are written with numpy and assembled straight into a
:class:`~h2lmi.linalg.conic.ConicProblem` (benchmarks/lmi_time.py measures
both).

An :class:`Affine` expression is ``const + sum_k x_k coef_k`` for the
scalar variables ``x_k`` of a :class:`Program`, stored per variable block as
an array of shape ``(k, rows, cols)``; matrix products with constants,
sums, transposes and :func:`bmat` act on all coefficients at once. Only
affine operations exist: a product of two expressions raises.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .conic import ConicProblem, psd_scaling, triu_count, triu_entries, triu_index

__all__ = ["Affine", "Program", "bmat", "trace"]


class Affine:
    """``const + sum_k x_k coef_k``: a matrix affine in a program's variables.

    Parameters
    ----------
    const : ndarray, shape (rows, cols)
    terms : dict
        ``block id -> coefficients``, each of shape ``(k, rows, cols)`` for
        the ``k`` scalar variables of that block.
    """

    __array_ufunc__ = None          # ndarray @ Affine -> Affine.__rmatmul__

    def __init__(self, const, terms=None):
        self.const = np.atleast_2d(np.asarray(const, float))
        self.terms = dict(terms or {})

    @property
    def shape(self):
        return self.const.shape

    @property
    def T(self):
        return Affine(self.const.T,
                      {b: c.swapaxes(1, 2) for b, c in self.terms.items()})

    @staticmethod
    def of(value):
        """``value`` as an expression (constants have no terms)."""
        return value if isinstance(value, Affine) else Affine(value)

    def _combine(self, other, sign):
        other = Affine.of(other)
        terms = dict(self.terms)
        for b, c in other.terms.items():
            terms[b] = terms[b] + sign * c if b in terms else sign * c
        return Affine(self.const + sign * other.const, terms)

    def __add__(self, other):
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other):
        return self._combine(other, -1.0)

    def __rsub__(self, other):
        return Affine.of(other)._combine(self, -1.0)

    def __neg__(self):
        return self * -1.0

    def __mul__(self, s):
        """A scalar multiple, or a ``1 x 1`` expression times a constant
        matrix."""
        if isinstance(s, Affine):
            raise TypeError("Affine: the product of two expressions is not affine")
        if np.ndim(s) == 0:
            s = float(s)
            return Affine(s * self.const, {b: s * c for b, c in self.terms.items()})
        if self.shape != (1, 1):
            raise TypeError("Affine: only a 1 x 1 expression times a matrix "
                            "(use @ for matrix products)")
        M = np.atleast_2d(np.asarray(s, float))
        return Affine(self.const[0, 0] * M,
                      {b: c[:, 0, 0, None, None] * M for b, c in self.terms.items()})

    __rmul__ = __mul__

    def __truediv__(self, s):
        return self * (1.0 / float(s))

    def __matmul__(self, M):
        if isinstance(M, Affine):
            raise TypeError("Affine: the product of two expressions is not affine")
        M = np.atleast_2d(np.asarray(M, float))
        return Affine(self.const @ M, {b: c @ M for b, c in self.terms.items()})

    def __rmatmul__(self, M):
        M = np.atleast_2d(np.asarray(M, float))
        return Affine(M @ self.const, {b: M @ c for b, c in self.terms.items()})

    def value(self, blocks):
        """The matrix at the variables' values (``blocks``: block id ->
        vector of that block's scalar variables)."""
        out = self.const.copy()
        for b, c in self.terms.items():
            out += np.tensordot(blocks[b], c, axes=1)
        return out


def trace(X):
    """The trace of a square expression, as a ``1 x 1`` expression."""
    X = Affine.of(X)
    return Affine(np.trace(X.const)[None, None],
                  {b: np.trace(c, axis1=1, axis2=2)[:, None, None]
                   for b, c in X.terms.items()})


def bmat(rows):
    """The block matrix of expressions and constants (``np.block`` of the
    constant parts and of every block's coefficients)."""
    rows = [[Affine.of(e) for e in row] for row in rows]
    blocks = {b: c.shape[0] for row in rows for e in row for b, c in e.terms.items()}

    def coef(e, b):
        c = e.terms.get(b)
        return c if c is not None else np.zeros((blocks[b], *e.shape))

    return Affine(np.block([[e.const for e in row] for row in rows]),
                  {b: np.block([[coef(e, b) for e in row] for row in rows])
                   for b in blocks})


@dataclass(frozen=True)
class _Block:
    """A variable's scalars: ``x[start:start + size]``."""

    start: int
    size: int


class Program:
    """A conic program over matrix variables, assembled for Clarabel.

    Declare variables (:meth:`variable`), add constraints (:meth:`psd`,
    :meth:`nonneg`, :meth:`quadratic_at_most`) and an objective
    (:meth:`minimise`), then :meth:`conic` gives the
    :class:`~h2lmi.linalg.conic.ConicProblem` and :meth:`value` reads an
    expression at its solution. Positive semidefinite constraints must be
    symmetric expressions to rounding (checked, never symmetrised
    silently).
    """

    def __init__(self):
        self._blocks = []
        self._nonneg, self._soc, self._psd = [], [], []
        self._q = None
        self._quad = None

    @property
    def size(self):
        """Number of scalar variables."""
        return sum(b.size for b in self._blocks)

    def variable(self, shape=(), symmetric=False):
        """A new matrix variable (a scalar for ``shape=()``): ``rows x cols``
        free entries, or the upper triangle of a symmetric matrix."""
        shape = tuple(shape) if shape else (1, 1)
        r, c = shape
        if symmetric:
            if r != c:
                raise ValueError("a symmetric variable must be square")
            k = triu_count(r)
            idx = triu_index(r)
            coef = (idx[None] == np.arange(k)[:, None, None]).astype(float)
        else:
            k = r * c
            coef = np.eye(k).reshape(k, r, c)
        bid = len(self._blocks)
        self._blocks.append(_Block(self.size, k))
        return Affine(np.zeros(shape), {bid: coef})

    def _rows(self, expr):
        """``(A, b)`` with ``b - A x = vec(expr)`` (row-major entries)."""
        expr = Affine.of(expr)
        A = np.zeros((expr.const.size, self.size))
        for bid, c in expr.terms.items():
            blk = self._blocks[bid]
            A[:, blk.start:blk.start + blk.size] = -c.reshape(blk.size, -1).T
        return A, expr.const.ravel()

    def nonneg(self, expr):
        """``expr >= 0`` entrywise."""
        self._nonneg.append(Affine.of(expr))

    def psd(self, expr, *, rtol=1e-12):
        """``expr`` positive semidefinite (a symmetric expression)."""
        expr = Affine.of(expr)
        m = expr.shape[0]
        mats = [expr.const, *expr.terms.values()]
        scale = max(max(np.abs(M).max() for M in mats), np.finfo(float).tiny)
        asym = max(np.abs(M - M.swapaxes(-1, -2)).max() for M in mats)
        if expr.shape != (m, m) or asym > rtol * scale:
            raise ValueError(f"Program.psd: the expression is not symmetric "
                             f"(shape {expr.shape}, asymmetry {asym:.3g})")
        self._psd.append(expr)

    def quadratic_at_most(self, M, weight, linear, bound):
        """``weight ||M||_F^2 + linear <= bound`` (``linear`` a ``1 x 1``
        expression): one second-order cone, ``||(2 sqrt(weight) vec M,
        tau - 1)|| <= tau + 1`` with ``tau = bound - linear``."""
        self._soc.append((Affine.of(M), float(weight), Affine.of(linear), float(bound)))

    def minimise(self, linear, quadratic=None):
        """Minimise ``linear`` (``1 x 1``) plus, with ``quadratic = (M,
        weight)``, ``weight ||M||_F^2`` (Clarabel's quadratic objective)."""
        self._q, self._quad = Affine.of(linear), quadratic

    def conic(self):
        """The program as a :class:`~h2lmi.linalg.conic.ConicProblem`."""
        n = self.size
        As, bs = [], []
        for e in self._nonneg:
            A, b = self._rows(e)
            As.append(A)
            bs.append(b)
        socs = []
        for M, w, lin, bound in self._soc:
            Am, bm = self._rows(M)
            Al, bl = self._rows(lin)
            h = 2 * np.sqrt(w)
            # s = (tau + 1, tau - 1, 2 sqrt(w) vec M), tau = bound - lin
            As.append(np.vstack([-Al, -Al, h * Am]))
            bs.append(np.concatenate([bound + 1 - bl, bound - 1 - bl, h * bm]))
            socs.append(2 + bm.size)
        for e in self._psd:
            m = e.shape[0]
            A, b = self._rows(e)
            r, c = triu_entries(m)
            sel = r * m + c
            sc = psd_scaling(m)
            As.append(sc[:, None] * A[sel])
            bs.append(sc * b[sel])
        q = np.zeros(n)
        P = None
        if self._q is not None:
            A, b = self._rows(self._q)
            q = -A[0]
        if self._quad is not None:
            M, w = self._quad
            Am, bm = self._rows(M)
            # w ||bm - Am x||^2 = x^T (w Am^T Am) x - 2 w bm^T Am x + const
            P = sp.triu(sp.csc_matrix(2 * w * (Am.T @ Am))).tocsc()
            q = q - 2 * w * (Am.T @ bm)
        A = sp.csc_matrix(np.vstack(As)) if As else sp.csc_matrix((0, n))
        b = np.concatenate(bs) if bs else np.zeros(0)
        return ConicProblem(q, A, b, 0, sum(e.const.size for e in self._nonneg),
                            tuple(e.shape[0] for e in self._psd), soc=tuple(socs), P=P)

    def value(self, expr, x):
        """``expr`` at the solution vector ``x`` of :meth:`conic`."""
        x = np.asarray(x, float)
        return Affine.of(expr).value({
            bid: x[blk.start:blk.start + blk.size]
            for bid, blk in enumerate(self._blocks)})
