"""MATLAB ``.mat`` files (``scipy.io``): JSON-like trees in and out.

Writing maps a JSON-like tree (what ``to_dict`` methods return) to MATLAB
values: mappings become structs, numeric (nested) lists 2-D double
matrices, lists of anything else (ragged gains of heterogeneous designs,
lists of records) cell arrays, ``None`` the empty matrix ``[]``, strings
char arrays. Names that are not MATLAB identifiers (``a-priori``) get their
other characters replaced by ``_``.

Reading returns the inverse tree: structs as dicts (struct arrays as lists
of dicts), cell arrays as lists, char arrays as strings, numeric arrays as
2-D float arrays (sparse matrices stay sparse), logicals as booleans (a
1 x 1 logical as ``True`` / ``False``, a larger one as a boolean array,
which no numeric field accepts). A schema that needs scalars or vectors
coerces them itself. Complex data is refused, naming the file and the
variable.
"""

from __future__ import annotations

import dataclasses
import io
import re
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .errors import ProblemFileError, os_error_text

__all__ = ["to_matlab", "save_mat", "load_mat", "matlab_name"]

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")


def matlab_name(key):
    """``key`` as a MATLAB identifier (letters, digits, ``_``; a letter
    first; at most 63 characters)."""
    key = str(key)
    if _NAME.match(key):
        return key
    name = re.sub(r"[^A-Za-z0-9_]", "_", key)
    if not name or not name[0].isalpha():
        name = "x" + name
    return name[:63]


def _numeric(values):
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.ndim <= 2 else None


def to_matlab(obj):
    """A value :func:`scipy.io.savemat` writes as the MATLAB value described
    in the module docstring."""
    if (dataclasses.is_dataclass(obj) and not isinstance(obj, type)
            and not isinstance(obj, Mapping)):
        obj = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)
               if not f.name.startswith("_")}
    if isinstance(obj, Mapping):
        out, seen = {}, set()
        for k, v in obj.items():
            name = matlab_name(k)
            while name in seen:
                name = (name + "_")[:63]
            seen.add(name)
            out[name] = to_matlab(v)
        return out
    if obj is None:
        return np.zeros((0, 0))
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, float, np.integer, np.floating)):
        return float(obj)
    if isinstance(obj, str):
        return obj
    if isinstance(obj, np.ndarray) and obj.dtype != object:
        return np.atleast_2d(obj.astype(float)) if obj.ndim < 2 else obj.astype(float)
    if isinstance(obj, (list, tuple, np.ndarray)):
        items = list(obj)
        if all(not isinstance(x, (str, Mapping)) and x is not None for x in items):
            arr = _numeric(items)
            if arr is not None:
                return np.atleast_2d(arr)
        cell = np.empty((1, len(items)), dtype=object)
        for i, x in enumerate(items):
            cell[0, i] = to_matlab(x)
        return cell
    return str(obj)


def save_mat(path, variables):
    """Write a mapping of top-level variables to a MATLAB (v5) ``.mat`` file.

    Raises
    ------
    ProblemFileError
        The file cannot be written.
    """
    import scipy.io

    tree = to_matlab(variables)
    try:     # opened here: scipy's own open hides the reason ("Reader needs ...")
        with open(Path(path), "wb") as f:
            scipy.io.savemat(f, tree, do_compression=True, oned_as="row")
    except OSError as exc:
        raise ProblemFileError(f"cannot write {path}: {os_error_text(exc)}") from None


def _from_matlab(x, logical, where):
    """The tree of one MATLAB value. ``logical`` is the same value as read
    with ``mat_dtype=True``, where MATLAB logicals are boolean arrays (that
    reader is not used for the values: it casts complex data to real);
    ``where`` names the value in messages (``file: variable.field``)."""
    import scipy.io.matlab as smat

    if isinstance(x, smat.mat_struct):
        return {k: _from_matlab(getattr(x, k), getattr(logical, k), f"{where}.{k}")
                for k in x._fieldnames}
    if sp.issparse(x):
        if x.dtype.kind not in "iuf" or logical.dtype == bool:
            raise ProblemFileError(f"{where}: a sparse matrix of type {x.dtype}; "
                                   f"expected real numbers")
        return sp.csr_array(x, dtype=float)
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "U":
            return "".join(x.ravel().tolist())
        if x.dtype == object:
            if x.size == 1 and isinstance(x.ravel()[0], smat.mat_struct):
                return _from_matlab(x.ravel()[0], logical.ravel()[0], where)
            return [_from_matlab(v, b, f"{where}{{{i + 1}}}") for i, (v, b) in
                    enumerate(zip(x.ravel(order="F"), logical.ravel(order="F")))]
        if logical.dtype == bool:   # MATLAB logical: true / false, never numbers
            return bool(logical.ravel()[0]) if x.size == 1 else np.array(logical)
        if x.dtype.kind in "iuf":
            return np.asarray(x, dtype=float)
        kind = "complex numbers" if x.dtype.kind == "c" else f"values of type {x.dtype}"
        raise ProblemFileError(f"{where}: {kind}; expected real numbers")
    return x


def load_mat(path, data=None):
    """The variables of a ``.mat`` file as a dict (module docstring).

    Parameters
    ----------
    path : str or Path
        Used in messages (and read when ``data`` is None).
    data : bytes, optional
        The file's contents, already read.

    Raises
    ------
    ProblemFileError
        Not a MATLAB v4-v7.2 file (v7.3 files are HDF5: save with ``-v7``).
    """

    import scipy.io

    def read(mat_dtype):
        src = io.BytesIO(data) if data is not None else path
        with warnings.catch_warnings():    # mat_dtype's cast of complex data
            warnings.simplefilter("ignore")
            return scipy.io.loadmat(src, squeeze_me=False, struct_as_record=False,
                                    chars_as_strings=True, mat_dtype=mat_dtype)
    try:
        raw, logical = read(False), read(True)
    except NotImplementedError:
        raise ProblemFileError(f"{path}: MATLAB v7.3 (HDF5) files are not "
                               f"supported; save with save(..., '-v7')") from None
    except MemoryError:
        raise
    except Exception as exc:   # scipy's reader of untrusted bytes: MatReadError,
        # zlib.error, ValueError, struct errors... all mean "unreadable"
        raise ProblemFileError(f"{path}: not a readable .mat file ({exc})") from None
    return {k: _from_matlab(v, logical[k], f"{path}: {k}") for k, v in raw.items()
            if not k.startswith("__")}
