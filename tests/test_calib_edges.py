"""Thin or odd data: the fits say what they cannot determine instead of crashing;
malformed input files are rejected naming the line and column; the CLI writes a
parameter file that the model reads back."""
import math

import numpy as np
import pandas as pd
import pytest

from clogmodel import Scene, Silo, default_params, load_scene_file, simulate
from clogmodel.cli import main
from calibration.data import (DataError, experiment_record, passage_events, read_clogs_csv,
                              read_mass_csv)
from calibration.fits import calibrate, fit_blocking, fit_release

BASE = default_params()


def test_no_clogs_gives_upper_bounds():
    p = BASE.with_changes({"blocking": {"p_hyd_ref": 0.0, "p_hf_ref": 0.0}})
    rec = simulate(Scene(grains=3000), p, seed=3)
    assert len(rec.clogs) == 0
    fits = calibrate([rec], BASE)          # every fit runs without raising
    b = fits["blocking"]
    for key in ("p_hyd_ref", "p_hf_ref"):
        e = b[key]
        assert e.upper_bound is not None and 0 < e.upper_bound < 0.01
        assert e.value == 0.0 and "no " in e.note and "blocking" in e.note
    # 0 events in n passages: the bound is 1 - 0.05^(1/n)
    n_soft = b.data["n_soft"]
    assert b["p_hyd_ref"].upper_bound == pytest.approx(1 - 0.05 ** (1 / n_soft))
    assert "no clogs" in fits["release"].note


def test_a_bound_above_one_is_not_printed_as_one():
    """Few hard passages through a wide orifice (f_D small): the zero-event bound of
    p_hf_ref exceeds 1, so the note says p is not bounded, never "p < 4.79"."""
    p = BASE.with_changes({"blocking": {"p_hyd_ref": 0.0, "p_hf_ref": 0.0}})
    rec = simulate(Scene(grains=400, x_hf=0.02, silo=Silo(orifice=0.016)), p, seed=3)
    b = calibrate([rec], BASE)["blocking"]
    e = b["p_hf_ref"]
    assert b.data["n_hard"] > 0 and e.upper_bound == 1.0
    assert "too few to bound p below 1" in e.note and "p <" not in e.note


def test_only_permanent_clogs():
    p = BASE.with_changes({"release": {"enabled": False, "flush_wait": 2.0}})
    rec = simulate(Scene(grains=3000), p, seed=4)
    assert len(rec.clogs) > 5 and (rec.clogs["ended"] == "flushed").all()
    f = fit_release([rec], BASE)
    assert f["permanent_share"].value == 1.0 and f["permanent_share"].ci[0] > 0.5
    assert not f["scale"].identified and math.isnan(f["scale"].value)
    assert "no clog released" in f.note
    assert f.params[("release", "permanent_soft")] == 1.0


def test_one_species_only():
    rec = simulate(Scene(x_hf=0.0), BASE, seed=5)
    f = fit_blocking([rec], BASE)
    assert not f["p_hf_ref"].identified
    assert "not identifiable" in f["p_hf_ref"].note
    assert ("blocking", "p_hf_ref") not in f.params
    assert f["p_hyd_ref"].covers(BASE.blocking.p_hyd_ref)
    fits = calibrate([rec], BASE)
    assert "undefined" in fits["eq2"].note


def test_tiny_data_wide_intervals():
    small = fit_blocking([simulate(Scene(grains=300), BASE, seed=6)], BASE)
    big = fit_blocking([simulate(Scene(grains=10000), BASE, seed=6)], BASE)
    for key in ("p_hyd_ref", "p_hf_ref"):
        e = small[key]
        if e.upper_bound is None:
            assert e.covers(TRUE[key])
            w_small = e.ci[1] - e.ci[0]
            assert w_small > 2 * (big[key].ci[1] - big[key].ci[0])
        else:
            assert e.upper_bound > TRUE[key]
    assert small.data["pressure_law"] is False  # 300 grains cannot show the pressure law


TRUE = {"p_hyd_ref": 0.02, "p_hf_ref": 0.03}


def test_release_without_permanent_clogs():
    p = BASE.with_changes({"release": {"permanent_soft": 0.0, "permanent_per_hard": 0.0,
                                       "flush_wait": float("inf"), "tail_exponent": 3.0}})
    # three discharges (~250 clogs): with one (~60) the form rule rightly takes the
    # exponential, which a Lomax tail of 3 does not yet differ from
    recs = [simulate(Scene(grains=4000), p, seed=s) for s in (7, 8, 9)]
    f = fit_release(recs, BASE)
    assert f["permanent_soft"].upper_bound is not None
    assert f.data["form"]["dist"] == "lomax" and f.data["form"]["count"] == "shell"
    assert f["tail_exponent"].covers(3.0) and f["scale"].covers(BASE.release.scale)


# ------------------------------------------------------------------------- CSV input
def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, needle", [
    ("t,m\n0,0\n1,0.01\n2,abc\n", ":4: column 'm' (column 2) = 'abc': not a number"),
    ("t,m\n0,0\n1,0.02\n2,0.01\n", ":4: column 'm' (column 2) = 0.01 decreases"),
    ("time,m\n0,0\n", ":1: header ['time', 'm'] lacks column(s) ['t']"),
    ("# comment\nm,t\n0,0\n1\n", ":4: 1 fields, the header has 2"),
    ("t,m\n0,0\n1,inf\n", ":3: column 'm' (column 2) = 'inf': must be finite"),
])
def test_malformed_mass_csv_names_line_and_column(tmp_path, text, needle):
    p = _write(tmp_path / "mass.csv", text)
    with pytest.raises(DataError) as e:
        read_mass_csv(p)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_malformed_clogs_csv(tmp_path):
    head = "start,end,arch_size,arch_hard,shell_hard,flushed\n"
    p = _write(tmp_path / "c.csv", head + "1,2,3,0,0,0\n5,4,3,0,0,0\n")
    with pytest.raises(DataError, match=r":3: column 'end' \(column 2\) = 4: before start"):
        read_clogs_csv(p)
    p = _write(tmp_path / "c.csv", head + "1,2,9,0,0,0\n")
    with pytest.raises(DataError, match=r":2: column 'arch_size' \(column 3\) = 9"):
        read_clogs_csv(p)
    p = _write(tmp_path / "c.csv", head + "1,,3,1,0,1\n")
    assert math.isnan(read_clogs_csv(p)["end"][0])


def _mass_csv_from(rec, path):
    m = np.cumsum(np.full(len(rec.exits), rec.scene.grain_mass))
    pd.DataFrame({"t": rec.exits["t"], "m": m}).to_csv(path, index=False)
    return path


def test_mass_curve_to_record(tmp_path):
    rec = simulate(Scene(grains=2000), BASE, seed=8)
    mass = read_mass_csv(_mass_csv_from(rec, tmp_path / "mass.csv"))
    ex = experiment_record(mass, None, rec.scene, BASE)
    assert len(ex.exits) == len(rec.exits)
    np.testing.assert_allclose(ex.exits["t"], rec.exits["t"], rtol=1e-9, atol=1e-9)
    stops = np.diff(rec.exits["t"].to_numpy()) >= 1.0
    assert len(ex.clogs) == stops.sum()
    assert ex.meta["species_known"] is False
    with pytest.raises(DataError, match="species of single passages are unknown"):
        passage_events(ex)
    fits = calibrate([ex], BASE)  # runs; blocking says what it could not do
    assert not fits["blocking"]["p_hyd_ref"].identified
    assert "mass curves" in fits["blocking"].note


# ------------------------------------------------------------------------------ CLI
def test_cli_calibrate_writes_usable_params(tmp_path, capsys):
    dirs = []
    for s in (1, 2):
        d = tmp_path / f"r{s}"
        simulate(Scene(grains=4000), BASE, seed=s).save(d)
        dirs.append(str(d))
    out = tmp_path / "fit" / "params.toml"
    assert main(["calibrate", *dirs, "--out", str(out)]) == 0
    assert "p_hf_ref" in capsys.readouterr().out
    scene, params = load_scene_file(None, (), out)
    import tomllib
    d = tomllib.loads(out.read_text())
    assert params.blocking.p_hf_ref == pytest.approx(d["meta"]["blocking"]["p_hf_ref"]["value"])
    assert "blocking.p_hf_ref" in d["meta"]["fitted"]
    lo, hi = d["meta"]["blocking"]["p_hf_ref"]["ci"]
    assert lo < params.blocking.p_hf_ref < hi
    rep = (out.parent / "report.md").read_text()
    assert "## blocking" in rep and "fit_blocking.png" in rep
    assert (out.parent / "fit_blocking.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["run", "--params", str(out), "--set", "fill.grains=500", "--no-plot",
                 "--out", str(tmp_path / "again")]) == 0


def test_cli_experiment_and_bad_input(tmp_path, capsys):
    rec = simulate(Scene(grains=2000), BASE, seed=9)
    mass = _mass_csv_from(rec, tmp_path / "mass.csv")
    out = tmp_path / "e.toml"
    assert main(["calibrate", "--experiment", str(mass), "--out", str(out), "--no-plot"]) == 0
    bad = _write(tmp_path / "bad.csv", "t,m\n0,0\n1,x\n")
    assert main(["calibrate", "--experiment", str(bad), "--out", str(tmp_path / "b.toml")]) == 2
    err = capsys.readouterr().err
    assert "bad.csv:3: column 'm'" in err and "Traceback" not in err
    assert not (tmp_path / "b.toml").exists()
    assert main(["calibrate", str(tmp_path / "nope"), "--out", str(tmp_path / "c.toml")]) == 2


def test_experiment_with_clogs_file(tmp_path):
    """Mass curve + clogs file of the significant clogs (>= 1 s): the release fit uses
    the arch columns and the left truncation at 1 s."""
    recs = [simulate(Scene(), BASE, seed=s) for s in range(20, 32)]
    exps = []
    for i, rec in enumerate(recs):
        c = rec.clogs[(rec.clogs["duration"] >= 1.0)]
        cl = pd.DataFrame({"start": c["start"], "end": c["end"], "arch_size": c["arch_size"],
                           "arch_hard": c["arch_hard"], "shell_hard": c["shell_hard"],
                           "flushed": (c["ended"] == "flushed").astype(int)})
        cp = tmp_path / f"clogs{i}.csv"
        cl.to_csv(cp, index=False)
        mass = read_mass_csv(_mass_csv_from(rec, tmp_path / f"mass{i}.csv"))
        ex = experiment_record(mass, read_clogs_csv(cp), rec.scene, BASE)
        assert len(ex.clogs) == len(c)
        np.testing.assert_array_equal(ex.clogs["n_out"], c["n_out"])
        exps.append(ex)
    f = fit_release(exps, BASE)
    assert "left-truncated" in f.note
    lp = BASE.release
    for key in ("permanent_soft", "permanent_per_hard", "scale", "hard_factor",
                "tail_exponent"):
        assert f[key].covers(getattr(lp, key)), (key, f[key])


def test_calibrate_a_dem_record():
    """The stored DEM record calibrates to its analytic maximum-likelihood answer: with
    one orifice and no pressure law kept, each species' p_ref is its share of blocked
    trials k/n over the orifice factor f_D, and the 95 % Wald interval on the log
    scale is p exp(+-1.96 sqrt((1 - k/n)/k)) (the variance of log k/n). A fit off by
    a factor, or an interval on the wrong scale, fails. (Broken on purpose: scaling
    the likelihood's p by 1.2 fails the share; a linear-scale interval fails the
    bounds.)"""
    from pathlib import Path

    from calibration.data import passage_events
    from calibration.fits import calibrate
    from clogmodel import default_params, load_record
    rec = load_record(Path(__file__).parents[1] / "dem_reference" / "data" / "ref3000")
    b = calibrate([rec])["blocking"]
    assert b.params[("blocking", "pressure_dependence")] is False
    bp = default_params().blocking
    f_D = math.exp(-(rec.scene.silo.orifice - bp.reference_orifice) / bp.orifice_length)
    ev = passage_events(rec)
    for key, hard in (("p_hyd_ref", 0), ("p_hf_ref", 1)):
        trials = ev[ev.hard == hard]
        k, n = int(trials.blocked.sum()), len(trials)
        assert k >= 5, (key, k)
        est = b.estimates[key]
        assert est.value == pytest.approx(k / n / f_D, rel=1e-6), key
        half = 1.959964 * math.sqrt((1 - k / n) / k)
        assert est.ci[0] == pytest.approx(est.value * math.exp(-half), rel=2e-3), key
        assert est.ci[1] == pytest.approx(est.value * math.exp(half), rel=2e-3), key
    assert b.estimates["ratio"].value == pytest.approx(
        b.estimates["p_hf_ref"].value / b.estimates["p_hyd_ref"].value, rel=1e-6)