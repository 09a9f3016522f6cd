"""The relax campaign's make script (calibration/campaign/relax_set.py) refuses what
would not be the plan's set: unfinished fit parts (unless --partial with another
--out), and replacing the built-in `dem` before the elastic set is kept as dem-hertz."""
import shutil

from calibration.campaign import relax_set


def _campaign(tmp_path, monkeypatch, records: dict):
    """A copy of the plan's sweep files with ``records`` {part: n} finished records."""
    for p in relax_set.FIT_PARTS:
        shutil.copy(relax_set.RELAX / f"{p}.toml", tmp_path / f"{p}.toml")
        for i in range(records.get(p, 0)):
            d = tmp_path / "out" / p / "records" / f"{i:05d}-000"
            d.mkdir(parents=True)
            (d / "record.json").write_text("{}")
    monkeypatch.setattr(relax_set, "RELAX", tmp_path)


def test_expected_records_are_the_sweep_files():
    assert [relax_set.expected_records(p) for p in relax_set.FIT_PARTS] == [18, 8, 3]


def test_unfinished_parts_are_refused(tmp_path, monkeypatch, capsys):
    _campaign(tmp_path, monkeypatch, {"fit": 4})
    assert relax_set.main(["--out", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert "fit: 4 of 18" in err and "fit_width: 0 of 3" in err and "--partial" in err
    assert not (tmp_path / "x.toml").exists()


def test_the_built_in_set_is_not_replaced_before_the_elastic_one_is_kept(
        tmp_path, monkeypatch, capsys):
    _campaign(tmp_path, monkeypatch, {"fit": 18, "fit_friction": 8, "fit_width": 3})
    monkeypatch.setattr(relax_set, "HERTZ", tmp_path / "absent.toml")
    before = relax_set.OUT.read_bytes()
    assert relax_set.main([]) == 2
    assert "dem-hertz" in capsys.readouterr().err
    assert relax_set.main(["--partial"]) == 2
    assert relax_set.OUT.read_bytes() == before
