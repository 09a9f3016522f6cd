"""The speed/accuracy table: the full level reproduces its own reference, the cheap
levels lose what they lack, --tolerance picks the cheapest level within it."""
import math
from pathlib import Path

import numpy as np

import pytest

from calibration.tradeoff import LEVELS, level_params, pick_level, tradeoff
from clogmodel import Scene, Silo, analysis as A, simulate

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def table():
    return tradeoff(Scene(grains=4000), runs=8, seed=3, progress=False)


def test_levels_switch_ingredients_only():
    scene = Scene(grains=2000)
    ref = [simulate(scene, seed=s) for s in range(2)]
    p0 = level_params("constant_p", scene, ref)
    assert p0.pressure.model == "none" and not p0.reservoir.enabled and not p0.arch.enabled
    assert not p0.release.enabled and not p0.blocking.pressure_dependence
    full = level_params("full", scene, ref)
    assert full.release.enabled and full.arch.enabled and full.reservoir.enabled


def test_full_level_matches_reference_within_noise(table):
    full = table.set_index("level").loc["full"]
    for k in ("mean_avalanche", "flow_rate", "X_hf", "released_share"):
        assert full[f"err_{k}"] < 4 * full[f"se_{k}"] + 0.02, k


def test_cheap_levels_lose_the_release_law(table):
    t = table.set_index("level")
    for level in LEVELS[:-1]:
        # without the release law no clog releases: the released share is off by ~0.5
        assert t.loc[level, "err_released_share"] > 0.3
    assert math.isnan(t.loc["constant_p", "err_X_hf"])  # arches not modelled


def test_tolerance_picks_cheapest_level(table):
    level, why = pick_level(table, {"mean_avalanche": 10.0})
    cheapest = table.sort_values("wall_per_discharge_s").level.iloc[0]
    assert level == cheapest and "cheapest" in why
    # full's released-share error (about 0.07 +- 0.03 on 8 runs) is within 0.1, but
    # its upper 95 % bound err + 1.96 se is not: no level is picked for 0.1
    full = table.set_index("level").loc["full"]
    ub = full["err_released_share"] + 1.96 * full["se_released_share"]
    assert full["err_released_share"] < 0.1 < ub
    assert pick_level(table, {"released_share": 0.1})[0] is None
    level, _ = pick_level(table, {"released_share": ub + 0.01})
    assert level == "full"
    assert pick_level(table, {"released_share": -1})[0] is None
    with pytest.raises(ValueError, match="unknown observable"):
        pick_level(table, {"bogus": 1})


def test_wall_time_is_the_median_of_at_least_20_runs(table):
    assert (table["timed_runs"] >= 20).all()


def test_tolerance_uses_the_upper_confidence_bound():
    """A level whose error is within the tolerance but whose err + 1.96 se is not is
    not picked; the reason states the bound."""
    import pandas as pd
    t = pd.DataFrame({"level": ["cheap", "dear"], "wall_per_discharge_s": [0.001, 0.01],
                      "runs": [8, 8], "err_flow_rate": [0.04, 0.04],
                      "se_flow_rate": [0.02, 0.001]})
    level, why = pick_level(t, {"flow_rate": 0.05})
    assert level == "dear" and "1.96" in why and "0.042" in why
    t.loc[0, "se_flow_rate"] = float("nan")     # an unresolved error is not within
    assert pick_level(t, {"flow_rate": 0.05})[0] == "dear"


def test_table_states_the_rule(table, tmp_path):
    from calibration.tradeoff import write_table
    text = write_table(table, tmp_path / "t.md", "clog tradeoff").read_text()
    assert "err + 1.96 se" in text and "median of 20 timed runs" in text


def test_mixed_scene_references_refused(tmp_path, capsys):
    from calibration.data import DataError
    from calibration.tradeoff import check_one_scene
    from clogmodel import Silo
    from clogmodel.cli import main
    a = simulate(Scene(grains=500), seed=1)
    b = simulate(Scene(grains=500, silo=Silo(orifice=0.012)), seed=2)
    with pytest.raises(DataError, match="different scenes.*silo.orifice: 0.011 vs 0.012"):
        check_one_scene([a, a, b])
    check_one_scene([a, simulate(Scene(grains=500), seed=3)])
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    assert main(["tradeoff", "--reference", str(tmp_path / "a"), str(tmp_path / "b"),
                 "--out", str(tmp_path / "t.md"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "different scenes" in err and err.count("\n") == 1
    assert not (tmp_path / "t.md").exists()


def _dem_like(r, flush_wait=None):
    """A model record dressed as a DEM one (its protocol in the meta: the paper's, no
    release, or with a flush wait [s], the experiment's)."""
    from clogmodel.record import Record
    proto = {"check_interval": 1.0, "bar_length": 0.04}
    if flush_wait is not None:
        proto["flush_wait"] = flush_wait
    meta = dict(r.meta, engine="dem_reference", params=dict(r.meta["params"], protocol=proto))
    return Record(r.exits, r.clogs, r.series, meta)


def test_against_dem_records_every_level_runs_their_protocol_over_their_spans():
    from clogmodel import default_params
    scene = Scene(grains=1500, x_hf=0.1, silo=Silo(orifice=0.0115))
    dem_like = default_params().with_changes({"release": {"enabled": False,
                                                          "flush_wait": 1.5},
                                              "run": {"max_time": 40.0}})
    ref = [_dem_like(simulate(scene, dem_like, seed=s)) for s in (11, 12)]
    df = tradeoff(scene, ref, runs=6, seed=2, progress=False)
    assert list(df.level) == list(LEVELS[:-1])                # no release law: no full level
    assert "DEM clog protocol" in df.attrs["reference"]
    assert df["err_released_share"].isna().all()
    # the +arch level is the model that made the records: its errors are noise only
    arch = df.set_index("level").loc["+arch"]
    for k in ("flow_rate", "X_hf"):
        assert arch[f"err_{k}"] < 4 * arch[f"se_{k}"] + 0.02, (k, arch[f"err_{k}"])
    # and each run is cut to its record's span
    from calibration.tradeoff import _reference_runs
    full, levels, run, note = _reference_runs(ref, default_params())
    assert not full.release.enabled and full.release.flush_wait == 1.5
    from calibration.validate import SPAN_TIME
    for j in range(2):
        r = run(scene, full, 5, j)    # the record's heights, given time enough to cover them
        assert r.n_out <= ref[j].n_out and r.t_end <= SPAN_TIME * ref[j].t_end + 1e-9
        assert r.n_out == ref[j].n_out or r.t_end >= SPAN_TIME * ref[j].t_end - 1e-6


def test_against_flush_wait_records_the_full_level_and_its_releases_apply():
    """Records with the experiment's flush wait (the relax campaign's): the clogs may end
    by themselves before the flush, so the full level (the release law) is on the ladder,
    flushed at the wait plus half a check interval, and the released share is compared."""
    from clogmodel import default_params
    from calibration.tradeoff import _reference_runs
    scene = Scene(grains=1500, x_hf=0.1, silo=Silo(orifice=0.011))
    made = default_params().with_changes({"release": {"flush_wait": 8.5},
                                          "run": {"max_time": 60.0}})
    ref = [_dem_like(simulate(scene, made, seed=s), flush_wait=8.0) for s in (11, 12, 13)]
    shares = [A.summary(r)["released_share"] for r in ref]
    assert min(shares) > 0.2                       # the records do release clogs
    full, levels, run, note = _reference_runs(ref, default_params())
    assert levels == LEVELS and full.release.enabled and full.release.flush_wait == 8.5
    df = tradeoff(scene, ref, runs=6, seed=2, progress=False).set_index("level")
    assert list(df.index) == list(LEVELS)
    assert "lasted 8.5 s" in df.attrs["reference"]
    # the full level made the records: its released share is off by noise only; the
    # levels without the release law release nothing, and miss the records' whole share
    f = df.loc["full"]
    assert f.err_released_share < 4 * f.se_released_share + 0.05
    arch = df.loc["+arch"]
    assert abs(arch.err_released_share - np.mean(shares)) < 1e-9


def test_default_reference_is_the_shipped_dem_centre_scene():
    from calibration.cli import shipped_reference
    dirs = shipped_reference()
    assert dirs, "calibration/data/dem_campaign/centre/records: the shipped reference is missing"
    from calibration.data import load_records
    from calibration.tradeoff import check_one_scene
    recs = load_records(dirs)
    check_one_scene(recs)
    sc = recs[0].scene
    assert len(recs) >= 6 and sc.x_hf == pytest.approx(0.1) and sc.silo.orifice == 0.012
    assert sc.silo.width == pytest.approx(0.15)


def test_against_dem_records_the_default_set_is_the_one_fitted_to_their_law():
    """clog tradeoff without --params compares the model with the set fitted to the
    reference's own DEM law: the elastic campaign's records with dem-hertz, the relax
    campaign's with dem (the set fitted to the relaxing contact)."""
    from calibration.cli import fitted_set_for, shipped_reference
    assert fitted_set_for(shipped_reference()) == "dem-hertz"
    relax = sorted((ROOT / "calibration/data/relax_campaign/out/fit/records").glob("*"))
    assert relax and fitted_set_for([str(relax[0])]) == "dem"


def test_constant_p_is_the_references_own_rate_whatever_the_full_laws():
    """constant_p blocks at the reference's per-passage rates: the full set's orifice,
    pressure and friction factors (a fitted friction gain of 132 multiplied them 3.8
    times at mu 0.2) are not put on top."""
    from calibration.tradeoff import _rates
    from clogmodel import default_params, physics
    scene = Scene(grains=2000, x_hf=0.1)
    ref = [simulate(scene, seed=s) for s in range(2)]
    full = default_params().with_changes({"blocking": {"friction_gain": 132.0,
                                                       "friction_saturation": 0.13,
                                                       "orifice_length_friction": 100.0},
                                          "flow": {"opening_boost": 0.4}})
    p0 = level_params("constant_p", scene, ref, full)
    ps, ph = _rates(ref)
    assert float(physics.p_soft(scene, p0.blocking, 500.0)) == pytest.approx(ps, rel=1e-12)
    assert physics.p_hard(scene, p0.blocking) == pytest.approx(ph, rel=1e-12)
    # and flows at one constant rate: no opening transient
    assert physics.opening_factors(p0.flow, 2000).size == 0
    assert physics.opening_factors(level_params("+pressure", scene, ref, full).flow,
                                   2000).size > 0


# ------------------------------------------------ an engine's own levels on the ladder
def _flush_wait_set(scene, seeds, *, wall=None, law=None, slower=1.0):
    """Model records dressed as the relax campaign's DEM records (flush wait 8 s), with
    a wall_time [s] and, with ``law``, the scene's hydrogel law replaced (an engine's
    cheaper level, e.g. its elastic law)."""
    from clogmodel import default_params
    from clogmodel.record import Record
    p = default_params()
    made = p.with_changes({"release": {"flush_wait": 8.5}, "run": {"max_time": 60.0},
                           "flow": {"beverloo_c": p.flow.beverloo_c / slower}})
    out = []
    for s in seeds:
        r = _dem_like(simulate(scene, made, seed=s), flush_wait=8.0)
        meta = dict(r.meta)
        if wall == "none":
            meta.pop("wall_time", None)
        elif wall is not None:
            meta["wall_time"] = wall
            meta["params"] = dict(meta["params"], dem={"substeps": 8, "dt": 1.09e-5})
        if law is not None:
            meta["scene"] = law(r.scene).to_dict()
        out.append(Record(r.exits, r.clogs, r.series, meta))
    return out


def test_an_engine_level_is_a_row_of_its_records_against_the_reference():
    from calibration.data import DataError
    from calibration.tradeoff import engine_level
    scene = Scene(grains=1500, x_hf=0.1, silo=Silo(orifice=0.011))
    ref = _flush_wait_set(scene, (11, 12, 13))
    cheap = _flush_wait_set(scene, (21, 22, 23), wall=300.0, law=lambda sc: sc.elastic())
    row = engine_level("elastic", cheap, ref)
    assert row["wall_per_discharge_s"] == 300.0 and row["runs"] == 3
    assert row["kind"] == "engine: elastic, multirate x8, dt 1.09e-05 s"
    # the same law made both sets: the errors are noise, and resolved as such
    for k in ("flow_rate", "X_hf", "released_share"):
        assert np.isfinite(row[f"err_{k}"]) and row[f"err_{k}"] < 4 * row[f"se_{k}"] + 0.05, k
    # a level that flows 20 % slower: its flow error is its own, and resolved
    slow = engine_level("slow", _flush_wait_set(scene, (21, 22, 23), wall=300.0,
                                                slower=1.25), ref)
    assert abs(slow["err_flow_rate"] - 0.2) < 0.05 and slow["se_flow_rate"] < 0.02
    # another scene, another protocol, no wall time, a model level's name: refused
    other = _flush_wait_set(Scene(grains=1500, x_hf=0.1, silo=Silo(orifice=0.012)), (21,),
                            wall=300.0)
    with pytest.raises(DataError, match="not of the reference's scene.*silo.orifice"):
        engine_level("wide", other, ref)
    paper = [_dem_like(r) for r in cheap]
    with pytest.raises(DataError, match="another clog protocol"):
        engine_level("paper", paper, ref)
    with pytest.raises(DataError, match="no wall_time"):
        engine_level("untimed", _flush_wait_set(scene, (21,), wall="none"), ref)
    with pytest.raises(DataError, match="name of a model level"):
        engine_level("full", cheap, ref)


def test_clog_tradeoff_puts_engine_levels_on_the_ladder(tmp_path, capsys):
    from clogmodel.cli import main
    scene = Scene(grains=1500, x_hf=0.1, silo=Silo(orifice=0.011))
    for i, r in enumerate(_flush_wait_set(scene, (11, 12))):
        r.save(tmp_path / f"ref{i}")
    for i, r in enumerate(_flush_wait_set(scene, (21, 22), wall=120.0)):
        r.save(tmp_path / f"mr{i}")
    out = tmp_path / "t.md"
    assert main(["tradeoff", "--reference", str(tmp_path / "ref0"), str(tmp_path / "ref1"),
                 "--level", "multirate", str(tmp_path / "mr0"), str(tmp_path / "mr1"),
                 "--runs", "3", "--out", str(out), "--quiet",
                 "--params", "paper-magnitudes"]) == 0
    text = out.read_text()
    assert "| multirate | 120000.00 |" in text and "| full |" in text
    assert out.with_suffix(".png").stat().st_size > 10_000    # the figure beside the table
    assert "- multirate: relaxing (tau 2 s, phi 0.4), multirate x8, dt 1.09e-05 s, 2 record(s)" \
        in text
    capsys.readouterr()
    assert main(["tradeoff", "--reference", str(tmp_path / "ref0"), "--level", "lonely",
                 "--out", str(tmp_path / "u.md"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == ["clog tradeoff: error: --level lonely: expected NAME RUNDIR "
                                "[RUNDIR ...]"]
    assert not (tmp_path / "u.md").exists()


def test_the_trade_figure_draws_each_level_with_its_bound_and_the_tolerance(tmp_path):
    """plot_tradeoff: one panel per observable with errors, model and engine levels
    apart, the bar up to err + 1.96 se, the tolerance line; a table with no error to
    draw is refused in one line (and the CLI then writes no figure)."""
    import matplotlib
    matplotlib.use("Agg")
    import pandas as pd
    from calibration.tradeoff_plot import drawable, plot_tradeoff
    df = pd.DataFrame({"level": ["constant_p", "full", "multirate"],
                       "wall_per_discharge_s": [1e-3, 3e-3, 300.0],
                       "kind": ["model", "model", "engine: relaxing"],
                       "err_flow_rate": [0.2, 0.02, 0.01], "se_flow_rate": [0.01, 0.01, 0.005],
                       "err_clogs": [0.5, 0.1, math.nan], "se_clogs": [0.1, 0.05, math.nan]})
    captured = {}
    import matplotlib.figure
    orig = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **k):
        captured["fig"] = fig
        return orig(fig, *a, **k)
    matplotlib.figure.Figure.savefig = keep
    try:
        p = plot_tradeoff(df, tmp_path / "t.png", {"flow_rate": 0.05})
    finally:
        matplotlib.figure.Figure.savefig = orig
    assert p.stat().st_size > 10_000
    axes = [a for a in captured["fig"].axes if a.get_visible()]
    assert [a.get_ylabel() for a in axes] == ["error of flow rate (relative)",
                                              "error of clogs (relative)"]
    flow = axes[0]
    names = sorted(t.get_text() for t in flow.texts)
    assert names == ["constant_p", "full", "multirate"]
    assert [ln.get_ydata()[0] for ln in flow.get_lines() if ln.get_linestyle() == "--"] == [0.05]
    # the engine level's bar reaches err + 1.96 se
    tops = [seg[1][1] for coll in flow.collections for seg in coll.get_segments()]
    assert any(abs(t - (0.01 + 1.96 * 0.005)) < 1e-12 for t in tops)
    assert "multirate" not in sorted(t.get_text() for t in axes[1].texts)   # no clogs there
    empty = df[["level", "wall_per_discharge_s"]]
    assert not drawable(empty)
    with pytest.raises(ValueError, match="no observable"):
        plot_tradeoff(empty, tmp_path / "u.png")
