"""Summaries and figures of a sweep's results table.

Per method: how many rows, failures and unstable designs; the median of
``J / lower bound`` (how far the design is from the best any protocol of
the paper's form can do); the share of *claimed* bounds that the exact cost
violates; the median ``gamma / J`` of *certified* bounds (how loose a valid
bound is); the medians of the a-priori and a-posteriori bounds of every
design's gains over ``J`` (columns ``a_priori_gamma`` and
``a_posteriori_gamma``); and the median design time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..studies.style import figure, legend_outside, plain_log_labels, save, styled
from .results import read_rows

__all__ = ["MethodSummary", "summarise", "summary_table", "report_figures",
           "load_report"]


@dataclass(frozen=True)
class MethodSummary:
    """Summary of one method's rows (medians ignore rows without the value)."""

    method: str
    rows: int
    errors: int
    unstable: int
    median_J_over_lower_bound: float
    claimed: int
    violated: int
    certified: int
    median_certified_gamma_over_J: float
    median_seconds: float
    median_a_priori_over_J: float = math.nan
    median_a_posteriori_over_J: float = math.nan
    a_priori_count: int = 0

    @property
    def violated_share(self):
        """Violated claimed bounds / claimed bounds (NaN without any)."""
        total = self.claimed + self.violated
        return self.violated / total if total else math.nan

    def to_dict(self):
        """Plain data (NaN stays NaN)."""
        d = dict(self.__dict__)
        d["violated_share"] = self.violated_share
        return d


def _median(values):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    return float(np.median(v)) if v.size else math.nan


def _ratio(row, key):
    v, J = row.get(key, math.nan), row["J"]
    return v / J if np.isfinite(v) and 0 < J < math.inf else math.nan


def summarise(rows):
    """:class:`MethodSummary` per method, in first-appearance order."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    for m in methods:
        rs = [r for r in rows if r["method"] == m]
        ok = [r for r in rs if r["status"] != "error"]
        cert = [r for r in ok if r["status"] == "certified"]
        out.append(MethodSummary(
            m, len(rs), len(rs) - len(ok),
            sum(1 for r in ok if not r["stable"]),
            _median(r["J_over_lower_bound"] for r in ok),
            sum(1 for r in ok if r["status"] == "claimed"),
            sum(1 for r in ok if r["status"] == "violated"),
            len(cert), _median(r["gamma_over_J"] for r in cert),
            _median(r["seconds"] for r in ok),
            _median(_ratio(r, "a_priori_gamma") for r in ok),
            _median(_ratio(r, "a_posteriori_gamma") for r in ok),
            sum(1 for r in ok if np.isfinite(r.get("a_priori_gamma", math.nan)))))
    return out


def _f(x, fmt):
    return "-" if not np.isfinite(x) else format(x, fmt)


def summary_table(rows):
    """The per-method summary as fixed-width text, followed by the most
    frequent error messages."""
    head = (f"{'method':<10} {'rows':>5} {'errors':>6} {'unstable':>8} "
            f"{'med J/LB':>9} {'claimed':>7} {'violated':>8} {'viol %':>7} "
            f"{'certified':>9} {'med gamma/J':>11} {'a priori':>8} "
            f"{'apri/J':>7} {'apost/J':>8} {'med s':>7}")
    lines = [head, "-" * len(head)]
    for s in summarise(rows):
        lines.append(
            f"{s.method:<10} {s.rows:>5} {s.errors:>6} {s.unstable:>8} "
            f"{_f(s.median_J_over_lower_bound, '.4g'):>9} {s.claimed:>7} "
            f"{s.violated:>8} {_f(100 * s.violated_share, '.1f'):>7} "
            f"{s.certified:>9} {_f(s.median_certified_gamma_over_J, '.4g'):>11} "
            f"{s.a_priori_count:>8} {_f(s.median_a_priori_over_J, '.4g'):>7} "
            f"{_f(s.median_a_posteriori_over_J, '.4g'):>8} "
            f"{_f(s.median_seconds, '.3f'):>7}")
    errs = {}
    for r in rows:
        if r["status"] == "error":
            key = (r["method"], r["error"].split(":")[0])
            errs[key] = errs.get(key, 0) + 1
    if errs:
        lines.append("")
        lines.append("errors by method and kind:")
        for (m, kind), n in sorted(errs.items(), key=lambda kv: -kv[1]):
            lines.append(f"  {m:<10} {kind:<28} {n}")
    instances = len({r["instance"] for r in rows})
    lines.insert(0, f"{instances} instances, {len(rows)} rows\n")
    return "\n".join(lines)


def _boxes(ax, methods, rows, column, keep_row, ylabel, title):
    """Log-scale box plots of ``column`` per method (methods without a
    finite value are left out)."""
    data = [[r[column] for r in rows if r["method"] == m and keep_row(r)
             and np.isfinite(r[column])] for m in methods]
    keep = [k for k, d in enumerate(data) if d]
    if keep:
        ax.boxplot([data[k] for k in keep], tick_labels=[methods[k] for k in keep])
    ax.set_yscale("log")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_ylabel(ylabel)
    ax.set_xlabel("method")
    ax.set_title(title)
    ax.tick_params(axis="x", labelrotation=30)
    plain_log_labels(ax, "y")


@styled
def report_figures(rows, outdir):
    """Write the report's figures (PNG and PDF) into ``outdir``.

    ``distributions``: ``J / lower bound`` per method (log scale) and the
    certified ``gamma / J``; ``violations``: exact ``J`` against ``gamma``
    for every design, coloured by status (points above the diagonal are
    violated bounds).

    Returns
    -------
    list of Path
    """
    methods = list(dict.fromkeys(r["method"] for r in rows))
    ok = [r for r in rows if r["status"] != "error" and np.isfinite(r["J"])]
    paths = []

    fig, axes = figure(1, 2, height=3.0)
    ax1, ax2 = axes[0]
    _boxes(ax1, methods, ok, "J_over_lower_bound", lambda r: True,
           "J / lower bound", "distance from the lower bound")
    _boxes(ax2, methods, ok, "gamma_over_J", lambda r: r["status"] == "certified",
           "certified gamma / J", "looseness of certified bounds")
    paths += save(fig, f"{outdir}/distributions")

    fig, axes = figure(1, 1, width=5.0, height=4.0)
    ax = axes[0, 0]
    colours = {"certified": "tab:green", "claimed": "tab:blue",
               "violated": "tab:red"}
    pos = [r for r in ok if r["J"] > 0 and r["gamma"] > 0 and np.isfinite(r["gamma"])]
    for status, c in colours.items():
        pts = [(r["gamma"], r["J"]) for r in pos if r["status"] == status]
        if pts:
            g, J = np.array(pts).T
            ax.scatter(g, J, s=10, c=c, alpha=0.6, label=f"{status} ({len(pts)})")
    if pos:
        lo = min(min(r["J"], r["gamma"]) for r in pos)
        hi = max(max(r["J"], r["gamma"]) for r in pos)
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="J = gamma")
        ax.set_xscale("log")
        ax.set_yscale("log")
        legend_outside(fig)
    ax.set_xlabel("bound gamma")
    ax.set_ylabel("exact J")
    ax.set_title("bounds against exact costs (above the line: violated)")
    paths += save(fig, f"{outdir}/violations")
    return paths


def load_report(path):
    """Rows of a results table and its summary text."""
    rows = read_rows(path)
    return rows, summary_table(rows)
