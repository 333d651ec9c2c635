"""One style for every figure: paper column widths, fonts, axes, files.

Figures are built without pyplot (no global state): :func:`figure` makes
a :class:`matplotlib.figure.Figure` of a journal's one- or two-column width
under this module's rc settings (applied only while the figure is built,
through :func:`styled`), and :func:`save` writes PDF (vector, for the
paper) and PNG (for notebooks and slides). The helpers put the axes in
the form a paper needs: integer ticks for sample numbers, plain numbers on
logarithmic axes, legends outside the data.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

__all__ = ["ONE_COLUMN", "TWO_COLUMN", "RC", "TIME_LABEL", "styled", "figure",
           "save", "integer_ticks", "plain_log_labels", "legend_outside",
           "decimate", "decimate_band"]

#: Figure widths in inches: one column and the full page of a two-column
#: paper (IEEE: 3.5 in and 7.16 in).
ONE_COLUMN = 3.5
TWO_COLUMN = 7.16
#: Axis label of every time axis.
TIME_LABEL = "t [s]"
#: rc settings every figure is built under.
RC = {
    "font.size": 8, "axes.titlesize": 9, "axes.labelsize": 8,
    "xtick.labelsize": 7, "ytick.labelsize": 7, "legend.fontsize": 7,
    "figure.titlesize": 10, "lines.linewidth": 1.0, "lines.markersize": 4,
    "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 200,
    "pdf.fonttype": 42, "ps.fonttype": 42,       # embed TrueType fonts
}


def styled(build):
    """Decorator: run a figure-building function under :data:`RC` (the
    settings are restored afterwards)."""
    @functools.wraps(build)
    def wrapper(*args, **kwargs):
        import matplotlib
        with matplotlib.rc_context(RC):
            return build(*args, **kwargs)
    return wrapper


def figure(rows=1, cols=1, *, width="two-column", height=None, sharex=False,
           sharey=False):
    """A constrained-layout figure with a grid of axes.

    Parameters
    ----------
    rows, cols : int
    width : {"one-column", "two-column"} or float
        Journal column width or inches.
    height : float, optional
        Inches (default: 1.9 per row plus 0.7).
    sharex, sharey : bool or {"row", "col", "all"}

    Returns
    -------
    (Figure, ndarray of Axes with shape (rows, cols))
    """
    from matplotlib.figure import Figure

    w = {"one-column": ONE_COLUMN, "two-column": TWO_COLUMN}.get(width, width)
    fig = Figure(figsize=(float(w), height or 1.9 * rows + 0.7),
                 layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=sharex, sharey=sharey)
    return fig, axes


@styled
def save(fig, path_stem):
    """Write ``path_stem.png`` and ``path_stem.pdf``; returns both paths."""
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in ("png", "pdf"):
        p = stem.with_suffix(f".{ext}")
        fig.savefig(p)
        out.append(p)
    return out


def integer_ticks(ax, axis="x"):
    """Only integer tick positions (sample numbers, iterations)."""
    from matplotlib.ticker import MaxNLocator
    getattr(ax, f"{axis}axis").set_major_locator(MaxNLocator(integer=True))


def plain_log_labels(ax, axis="y"):
    """Plain numbers (``0.5``, ``20``, ``1e-04`` far from 1) instead of
    ``10^k`` / ``2 x 10^1`` on a log axis; minor ticks labelled (2, 3, 4, 6)
    when the axis spans two decades or less."""
    from matplotlib.ticker import LogFormatter
    ax_ = getattr(ax, f"{axis}axis")
    ax_.set_major_formatter(LogFormatter(labelOnlyBase=False))
    ax_.set_minor_formatter(LogFormatter(labelOnlyBase=False,
                                         minor_thresholds=(2, 0.5)))


def legend_outside(fig, axes=None, **kwargs):
    """One figure legend to the right of the axes (never over the data),
    from the labelled artists of ``axes`` (default: every axes), each label
    once; ``loc="outside lower center"`` puts it below them."""
    handles, labels = [], []
    for ax in (axes if axes is not None else fig.axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        kwargs.setdefault("loc", "outside right upper")
        fig.legend(handles, labels, **kwargs)


def decimate(t, y, max_points=2000):
    """At most about ``max_points`` points of the series ``y(t)`` that keep
    its envelope: in each of ``max_points / 2`` bins the minimum and the
    maximum, in time order (a long noisy trajectory plots as it looks, in
    a small file).

    Parameters
    ----------
    t : (T,) array
    y : (T,) array

    Returns
    -------
    (t, y) : arrays
    """
    t, y = np.asarray(t), np.asarray(y)
    T = t.shape[0]
    bins = max(int(max_points) // 2, 1)
    if T <= max_points:
        return t, y
    edges = np.linspace(0, T, bins + 1).astype(int)
    idx = []
    for a, b in zip(edges[:-1], edges[1:]):
        seg = y[a:b]
        i, j = a + int(np.argmin(seg)), a + int(np.argmax(seg))
        idx += sorted({i, j})
    idx = np.asarray(idx)
    return t[idx], y[idx]


def decimate_band(t, lo, hi, max_points=2000):
    """A band ``lo(t) <= y <= hi(t)`` on at most ``max_points`` times that
    still covers it: per bin the smallest ``lo`` and the largest ``hi``, at
    both ends of the bin."""
    t, lo, hi = np.asarray(t), np.asarray(lo), np.asarray(hi)
    T = t.shape[0]
    if T <= max_points:
        return t, lo, hi
    bins = max(int(max_points) // 2, 1)
    edges = np.linspace(0, T, bins + 1).astype(int)
    lo_b = np.minimum.reduceat(lo, edges[:-1])
    hi_b = np.maximum.reduceat(hi, edges[:-1])
    tt = np.column_stack([t[edges[:-1]], t[edges[1:] - 1]]).ravel()
    return tt, np.repeat(lo_b, 2), np.repeat(hi_b, 2)
