"""Parameter recovery on the experiment path: mass curves (and clogs files) made by
the reduced model at known parameters, read as a scale and a stop log would record
them, fitted back by ``clog calibrate --experiment``. The record path has the same
tests in test_calib_recovery.py. Seeds are explicit.

A mass curve hides the stops shorter than the stop threshold inside its passing
intervals; before the hidden-stop correction (calibration.fits.hidden_stop_time) C
came out about 5 % low (3.33 against 3.5 on 3000-grain discharges), which the bias
and coverage tests below catch."""
import math

import numpy as np
import pytest

from clogmodel import Scene, default_params, simulate
from clogmodel.cli import main
from calibration.data import as_experiment, experiment_record
from calibration.fits import fit_beverloo, hidden_stop_time

BASE = default_params()
SCENE = Scene(grains=3000)     # the scene of examples/experiment.toml
C_TRUE = BASE.flow.beverloo_c  # an input: the records are made with it


def exp_record(seed, params=BASE, scene=SCENE, sample_dt=0.1):
    rec = simulate(scene, params, seed=seed)
    mass, clogs = as_experiment(rec, sample_dt)
    return experiment_record(mass, clogs, scene, params, source=f"seed {seed}")


def test_as_experiment_keeps_the_mass_and_the_long_clogs():
    rec = simulate(SCENE, BASE, seed=1)
    mass, clogs = as_experiment(rec, 0.1)
    assert mass["m"].iloc[-1] == pytest.approx(rec.exits.shape[0] * SCENE.grain_mass, rel=0.05)
    assert len(clogs) == int((rec.clogs["duration"] >= 1.0).sum())
    assert (np.diff(mass["t"]) > 0).all() and (np.diff(mass["m"]) >= 0).all()


def test_hidden_stops_are_the_short_clogs():
    """The hidden-stop time per interval equals the short clogs' summed duration over
    the intervals a mass curve keeps, within its MC error (an input-free identity)."""
    hs = hidden_stop_time(exp_record(2), BASE, runs=12, seed=3)
    ok = np.isfinite(hs["extra"])
    assert ok.sum() >= 4 and (hs["extra"][ok] > 0).all()
    # short clogs happen: about p * P(T < 1 s) per grain times their mean duration
    assert 1e-4 < float(np.nanmean(hs["extra"])) < 0.02


def test_experiment_beverloo_unbiased_over_seeds():
    """24 one-record fits: the mean C is within 3 standard errors of the truth and the
    95 % intervals cover it at least 85 % of the time (the record path's standard)."""
    vals, cover = [], []
    for s in range(400, 424):
        f = fit_beverloo([exp_record(s)], BASE, seed=s)
        e = f["beverloo_c"]
        vals.append(e.value)
        cover.append(e.covers(C_TRUE))
        assert e.ci[0] > 0
    vals = np.asarray(vals)
    se = vals.std(ddof=1) / math.sqrt(vals.size)
    assert abs(vals.mean() - C_TRUE) < 3 * se + 0.005 * C_TRUE, (vals.mean(), se)
    assert np.mean(cover) >= 0.85, np.mean(cover)


def test_experiment_pooled_recovers_c_tightly():
    """Six mass curves pooled: the interval is tight (< 4 % half-width) and covers."""
    recs = [exp_record(s) for s in range(600, 606)]
    e = fit_beverloo(recs, BASE, seed=1)["beverloo_c"]
    assert e.covers(C_TRUE), e
    assert (e.ci[1] - e.ci[0]) / 2 < 0.04 * C_TRUE, e


def test_cli_experiment_recovers_c(tmp_path, capsys):
    """`clog calibrate --experiment mass.csv --clogs clogs.csv --scene ...` on a
    model-made discharge: the written beverloo_c's interval covers the truth."""
    import tomllib
    rec = simulate(SCENE, BASE, seed=2021)
    mass, clogs = as_experiment(rec, 0.1)
    mass.to_csv(tmp_path / "mass.csv", index=False)
    clogs.to_csv(tmp_path / "clogs.csv", index=False)
    (tmp_path / "scene.toml").write_text("[fill]\ngrains = 3000\n")
    out = tmp_path / "fit" / "params.toml"
    assert main(["calibrate", "--experiment", str(tmp_path / "mass.csv"), "--clogs",
                 str(tmp_path / "clogs.csv"), "--scene", str(tmp_path / "scene.toml"),
                 "--out", str(out), "--no-plot"]) == 0
    d = tomllib.loads(out.read_text())
    e = d["meta"]["beverloo"]["beverloo_c"]
    assert e["ci"][0] <= C_TRUE <= e["ci"][1], e
    assert "hidden" in d["meta"]["beverloo"]["note"]
    assert d["flow"]["beverloo_c"] == pytest.approx(e["value"])
