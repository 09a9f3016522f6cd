"""The paper's figures draw the data they say they draw: each figure is caught before it
is saved (paper.plotting.save_figure, the one way figures are saved) and its plotted
arrays are compared with the tables they come from. A PNG that exists proves nothing."""
import numpy as np
import pytest

import paper.figures as F
import paper.figures_dem as FD
from paper.data import Settings, produce


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """Every figure of `clog paper` drawn from a small data set: {name: (Figure, tables)}."""
    out = tmp_path_factory.mktemp("paper")
    tables = produce(out, Settings(seeds=2), progress=False)
    caught = {}
    saved = F.save_figure

    def catch(fig, path):
        caught[path.stem] = fig
        return saved(fig, path)
    mp = pytest.MonkeyPatch()
    mp.setattr(F, "save_figure", catch)
    mp.setattr(FD, "save_figure", catch)
    try:
        for name, (fn, _) in F.FIGURES.items():
            fn(tables, out / f"{name}.png")
    finally:
        mp.undo()
    return caught, tables


def _plotted(fig):
    """All y values a figure draws: lines, scatter/errorbar offsets, bar heights."""
    ys = []
    for ax in fig.axes:
        ys += [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()]
        ys += [np.asarray(c.get_offsets(), float)[:, 1] for c in ax.collections
               if len(c.get_offsets())]
        ys += [np.array([p.get_height()]) for p in ax.patches if hasattr(p, "get_height")]
    return np.concatenate(ys) if ys else np.zeros(0)


def test_every_figure_draws_finite_data(drawn):
    figs, _ = drawn
    assert set(figs) == set(F.FIGURES)
    for name, fig in figs.items():
        y = _plotted(fig)
        assert np.isfinite(y).sum() >= 3, name


def test_fig02_draws_the_mass_curve_of_its_condition(drawn):
    figs, t = drawn
    m = t["mass"].query("D == 0.011 and x_hf == 0.1")
    line = figs["fig02_mass_time"].axes[0].get_lines()[0]
    np.testing.assert_array_equal(line.get_xdata(), m["t"].to_numpy())
    np.testing.assert_allclose(line.get_ydata(), m["m"].to_numpy() * 1e3, rtol=1e-12)


def test_fig05_draws_band_means_and_their_beverloo_fit(drawn):
    """Panel (b): the markers are the 40-45 cm band means [g/s] per mixture, and each
    black curve is the Beverloo law (clogmodel.laws) at the fitted C and k."""
    figs, t = drawn
    ax = figs["fig05_flow_rate"].axes[1]
    band = F.w_band(t, 0.40, 0.45)
    curves = [ln for ln in ax.get_lines() if ln.get_color() == "k"]
    groups = list(band.groupby("x_hf"))
    assert len(curves) == len(groups) >= 2
    markers = [c.lines[0] for c in ax.containers]  # the errorbars' data lines
    for (x, sub), mk, curve in zip(groups, markers, curves):
        np.testing.assert_allclose(np.asarray(mk.get_ydata(), float), sub["mean"].to_numpy() * 1e3, rtol=1e-12)
        C, k, _ = F.beverloo_fit(sub["D"], sub["mean"])
        D = np.asarray(curve.get_xdata()) / 1e3
        np.testing.assert_allclose(np.asarray(curve.get_ydata(), float), F.beverloo_curve(D, C, k) * 1e3,
                                   rtol=1e-12)
