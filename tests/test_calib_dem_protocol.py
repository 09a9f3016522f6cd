"""Records read as their discharge (the empty-bed tail cut) and the DEM's clog protocol
in the model runs of ``clog validate``."""
import numpy as np
import pandas as pd
import pytest

from calibration.data import TAIL_HEIGHT, without_tail
from calibration.validate import protocol_changes
from clogmodel import Scene, Silo, default_params, simulate
from clogmodel.record import Record


def _record_with_stops():
    """A model record of a small silo with several significant stops (seed fixed)."""
    sc = Scene(silo=Silo(orifice=0.0112), grains=1500, x_hf=0.1)
    p = default_params().with_changes({"release": {"enabled": False, "flush_wait": 1.5}})
    for seed in range(20):
        r = simulate(sc, p, seed=seed)
        if len(r.clogs) >= 4:
            # no stop low in the bed but those a test puts there (the model's own clogs
            # go down to the last grains)
            c = r.clogs.copy()
            c["fill_height"] = np.maximum(c["fill_height"], 1.5 * TAIL_HEIGHT * sc.soft.diameter)
            return Record(r.exits, c, r.series, dict(r.meta))
    raise AssertionError("no seed gave 4 stops")


def _with_low_fill(r, rows, duration=None):
    """``rows`` of the clogs moved low in the bed; with ``duration``, also made that
    short and released, the exits (and everything) after each moved earlier by the time
    cut off, so that the outflow's pause is that short too (a stop is a pause of the
    outflow: clogmodel.stats)."""
    c = r.clogs.copy()
    c.loc[rows, "fill_height"] = 0.5 * TAIL_HEIGHT * r.scene.soft.diameter
    ex, se, meta = r.exits, r.series, dict(r.meta)
    if duration is not None:
        ex, se = ex.copy(), se.copy()
        for row in sorted(rows, reverse=True):
            cut = float(c.loc[row, "duration"]) - duration
            after = float(c.loc[row, "start"])
            ex.loc[ex.index >= int(c.loc[row, "n_out"]), "t"] -= cut
            se.loc[se["t"] > after, "t"] -= cut
            later = c.index > row
            c.loc[later, ["start", "end"]] -= cut
            c.loc[row, "duration"] = duration
            c.loc[row, "end"] = c.loc[row, "start"] + duration
            meta["t_end"] = meta["t_end"] - cut
        c.loc[rows, "ended"] = pd.Categorical(["released"] * len(rows),
                                              categories=c["ended"].cat.categories)
    return Record(ex, c, se, meta)


def test_a_record_without_low_stops_is_kept_whole():
    r = _record_with_stops()
    assert (r.clogs["fill_height"] >= TAIL_HEIGHT * r.scene.soft.diameter).all()
    assert without_tail(r) is r


def test_the_tail_is_cut_at_the_first_significant_stop_of_the_empty_bed():
    r = _record_with_stops()
    k = 2
    t = _with_low_fill(r, [k, k + 1])
    cut = without_tail(t)
    t_cut = float(r.clogs["start"].iloc[k])
    assert len(cut.clogs) == k and cut.meta["n_arches"] == k
    assert cut.t_end == t_cut and cut.meta["tail_cut"]["t"] == t_cut
    assert (cut.exits["t"] <= t_cut).all() and cut.n_out == len(cut.exits)
    assert cut.n_out == int((r.exits["t"] <= t_cut).sum()) < r.n_out
    assert cut.meta["tail_cut"]["stops"] == len(r.clogs) - k
    assert cut.meta["tail_cut"]["grains_left"] == r.n_grains - cut.n_out
    assert (cut.series["t"] <= t_cut).all() and len(cut.series) > 0
    # the original is untouched
    assert len(t.clogs) == len(r.clogs) and t.n_out == r.n_out


def test_a_short_released_stop_low_in_the_bed_does_not_end_the_discharge():
    r = _record_with_stops()
    thr = r.meta["params"]["analysis"]["stop_threshold"]
    t = _with_low_fill(r, [1], duration=0.5 * thr)
    assert without_tail(t) is t
    t2 = _with_low_fill(t, [3])
    assert len(without_tail(t2).clogs) == 3


def test_dem_records_run_the_model_without_release_and_with_the_check_flush():
    r = _record_with_stops()
    assert protocol_changes(r) == {}
    meta = dict(r.meta, params=dict(r.meta["params"], protocol={"check_interval": 2.0}))
    d = Record(r.exits, r.clogs, r.series, meta)
    assert protocol_changes(d) == {"release": {"enabled": False, "flush_wait": 3.0}}
    p = default_params().with_changes(protocol_changes(d))
    assert p.release.enabled is False and p.release.flush_wait == pytest.approx(3.0)
    # and the model runs of validate follow it: every clog flushed after 3 s
    from calibration.validate import model_runs
    sims = model_runs([d], default_params(), n_seeds=3, seed=5)[0]
    c = pd.concat([s.clogs.iloc[:-1] for s in sims])   # the last may still block at the end
    assert len(c) > 10 and (c["ended"] == "flushed").all()
    assert np.allclose(c["duration"], 3.0)


def _as_dem(r, bar=0.04):
    meta = dict(r.meta, engine="dem_reference",
                params=dict(r.meta["params"], protocol={"check_interval": 1.0,
                                                        "bar_length": bar}))
    return Record(r.exits, r.clogs, r.series, meta)


def test_dem_bar_pressure_is_read_on_the_bars_solid_part():
    from calibration.data import solid_bar_pressure
    r = _record_with_stops()
    assert solid_bar_pressure(r) is r                      # not a DEM record
    d = _as_dem(r)
    s = solid_bar_pressure(d)
    f = 0.04 / (0.04 - r.scene.silo.orifice)
    assert np.allclose(s.series["pressure"], f * r.series["pressure"])
    assert np.allclose(s.clogs["pressure"], f * r.clogs["pressure"])
    assert "solid part" in s.meta["pressure_basis"]
    assert solid_bar_pressure(s) is s                      # never twice
    assert np.allclose(d.series["pressure"], r.series["pressure"])   # input untouched


def test_p_of_h_compares_window_means_at_their_mean_height():
    """A noisy DEM-like series of the model's own law: single samples scatter by 30 %
    and whole windows by +-15 % in turn (a DEM's bar pressure scatters so from seed to
    seed); on average over the heights it agrees with the law, so it passes though no
    window is within 10 %; the law scaled by 1.2 is off by 20 % on average and fails."""
    from calibration.validate import REL_TOL, _p_of_h, _p_row
    r = _record_with_stops()
    rng = np.random.default_rng(7)
    se = r.series.copy()
    noisy = se.copy()
    k = np.round(se["fill_height"].to_numpy() / 0.05).astype(int)
    noisy["pressure"] = se["pressure"] * (1 + 0.15 * (-1.0) ** k
                                          + 0.3 * rng.standard_normal(len(se)))
    d = Record(r.exits, r.clogs, noisy, dict(r.meta))
    w = _p_of_h(d)
    assert len(w) >= 2 and all(abs(h - g) <= 0.025 for g, (h, _) in w.items())
    ok = _p_row("", [d], [[r]])
    assert ok[3] is True, ok
    worst = float(ok[1].split("largest ")[1].split()[0])
    assert abs(worst) > REL_TOL                             # no window within the band
    high = se.copy()
    high["pressure"] = 1.2 * se["pressure"]
    bad = _p_row("", [d], [[Record(r.exits, r.clogs, high, dict(r.meta))]])
    bias = float(bad[1].split("mean relative error ")[1].split()[0])
    assert bad[3] is False and bias > REL_TOL


def test_dem_records_keep_the_flow_through_their_short_stops():
    """A DEM stop shorter than the threshold ended by itself: the interval over it is
    flow (as in the record's flow rate), which the model under the DEM protocol has no
    release law for; a model record's short stop is the release law's, and its
    interval is dropped."""
    from calibration.data import passing_intervals
    r = _record_with_stops()
    thr = r.meta["params"]["analysis"]["stop_threshold"]
    t = _with_low_fill(r, [1], duration=0.5 * thr)     # the pause is short, too
    c = t.clogs.copy()
    c.loc[1, "fill_height"] = r.clogs.loc[1, "fill_height"]
    model_rec = Record(t.exits, c, t.series, dict(t.meta))
    dem_rec = _as_dem(model_rec)
    n_model = passing_intervals(model_rec).dt.size
    n_dem = passing_intervals(dem_rec).dt.size
    assert n_dem == n_model + 1
    # a DEM record with the experiment's flush wait: the model keeps its release law
    # and makes such short clogs itself, so the interval is dropped as the model's is
    m = dem_rec.meta
    wait = Record(dem_rec.exits, dem_rec.clogs, dem_rec.series, dict(m, params=dict(
        m["params"], protocol=dict(m["params"]["protocol"], flush_wait=8.0))))
    assert passing_intervals(wait).dt.size == n_model


def test_pressure_is_fitted_and_compared_at_the_grains_left_height():
    """A DEM's series carries its measured surface as fill_height, which is not the
    height the model knows (grains left x height per grain). A DEM-like record whose
    surface stands 15 % above the grains' height: the pressure fit recovers the law's
    screening length on the grains' height, and validate's P(h) passes the model that
    made the pressure; read on the surface height, both would be off."""
    from calibration.fits import fit_pressure
    from calibration.validate import _p_row
    base = default_params().with_changes({"pressure": {"screening_length_soft": 0.5}})
    sc = Scene(grains=2000, x_hf=0.0)
    r = simulate(sc, base, seed=3)
    se = r.series.copy()
    se["fill_height"] = 1.15 * se["fill_height"]          # the measured surface
    d = Record(r.exits, r.clogs, se, dict(r.meta))
    L = fit_pressure([d], base).estimates["screening_length_soft"].value
    assert L == pytest.approx(0.5, rel=1e-3)
    assert _p_row("", [d], [[r]])[3] is True
    # on the surface height the same series reads as a longer screening length
    from calibration.data import series_height
    assert np.allclose(series_height(d), series_height(r))
    assert not np.allclose(series_height(d), d.series["fill_height"])


def test_records_with_the_experiments_flush_wait_keep_the_release_law():
    """A DEM record of the experiment's protocol (the relax campaign's: a stop flushed at
    the first 1 s check once it lasted 8 s) is compared with the model flushing at 8.5 s
    (the mean of 8-9 s) and its release law on: its clogs may end by themselves before."""
    r = _record_with_stops()
    meta = dict(r.meta, params=dict(r.meta["params"], protocol={"check_interval": 1.0,
                                                                "flush_wait": 8.0}))
    d = Record(r.exits, r.clogs, r.series, meta)
    assert protocol_changes(d) == {"release": {"flush_wait": 8.5}}
    from calibration.validate import model_runs
    sims = model_runs([d], default_params(), n_seeds=3, seed=5)[0]
    c = pd.concat([s.clogs.iloc[:-1] for s in sims])
    flushed = c[c["ended"] == "flushed"]
    assert len(flushed) and np.allclose(flushed["duration"], 8.5)
    assert (c["ended"] == "released").any() and (c["duration"] <= 8.5 + 1e-9).all()
