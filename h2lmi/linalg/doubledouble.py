"""Double-double arithmetic on numpy arrays: about 32 significant digits.

A value is the unevaluated sum ``hi + lo`` of two doubles with
``|lo| <= ulp(hi) / 2`` (Dekker 1971; the algorithms of Bailey, Hida and
Li's QD library). Every operation is a fixed sequence of IEEE double
additions and multiplications, each correctly rounded by numpy's
element-wise loops and never fused, so a result is the same to the bit on
every machine and BLAS; there is no matrix product from a BLAS in here.

The exact H2 evaluation (:mod:`h2lmi.evaluate.h2`) uses it for iterative
refinement where ``numpy.longdouble`` (11 more bits on x86, none on most
ARM and Windows builds) is not enough: high-gain loops
(``||F|| ~ 1e4 .. 1e7``). numpy has no double-double type of its own; the
one extension that adds it (``xprec``, compiled) multiplies stacks of
small matrices faster than :func:`matmul` (benchmarks/exact_accuracy.py
``--dd-speed``); whether that earns it a place as a dependency is not yet
measured on whole evaluations.

Dekker's splitting overflows for ``|x| > 2^996 ~ 6.7e299``; the callers
never come near (their Gramians are refused long before).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DD", "EPS", "two_sum", "two_prod", "matmul", "kron"]

#: Unit roundoff of double-double addition and multiplication: ``2^-104``.
EPS = 2.0 ** -104
_SPLITTER = 134217729.0            # 2^27 + 1


def two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _quick_two_sum(a, b):
    """:func:`two_sum` for ``|a| >= |b|`` (or ``a = 0``)."""
    s = a + b
    return s, b - (s - a)


def _split(a):
    t = _SPLITTER * a
    hi = t - (t - a)
    return hi, a - hi


def two_prod(a, b):
    """``(p, e)`` with ``p = fl(a b)`` and ``p + e = a b`` exactly (Dekker's
    product; no fused multiply-add needed)."""
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _dd(x):
    if isinstance(x, DD):
        return x
    x = np.asarray(x, dtype=float)
    return DD(x, np.zeros_like(x))


@dataclass(frozen=True, eq=False)
class DD:
    """An array of double-double numbers ``hi + lo`` (same shape).

    Supports ``+``, ``-``, ``*``, ``/`` and ``@`` (batched, as numpy's) with
    other ``DD`` arrays and with float arrays or scalars (exact doubles),
    indexing, :attr:`T` (the last two axes swapped) and broadcasting.
    """

    hi: np.ndarray
    lo: np.ndarray

    #: numpy defers to these operators (``ndarray + DD`` is a ``DD``, not an
    #: object array)
    __array_ufunc__ = None

    @classmethod
    def of(cls, x):
        """``x`` (a float array, or a ``DD``) as a ``DD``."""
        return _dd(x)

    @property
    def shape(self):
        return self.hi.shape

    def __float__(self):
        return float(self.hi + self.lo)

    def to_float(self):
        """The nearest double array (``hi + lo`` rounded once)."""
        return self.hi + self.lo

    def __getitem__(self, index):
        return DD(self.hi[index], self.lo[index])

    def __neg__(self):
        return DD(-self.hi, -self.lo)

    def __add__(self, other):
        o = _dd(other)
        s, e = two_sum(self.hi, o.hi)
        t, f = two_sum(self.lo, o.lo)
        s, e = _quick_two_sum(s, e + t)
        return DD(*_quick_two_sum(s, e + f))

    __radd__ = __add__

    def __sub__(self, other):
        return self + (-_dd(other))

    def __rsub__(self, other):
        return _dd(other) + (-self)

    def __mul__(self, other):
        o = _dd(other)
        p, e = two_prod(self.hi, o.hi)
        e = e + (self.hi * o.lo + self.lo * o.hi)
        return DD(*_quick_two_sum(p, e))

    __rmul__ = __mul__

    def __truediv__(self, other):
        o = _dd(other)
        q1 = self.hi / o.hi
        r = self - o * q1
        q2 = r.hi / o.hi
        r = r - o * q2
        q3 = r.hi / o.hi
        return DD(*_quick_two_sum(q1, q2)) + q3

    def __rtruediv__(self, other):
        return _dd(other) / self

    def __matmul__(self, other):
        return matmul(self, other)

    def __rmatmul__(self, other):
        return matmul(_dd(other), self)

    @property
    def T(self):
        """The last two axes swapped (a stack of transposes)."""
        return DD(np.swapaxes(self.hi, -1, -2), np.swapaxes(self.lo, -1, -2))

    def sum(self, axis):
        """Sum over one axis, in double-double."""
        hi, lo = np.moveaxis(self.hi, axis, 0), np.moveaxis(self.lo, axis, 0)
        acc = DD(hi[0], lo[0])
        for k in range(1, hi.shape[0]):
            acc = acc + DD(hi[k], lo[k])
        return acc

    def trace(self):
        """Traces of a stack of square matrices (over the last two axes)."""
        return DD(np.diagonal(self.hi, axis1=-2, axis2=-1),
                  np.diagonal(self.lo, axis1=-2, axis2=-1)).sum(-1)

    def reshape(self, *shape):
        return DD(self.hi.reshape(*shape), self.lo.reshape(*shape))

    @classmethod
    def block(cls, rows):
        """Assemble a matrix from a nested list of ``DD`` (or float) blocks,
        as :func:`numpy.block` (no arithmetic: each entry is kept)."""
        rows = [[_dd(b) for b in row] for row in rows]
        return DD(np.block([[b.hi for b in row] for row in rows]),
                  np.block([[b.lo for b in row] for row in rows]))


#: Inner dimensions up to this are summed from one array of all products;
#: beyond it, by rank-one updates (memory ``O(n m)`` instead of ``O(n k m)``).
_ALL_PRODUCTS = 16


def matmul(a, b):
    """``a @ b`` for stacks of matrices in double-double: the products,
    then a double-double sum over the inner index."""
    a, b = _dd(a), _dd(b)
    if a.hi.ndim == 1 or b.hi.ndim == 1:
        raise ValueError("doubledouble.matmul needs matrices (ndim >= 2)")
    if a.shape[-1] <= _ALL_PRODUCTS:
        prod = (DD(a.hi[..., :, :, None], a.lo[..., :, :, None])
                * DD(b.hi[..., None, :, :], b.lo[..., None, :, :]))
        return prod.sum(-2)
    acc = None
    for k in range(a.shape[-1]):
        term = (DD(a.hi[..., :, k, None], a.lo[..., :, k, None])
                * DD(b.hi[..., None, k, :], b.lo[..., None, k, :]))
        acc = term if acc is None else acc + term
    return acc


def kron(a, b):
    """The Kronecker product of two matrices in double-double (each entry
    one double-double product)."""
    a, b = _dd(a), _dd(b)
    (p, q), (r, s) = a.shape, b.shape
    prod = (DD(a.hi[:, None, :, None], a.lo[:, None, :, None])
            * DD(b.hi[None, :, None, :], b.lo[None, :, None, :]))
    return prod.reshape(p * r, q * s)
