"""Fault injection at the command line: every fault a user can meet is ONE line on
stderr (`clog <command>: error: ...`), exit 2, no traceback, and nothing of the
user's is lost (their files untouched, no temporary directory left behind)."""
import errno
import json
import os
import tempfile

import pandas as pd
import pytest

from clogmodel import Scene, simulate
from clogmodel.cli import main

TINY = ["--set", "fill.grains=200", "--no-plot"]
SWEEP = """\
[sweep]
seed = 3
repetitions = 3
[base]
fill.grains = 200
[grid]
"silo.orifice" = [0.011, 0.012]
"""


def tree(root):
    """{relative path: bytes} of every file below root (dirs as None)."""
    out = {}
    for dp, dns, fns in os.walk(root):
        for n in dns:
            out[os.path.relpath(os.path.join(dp, n), root) + "/"] = None
        for n in fns:
            p = os.path.join(dp, n)
            with open(p, "rb") as f:
                out[os.path.relpath(p, root)] = f.read()
    return out


def one_line(capsys, rc, command, needle=""):
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    assert err.startswith(f"clog {command}: error: "), err
    assert needle in err, err
    return err


@pytest.fixture
def user(tmp_path):
    """A user's working directory with a notes file and a folder of theirs."""
    (tmp_path / "notes.txt").write_text("my notes\n")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "data.txt").write_text("keep me\n")
    return tmp_path


def _no_temp_left(root):
    left = [n for n in tree(root) if ".tmp" in n or ".old" in n]
    assert not left, left


# ------------------------------------------------------------- files that are not text
@pytest.mark.parametrize("content, flag", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", "scene"),
    ("[silo]\n# Caf\xe9\norifice = 0.012\n".encode("latin-1"), "scene"),
    (b"\x00\xff\xfe\x00binary", "params"),
    ("[blocking]\n# d\xe9j\xe0 vu\np_hf_ref = 0.02\n".encode("latin-1"), "params"),
])
def test_file_not_utf8(user, capsys, content, flag):
    f = user / "bad.toml"
    f.write_bytes(content)
    before = tree(user)
    args = [str(f)] if flag == "scene" else ["--params", str(f)]
    rc = main(["run", *args, "--out", str(user / "out"), *TINY])
    one_line(capsys, rc, "run", "not a UTF-8 text file")
    assert tree(user) == before


def test_sweep_file_not_utf8(user, capsys):
    f = user / "s.toml"
    f.write_bytes(b"[sweep]\nseed = 1 # \xe9\n")
    one_line(capsys, main(["sweep", str(f), "--out", str(user / "sw"), "--quiet"]), "sweep",
             "not a UTF-8 text file")
    assert not (user / "sw").exists()


# ---------------------------------------------------------------- --out that is unusable
def test_out_parent_is_a_file(user, capsys):
    before = tree(user)
    one_line(capsys, main(["run", "--out", str(user / "notes.txt" / "r"), *TINY]), "run",
             "is a file, not a directory")
    assert tree(user) == before


def test_out_unwritable(user, capsys, monkeypatch):
    """A read-only --out parent (injected: the tests may run as root, who may write
    anywhere)."""
    before = tree(user)

    def denied(*a, dir=None, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(dir))
    monkeypatch.setattr(tempfile, "mkdtemp", denied)
    err = one_line(capsys, main(["run", "--out", str(user / "ro" / "r"), *TINY]), "run",
                   "Permission denied")
    assert "[Errno" not in err
    monkeypatch.undo()
    assert {k for k in tree(user) if k != "ro/"} == set(before)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_out_read_only_directory(user, capsys):
    ro = user / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        one_line(capsys, main(["run", "--out", str(ro / "r"), *TINY]), "run", "not writable")
    finally:
        ro.chmod(0o755)


def test_out_is_the_working_directory(user, capsys, monkeypatch):
    monkeypatch.chdir(user)
    before = tree(user)
    one_line(capsys, main(["run", "--out", ".", *TINY]), "run", "working directory")
    assert tree(user) == before


def test_out_directory_of_the_user_is_never_deleted(user, capsys):
    before = tree(user)
    for force in ([], ["--force"]):
        one_line(capsys, main(["run", "--out", str(user), *TINY, *force]), "run",
                 "notes.txt")
        one_line(capsys, main(["run", "--out", str(user / "mine"), *TINY, *force]), "run",
                 "data.txt")
    assert tree(user) == before


def test_out_file_is_not_displaced(user, capsys):
    before = tree(user)
    for force in ([], ["--force"]):
        one_line(capsys, main(["run", "--out", str(user / "notes.txt"), *TINY, *force]),
                 "run", "is a file")
    assert tree(user) == before     # no hidden .notes.txt.old-PID either


def test_finished_record_needs_force_and_force_replaces_only_it(user, capsys):
    out = user / "rec"
    assert main(["run", "--out", str(out), "--seed", "1", *TINY]) == 0
    first = tree(out)
    capsys.readouterr()
    one_line(capsys, main(["run", "--out", str(out), "--seed", "2", *TINY]), "run",
             "pass --force")
    assert tree(out) == first
    assert main(["run", "--out", str(out), "--seed", "2", *TINY, "--force"]) == 0
    assert json.loads((out / "record.json").read_text())["seed"] == 2
    (out / "notes.txt").write_text("mine")      # now it is not only a record
    capsys.readouterr()
    one_line(capsys, main(["run", "--out", str(out), "--seed", "3", *TINY, "--force"]),
             "run", "notes.txt would be lost")
    assert (out / "notes.txt").read_text() == "mine"
    _no_temp_left(user)


def test_default_directories_are_unique(tmp_path):
    from clogmodel.outdir import unique_dir
    a, b, c = (unique_dir(tmp_path / "runs") for _ in range(3))
    assert len({a, b, c}) == 3 and all(p.is_dir() for p in (a, b, c))


# -------------------------------------------------------------------------- disk full
def _disk_full(monkeypatch):
    def full(self, path, *a, **k):
        with open(path, "wb") as f:        # a partial file, then the disk is full
            f.write(b"PAR1")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(pd.DataFrame, "to_parquet", full)


def test_disk_full_during_run(user, capsys, monkeypatch):
    before = tree(user)
    _disk_full(monkeypatch)
    one_line(capsys, main(["run", "--out", str(user / "r"), *TINY]), "run",
             "No space left on device")
    monkeypatch.undo()
    assert tree(user) == before      # no record, no temporary directory


def test_disk_full_during_sweep_then_continue(user, capsys, monkeypatch):
    sf = user / "s.toml"
    sf.write_text(SWEEP)
    out = user / "sw"
    _disk_full(monkeypatch)
    one_line(capsys, main(["sweep", str(sf), "--out", str(out), "--quiet"]), "sweep",
             "No space left on device")
    monkeypatch.undo()
    assert not list((out / "results").glob(".*tmp*"))          # no partial part
    assert main(["sweep", str(sf), "--out", str(out), "--quiet"]) == 0
    from clogmodel.sweep import read_results
    assert len(read_results(out)) == 6


# ---------------------------------------------------------------- corrupt sweep state
def test_truncated_sweep_json(user, capsys):
    sf = user / "s.toml"
    sf.write_text(SWEEP)
    out = user / "sw"
    assert main(["sweep", str(sf), "--out", str(out), "--quiet"]) == 0
    spec = out / "sweep.json"
    spec.write_bytes(spec.read_bytes()[:40])
    before = tree(user)
    capsys.readouterr()
    one_line(capsys, main(["sweep", str(sf), "--out", str(out), "--quiet"]), "sweep",
             "sweep.json: truncated or not valid JSON")
    assert tree(user) == before


def test_corrupt_results_part_is_set_aside_and_recomputed(user, capsys):
    sf = user / "s.toml"
    sf.write_text(SWEEP)
    out = user / "sw"
    assert main(["sweep", str(sf), "--out", str(out), "--quiet"]) == 0
    part = sorted((out / "results").glob("part-*.parquet"))[0]
    good = pd.read_parquet(part)
    part.write_bytes(part.read_bytes()[:100])              # truncated
    (out / "results" / ".part-000009-1.parquet.tmp").write_bytes(b"PAR1")   # partial
    capsys.readouterr()
    assert main(["sweep", str(sf), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert part.name in err and "set aside" in err and "Traceback" not in err
    assert (part.parent / (part.name + ".corrupt")).exists()   # kept, never deleted
    assert not list((out / "results").glob(".*.tmp"))
    from clogmodel.sweep import read_results
    res = read_results(out)
    assert len(res) == 6
    pd.testing.assert_frame_equal(
        res.sort_values(["point", "repetition"])[["seed", "grains_out"]].reset_index(drop=True),
        good.sort_values(["point", "repetition"])[["seed", "grains_out"]].reset_index(drop=True))


def test_sweep_out_of_the_user_refused(user, capsys):
    sf = user / "s.toml"
    sf.write_text(SWEEP)
    before = tree(user)
    for force in ([], ["--force"]):
        one_line(capsys, main(["sweep", str(sf), "--out", str(user / "mine"), "--quiet",
                               *force]), "sweep", "data.txt")
        one_line(capsys, main(["sweep", str(sf), "--out", str(user / "notes.txt"), "--quiet",
                               *force]), "sweep", "is a file")
    assert tree(user) == before


# --------------------------------------------------------------- calibration inputs
@pytest.fixture
def truncated_record(tmp_path):
    d = tmp_path / "rec"
    simulate(Scene(grains=500), seed=1).save(d)
    ex = d / "exits.parquet"
    ex.write_bytes(ex.read_bytes()[: ex.stat().st_size // 2])
    return d


def test_truncated_exits_parquet_calibrate(truncated_record, capsys, tmp_path):
    one_line(capsys, main(["calibrate", str(truncated_record), "--out",
                           str(tmp_path / "fit" / "p.toml"), "--no-plot"]), "calibrate",
             "exits.parquet: unreadable, truncated or not Parquet")
    assert not (tmp_path / "fit").exists()


def test_truncated_exits_parquet_validate(truncated_record, capsys, tmp_path):
    p = tmp_path / "p.toml"
    p.write_text("[blocking]\np_hf_ref = 0.02\n")
    one_line(capsys, main(["validate", str(p), str(truncated_record)]), "validate",
             "exits.parquet: unreadable")


def test_experiment_csv_not_utf8(tmp_path, capsys):
    m = tmp_path / "mass.csv"
    m.write_bytes("t,m\n0,0\n# caf\xe9\n1,0.1\n".encode("latin-1"))
    one_line(capsys, main(["calibrate", "--experiment", str(m), "--out",
                           str(tmp_path / "f.toml")]), "calibrate", "not a UTF-8 text file")


# ---------------------------------------------------------------- the other --out flags
def test_calibrate_out_policy(user, capsys, tmp_path):
    d = tmp_path / "rec"
    simulate(Scene(grains=2000), seed=1).save(d)
    before = tree(user)
    one_line(capsys, main(["calibrate", str(d), "--out", str(user / "notes.txt"), "--force"]),
             "calibrate", "is not a parameter file from clog calibrate")
    (user / "report.md").write_text("# my report\n")
    before = tree(user)
    one_line(capsys, main(["calibrate", str(d), "--out", str(user / "fit.toml"), "--force"]),
             "calibrate", "report.md is in the way")
    assert tree(user) == before
    out = tmp_path / "fit" / "p.toml"
    assert main(["calibrate", str(d), "--out", str(out), "--no-plot"]) == 0
    capsys.readouterr()
    one_line(capsys, main(["calibrate", str(d), "--out", str(out), "--no-plot"]), "calibrate",
             "pass --force")
    assert main(["calibrate", str(d), "--out", str(out), "--no-plot", "--force"]) == 0
    _no_temp_left(tmp_path)


def test_paper_tradeoff_dem_out_of_the_user_refused(user, capsys):
    (user / "table.md").write_text("# my table\n")
    before = tree(user)
    for force in ([], ["--force"]):
        one_line(capsys, main(["paper", "--out", str(user / "mine"), "--quick", "--quiet",
                               *force]), "paper", "data.txt")
        one_line(capsys, main(["tradeoff", "--out", str(user / "table.md"), "--quiet",
                               "--set", "fill.grains=200", *force]), "tradeoff",
                 "is not a table of clog tradeoff")
        one_line(capsys, main(["dem", "export-liggghts", "--out", str(user / "mine"),
                               *force]), "dem export-liggghts", "data.txt")
        one_line(capsys, main(["dem", "run", "--out", str(user / "mine"), "--set",
                               "fill.grains=20", "--set", "silo.width=0.05", "--no-progress",
                               *force]), "dem run", "data.txt")
    assert tree(user) == before


def test_tradeoff_writes_only_where_told(tmp_path, capsys, monkeypatch):
    """No ./tradeoff.md behind the user's back: a fresh runs/tradeoff-<time>/, said."""
    import calibration.tradeoff as T
    df = pd.DataFrame({"level": ["full"], "runs": [1], "wall_per_discharge_s": [1e-3]})
    monkeypatch.setattr(T, "tradeoff", lambda *a, **k: df)
    monkeypatch.setattr(T, "write_table", lambda d, p, c: p.write_text(
        "# Speed/accuracy trade of the reduced model\n"))
    monkeypatch.chdir(tmp_path)
    assert main(["tradeoff", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert not (tmp_path / "tradeoff.md").exists()
    made = list((tmp_path / "runs").glob("tradeoff-*/tradeoff.md"))
    assert len(made) == 1 and f"written: {made[0].relative_to(tmp_path)}" in out


# ------------------------------------------------------------ scenes that cannot exist
@pytest.mark.parametrize("sets, needle", [
    (["species.hf.diameter=0.03"], "silo.gap = 0.00612 m is narrower than the grain"),
    (["fill.grains=1000000"], "the fill is 76.5 m high"),
    (["silo.orifice=0.005"], "not wider than the smallest grain"),
    (["silo.orifise=0.012"], "did you mean 'orifice'?"),
    (["blocking.p_hf_rf=0.1"], "did you mean 'p_hf_ref'?"),
    (["mixtur.x_hf=0.1"], "did you mean 'mixture'?"),
])
def test_scene_that_cannot_exist(tmp_path, capsys, sets, needle):
    args = [a for s in sets for a in ("--set", s)]
    one_line(capsys, main(["run", "--out", str(tmp_path / "r"), *args, "--no-plot"]), "run",
             needle)
    assert not (tmp_path / "r").exists()


def test_empty_scene_file_refused(tmp_path, capsys):
    f = tmp_path / "empty.toml"
    f.write_text("# nothing here\n")
    one_line(capsys, main(["run", str(f), "--out", str(tmp_path / "r"), "--no-plot"]), "run",
             "an empty scene file")


def test_scene_file_as_parameter_file_refused(tmp_path, capsys):
    from pathlib import Path
    scene = Path(__file__).parents[1] / "examples" / "scene.toml"
    d = tmp_path / "rec"
    simulate(Scene(grains=500), seed=1).save(d)
    one_line(capsys, main(["validate", str(scene), str(d)]), "validate",
             "holds scene sections")
    one_line(capsys, main(["run", "--params", str(scene), "--out", str(tmp_path / "r"),
                           *TINY]), "run", "holds scene sections")


def test_argparse_errors_on_one_line(capsys):
    for argv, command in ((["run", "--seed", "x"], "run"),
                          (["sweep"], "sweep"),
                          (["calibrate", "--nosuch"], "calibrate")):
        with pytest.raises(SystemExit) as e:
            main(argv)
        one_line(capsys, e.value.code, command)


def test_a_bug_keeps_its_traceback(tmp_path, monkeypatch):
    """Only the user's faults are one line: an unexpected error is a bug and propagates
    (with its traceback) instead of being dressed up as bad input."""
    import clogmodel.model as M

    def bug(*a, **k):
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(M, "simulate", bug)
    with pytest.raises(ZeroDivisionError):
        main(["run", "--out", str(tmp_path / "r"), *TINY])
    assert not (tmp_path / "r").exists()
