"""The shared record: round trip, atomic writes, analysis on hand-made records."""
import json
import math
import os

import numpy as np
import pandas as pd
import pytest

from clogmodel import Record, RecordError, Scene, analysis as A, load_record, simulate
from clogmodel.record import empty_tables, make_clogs_frame


def test_round_trip_is_identical(tmp_path):
    rec = simulate(Scene(grains=3000), seed=4)
    rec.save(tmp_path / "r")
    back = load_record(tmp_path / "r")
    for name in ("exits", "clogs", "series"):
        pd.testing.assert_frame_equal(getattr(rec, name), getattr(back, name))
    assert back.meta == rec.meta
    assert back.scene == Scene(grains=3000)
    assert math.isinf(back.meta["params"]["run"]["max_time"])
    assert set(os.listdir(tmp_path / "r")) == {"exits.parquet", "clogs.parquet",
                                               "series.parquet", "record.json"}


def test_crash_during_save_keeps_the_old_record(tmp_path, monkeypatch):
    old = simulate(Scene(grains=1000), seed=1)
    old.save(tmp_path / "r")
    new = simulate(Scene(grains=1000), seed=2)

    def boom(self, *a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(pd.DataFrame, "to_parquet", boom)
    with pytest.raises(OSError):
        new.save(tmp_path / "r")
    monkeypatch.undo()
    back = load_record(tmp_path / "r")
    pd.testing.assert_frame_equal(back.exits, old.exits)
    assert os.listdir(tmp_path) == ["r"]  # no temporary directory left behind


def test_refuse_overwrite_and_bad_directories(tmp_path):
    rec = simulate(Scene(grains=500), seed=0)
    rec.save(tmp_path / "r")
    with pytest.raises(FileExistsError):
        rec.save(tmp_path / "r", overwrite=False)
    with pytest.raises(RecordError, match="no such record"):
        load_record(tmp_path / "nope")
    (tmp_path / "half").mkdir()
    with pytest.raises(RecordError, match="no record.json"):
        load_record(tmp_path / "half")


def hand_record(times, clogs=None, t_end=None):
    """A record built by hand: one species, exits at the given times."""
    scene = Scene(x_hf=0.0, grains=len(times))
    exits, c, series = empty_tables(["hyd", "hf"])
    exits = pd.DataFrame({"t": np.asarray(times, float), "grain": np.arange(len(times)),
                          "species": pd.Categorical.from_codes(np.zeros(len(times), np.int8),
                                                               ["hyd", "hf"]),
                          "hard_near": np.full(len(times), -1, np.int16)})
    if clogs is not None:
        c = clogs
    series = pd.DataFrame({"t": [0.0, times[-1]], "grains_left": [len(times), 0],
                           "fill_height": [0.1, 0.0], "pressure": [0.0, 0.0]})
    meta = {"scene": scene.to_dict(), "n_grains": len(times), "t_end": t_end or times[-1],
            "engine": "hand", "params": {"analysis": {"stop_threshold": 1.0}}}
    return Record(exits, c, series, meta)


def test_avalanches_and_trimming_by_hand():
    # 3 grains, a 5 s stop, 2 grains, a 0.5 s stop (not a separator), 2 grains, a 2 s stop
    t = [0.1, 0.2, 0.3, 5.3, 5.4, 5.9, 6.0, 8.0]
    rec = hand_record(t, t_end=8.0)
    assert list(A.avalanche_sizes(rec)) == [3, 4]
    assert list(A.avalanche_sizes(rec, include_last=True)) == [3, 4, 1]
    assert list(A.avalanche_sizes(rec, threshold=0.4)) == [3, 2, 2]
    tr = A.trimmed_mass_curve(rec)
    gaps = np.diff(tr["t_trimmed"])
    assert gaps.max() < 1.0
    assert tr["m"].iloc[-1] == pytest.approx(8 * Scene().soft.mass)
    pt = A.passing_times(rec)
    assert np.allclose(sorted(pt), sorted([0.1, 0.1, 0.1, 0.5, 0.1]))


def test_the_stop_threshold_is_the_given_one_else_the_records_else_1_s():
    rec = hand_record([0.1, 0.2, 0.3], t_end=0.3)
    rec.meta["params"]["analysis"]["stop_threshold"] = 0.25
    assert A.stop_threshold(rec) == 0.25 and A.stop_threshold(rec, 2.0) == 2.0
    del rec.meta["params"]["analysis"]["stop_threshold"]
    assert A.stop_threshold(rec) == 1.0
    rec.meta.pop("params")
    assert A.stop_threshold(rec) == 1.0 and isinstance(A.stop_threshold(rec, 3), float)


def test_eq2_inverts_eq1():
    from clogmodel.laws import eq1_hard_fraction, eq2_ratio
    for x in (0.05, 0.1, 0.5):
        for r in (0.5, 2.2, 10):
            X = eq1_hard_fraction(x, r * 0.01, 0.01)
            assert float(eq2_ratio(X, x)) == pytest.approx(r)
    assert np.isnan(eq2_ratio(0.3, 0.0)) and np.isnan(eq2_ratio(1.0, 0.5))


def test_eq2_on_arrays_broadcasts_like_the_scalar_law():
    from clogmodel.laws import eq2_ratio, eq2_ratio_scalar
    X = np.array([[0.0, 0.1, 0.5, 1.0, np.nan]]).T       # (5, 1)
    x = np.array([0.0, 0.05, 0.1, 0.99, 1.0])            # (5,)
    out = eq2_ratio(X, x)
    assert out.shape == (5, 5)
    for i in range(5):
        for j in range(5):
            want = eq2_ratio_scalar(float(X[i, 0]), float(x[j]))
            assert (np.isnan(out[i, j]) and np.isnan(want)) or out[i, j] == want
    assert out[1, 2] == pytest.approx(0.1 * 0.9 / (0.1 * 0.9)) and np.isnan(out[3, 1])
    assert isinstance(eq2_ratio(0.2, 0.1), np.floating)     # a scalar in, a scalar out
    # a view that is not contiguous
    assert np.allclose(eq2_ratio(X[::2, 0], x[1:4:1][:3]), [eq2_ratio_scalar(X[k, 0], x[1 + j])
                       for j, k in enumerate((0, 2, 4))], equal_nan=True)


def test_z95_is_the_normal_quantile():
    from statistics import NormalDist
    from clogmodel.stats import Z95
    assert Z95 == NormalDist().inv_cdf(0.975)   # to the last bit: the summaries depend on it


def test_record_json_has_provenance(tmp_path):
    simulate(Scene(grains=500), seed=7).save(tmp_path / "r")
    meta = json.loads((tmp_path / "r" / "record.json").read_text())
    for key in ("engine", "version", "seed", "scene", "params", "created", "end_reason"):
        assert key in meta
    assert meta["engine"] == "clogmodel" and meta["seed"] == 7


def test_hydrogel_law_of_a_records_metadata(tmp_path):
    """The relaxing law a DEM record ran, read from record.json alone: (tau, phi) when
    its soft species relaxes, None for the elastic law however it is written (phi 1,
    no tau, the fields absent), for no soft species and for an unreadable record."""
    from clogmodel.record import hydrogel_law, record_meta

    def meta(**hyd):
        return {"scene": {"species": {"hf": {"soft": False, "relax_time": 5.0,
                                             "relaxed_fraction": 0.1},
                                      "hyd": dict(soft=True, **hyd)}}}
    assert hydrogel_law(meta(relax_time=2.0, relaxed_fraction=0.4)) == (2.0, 0.4)
    assert hydrogel_law(meta(relax_time=2.0, relaxed_fraction=1.0)) is None
    assert hydrogel_law(meta(relax_time=0.0, relaxed_fraction=0.4)) is None
    assert hydrogel_law(meta()) is None
    assert hydrogel_law({"scene": {"species": {}}}) is None and hydrogel_law({}) is None
    d = tmp_path / "rec"
    d.mkdir()
    assert record_meta(d) == {}
    (d / "record.json").write_text("{not json")
    assert record_meta(d) == {}
    (d / "record.json").write_text(json.dumps(meta(relax_time=2.0, relaxed_fraction=0.4)))
    assert hydrogel_law(record_meta(d)) == (2.0, 0.4)
