"""Sweep result tables: one row per (instance, method), CSV or Parquet.

The columns and their types are fixed (:data:`COLUMNS`), so a table reads
back with the types it was written with. Missing numbers are NaN (an empty
CSV cell); an unstable closed loop has ``J = inf``. Parquet needs the
optional ``pyarrow``; CSV needs nothing beyond the standard library.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

from ..errors import ParameterError, ProblemFileError, os_error_text

__all__ = ["COLUMNS", "OPTIONAL_COLUMNS", "TIMING_COLUMNS", "STATUSES", "read_rows",
           "write_rows", "table_format", "row_key", "normalise", "read_frame"]

#: Column name -> type (``str``, ``int``, ``float`` or ``bool``).
COLUMNS = {
    "spec": str, "instance": int, "method": str, "kind": str, "family": str,
    "followers": int, "leaders": int, "n": int, "params": str,
    "status": str, "gamma": float, "J": float, "J_rel_error": float,
    "h2_norm": float,
    "lower_bound": float, "J_over_lower_bound": float, "gamma_over_J": float,
    "stable": bool, "seconds": float, "eval_seconds": float,
    "solver_status": str, "stop_reason": str, "error": str,
    "a_priori_gamma": float, "a_posteriori_gamma": float, "h2lmi_version": str,
    "environment": str,
}
#: Columns a table written before they existed may lack (read as NaN / "").
OPTIONAL_COLUMNS = ("a_priori_gamma", "a_posteriori_gamma", "h2lmi_version",
                    "J_rel_error", "environment")
#: The values of ``status``.
STATUSES = ("certified", "claimed", "violated", "error")
#: Columns that depend on the machine and the load (left out when rows from
#: two runs are compared).
TIMING_COLUMNS = ("seconds", "eval_seconds", "environment")


def row_key(row):
    """``(instance, method)``: the identity of a row."""
    return int(row["instance"]), str(row["method"])


def table_format(path):
    """``"csv"`` or ``"parquet"`` from the file name.

    Raises
    ------
    ParameterError
        Another extension, or Parquet without pyarrow.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ParameterError("writing Parquet needs pyarrow (pip install "
                                 "pyarrow), or use a .csv output") from None
        return "parquet"
    raise ParameterError(f"{path}: results must be .csv or .parquet")


def normalise(row):
    """A row with every column, converted to its type (missing -> NaN /
    empty / False).

    Raises
    ------
    ValueError
        Not a mapping, a value that does not convert, an unknown ``status``.
    """
    if not isinstance(row, dict):
        raise ValueError(f"a row must be a mapping, got {type(row).__name__}")
    out = {}
    for name, typ in COLUMNS.items():
        v = row.get(name)
        if typ is float:
            out[name] = math.nan if v is None or v == "" else float(v)
        elif typ is int:
            out[name] = -1 if v is None or v == "" else int(v)
        elif typ is bool:
            out[name] = v in (True, "True", "true", "1", 1)
        else:
            out[name] = "" if v is None else str(v)
    if out["status"] not in STATUSES:
        raise ValueError(f"status {out['status']!r} is not one of "
                         f"{', '.join(STATUSES)}")
    return out


def _csv_value(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def write_rows(path, rows):
    """Write ``rows`` to ``path`` atomically (a temporary file, then a
    rename), in the format its extension names."""
    path = Path(path)
    fmt = table_format(path)
    rows = [normalise(r) for r in rows]
    tmp = path.with_name(path.name + ".tmp")
    try:
        if fmt == "csv":
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(COLUMNS)
                for r in rows:
                    w.writerow([_csv_value(r[c]) for c in COLUMNS])
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq
            types = {str: pa.string(), int: pa.int64(), float: pa.float64(),
                     bool: pa.bool_()}
            schema = pa.schema([(c, types[t]) for c, t in COLUMNS.items()])
            table = pa.Table.from_pylist(rows, schema=schema)
            pq.write_table(table, tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise ProblemFileError(f"cannot write {path}: {os_error_text(exc)}") from None


def read_rows(path, *, incomplete="error"):
    """Read a results table written by :func:`write_rows`.

    Parameters
    ----------
    path : str or Path
    incomplete : {"error", "drop"}
        What to do with a CSV row that has fewer fields than the header (a
        file cut by a crash or a full disk): refuse the table, or leave the
        row out (a resumed sweep recomputes it).

    Returns
    -------
    list of dict
        One dict per row, the values typed by column (:data:`COLUMNS`).

    Raises
    ------
    ProblemFileError
        Unreadable file, columns that are not a sweep table's, a malformed
        or (with ``incomplete="error"``) cut row.

    Examples
    --------
    >>> import os, tempfile, h2lmi
    >>> spec = {"sweep": {"name": "tiny", "seed": 1, "instances": 2,
    ...                   "methods": ["riccati"]},
    ...         "instance": {"n": 2, "followers": 4}}
    >>> out = os.path.join(tempfile.mkdtemp(), "rows.csv")
    >>> _ = h2lmi.run_sweep(spec, out, workers=1, progress=False)
    >>> rows = h2lmi.read_rows(out)
    >>> [(r["instance"], r["method"], r["status"]) for r in rows]
    [(0, 'riccati', 'claimed'), (1, 'riccati', 'claimed')]
    """
    if incomplete not in ("error", "drop"):
        raise ParameterError("incomplete must be 'error' or 'drop'")
    path = Path(path)
    fmt = table_format(path)
    try:
        if fmt == "csv":
            with open(path, newline="") as fh:
                reader = csv.DictReader(fh)
                header = reader.fieldnames or []
                rows = []
                for k, r in enumerate(reader, start=2):
                    if None in r.values() or None in r:
                        if incomplete == "drop":
                            continue
                        got = sum(v is not None for v in r.values())
                        raise ProblemFileError(
                            f"{path}: line {k} has {got} of {len(header)} "
                            f"fields (was the file cut?)")
                    rows.append(r)
        else:
            import pyarrow.parquet as pq
            table = pq.read_table(path)
            header = table.column_names
            rows = table.to_pylist()
    except OSError as exc:
        raise ProblemFileError(f"cannot read {path}: {os_error_text(exc)}") from None
    except ProblemFileError:
        raise
    except Exception as exc:  # pyarrow's ArrowInvalid, csv.Error
        raise ProblemFileError(f"{path}: not a readable results table "
                               f"({exc})") from None
    missing = [c for c in COLUMNS if c not in header and c not in OPTIONAL_COLUMNS]
    if missing:
        raise ProblemFileError(f"{path}: not an h2lmi sweep table (missing "
                               f"columns {', '.join(missing[:5])})")
    try:
        return [normalise(r) for r in rows]
    except (TypeError, ValueError) as exc:
        raise ProblemFileError(f"{path}: malformed value ({exc})") from None


_PANDAS_DTYPES = {str: "string", int: "int64", float: "float64", bool: "bool"}


def read_frame(path):
    """A results table as a :class:`pandas.DataFrame` with one dtype per
    column whatever the rows hold (needs pandas): ``string`` for text
    (``status``, ``method``, ``error``...), ``int64``, ``float64`` (NaN for
    a missing number, ``inf`` for an unstable loop) and ``bool``, in the
    column order of :data:`COLUMNS`.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` table written by :func:`run_sweep`.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    ImportError
        pandas is not installed (it is not a dependency of h2lmi).
    ProblemFileError
        As :func:`read_rows`.

    Examples
    --------
    >>> import os, tempfile, h2lmi
    >>> spec = {"sweep": {"name": "tiny", "seed": 1, "instances": 2,
    ...                   "methods": ["riccati"]},
    ...         "instance": {"n": 2, "followers": 4}}
    >>> out = os.path.join(tempfile.mkdtemp(), "rows.csv")
    >>> _ = h2lmi.run_sweep(spec, out, workers=1, progress=False)
    >>> df = h2lmi.read_frame(out)
    >>> df[["instance", "method", "status"]].values.tolist()
    [[0, 'riccati', 'claimed'], [1, 'riccati', 'claimed']]
    """
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("read_frame needs pandas, which h2lmi does not "
                          "install; use read_rows(), or pip install pandas") from None
    rows = read_rows(path)
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    return df.astype({k: _PANDAS_DTYPES[t] for k, t in COLUMNS.items()})
