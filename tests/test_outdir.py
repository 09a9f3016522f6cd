"""The --out policy (clogmodel.outdir), sweeps under concurrency, and calibration
output that a user can read (probabilities in [0, 1], no bare nan, one flow unit)."""
import math
import shutil

import pandas as pd
import pytest

from clogmodel import Scene, simulate
from clogmodel.cli import main
from clogmodel.outdir import OutError, OutExists, check_out_dir, commit_dir, stage_dir

SWEEP = """\
[sweep]
seed = 5
repetitions = 4
[base]
fill.grains = 200
[grid]
"silo.orifice" = [0.011, 0.013]
"""


def test_policy(tmp_path):
    assert check_out_dir(tmp_path / "new") == tmp_path / "new"
    (tmp_path / "empty").mkdir()
    check_out_dir(tmp_path / "empty")
    rec = tmp_path / "rec"
    simulate(Scene(grains=300), seed=1).save(rec)
    with pytest.raises(OutExists, match="pass --force"):
        check_out_dir(rec)
    check_out_dir(rec, force=True)
    (rec / "snapshots").mkdir()                 # a DEM record's snapshots are its own
    check_out_dir(rec, force=True)
    (rec / "sub").mkdir()
    with pytest.raises(OutError, match=r"sub/ would be lost"):
        check_out_dir(rec, force=True)


def test_record_save_never_displaces(tmp_path):
    rec = simulate(Scene(grains=300), seed=1)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutError, match="is a file"):
        rec.save(f)
    d = tmp_path / "d"
    d.mkdir()
    (d / "notes.txt").write_text("n")
    with pytest.raises(OutError, match="notes.txt"):
        rec.save(d)
    assert f.read_text() == "x" and (d / "notes.txt").read_text() == "n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "file"]


def test_commit_puts_the_old_record_back_when_the_rename_fails(tmp_path, monkeypatch):
    import os
    old = tmp_path / "r"
    simulate(Scene(grains=300), seed=1).save(old)
    before = (old / "exits.parquet").read_bytes()
    tmp = stage_dir(old)
    real = os.replace

    def fail_second(a, b):
        if str(a) == str(tmp):
            raise OSError(28, "No space left on device", str(b))
        return real(a, b)
    monkeypatch.setattr(os, "replace", fail_second)
    with pytest.raises(OSError):
        commit_dir(tmp, old)
    monkeypatch.undo()
    assert (old / "exits.parquet").read_bytes() == before
    shutil.rmtree(tmp)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


# ---------------------------------------------------------------- sweeps, concurrently
@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP)
    return p


def test_second_sweep_on_one_directory_is_refused(sweep_file, tmp_path, capsys):
    from clogmodel.sweep import SweepLock, read_results
    out = tmp_path / "sw"
    out.mkdir()
    with SweepLock(out):       # another sweep holds the directory
        rc = main(["sweep", str(sweep_file), "--out", str(out), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1
        assert f"another sweep is running in {out} (pid " in err
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    assert len(read_results(out)) == 8
    capsys.readouterr()
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_rows_written_twice_count_once(sweep_file, tmp_path):
    """The second guard: two sweeps that both wrote a run (before the lock existed, or
    on a filesystem without flock) give one row per (point, repetition)."""
    from clogmodel.sweep import read_results
    out = tmp_path / "sw"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    part = sorted((out / "results").glob("part-*.parquet"))[0]
    shutil.copy(part, part.with_name("part-999999-1.parquet"))
    res = read_results(out)
    assert len(res) == 8 and not res.duplicated(["point_key", "repetition"]).any()


def test_different_sweep_needs_force(sweep_file, tmp_path, capsys):
    from clogmodel.sweep import read_results
    out = tmp_path / "sw"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    other = tmp_path / "o.toml"
    other.write_text(SWEEP.replace("seed = 5", "seed = 6"))
    capsys.readouterr()
    assert main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
    assert "different sweep" in capsys.readouterr().err
    assert main(["sweep", str(other), "--out", str(out), "--quiet", "--force"]) == 0
    from clogmodel.sweep import load_sweep, run_seed
    sw = load_sweep(other)
    assert set(read_results(out)["seed"]) == {run_seed(6, sw.point_key(i), r)
                                              for i in range(2) for r in range(4)}
    assert len(list((out / "results").glob("part-*"))) == 1
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


# ----------------------------------------------------------------- calibration output
def test_probability_bounds_clipped_and_nan_explained():
    from calibration.fits import Estimate
    from calibration.report import clip_note, present_estimate
    e = Estimate(0.0, math.nan, (0.0, 1.0), 40, "",
                 "no hard blocking in 40 passages: p < 4.79 (95 % upper bound)",
                 upper_bound=1.0)
    value, ci, remark = present_estimate("p_hf_ref", e)
    assert "4.79 exceeds 1: clipped to 1" in remark and "p < 1" in remark
    assert clip_note("p < 0.05 (95 %)") == "p < 0.05 (95 %)"
    wide = Estimate(0.6, 0.4, (0.1, 1.7), 10, "")
    value, ci, remark = present_estimate("p_hyd_ref", wide)
    assert ci == "0.1 .. 1" and "clipped to 1" in remark
    unk = Estimate(math.nan, math.nan, (math.nan, math.nan), 0, "", "", identified=False)
    value, ci, remark = present_estimate("p_hyd_ref", unk)
    assert value == "-" and "nan" not in remark and remark.startswith("not ")


def test_calibrate_prints_no_bare_nan_and_no_p_above_1(tmp_path, capsys):
    """A pure-hydrogel record: p_hf has no trials (not identified) — said, not 'nan'."""
    d = tmp_path / "r"
    simulate(Scene(grains=2000, x_hf=0.0), seed=2).save(d)
    out = tmp_path / "fit" / "p.toml"
    assert main(["calibrate", str(d), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    import re
    assert not re.search(r"\bnan\b", text), text
    assert "p_hf_ref         -  not identified: no hard passages" in text
    report = (out.parent / "report.md").read_text()
    assert not re.search(r"\bnan\b", report)
    assert "kg/s" not in report


def test_paper_directory_of_other_settings_needs_force(tmp_path, capsys):
    """A paper's own directory is brought up to date (its cache reused); one made with
    other settings is replaced only with --force; refused before any data is made."""
    out = tmp_path / "paper"
    (out / "data").mkdir(parents=True)
    (out / "data" / "manifest.json").write_text('{"key": "made-with-other-settings"}')
    (out / "report.md").write_text("# old\n")
    rc = main(["paper", "--out", str(out), "--quick", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "other settings" in err and "--force" in err
    assert (out / "report.md").read_text() == "# old\n"
    scene = tmp_path / "scene_as_params.toml"
    scene.write_text("[silo]\norifice = 0.012\n")
    rc = main(["paper", "--out", str(tmp_path / "p2"), "--quick", "--quiet", "--params",
               str(scene)])
    assert rc == 2 and "holds scene sections" in capsys.readouterr().err
    assert not (tmp_path / "p2").exists()
