"""Fill, discharge protocol, record and CLI of the DEM reference (small silos).

The fast tier uses a 4 cm silo of 60 grains whose hard species is softened to
5 MPa (a 2.5x larger time step); the slow tier runs the paper's materials."""
import dataclasses

import numpy as np
import pandas as pd
import pytest

from clogmodel import Scene, SceneError, Silo, analysis, load_record
from dem_reference.silo import Packing, Protocol, discharge, fill, fill_height
from dem_reference.system import DEMSettings


def tiny_scene(orifice=0.012, grains=60, width=0.04, x_hf=0.1):
    sc = Scene(silo=Silo(width=width, orifice=orifice, height=0.2), grains=grains, x_hf=x_hf)
    return sc.replace(species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=5e6)))


@pytest.fixture(scope="module")
def packing():
    return fill(tiny_scene(), seed=4)


def test_fill_reproducible_and_settled(packing):
    sc = tiny_scene()
    assert packing.settled
    assert (packing.species == 1).sum() == sc.n_hard
    again = fill(sc, seed=4)
    assert np.array_equal(again.pos, packing.pos)
    assert np.array_equal(again.species, packing.species)
    other = fill(sc, seed=5, protocol=Protocol(settle_time_max=0.15))
    assert not np.array_equal(other.pos, packing.pos)


def test_packing_round_trip(packing, tmp_path):
    p = packing.save(tmp_path / "fill.npz")
    back = Packing.load(p)
    assert np.array_equal(back.pos, packing.pos) and back.seed == 4
    back.check(tiny_scene())
    with pytest.raises(SceneError, match="grains"):
        back.check(tiny_scene(grains=61))


@pytest.fixture(scope="module")
def record(packing):
    return discharge(tiny_scene(), duration=3.0, packing=packing)


def test_discharge_record(record, tmp_path):
    rec = record
    sc = tiny_scene()
    m = rec.meta
    assert m["engine"] == "dem_reference" and m["seed"] == 4
    for k in ("version", "created", "scene", "params", "n_grains", "n_out", "n_arches", "t_end",
              "end_reason", "wall_time"):
        assert k in m
    assert m["params"]["analysis"]["stop_threshold"] == 1.0
    assert m["params"]["dem"]["dt"] > 0
    # the largest overlap of the run: a real contact within the guard (0.2 d), inside the
    # silo and during the run
    assert 0.0 < m["max_overlap"] < 0.2
    assert 0.0 <= m["max_overlap_t"] <= m["t_end"] and -sc.diameter < m["max_overlap_y"] < 0.2
    # grain count: in silo + exited + removed by flushes = N
    assert m["grains_left"] + m["n_out"] + m["removed"] == sc.grains
    assert m["n_out"] == len(rec.exits) > 10
    ex = rec.exits
    assert list(ex.columns) == ["t", "grain", "species", "hard_near", "v_exit"]
    # leaving downwards, at least as fast as a grain released at rest at the plate
    # falls the distance d to y_exit (sqrt(2 g d))
    assert (ex["v_exit"] < -0.9 * np.sqrt(2 * 9.81 * sc.diameter)).all()
    assert ex["grain"].is_unique and np.all(np.diff(ex["t"]) >= 0)
    assert set(ex["species"].cat.categories) == {"hyd", "hf"}
    assert ex["hard_near"].dtype == np.int16
    se = rec.series
    assert se["grains_left"].iloc[0] == sc.grains
    assert np.all(np.diff(se["grains_left"]) <= 0)
    assert se["fill_height"].iloc[0] > se["fill_height"].iloc[-1] > 0 or m["end_reason"] == "empty"
    assert (se["pressure"] >= 0).mean() > 0.9
    s = analysis.summary(rec)
    assert s["grains_out"] == m["n_out"]
    rec.save(tmp_path / "r")
    back = load_record(tmp_path / "r")
    pd.testing.assert_frame_equal(back.exits, rec.exits)
    pd.testing.assert_frame_equal(back.clogs, rec.clogs)
    assert back.scene == sc


def test_clog_is_recorded_flushed_and_cleared():
    """An orifice of 1.4 d blocks fast: the check finds no exits, records the arch,
    clears it (removal + flush), and the flow goes on."""
    sc = tiny_scene(orifice=0.0085)
    proto = Protocol(check_interval=0.5, arch_probe=0.25)
    rec = discharge(sc, seed=2, duration=2.6, protocol=proto)
    c = rec.clogs
    assert (c["ended"] == "flushed").sum() >= 1
    fl = c[c["ended"] == "flushed"]
    row = fl.iloc[0]
    assert row["arch_size"] >= 1
    assert row["duration"] >= 0.5 - 1e-9
    assert len(row["arch"].split("|")) == min(row["arch_size"], 6)
    assert 0 <= row["arch_hard_lateral"] <= row["arch_hard"] <= row["arch_size"]
    assert row["shell_size"] >= row["shell_hard"] >= 0
    m = rec.meta
    assert m["grains_left"] + m["n_out"] + m["removed"] == sc.grains
    assert m["n_out"] > fl["n_out"].iloc[0]      # flow resumed after the flush


def test_plug_in_a_slit_narrower_than_a_grain_is_removed():
    """D = 5 mm < d: one grain rests on both edges (an arch of one, lateral), or two
    grains on one edge each; every check removes what lies within 5 mm of the
    orifice centre and the next grains plug the slit again. Nothing exits; the
    count is conserved by the removals."""
    sc = tiny_scene(orifice=0.005, grains=30)
    rec = discharge(sc, seed=1, duration=1.0, protocol=Protocol(check_interval=0.3))
    m = rec.meta
    c = rec.clogs
    assert m["n_out"] == 0
    assert (c["ended"] == "flushed").sum() == 3
    assert m["removed"] >= 3
    assert c["arch_size"].between(1, 2).all()
    assert (c["arch_hard_lateral"] == c["arch_hard"]).all()     # all sites lateral
    assert m["grains_left"] + m["removed"] == 30


def test_fill_height_method(packing):
    from dem_reference.system import System
    sc = tiny_scene()
    s = System(sc, packing.pos, packing.species)
    h = fill_height(s)
    top = packing.pos[:, 1].max() + sc.soft.radius
    assert 0.5 * top < h <= top


def test_bad_input():
    with pytest.raises(SceneError, match="seed"):
        discharge(tiny_scene(), seed=-1, duration=1)
    with pytest.raises(SceneError, match="duration"):
        discharge(tiny_scene(), duration=0)
    with pytest.raises(SceneError, match="check_interval"):
        Protocol(check_interval=0)


def test_cli_dem_run(tmp_path, capsys):
    from clogmodel.cli import main
    out = tmp_path / "rec"
    args = ["dem", "run", "--set", "silo.width=0.04", "--set", "fill.grains=40",
            "--set", "species.hf.youngs_modulus=5e6", "--set", "silo.height=0.2",
            "--duration", "0.3", "--seed", "1", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    rec = load_record(out)
    assert rec.engine == "dem_reference" and rec.meta["n_grains"] == 40
    assert "grains out" in capsys.readouterr().out
    # save the fill, then start from it: the same record
    pk = tmp_path / "fill.npz"
    assert main(args[:-3] + ["--out", str(tmp_path / "a"), "--save-packing", str(pk),
                             "--no-progress"]) == 0
    assert main(args[:-3] + ["--out", str(tmp_path / "b"), "--packing", str(pk),
                             "--no-progress"]) == 0
    a, b = load_record(tmp_path / "a"), load_record(tmp_path / "b")
    pd.testing.assert_frame_equal(a.exits, b.exits)
    assert main(args[:-3] + ["--packing", str(pk), "--set", "fill.grains=41",
                             "--out", str(tmp_path / "y")]) == 2
    capsys.readouterr()
    assert main(args[:-5] + ["--dt", "1.0", "--out", str(tmp_path / "x")]) == 2
    assert "dem.dt" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_paper_materials_600_grains_flow_and_clog():
    """10 cm silo, 600 grains, D = 12 mm, 10 % hard (paper's materials): steady
    exits, and at least one clog formed and cleared within a few seconds."""
    sc = Scene(silo=Silo(width=0.1, orifice=0.012, height=0.4), grains=600)
    rec = discharge(sc, seed=1, duration=6.0)
    m = rec.meta
    assert m["grains_left"] + m["n_out"] + m["removed"] == 600
    assert m["n_out"] > 50
    flushed = rec.clogs[rec.clogs["ended"] == "flushed"]
    assert len(flushed) >= 1
    t_clear = flushed["end"].iloc[0]
    assert (rec.exits["t"] > t_clear).any()       # flow resumed after clearing


def test_dead_zone_grains_end_the_run_stalled():
    """A flat bottom keeps grains in its corners: once none is left within the flush
    radius and a check window passes without exits, the run ends "stalled" instead of
    flushing nothing every second until the time limit (no clog rows for it). While a
    grain is still within the flush radius the flushes go on (a stop row each); the run
    then ends within two check windows of the last of them."""
    sc = Scene(silo=Silo(width=0.1, orifice=0.013, height=0.2), grains=60, x_hf=0.0)
    rec = discharge(sc, seed=2, duration=30.0)
    m = rec.meta
    assert m["end_reason"] == "stalled", m["end_reason"]
    assert m["grains_left"] > 0 and m["t_end"] < 30.0
    assert m["grains_left"] + m["n_out"] + m["removed"] == sc.grains
    last = rec.exits["t"].max()
    after = rec.clogs[rec.clogs["start"] > last - 1e-9]
    assert (after["ended"] == "flushed").all()       # after the flow ended: only flushes
    end = max(last, float(after["end"].max()) if len(after) else last)
    assert m["t_end"] - end <= 2.0 + 1e-9            # ended within two check windows
