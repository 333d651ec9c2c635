"""Every design method on one problem, next to the exact cost and the
lower bound: :func:`compare` and the :class:`Comparison` table."""

from __future__ import annotations

import csv
import html
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._environment import environment
from .._json import dumps, jsonable
from .._matlab import save_mat
from .._validation import problem_kind
from ..errors import (
    H2LMIError,
    InputError,
    MethodFailedError,
    NumericalError,
    ParameterError,
    ProblemFileError,
    os_error_text,
)
from ..evaluate.optimal import lower_bound
from ..methods.registry import available_methods, design, directed_methods, get_method
from ..methods.result import ratio_to_lower_bound
from ..model.problem import Problem
from .certificates import side_certificates

__all__ = ["Comparison", "Row", "compare"]


@dataclass(frozen=True, eq=False)
class Row:
    """One method's outcome: a :class:`~h2lmi.methods.result.Result` or an error."""

    method: str
    result: object = None
    error: str = ""
    seconds: float = 0.0
    certificates: object = None

    def as_dict(self, lower, *, matrices=False):
        """Flat record (``J`` etc. ``None`` for failed methods)."""
        r = self.result
        c = self.certificates or {}
        d = {"method": self.method, "gamma": None, "status": "failed", "J": None,
             "J_rel_error": None, "h2_norm": None, "J_over_lower_bound": None,
             "stable": None,
             "a_priori_gamma": c.get("a_priori_gamma"),
             "a_posteriori_gamma": c.get("a_posteriori_gamma"),
             "seconds": self.seconds, "error": self.error or None}
        if r is not None:
            d.update(gamma=r.gamma, status=r.status, J=r.J,
                     J_rel_error=r.cost.rel_error, h2_norm=r.h2_norm,
                     stable=r.stable,
                     J_over_lower_bound=ratio_to_lower_bound(r.J, lower))
            if matrices:
                d["F"], d["G"] = r.F, r.G
        return d


@dataclass(frozen=True, eq=False)
class Comparison:
    """Results of several methods on one problem.

    Attributes
    ----------
    kind : str
    name : str
    lower_bound : float or None
        ``tr(L1^2) J0*`` / ``sum_i (L1^2)_ii J_i*``; ``None`` when the
        single-agent optimum does not exist (see ``lower_bound_error``).
    rows : tuple of Row
    lower_bound_error : str
    """

    kind: str
    name: str
    lower_bound: float | None
    rows: tuple
    lower_bound_error: str = ""

    def __getitem__(self, method):
        """The :class:`~h2lmi.methods.result.Result` of ``method``.

        Raises
        ------
        ParameterError
            No row for ``method``.
        MethodFailedError
            ``method`` failed on this problem (the message is its error).
        """
        for row in self.rows:
            if row.method == method:
                if row.result is None:
                    raise MethodFailedError(f"{method} failed on this problem: "
                                            f"{row.error}")
                return row.result
        raise ParameterError(f"no row for method {method!r} in this comparison "
                             f"(rows: {', '.join(r.method for r in self.rows)})")

    def records(self, *, matrices=False):
        """One flat dict per method."""
        return [r.as_dict(self.lower_bound, matrices=matrices) for r in self.rows]

    def to_dict(self):
        """The ``h2lmi compare --json`` document."""
        lb = self.lower_bound
        return jsonable({
            "kind": self.kind, "name": self.name, "lower_bound": lb,
            "lower_bound_norm": None if lb is None else float(np.sqrt(lb)),
            "lower_bound_error": self.lower_bound_error or None,
            "methods": self.records(matrices=True)})

    def to_frame(self):
        """The table as a :class:`pandas.DataFrame` indexed by method (needs
        pandas).

        Columns: ``gamma``, ``status``, ``J``, ``J_rel_error`` (its estimated
        relative error), ``h2_norm``, ``lower_bound``,
        ``J_over_lower_bound``, ``stable``, ``a_priori_gamma``,
        ``a_posteriori_gamma``, ``seconds``, ``error`` (float columns are
        ``float64`` with NaN for a missing value, ``stable`` the nullable
        ``boolean``, text columns ``string``) and ``F``, ``G`` (the gains as
        objects, ``None`` for a failed method).

        Raises
        ------
        ImportError
            pandas is not installed (it is not a dependency of h2lmi).
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Comparison.to_frame needs pandas, which h2lmi "
                              "does not install; use records() or to_dict() "
                              "instead, or pip install pandas") from None
        recs = self.records(matrices=True)
        for r in recs:
            r["lower_bound"] = self.lower_bound
            r.setdefault("F", None)
            r.setdefault("G", None)
        df = pd.DataFrame(recs).set_index("method")
        floats = ["gamma", "J", "J_rel_error", "h2_norm", "lower_bound",
                  "J_over_lower_bound", "a_priori_gamma", "a_posteriori_gamma",
                  "seconds"]
        df[floats] = df[floats].astype("float64")
        df["stable"] = df["stable"].astype("boolean")
        df[["status", "error"]] = df[["status", "error"]].astype("string")
        order = ["gamma", "status", "J", "J_rel_error", "h2_norm", "lower_bound",
                 "J_over_lower_bound", "stable", "a_priori_gamma",
                 "a_posteriori_gamma", "seconds", "error", "F", "G"]
        return df[order]

    def save(self, path):
        """Write the comparison to ``path`` (.json and .mat with the numerical
        ``environment`` it was computed in): ``.json`` (:meth:`to_dict`),
        ``.csv`` (one row per method, no gains) or ``.mat`` (``kind``,
        ``name``, ``lower_bound``, ``methods``: a cell array of one struct per
        method with its gains, and ``table``: a struct of columns for
        ``struct2table``).

        Raises
        ------
        ProblemFileError
            Unknown extension, or the file cannot be written.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        try:
            if suffix == ".json":
                path.write_text(dumps({**self.to_dict(),
                                       "environment": environment()}) + "\n")
            elif suffix == ".csv":
                recs = jsonable(self.records())
                with open(path, "w", newline="") as fh:
                    w = csv.DictWriter(fh, fieldnames=list(recs[0]))
                    w.writeheader()
                    w.writerows(recs)
            elif suffix == ".mat":
                doc = self.to_dict()
                recs = jsonable(self.records())
                table = {k: [np.nan if r[k] is None else r[k] for r in recs]
                         if k not in ("method", "status", "error")
                         else [r[k] or "" for r in recs] for k in recs[0]}
                save_mat(path, {**doc, "table": table, "environment": environment()})
            else:
                raise ProblemFileError(f"{path}: a comparison is written as "
                                       f".json, .csv or .mat")
        except OSError as exc:
            raise ProblemFileError(f"cannot write {path}: "
                                   f"{os_error_text(exc)}") from None

    _COLS = (("method", "method", "{}"), ("gamma", "gamma", "{:.6g}"),
             ("status", "status", "{}"), ("J", "exact J", "{:.6g}"),
             ("h2_norm", "||T||_H2", "{:.6g}"),
             ("J_over_lower_bound", "J / LB", "{:.4f}"),
             ("a_priori_gamma", "a priori", "{:.6g}"),
             ("a_posteriori_gamma", "a posteriori", "{:.6g}"),
             ("seconds", "seconds", "{:.3f}"))

    def _cells(self):
        out = []
        for rec in self.records():
            row = []
            for key, _, fmt in self._COLS:
                v = rec[key]
                row.append("-" if v is None else fmt.format(v))
            out.append((row, rec["error"]))
        return out

    def table(self):
        """Plain-text table, with the lower bound and any errors below it."""
        head = [c[1] for c in self._COLS]
        cells = self._cells()
        body = [r for r, _ in cells]
        w = [max(len(x[i]) for x in [head] + body) for i in range(len(head))]
        fmt = lambda r: "  ".join(x.ljust(w[i]) if i in (0, 2) else x.rjust(w[i])  # noqa: E731
                                  for i, x in enumerate(r))
        lines = [fmt(head), "-" * (sum(w) + 2 * (len(w) - 1))]
        lines += [fmt(r) for r in body]
        lb = self.lower_bound
        lines.append("")
        if lb is not None:
            lines.append(f"lower bound (no protocol of this form does better): "
                         f"J >= {lb:.6g}, ||T||_H2 >= {np.sqrt(lb):.6g}")
        else:
            lines.append(f"lower bound unavailable: {self.lower_bound_error}")
        for (r, err) in cells:
            if err:
                lines.append(f"{r[0]} failed: {err}")
        lines.append("status: certified = valid theorem re-verified in floating "
                     "point; claimed = the paper's Theorem 7/8 reduction (not "
                     "valid in general); violated = claimed but J > gamma")
        return "\n".join(lines)

    def __str__(self):
        return self.table()

    def _repr_html_(self):
        head = "".join(f"<th>{html.escape(c[1])}</th>" for c in self._COLS)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in r)
                       + "</tr>" for r, _ in self._cells())
        lb = self.lower_bound
        foot = (f"lower bound J &ge; {lb:.6g}" if lb is not None
                else f"lower bound unavailable: {html.escape(self.lower_bound_error)}")
        return f"<table><tr>{head}</tr>{body}</table><p>{foot}</p>"


def _selected_methods(methods, kind, directed):
    """The registry entries of ``methods`` (default: every method for
    ``kind`` and the graph's direction), refused when malformed."""
    if methods is None:
        methods = directed_methods() if directed else available_methods(kind)
    if isinstance(methods, str):
        methods = [methods]
    try:
        names = list(methods)
    except TypeError:
        raise ParameterError(f"methods must be a sequence of method names, got "
                             f"{methods!r}") from None
    if any(not isinstance(n, str) or not n for n in names):
        raise ParameterError(f"methods must be non-empty method names, got "
                             f"{names!r}")
    if not names:
        raise ParameterError("methods is empty: name at least one method "
                             f"({', '.join(available_methods(kind))})")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"method(s) named twice: {', '.join(map(str, dup))}")
    return [get_method(n, kind) for n in names]


def compare(problem: Problem, methods: Sequence[str] | None = None, *,
            progress: Callable[[str], object] | None = None,
            certificates: bool = True, **options: object) -> Comparison:
    """Run several design methods on ``problem`` and tabulate them.

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    methods : sequence of str, optional
        Default: every registered method that supports the problem's kind.
    progress : callable, optional
        Called as ``progress(method)`` before each method runs.
    certificates : bool
        Also certify every homogeneous design's gains a priori (from the
        graph's moments, :func:`h2lmi.studies.certificates.side_certificates`) and a
        posteriori (from all eigenvalues): the ``a_priori_gamma`` and
        ``a_posteriori_gamma`` of each row.
    **options
        Passed to each method that accepts them (e.g. ``delta``, ``eta``,
        solver settings); an option no selected method accepts is an error.

    Returns
    -------
    Comparison
        A method that fails numerically appears as a row with its error;
        bad input still raises.

    Raises
    ------
    ParameterError
        Unknown, repeated or no methods; an option no method accepts.

    Examples
    --------
    >>> import h2lmi
    >>> problem = h2lmi.builtin_problem("paper-homogeneous")
    >>> c = h2lmi.compare(problem, ["riccati", "li2017"], certificates=False)
    >>> [(row.method, row.result.status) for row in c.rows]
    [('riccati', 'claimed'), ('li2017', 'certified')]
    >>> round(c.lower_bound, 4)
    2.9427
    """
    kind = problem_kind(problem, "compare")
    directed = kind == "homogeneous" and problem.graph.directed
    ms = _selected_methods(methods, kind, directed)
    options = {k: v for k, v in options.items() if v is not None}
    accepted = set().union(*(m.options(problem.kind, directed) for m in ms)) \
        if ms else set()
    unknown = sorted(set(options) - accepted)
    if unknown:
        raise ParameterError(f"no selected method takes option(s) "
                             f"{', '.join(unknown)}")
    try:
        lb, lb_err = lower_bound(problem), ""
    except H2LMIError as exc:
        lb, lb_err = None, str(exc)
    rows = []
    for m in ms:
        if progress is not None:
            progress(m.name)
        opts = {k: v for k, v in options.items() if k in m.options(problem.kind)}
        # a method that takes starting gains starts from the designs this
        # comparison already has
        opts = m.with_starts(problem.kind, opts, [r.result for r in rows])
        t0 = time.perf_counter()
        try:
            res = design(problem, m.name, **opts)
        except InputError:
            raise
        except Exception as exc:    # any failure of one method is its row
            text = " ".join(str(exc).split())
            if not isinstance(exc, NumericalError):
                text = f"{type(exc).__name__}: {text}"
            rows.append(Row(m.name, None, text, time.perf_counter() - t0))
            continue
        extra = None
        if certificates:
            try:
                extra = side_certificates(problem, res)
            except InputError:
                raise
            except Exception as exc:   # the design row stands without them
                extra = {"a_priori_gamma": None, "a_posteriori_gamma": None,
                         "a_priori_reason": f"{type(exc).__name__}: {exc}"}
        rows.append(Row(m.name, replace(res, lower_bound=lb), "", res.seconds,
                        extra))
    return Comparison(problem.kind, problem.name, lb, tuple(rows), lb_err)
