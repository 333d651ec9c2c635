"""Input validation helpers shared by the model, graph and I/O modules."""

from __future__ import annotations

import numbers
from types import MappingProxyType

import numpy as np

from .errors import NonFiniteError, ParameterError, ShapeError

__all__ = ["as_matrix", "frozen", "frozen_tree", "positive_scalar", "positive_int",
           "tolerance", "problem_kind", "gains", "random_generator", "DEFAULT_RTOL"]

#: Default relative tolerance for structural assumption checks
#: (``||D1 E^T|| <= rtol ||D1|| ||E||`` and the like).
DEFAULT_RTOL = 1e-9


def frozen(a, dtype=float):
    """Return an immutable copy of ``a`` (so dataclasses stay immutable).

    The copy lives in a ``bytes`` buffer, so it cannot be made writeable
    again (``a.flags.writeable = True`` raises ``ValueError``): no later
    write through any reference can change a validated object.
    """
    a = np.ascontiguousarray(a, dtype=dtype)
    return np.frombuffer(a.tobytes(), dtype=a.dtype).reshape(a.shape)


def frozen_tree(x):
    """Read-only copies of the arrays in ``x``, recursively through tuples,
    lists (which become tuples) and dicts (which become read-only
    mappings); anything else as it is."""
    if isinstance(x, np.ndarray):
        return frozen(x, x.dtype)
    if isinstance(x, (tuple, list)) and any(isinstance(v, np.ndarray) for v in x):
        return tuple(frozen_tree(v) for v in x)
    if isinstance(x, dict):
        return MappingProxyType({k: frozen_tree(v) for k, v in x.items()})
    return x


def tolerance(name, value):
    """Validate a relative tolerance: a real number in ``(0, 1)``.

    Raises
    ------
    ParameterError
        NaN, Inf, a non-number, or outside ``(0, 1)`` (a tolerance of
        ``nan`` would silently switch comparisons off).
    """
    return positive_scalar(name, value, upper=1.0)


def as_matrix(name, value, *, rows=None, cols=None, square=False):
    """Convert ``value`` to a finite, real, 2-D float array.

    Parameters
    ----------
    name : str
        Name used in error messages (e.g. ``"A"`` or ``"follower 2: B"``).
    value : array_like
        Matrix data; nested lists or a 2-D array. A 1-D input is rejected
        because a row and a column cannot be told apart.
    rows, cols : int, optional
        Required number of rows / columns.
    square : bool
        Require a square matrix.

    Returns
    -------
    ndarray
        A read-only float array.

    Raises
    ------
    ShapeError
        Wrong dimensionality or size, ragged nesting, non-numeric entries.
    NonFiniteError
        NaN or Inf entries.
    """
    if isinstance(value, (list, tuple)):
        flat = [x for row in value for x in (row if isinstance(row, (list, tuple))
                                             else (row,))]
        if any(isinstance(x, (bool, np.bool_)) for x in flat):
            raise ShapeError(f"{name} has a true/false entry; write numbers")
        if any(isinstance(x, int) and abs(x) > 2**1023 for x in flat):
            raise NonFiniteError(f"{name} has an integer entry beyond the "
                                 f"floating-point range (|x| > 1.8e308)")
    elif isinstance(value, np.ndarray) and value.dtype == bool:
        raise ShapeError(f"{name} is a boolean array; give numbers")
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError, OverflowError) as exc:  # ragged lists
        raise ShapeError(f"{name} is not a rectangular matrix ({exc})") from None
    if arr.dtype == object:
        raise ShapeError(f"{name} is not a rectangular numeric matrix")
    if np.iscomplexobj(arr):
        if np.any(np.imag(arr) != 0):
            raise ShapeError(f"{name} must be real, got complex entries")
        arr = np.real(arr)
    if arr.dtype.kind not in "biuf":
        raise ShapeError(f"{name} must be numeric, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D matrix, got shape {arr.shape}"
                         + (" (write a column as [[a], [b], ...] and a row "
                            "as [[a, b, ...]])" if arr.ndim == 1 else ""))
    if arr.size and not np.all(np.isfinite(arr)):
        bad = tuple(int(i) + 1 for i in np.argwhere(~np.isfinite(arr))[0])
        raise NonFiniteError(f"{name} contains NaN or Inf (first at entry {bad}, "
                             "1-based)")
    if square and arr.shape[0] != arr.shape[1]:
        raise ShapeError(f"{name} must be square, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise ShapeError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if cols is not None and arr.shape[1] != cols:
        raise ShapeError(f"{name} must have {cols} columns, got shape {arr.shape}")
    return frozen(arr)


def positive_scalar(name, value, *, allow_zero=False, upper=None,
                    upper_inclusive=False):
    """Validate a real scalar parameter and return it as ``float``.

    Raises
    ------
    ParameterError
        Not a finite real number, or outside ``(0, upper)`` (``[0, upper)``
        when ``allow_zero``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {v}")
    if v < 0 or (v == 0 and not allow_zero):
        raise ParameterError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, "
                             f"got {v:g}")
    if upper is not None and (v > upper or (v == upper and not upper_inclusive)):
        raise ParameterError(f"{name} must be {'<=' if upper_inclusive else '<'} "
                             f"{upper:.6g}, got {v:.6g}")
    return v


def positive_int(name, value, *, minimum=1, maximum=None):
    """Validate an integer parameter (``bool`` and floats are refused).

    Raises
    ------
    ParameterError
        Not an integer, or outside ``[minimum, maximum]``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        rng = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
        raise ParameterError(f"{name} must be an integer {rng}, got {v}")
    return v


def problem_kind(problem, what):
    """``problem.kind`` of a problem object, else a ParameterError naming
    ``what`` needs one."""
    kind = getattr(problem, "kind", None)
    if kind not in ("homogeneous", "heterogeneous") or not hasattr(problem, "graph"):
        raise ParameterError(f"{what} needs a HomogeneousProblem or "
                             f"HeterogeneousProblem, got {type(problem).__name__}")
    return kind


def gains(problem, F, G):
    """The gains of the paper's protocol (or Li & Duan's, same shapes) as
    validated float arrays: ``F`` ``m x n`` and ``G`` ``n x r``
    (homogeneous), or one such pair per follower (heterogeneous).

    Raises
    ------
    ParameterError
        ``problem`` is not a problem.
    ShapeError, NonFiniteError
        Wrong number, shape or type of gains; complex, NaN or Inf entries.
    """
    kind = problem_kind(problem, "gains")
    if kind == "homogeneous":
        a = problem.agent
        return (as_matrix("F", F, rows=a.m, cols=a.n),
                as_matrix("G", G, rows=a.n, cols=a.r))
    fol = problem.followers
    out = []
    for name, X in (("F", F), ("G", G)):
        if isinstance(X, np.ndarray) and X.ndim == 3:
            X = list(X)
        if not isinstance(X, (list, tuple)) or len(X) != len(fol):
            raise ShapeError(f"{name} must be a sequence of {len(fol)} matrices "
                             f"(one per follower)")
        out.append(X)
    return (_per_follower("F", out[0], [(a.m, a.n) for a in fol]),
            _per_follower("G", out[1], [(a.n, a.r) for a in fol]))


def _per_follower(name, Xs, shapes):
    """Validated read-only copies of the gains ``Xs[i]`` of shapes
    ``shapes[i]``. Each distinct object is validated once (followers of one
    model often share one gain object, and the H2 evaluation then solves
    them once); real arrays of the right shapes are checked and copied as
    one stack per shape, others (and any that fail) by :func:`as_matrix`,
    which gives the precise error. One :func:`as_matrix` per gain would
    dominate an evaluation of 10^5 followers (benchmarks/exact_h2.py)."""
    index, distinct, where = {}, [], []
    for i, (X, shape) in enumerate(zip(Xs, shapes)):
        key = (id(X), shape)
        if key not in index:
            index[key] = len(distinct)
            distinct.append((X, shape))
            where.append(i)             # the first follower with this object
    checked = [None] * len(distinct)
    groups = {}
    for j, (X, shape) in enumerate(distinct):
        if (type(X) is np.ndarray and X.shape == shape
                and X.dtype.kind in "fiu"):
            groups.setdefault(shape, []).append(j)
    for js in groups.values():
        stack = np.stack([distinct[j][0] for j in js]).astype(float)
        if np.all(np.isfinite(stack)):
            stack = frozen(stack)
            for k, j in enumerate(js):
                checked[j] = stack[k]
    for j, (X, shape) in enumerate(distinct):
        if checked[j] is None:
            checked[j] = as_matrix(f"{name}[{where[j]}]", X, rows=shape[0],
                                   cols=shape[1])
    return tuple(checked[index[(id(X), shape)]] for X, shape in zip(Xs, shapes))


def random_generator(seed, name="seed"):
    """``numpy.random.Generator`` from a seed: a Generator (used as is),
    ``None`` (fresh entropy) or an integer ``>= 0``.

    Raises
    ------
    ParameterError
        Anything else (negative, float, string, bool).
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None:
        seed = positive_int(name, seed, minimum=0)
    return np.random.default_rng(seed)
