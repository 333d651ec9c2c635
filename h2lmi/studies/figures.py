"""Figures: trajectories, Monte Carlo over disturbance matrices, bound ladders.

Every function returns a :class:`matplotlib.figure.Figure` built without
pyplot (no global state) in the one style of :mod:`h2lmi.studies.style`;
:func:`save` writes it as PNG and PDF. :func:`paper_figures` makes the
analogues of the paper's Figures 2-7 plus a bound ladder for each example
(``h2lmi paper --figures DIR``).
"""

from __future__ import annotations

import contextlib
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._processes import single_threaded_children
from .._validation import positive_int, random_generator
from ..errors import ExecutorError, H2LMIError
from ..evaluate.h2 import h2_cost
from ..evaluate.optimal import lower_bound
from ..methods.registry import design
from ..methods.riccati import directed_riccati_gains
from ..model.io import builtin_problem
from ..model.problem import HeterogeneousProblem, HomogeneousProblem
from .compare import compare
from .simulate import simulate
from .style import (
    TIME_LABEL,
    decimate,
    decimate_band,
    figure,
    integer_ticks,
    legend_outside,
    plain_log_labels,
    save,
    styled,
)

__all__ = ["trajectory_figure", "monte_carlo", "MonteCarlo", "monte_carlo_figure",
           "directed_figure",
           "bound_ladder_figure", "save", "paper_figures"]

_STATUS_STYLE = {"certified": ("s", "tab:green"), "claimed": ("^", "tab:orange"),
                 "violated": ("X", "tab:red")}
#: Points per plotted line (longer trajectories keep their envelope).
MAX_POINTS = 2000


def _series(traj, what):
    """(followers (T, M, d), leaders (T, K, d) or None, label)."""
    if what == "eps":
        return traj.outputs["eps"], None, "eps"
    if traj.kind == "homogeneous":
        return traj.block("x_f"), traj.block("x_l"), "x"
    return traj.outputs["z_f"], traj.outputs["z_l"], "z"


@styled
def trajectory_figure(trajectories, labels, *, what="state", title=None):
    """Trajectories side by side (one column per design, shared y axes so
    designs compare at a glance).

    Parameters
    ----------
    trajectories : sequence of Trajectory
    labels : sequence of str
        Column titles (the design: method, ``||T||``...).
    what : {"state", "eps"}
        ``"state"``: follower and leader states (homogeneous) or outputs
        (heterogeneous), one row per component, the leaders' convex hull
        (its projection on the component) shaded; ``"eps"``: the
        containment error ``eps = (L1 (x) I) z_f + (L2 (x) I) z_l`` of every
        follower (``sum_j a_ij (z_i - z_j)`` over its neighbours, leaders
        included), one row per component.
    title : str, optional
        Figure title (name the problem).
    """
    f0, _, sym = _series(trajectories[0], what)
    d = f0.shape[2]
    fig, axes = figure(d, len(trajectories), height=1.5 * d + 0.9, sharex=True,
                       sharey="row")
    for j, (tr, lab) in enumerate(zip(trajectories, labels)):
        fol, lead, sym = _series(tr, what)
        t = tr.t
        for k in range(d):
            ax = axes[k, j]
            if lead is not None:
                tb, lo, hi = decimate_band(t, lead[:, :, k].min(axis=1),
                                           lead[:, :, k].max(axis=1), MAX_POINTS)
                ax.fill_between(tb, lo, hi, color="0.85", label="leaders' hull")
                for i in range(lead.shape[1]):
                    ax.plot(*decimate(t, lead[:, i, k], MAX_POINTS), "k--",
                            label="leaders" if i == 0 else None)
            for i in range(fol.shape[1]):
                ax.plot(*decimate(t, fol[:, i, k], MAX_POINTS),
                        color=f"C{i % 10}", label=f"follower {i + 1}")
            if j == 0:
                ax.set_ylabel(f"eps_{k + 1}" if what == "eps" else f"{sym}_{k + 1}")
            if k == 0:
                ax.set_title(lab)
        axes[-1, j].set_xlabel(TIME_LABEL)
    legend_outside(fig, axes[:, 0])
    if title:
        fig.suptitle(title)
    return fig


@dataclass(frozen=True, eq=False)
class MonteCarlo:
    """Exact ``||T||_H2`` per random disturbance matrix and method.

    Attributes
    ----------
    norms : dict of method -> (samples,) array (``nan`` where a method failed)
    lower_bound : (samples,) array of ``sqrt(lower bound)``
    E : list of the sampled disturbance matrices
    """

    kind: str
    norms: dict
    lower_bound: np.ndarray
    E: list

    def summary(self):
        """Per method: median norm and the share of samples below each other."""
        out = {}
        for m, v in self.norms.items():
            out[m] = {"median": float(np.nanmedian(v)),
                      "failed": int(np.isnan(v).sum())}
        return out


def _random_E(problem, rng, amplitude=0.5):
    """The paper's random disturbance structure (Section 5)."""
    if problem.kind == "homogeneous":
        e = rng.uniform(-amplitude, amplitude, 6)
        return np.array([[e[0], 0, e[3]], [e[1], 0, e[4]], [e[2], 0, e[5]]])
    return tuple(np.column_stack([np.zeros(3), rng.uniform(-amplitude, amplitude, 3)])
                 for _ in problem.followers)


def _mc_sample(task):
    """One Monte Carlo sample: ``(sqrt(lower bound), {method: ||T||})``,
    ``nan`` where something failed (a top-level function: it runs in worker
    processes too)."""

    problem, E, methods, options = task
    norms = dict.fromkeys(methods, np.nan)
    try:
        if problem.kind == "homogeneous":
            p = HomogeneousProblem(problem.agent.replace(E=E), problem.graph)
        else:
            p = HeterogeneousProblem(problem.leader, tuple(
                a.replace(E=e) for a, e in zip(problem.followers, E)),
                problem.graph)
        lb = float(np.sqrt(lower_bound(p)))
    except H2LMIError:
        return np.nan, norms
    for m in methods:
        try:
            norms[m] = design(p, m, **options.get(m, {})).h2_norm
        except H2LMIError:
            pass
    return lb, norms


def monte_carlo(problem, *, samples=100, seed=0, methods=None, amplitude=0.5,
                progress=None, options=None, workers=1):
    """Redesign and evaluate for random disturbance matrices (paper Figs 2, 5).

    Homogeneous: ``E = [[e1, 0, e4], [e2, 0, e5], [e3, 0, e6]]``;
    heterogeneous: ``E_i = [[0, e1], [0, e2], [0, e3]]`` per follower, with
    ``|e| <= amplitude``, the structure of the paper's examples (which keeps
    ``D1 E^T = 0``).

    Parameters
    ----------
    methods : sequence of str
        Default ``("riccati", peer, "certified")`` with the peer
        ``li2017`` / ``qin2018``.
    progress : callable, optional
        Called as ``progress(done, samples)`` after each sample finishes.
    options : dict, optional
        Keyword options per method. Default: ``certified`` without the
        descent refinement (``refine=False``, the Kalman-type design with its
        mode-dependent certificate: far cheaper per sample).
    workers : int
        Processes for the samples (they are independent; the same numbers
        for any ``workers``: the matrices ``E`` are drawn first, in order).
        Workers are spawned with one BLAS thread each
        (benchmarks/paper_figures_time.py times both).

    Raises
    ------
    ExecutorError
        A worker process died (e.g. the main script is not importable).
    """


    samples = positive_int("samples", samples)
    workers = positive_int("workers", workers)
    peer = "li2017" if problem.kind == "homogeneous" else "qin2018"
    methods = tuple(methods or ("riccati", peer, "certified"))
    if options is None:
        options = {"certified": {"refine": False}} if problem.kind == "homogeneous" \
            else {}
    rng = random_generator(seed)
    Es = [_random_E(problem, rng, amplitude) for _ in range(samples)]
    tasks = [(problem, E, methods, options) for E in Es]
    if workers == 1 or samples == 1:
        results = []
        for s, t in enumerate(tasks):
            results.append(_mc_sample(t))
            if progress:
                progress(s + 1, samples)
    else:
        results = []
        try:
            with single_threaded_children(), ProcessPoolExecutor(
                    max_workers=min(workers, samples),
                    mp_context=multiprocessing.get_context("spawn")) as pool:
                for s, r in enumerate(pool.map(_mc_sample, tasks)):
                    results.append(r)
                    if progress:
                        progress(s + 1, samples)
        except BrokenProcessPool:
            raise ExecutorError("monte_carlo: a worker process died (spawned "
                                "workers re-import the main script: run from "
                                "a file or a notebook, not from standard "
                                "input; or use workers=1)") from None
    lb = np.array([r[0] for r in results], dtype=float)
    norms = {m: np.array([r[1][m] for r in results], dtype=float) for m in methods}
    return MonteCarlo(problem.kind, norms, lb, Es)


@styled
def monte_carlo_figure(mc, *, labels=None, title=None):
    """``||T||_H2`` per sample for each method, with the lower bound.

    Parameters
    ----------
    mc : MonteCarlo
    labels : dict, optional
        Method -> legend label.
    title : str, optional
        Figure title (name the problem and the sample count).
    """
    fig, axes = figure(1, 1, height=2.9)
    ax = axes[0, 0]
    x = np.arange(1, len(mc.lower_bound) + 1)
    labels = labels or {}
    markers = ["o", "s", "^", "D", "v"]
    for k, (m, v) in enumerate(mc.norms.items()):
        ax.plot(x, v, markers[k % len(markers)], ms=3, label=labels.get(m, m))
    ax.plot(x, mc.lower_bound, "k_", ms=7,
            label="lower bound: no protocol of this form does better")
    ax.set_yscale("log")
    ax.set_xlabel("random disturbance matrix (sample)")
    ax.set_ylabel("exact ||T||_H2")
    integer_ticks(ax, "x")
    ax.grid(True, which="both", alpha=0.3)
    plain_log_labels(ax, "y")
    legend_outside(fig)
    if title:
        ax.set_title(title)
    return fig


@styled
@styled
def directed_figure(problem, descent=None, *, scales=None, title=None):
    """A directed follower graph: the eigenvalues of ``L1`` in the complex
    plane, and the exact ``J`` of the directed Riccati recipe as its coupling
    gain ``c`` is scaled (the recipe's ``c = 1 / (2 min Re lambda)`` marked,
    ``descent``'s J as a line when given)."""

    lam = problem.graph.complex_eigenvalues
    F, G, _, _, c, re_min = directed_riccati_gains(problem)
    scales = np.geomspace(0.5, 16, 25) if scales is None else np.asarray(scales)
    J = np.array([h2_cost(problem, s * F, G).J for s in scales])
    fig, axes = figure(1, 2)
    ax = axes[0, 0]
    ax.plot(lam.real, lam.imag, "o", color="tab:blue", ms=5)
    ax.axvline(re_min, color="0.5", ls=":", lw=1, label="min Re lambda")
    ax.set_xlabel("Re lambda(L1)")
    ax.set_ylabel("Im lambda(L1)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax = axes[0, 1]
    ax.plot(scales * c, J, "-", color="tab:blue", label="riccati gains, coupling c")
    ax.axvline(c, color="0.5", ls=":", lw=1, label="c = 1 / (2 min Re lambda)")
    if descent is not None:
        ax.axhline(descent.J, color="tab:green", ls="--", lw=1,
                   label=f"descent, J = {descent.J:.6g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("coupling gain c")
    ax.set_ylabel("exact J")
    ax.grid(True, which="both", alpha=0.3)
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator
    lo, hi = np.log2(scales.min() * c), np.log2(scales.max() * c)
    ax.xaxis.set_major_locator(FixedLocator(2.0 ** np.arange(np.ceil(lo),
                                                             np.floor(hi) + 1)))
    ax.xaxis.set_major_formatter(lambda v, _pos: f"{v:g}")
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    plain_log_labels(ax, "y")
    legend_outside(fig)
    fig.suptitle(title or f"{problem.name or 'directed graph'}: spectrum and "
                          f"coupling gain")
    return fig


def bound_ladder_figure(comparison, *, title=None):
    """Lower bound, exact ``J`` and ``gamma`` of every method, statuses marked."""
    rows = [r for r in comparison.rows if r.result is not None]
    fig, axes = figure(1, 1, height=0.35 * len(rows) + 1.8)
    ax = axes[0, 0]
    y = np.arange(len(rows))[::-1]
    seen = set()
    for yi, row in zip(y, rows):
        r = row.result
        ax.plot([r.J, r.gamma], [yi, yi], color="0.7", lw=1, zorder=1)
        ax.plot(r.J, yi, "o", color="tab:blue", ms=6, zorder=3,
                label="exact J" if "J" not in seen else None)
        seen.add("J")
        mk, col = _STATUS_STYLE[r.status]
        ax.plot(r.gamma, yi, mk, color=col, ms=7, zorder=2,
                label=f"gamma ({r.status})" if r.status not in seen else None)
        seen.add(r.status)
    if comparison.lower_bound is not None:
        ax.axvline(comparison.lower_bound, color="k", ls="--", lw=1,
                   label="lower bound: no protocol of this form does better")
    ax.set_yticks(y, [row.method for row in rows])
    ax.set_xscale("log")
    ax.set_xlabel("cost (J = ||T||_H2^2)")
    ax.set_ylabel("method")
    ax.grid(True, axis="x", which="both", alpha=0.3)
    plain_log_labels(ax, "x")
    legend_outside(fig, loc="outside lower center", ncols=2)
    ax.set_title(title or f"bound ladder: {comparison.name or comparison.kind}")
    return fig


def _mc_line(name, mc, peer):
    ours, other = mc.norms["riccati"], mc.norms[peer]
    ok = ~(np.isnan(ours) | np.isnan(other))
    below = int(np.sum(ours[ok] < other[ok]))
    ratio = float(np.median(other[ok] / ours[ok])) if ok.any() else float("nan")
    return (f"{name}: Monte Carlo over {len(ours)} random E: ours (riccati) "
            f"below {peer} on {below}/{int(ok.sum())} samples, median "
            f"||T|| ratio {peer} / ours {ratio:.3g}")


def paper_figures(outdir, *, samples=100, seed=0, progress=None, workers=1,
                  bar=False):
    """All figures for both paper examples; returns the written paths.

    Per example: trajectories (states / outputs and ``eps``, with noise) of
    the paper's design next to the peer's, the containment transient without
    noise, the Monte Carlo comparison over ``samples`` random disturbance
    matrices (the paper's figures use 100), and the bound ladder of
    :func:`h2lmi.compare`. ``workers`` processes share the Monte Carlo
    samples (:func:`monte_carlo`).

    Parameters
    ----------
    progress : callable, optional
        Called with one line per figure written (what it shows, e.g. the
        Monte Carlo outcome).
    bar : bool
        Show a tqdm progress bar over the Monte Carlo samples (stderr);
        otherwise ``progress`` gets a line before the samples start (the
        command line shows the bar only on a terminal).
    """

    samples = positive_int("samples", samples)
    random_generator(seed)              # a bad seed fails before any figure
    outdir = Path(outdir)
    say = progress or (lambda line: None)
    written = []
    for name, peer, short in (("paper-homogeneous", "li2017", "homogeneous"),
                              ("paper-heterogeneous", "qin2018", "heterogeneous")):
        p = builtin_problem(name)
        ours, other = design(p, "riccati"), design(p, peer)
        trs = [simulate(p, r.F, r.G, protocol=r.design.protocol, seed=seed)
               for r in (ours, other)]
        labels = [f"ours (riccati), ||T|| = {ours.h2_norm:.4g}",
                  f"{peer}, ||T|| = {other.h2_norm:.4g}"]
        written += save(trajectory_figure(trs, labels, title=f"{name}: with noise"),
                        outdir / f"{short}_trajectories")
        written += save(trajectory_figure(trs, labels, what="eps",
                                          title=f"{name}: eps with noise"),
                        outdir / f"{short}_eps")
        say(f"{name}: trajectories and eps with noise, ours ||T|| = "
            f"{ours.h2_norm:.4g} vs {peer} {other.h2_norm:.4g}")
        quiet = [simulate(p, r.F, r.G, protocol=r.design.protocol, noise=False)
                 for r in (ours, other)]
        written += save(trajectory_figure(quiet, labels,
                                          title=f"{name}: without noise"),
                        outdir / f"{short}_containment")
        say(f"{name}: containment without noise, final hull distance "
            f"{quiet[0].final_hull_distance:.3g} (ours) and "
            f"{quiet[1].final_hull_distance:.3g} ({peer}) at t = {quiet[0].t[-1]:g}")
        if not bar:                 # a log gets a line, not a bar's updates
            say(f"{name}: Monte Carlo over {samples} random E on {workers} "
                f"worker(s) ...")
        with _progress_bar(bar, samples, f"{name} Monte Carlo") as tick:
            mc = monte_carlo(p, samples=samples, seed=seed, workers=workers,
                             progress=tick)
        written += save(monte_carlo_figure(
            mc, labels={"riccati": "ours (riccati)"},
            title=f"{name}: {samples} random disturbance matrices E"),
            outdir / f"{short}_monte_carlo")
        say(_mc_line(name, mc, peer))
        comp = compare(p)
        written += save(bound_ladder_figure(comp), outdir / f"{short}_bound_ladder")
        say(f"{name}: bound ladder of {len(comp.rows)} methods, lower bound "
            f"{comp.lower_bound:.5g}")
    return written


@contextlib.contextmanager
def _progress_bar(show, total, desc):
    """``tick(done, total)`` for :func:`monte_carlo`: a tqdm bar on stderr
    when ``show``, else nothing."""
    if not show:
        yield None
        return
    from tqdm import tqdm
    with tqdm(total=total, desc=desc, unit="sample", mininterval=1.0,
              leave=True) as pb:
        yield lambda done, _total: pb.update(1)
