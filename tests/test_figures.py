"""Every figure h2lmi draws, rendered: labelled axes, titles, legends outside
the data, integer sample ticks, plain numbers on log axes, time in
seconds, and long trajectories decimated without losing their envelope."""

import numpy as np
import pytest

import h2lmi
from h2lmi.batch.report import report_figures
from h2lmi.studies.figures import (
    bound_ladder_figure,
    monte_carlo,
    monte_carlo_figure,
    trajectory_figure,
)
from h2lmi.studies.simulate import simulate
from h2lmi.studies.style import ONE_COLUMN, decimate, decimate_band, figure


def _labels_complete(fig):
    """Every data axes has x and y labels; the figure or each axes a title."""
    assert fig.axes
    titled = bool(fig.get_suptitle()) or all(ax.get_title() for ax in fig.axes
                                              if ax.get_visible())
    assert titled
    for ax in fig.axes:
        if ax.get_xlabel() == "" and ax.get_shared_x_axes().get_siblings(ax):
            # shared x: the bottom row carries the label
            assert any(a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax))
        else:
            assert ax.get_xlabel()
        if ax.get_ylabel() == "":
            assert any(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax))
    fig.canvas.draw()          # renders (constrained layout, legends) without error


def _legend_outside(fig):
    assert fig.legends and not any(ax.get_legend() for ax in fig.axes)


@pytest.fixture(scope="module")
def runs(hom):
    res = h2lmi.design(hom, "riccati")
    peer = h2lmi.design(hom, "li2017")
    trs = [simulate(hom, r.F, r.G, protocol=r.design.protocol, t_final=30.0)
           for r in (res, peer)]
    return res, peer, trs


@pytest.mark.parametrize("what", ["state", "eps"])
def test_trajectory_figure(runs, what):
    res, peer, trs = runs
    fig = trajectory_figure(trs, ["riccati", "li2017"], what=what,
                            title="paper-homogeneous: with noise")
    _labels_complete(fig)
    _legend_outside(fig)
    axes = np.array(fig.axes).reshape(-1, 2)
    assert axes[-1, 0].get_xlabel() == "t [s]"
    # ours next to the peer on one y scale
    assert axes[0, 0].get_ylim() == axes[0, 1].get_ylim()
    # 3001 samples per line are drawn with at most ~2000 points
    assert all(len(line.get_xdata()) <= 2002 for ax in fig.axes
               for line in ax.get_lines())


def test_monte_carlo_figure(hom):
    mc = monte_carlo(hom, samples=3, methods=("riccati", "li2017"))
    fig = monte_carlo_figure(mc, title="paper-homogeneous: 3 random E")
    _labels_complete(fig)
    _legend_outside(fig)
    ax = fig.axes[0]
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert all(float(t).is_integer() for t in ticks)
    labels = [t.get_text() for minor in (False, True)
              for t in ax.get_yticklabels(minor=minor) if t.get_text()]
    # plain numbers (matplotlib's default writes $10^{1}$, $2\times10^{1}$)
    assert labels and not any("$" in t or "^" in t or "times" in t for t in labels)
    assert any("no protocol of this form does better" in t.get_text()
               for t in fig.legends[0].get_texts())


def test_bound_ladder_figure(hom):
    comp = h2lmi.compare(hom, ["riccati", "li2017"], certificates=False)
    fig = bound_ladder_figure(comp)
    _labels_complete(fig)
    _legend_outside(fig)


def test_report_figures(tmp_path):
    rows = [{"method": m, "status": s, "J": J, "gamma": g, "J_over_lower_bound": r,
             "gamma_over_J": g / J}
            for m, s, J, g, r in (("riccati", "claimed", 10.0, 288.0, 3.7),
                                  ("certified", "certified", 2.95, 2.96, 1.001))]
    paths = report_figures(rows, tmp_path)
    assert len(paths) == 4 and all(p.stat().st_size > 1000 for p in paths)


def test_style_widths_and_decimation():
    fig, axes = figure(2, 1, width="one-column")
    assert fig.get_size_inches()[0] == ONE_COLUMN and axes.shape == (2, 1)
    t = np.linspace(0, 1, 100_001)
    y = np.sin(40 * t) + np.where(np.arange(t.size) == 54_321, 5.0, 0.0)
    td, yd = decimate(t, y, 1000)
    assert len(td) <= 1000 and np.all(np.diff(td) >= 0)
    assert yd.max() == y.max() and yd.min() == y.min()     # the spike survives
    tb, lo, hi = decimate_band(t, y - 1, y + 1, 1000)
    assert len(tb) <= 1000 and lo.min() == (y - 1).min() and hi.max() == (y + 1).max()


def test_directed_figure(tmp_path):
    """Spectrum of a directed L1 and J against the coupling gain: the curve
    passes through the recipe's own J at its c."""
    import h2lmi
    from h2lmi.studies.figures import directed_figure, save
    p = h2lmi.builtin_problem("paper-directed")
    r = h2lmi.design(p, "riccati")
    fig = directed_figure(p, scales=[0.5, 1.0, 2.0])
    line = fig.axes[1].get_lines()[0]
    assert line.get_xdata()[1] == pytest.approx(r.design.data.c)
    assert line.get_ydata()[1] == pytest.approx(r.J, rel=1e-12)
    paths = save(fig, tmp_path / "directed")
    assert all(path.stat().st_size > 0 for path in paths)
