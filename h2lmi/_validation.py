"""Input validation helpers shared by the model, graph and I/O modules."""

from __future__ import annotations

import numbers

import numpy as np

from .errors import NonFiniteError, ParameterError, ShapeError

__all__ = ["as_matrix", "frozen", "positive_scalar", "tolerance", "DEFAULT_RTOL"]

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
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged lists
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
