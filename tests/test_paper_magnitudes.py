"""The built-in parameters put the model at the paper's magnitudes (Wang et al.).

Each figure is a mean over several seeds; the bands are the paper's wording ("of the
order of", "about", "nearly twice") turned into ranges, stated beside each test.
"""
import numpy as np
import pandas as pd
import pytest

from clogmodel import Scene, Silo, analysis as A, simulate_many

SEEDS = list(range(8))


def runs(D, x, seeds=SEEDS, **kw):
    return simulate_many(Scene(silo=Silo(orifice=D), x_hf=x, **kw), seeds)


def mean_of(records, key):
    return float(np.nanmean([A.summary(r)[key] for r in records]))


def test_avalanches_1000_at_12mm_and_100_at_11mm():
    """'In the silo with 12 mm orifice width, clogs interrupt avalanches of ... nearly
    1000 particles, while with 11 mm opening avalanches are on average one order of
    magnitude smaller' (10 % mixture). Band: a factor 2 around each."""
    a12 = np.concatenate([A.avalanche_sizes(r) for r in runs(0.012, 0.10)]).mean()
    a11 = np.concatenate([A.avalanche_sizes(r) for r in runs(0.011, 0.10)]).mean()
    assert 500 < a12 < 2000
    assert 50 < a11 < 200
    assert 5 < a12 / a11 < 20


def test_13mm_practically_no_clogs_until_low_fill():
    """13 mm (5 % mixture, Fig. 4a): practically uninterrupted flow until the fill has
    fallen to about 20-25 cm; the clogs come when the pressure is low."""
    above = below = 0
    n = 48
    recs = runs(0.013, 0.05, seeds=range(n))
    for r in recs:
        c = A.significant_clogs(r)
        above += int((c["fill_height"] > 0.25).sum())
        below += int((c["fill_height"] <= 0.25).sum())
    scene = recs[0].scene
    grains_below = 0.25 / scene.height_per_grain
    grains_above = scene.grains - grains_below
    assert above / n < 0.5          # fewer than one clog in two discharges above 25 cm
    # clogs per passing grain: more frequent below 25 cm (the model gives ~2x; the
    # paper's single run suggests a sharper onset)
    assert below / grains_below > 1.5 * above / grains_above


@pytest.mark.parametrize("x", [0.05, 0.10])
def test_hard_grains_twice_overrepresented_in_arches(x):
    """X_hf ~ 2 x_hf, and so p_hf/p_hyd ~ 2.2 by Eq. 2 (Fig. 11; here at 11 mm).
    Band: X_hf/x_hf in [1.5, 3]."""
    recs = runs(0.011, x)
    hard = sum(A.hard_fraction_in_arches(r)["hard"] for r in recs)
    grains = sum(A.hard_fraction_in_arches(r)["grains"] for r in recs)
    X = hard / grains
    assert 1.5 * x < X < 3.0 * x
    ratio = X * (1 - x) / (x * (1 - X))
    assert 1.6 < ratio < 3.5


def test_next_shell_not_enriched():
    """Fig. 11b: hard grains in the second shell are not significantly enhanced."""
    recs = runs(0.011, 0.10)
    c = np.concatenate([r.clogs[["shell_hard", "shell_size"]].to_numpy() for r in recs])
    share = c[:, 0].sum() / c[:, 1].sum()
    assert 0.07 < share < 0.14


def test_about_half_the_clogs_release_at_11mm():
    """'roughly every second congestion ends spontaneously' (11 mm, 10 %)."""
    share = mean_of(runs(0.011, 0.10), "released_share")
    assert 0.35 < share < 0.65


def test_four_grain_arches_dominate():
    """Fig. 10: four-grain arches > 80 %; two-grain arches more frequent than 3 and 5
    at D <= 2d; 3 and 5 more frequent at the larger orifice."""
    h11 = sum(A.arch_size_histogram(r) for r in runs(0.011, 0.10)) / len(SEEDS)
    assert h11[4] > 0.8
    assert h11[2] > h11[3] and h11[2] > h11[5]
    # the size law at 13 mm (too few clogs there to histogram a handful of runs)
    from clogmodel import default_params
    from clogmodel.physics import arch_size_weights
    w11 = arch_size_weights(Scene(silo=Silo(orifice=0.011)), default_params().arch)
    w13 = arch_size_weights(Scene(silo=Silo(orifice=0.013)), default_params().arch)
    assert w13[1] + w13[3] > w11[1] + w11[3]      # sizes 3 and 5
    assert w13[0] < w11[0]                        # size 2
    # the records follow the law at 11 mm
    assert h11[4] == pytest.approx(w11[2], abs=0.05)


def test_flow_rate_pure_vs_10_percent_at_40cm():
    """'the outflow rate at a fill height of 40 cm is approximately 2.5 times higher
    for the pure hydrogel sample than for the 10 % mixture'. Band: [2, 3]."""
    def w40(x):
        ws = []
        for r in runs(0.012, x, seeds=range(4)):
            f = A.flow_rate_vs_height(r, bin_width=0.05)
            ws.append(f.loc[np.isclose(f.h, 0.425), "W"].mean())  # 40 cm < h < 45 cm
        return np.mean(ws)
    ratio = w40(0.0) / w40(0.10)
    assert 2.0 < ratio < 3.0


def test_flow_rate_falls_with_height_for_pure_flat_for_10_percent():
    """Fig. 5a: pure hydrogel's flow rate falls as the silo empties; with 10 % hard
    grains the trend has essentially vanished."""
    def profile(x):
        fs = [A.flow_rate_vs_height(r, bin_width=0.1) for r in runs(0.012, x, seeds=range(4))]
        f = fs[0][["h"]].copy()
        f["W"] = np.mean([g.set_index("h").reindex(f.h)["W"].to_numpy() for g in fs], axis=0)
        return f[(f.h > 0.05) & (f.h < 0.7)]
    pure, mix = profile(0.0), profile(0.10)
    assert pure.W.iloc[0] < 0.6 * pure.W.iloc[-1]
    assert pure.W.is_monotonic_increasing
    assert mix.W.max() / mix.W.min() < 1.25


def test_hard_grains_near_the_orifice_lengthen_clogs():
    """Fig. 8b: P(T > tau) of non-permanent clogs is shifted to longer times when hard
    grains are in the first two shells above the orifice."""
    recs = runs(0.011, 0.05, seeds=range(16))
    near, far = [], []
    for r in recs:
        s = A.clog_survival(r, split_by_hard_near=True)
        near.append(s["hard near"]["tau"].to_numpy())
        far.append(s["no hard near"]["tau"].to_numpy())
    near, far = np.concatenate(near), np.concatenate(far)
    assert near.size > 50 and far.size > 50
    assert np.median(near) > 1.3 * np.median(far)
    from scipy import stats
    assert stats.mannwhitneyu(near, far, alternative="greater").pvalue < 1e-3


def test_many_hard_grains_near_the_orifice_slow_the_flow_at_high_fill():
    """Fig. 6: above h = 37.5 cm the flow rate drops with more than 3 hard grains
    within 5 d of the orifice; below, it does not."""
    recs = runs(0.012, 0.10, seeds=range(4))
    hi = pd.concat([A.flow_rate_vs_hard_near(r, min_height=0.375) for r in recs])

    def split(df):
        w = df.groupby(df["hard_near"] > 3).apply(
            lambda g: np.average(g["W"], weights=g["grains"]), include_groups=False)
        return w[False], w[True]
    few, many = split(hi)
    assert many < 0.95 * few
    # below 37.5 cm no such decrease
    lo = pd.concat([A.flow_rate_vs_hard_near(r, max_height=0.375) for r in recs])
    few_lo, many_lo = split(lo)
    assert many_lo / few_lo > 0.97
