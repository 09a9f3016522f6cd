"""Faults of `clog dem run` / `clog dem show`: each is exit 2 (130 for
Ctrl-C) and one line on stderr starting `clog dem ...:`, no traceback, nothing of the
user's lost; a full disk at a checkpoint is a warning and the run goes on; --resume
honours --threads and a longer --duration and refuses the rest; checkpoints and
snapshots land on the requested times without changing a bit of the run.

Tiny scenes: 40 grains in a 4 cm silo, hard species softened to 5 MPa (dt ~ 2.7e-5 s)."""
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from clogmodel import load_record
from clogmodel.cli import main

SCENE = ["--set", "silo.width=0.04", "--set", "fill.grains=40",
         "--set", "species.hf.youngs_modulus=5e6", "--set", "silo.height=0.2"]
ARGS = [*SCENE, "--seed", "1", "--no-progress"]


def one_line(capsys, rc, command, needle="", code=2):
    err = capsys.readouterr().err
    assert rc == code, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    assert err.startswith(f"clog {command}:"), err
    assert needle in err, err
    return err


def tree(root: Path) -> dict:
    """Every file under root with its bytes (what must not change)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def same_record(a, b):
    for name in ("exits", "clogs", "series"):
        pd.testing.assert_frame_equal(getattr(a, name), getattr(b, name), check_exact=True)
    for k in ("n_out", "n_arches", "t_end", "end_reason", "removed", "seed", "max_overlap",
              "max_overlap_t", "max_overlap_y", "rebuilds"):
        assert a.meta[k] == b.meta[k], k


@pytest.fixture(scope="module")
def ref04(tmp_path_factory):
    """An uninterrupted 0.4 s run."""
    out = tmp_path_factory.mktemp("ref") / "ref"
    assert main(["dem", "run", *ARGS, "--duration", "0.4", "--out", str(out)]) == 0
    return load_record(out)


def stop_after(monkeypatch, t_stop):
    """Make a run stop as on Ctrl-C (Discharge.request_stop) once past t_stop [s]."""
    from dem_reference import silo
    chunk = silo.Discharge._chunk

    def spy(self):
        over = chunk(self)
        if self.system.t > t_stop:
            self.request_stop()
        return over
    monkeypatch.setattr(silo.Discharge, "_chunk", spy)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run of 0.2 s with checkpoints every 0.05 s, stopped as by Ctrl-C after 0.1 s:
    (its --out, its stage directory)."""
    mp = pytest.MonkeyPatch()
    stop_after(mp, 0.1)
    out = tmp_path_factory.mktemp("int") / "x"
    try:
        rc = main(["dem", "run", *ARGS, "--duration", "0.2", "--checkpoint-every", "0.05",
                   "--out", str(out)])
    finally:
        mp.undo()
    assert rc == 130
    stage = out.with_name(".x.run")
    assert (stage / "checkpoint.npz").exists() and not out.exists()
    return out, stage


def copy_run(src, tmp_path):
    out = tmp_path / "x"
    shutil.copytree(src[1], tmp_path / ".x.run")
    return out, tmp_path / ".x.run"


# -- bad flags: refused before the fill, no stage left behind -----------------------

@pytest.mark.parametrize("flags, needle", [
    (["--duration", "inf"], "--duration inf"),
    (["--duration", "-1"], "--duration -1"),
    (["--duration", "nan"], "--duration nan"),
    (["--duration", "0"], "--duration 0"),
    (["--checkpoint-every", "nan"], "--checkpoint-every nan"),
    (["--checkpoint-every", "0"], "--checkpoint-every 0"),
    (["--checkpoint-every", "1e-9"], "shorter than the time step"),
    (["--snapshot-every", "0"], "--snapshot-every 0"),
    (["--snapshot-every", "-1"], "--snapshot-every -1"),
    (["--snapshot-every", "inf"], "--snapshot-every inf"),
    (["--snapshot-formats", "png"], "'png'"),
    (["--threads", "0"], "dem.threads"),
    (["--dt", "1"], "dem.dt"),
    (["--substeps", "50"], "dem.substeps = 50: the step"),
    (["--substeps", "0"], "dem.substeps"),
    (["--seed", "-3"], "--seed"),
])
def test_bad_flags_refused_before_the_fill(flags, needle, tmp_path, capsys, monkeypatch):
    from dem_reference import silo

    def no_fill(*a, **k):
        raise AssertionError("the fill started")
    monkeypatch.setattr(silo, "fill", no_fill)
    out = tmp_path / "r"
    one_line(capsys, main(["dem", "run", *ARGS, *flags, "--out", str(out)]), "dem run",
             needle)
    assert os.listdir(tmp_path) == []          # no stage, no --out


def test_a_refused_run_does_not_block_the_next(tmp_path, capsys):
    out = tmp_path / "r"
    one_line(capsys, main(["dem", "run", *ARGS, "--duration", "inf", "--out", str(out)]),
             "dem run", "--duration")
    assert main(["dem", "run", *ARGS, "--duration", "0.02", "--out", str(out)]) == 0
    assert (out / "record.json").exists() and not (tmp_path / ".r.run").exists()


# -- a full disk at a checkpoint ------------------------------------------------------

def full_disk_after_first_write(monkeypatch, seen):
    """numpy.savez (the checkpoint write only: packings and snapshots use
    savez_compressed) writes once, then fails as on a full disk after a few bytes."""
    real = np.savez

    def savez(f, **arrays):
        ckpt = Path(f.name).with_name("checkpoint.npz")
        seen.append({"tmp_left": [p.name for p in ckpt.parent.glob(".*.tmp")
                                  if p.name != Path(f.name).name],
                     "ckpt": ckpt.read_bytes() if ckpt.exists() else None})
        if len(seen) == 1:
            return real(f, **arrays)
        f.write(b"PK\x03\x04 half a checkpoint")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(np, "savez", savez)


def test_full_disk_at_a_checkpoint_warns_once_and_goes_on(tmp_path, capsys, monkeypatch,
                                                          ref04):
    seen = []
    full_disk_after_first_write(monkeypatch, seen)
    out = tmp_path / "r"
    rc = main(["dem", "run", *ARGS, "--duration", "0.4", "--checkpoint-every", "0.05",
               "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert cap.err.count("\n") == 1 and "Traceback" not in cap.err
    assert cap.err.startswith("clog dem run: warning: checkpoint") and "No space" in cap.err
    assert "t = 0.05" in cap.err and "kept" in cap.err   # names the last good one
    assert len(seen) >= 7                                 # every checkpoint was tried
    first = seen[1]["ckpt"]
    assert first is not None and all(s["ckpt"] == first for s in seen[1:])  # kept
    assert all(s["tmp_left"] == [] for s in seen)         # the temporary file removed
    same_record(load_record(out), ref04)                  # nothing lost
    assert not (tmp_path / ".r.run").exists()


def test_full_disk_keeps_the_last_checkpoint_and_no_temporary_file(tmp_path, monkeypatch):
    from clogmodel.scenefile import load_scene_file
    from dem_reference.silo import Discharge, fill
    scene, _ = load_scene_file(None, [a for a in SCENE if a != "--set"])
    packing = fill(scene, 1)
    seen, warned = [], []
    full_disk_after_first_write(monkeypatch, seen)
    ck = tmp_path / "checkpoint.npz"
    d = Discharge(scene, packing, 0.2, checkpoint=ck, checkpoint_every=0.05,
                  warn=warned.append)
    d.run()
    assert len(seen) == 4 and len(warned) == 1 and "No space left" in warned[0]
    assert ck.read_bytes() == seen[1]["ckpt"]               # the first, good one
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.npz"]   # no temporary file
    assert abs(d.checkpoint_t - 0.05) < d.system.dt


def test_full_disk_then_ctrl_c_names_the_last_good_checkpoint(tmp_path, capsys, monkeypatch):
    seen = []
    full_disk_after_first_write(monkeypatch, seen)
    stop_after(monkeypatch, 0.15)
    out = tmp_path / "r"
    rc = main(["dem", "run", *ARGS, "--duration", "0.4", "--checkpoint-every", "0.05",
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 130
    lines = err.splitlines()
    assert len(lines) == 2 and "Traceback" not in err      # the warning, the stop
    assert lines[1].startswith("clog dem run: interrupted")
    assert "checkpoint of t = 0.05" in lines[1] and f"--resume {out}" in lines[1]


# -- broken inputs of --resume ------------------------------------------------------

def _truncate(p):
    b = p.read_bytes()
    p.write_bytes(b[:len(b) // 2])


def _old_format(p):
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format"] = np.array("dem_reference-checkpoint/2")
    with open(p, "wb") as f:
        np.savez(f, **arrays)


@pytest.mark.parametrize("name, damage, needle", [
    ("checkpoint.npz", _truncate, "checkpoint"),
    ("checkpoint.npz", lambda p: p.write_bytes(b"not a zip"), "checkpoint"),
    ("checkpoint.npz", _old_format, "dem_reference-checkpoint/2"),
    ("packing.npz", _truncate, "packing"),
    ("packing.npz", lambda p: p.write_bytes(b""), "packing"),
    ("args.json", _truncate, "args.json"),
    ("args.json", lambda p: p.write_text('{"seed": 1}'), "missing key"),
    ("args.json", lambda p: p.write_bytes(b"\xff\xfe\x00"), "args.json"),
])
def test_broken_resume_input_is_one_line(name, damage, needle, interrupted, tmp_path,
                                         capsys):
    out, stage = copy_run(interrupted, tmp_path)
    damage(stage / name)
    before = tree(tmp_path)
    err = one_line(capsys, main(["dem", "run", "--resume", str(out), "--no-progress"]),
                   "dem run", needle)
    assert name in err
    assert tree(tmp_path) == before                  # nothing removed or rewritten


# -- --resume: what may change and what may not -------------------------------------

@pytest.mark.parametrize("flags, needle", [
    (["--seed", "2"], "--seed 2: cannot change on resume"),
    (["--substeps", "1"], "--substeps 1: cannot change on resume"),
    (["--neighbor-lists", "fixed"], "--neighbor-lists fixed: cannot change on resume"),
    (["--set", "silo.orifice=0.013"], "cannot change on resume"),
    (["--checkpoint-every", "0.1"], "--checkpoint-every 0.1: cannot change on resume"),
    (["--snapshot-every", "0.1"], "cannot change on resume"),
    (["--dt", "1e-5"], "--dt"),
    (["--duration", "0.1"], "only go longer"),
    (["--duration", "inf"], "--duration inf"),
])
def test_resume_refuses_what_cannot_change(flags, needle, interrupted, tmp_path, capsys):
    out, stage = copy_run(interrupted, tmp_path)
    before = tree(tmp_path)
    one_line(capsys, main(["dem", "run", "--resume", str(out), *flags, "--no-progress"]),
             "dem run", needle)
    assert tree(tmp_path) == before


def test_resume_with_threads_and_a_longer_duration(interrupted, tmp_path, ref04):
    """Stopped at 0.1 s of a 0.2 s run, resumed on 2 threads to 0.4 s: the bits of an
    uninterrupted 0.4 s run on 1 thread; the wall time counts the first segment."""
    out, stage = copy_run(interrupted, tmp_path)
    # the wall time of the segments before: make it unmistakable
    with np.load(stage / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files}
    assert 0 < float(arrays["ds_wall_time"]) < 1000
    arrays["ds_wall_time"] = np.float64(1000.0)
    with open(stage / "checkpoint.npz", "wb") as f:
        np.savez(f, **arrays)
    p = subprocess.run([sys.executable, "-m", "clogmodel.cli", "dem", "run", "--resume",
                        str(out), "--duration", "0.4", "--threads", "2", "--no-progress"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    rec = load_record(out)
    same_record(rec, ref04)
    assert rec.meta["params"]["dem"]["threads"] == 2
    assert 1000.0 < rec.meta["wall_time"] < 1300.0
    assert not stage.exists()


# -- Ctrl-C ---------------------------------------------------------------------------

def test_ctrl_c_says_what_was_saved_and_how_to_resume(tmp_path, ref04):
    out = tmp_path / "c"
    stage = tmp_path / ".c.run"
    cmd = [sys.executable, "-m", "clogmodel.cli", "dem", "run", *ARGS, "--duration", "0.4",
           "--checkpoint-every", "0.05", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (stage / "checkpoint.npz").exists() and proc.poll() is None \
            and time.monotonic() - t0 < 120:
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    if proc.returncode == 0:
        pytest.skip("the run finished before Ctrl-C (machine too fast)")
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and "Traceback" not in err and "KeyboardInterrupt" not in err
    assert err.startswith("clog dem run: interrupted at t = ")
    assert "saved the checkpoint of t = " in err
    assert err.rstrip().endswith(f"clog dem run --resume {out}")
    assert main(["dem", "run", "--resume", str(out), "--no-progress"]) == 0
    same_record(load_record(out), ref04)


def test_ctrl_c_in_the_fill_leaves_nothing(tmp_path, capsys, monkeypatch):
    from dem_reference import silo

    def fill(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(silo, "fill", fill)
    out = tmp_path / "r"
    one_line(capsys, main(["dem", "run", *ARGS, "--out", str(out)]), "dem run",
             "interrupted during the fill", code=130)
    assert os.listdir(tmp_path) == []


# -- checkpoints and snapshots on their times, the same bits ------------------------

def test_checkpoints_and_snapshots_land_on_their_times(tmp_path, monkeypatch, ref04):
    """Every 0.07 s (not a multiple of the 0.05 s chunks): within one step of k 0.07 s,
    and the record is the one of a run without them."""
    from dem_reference import silo
    times = []
    save = silo.Discharge.save_checkpoint

    def spy(self):
        times.append((self.system.t, self.system.dt))
        return save(self)
    monkeypatch.setattr(silo.Discharge, "save_checkpoint", spy)
    out = tmp_path / "r"
    assert main(["dem", "run", *ARGS, "--duration", "0.4", "--checkpoint-every", "0.07",
                 "--snapshot-every", "0.07", "--snapshot-formats", "npz",
                 "--out", str(out)]) == 0
    dt = times[0][1]
    ts = np.array([t for t, _ in times])
    assert len(ts) == 5 and np.abs(ts - 0.07 * np.arange(1, 6)).max() <= 0.5 * dt + 1e-12
    from dem_reference.snapshots import list_snapshots, read_snapshot
    snap_t = [float(read_snapshot(p)["t"]) for p in list_snapshots(out)]
    assert len(snap_t) == 6
    assert np.abs(np.array(snap_t) - 0.07 * np.arange(6)).max() <= 0.5 * dt + 1e-12
    same_record(load_record(out), ref04)


def test_resume_from_a_checkpoint_inside_a_chunk(tmp_path, monkeypatch, ref04):
    """Killed right after a checkpoint that fell inside a chunk (t = 0.21 s): the resumed
    run has the bits of the uninterrupted one."""
    from dem_reference import silo
    save = silo.Discharge.save_checkpoint

    def save_then_die(self):
        ok = save(self)
        if self.system.t > 0.2:
            raise SystemExit(9)        # as a kill: nothing after the write runs
        return ok
    monkeypatch.setattr(silo.Discharge, "save_checkpoint", save_then_die)
    out = tmp_path / "r"
    with pytest.raises(SystemExit):
        main(["dem", "run", *ARGS, "--duration", "0.4", "--checkpoint-every", "0.07",
              "--out", str(out)])
    with np.load(tmp_path / ".r.run" / "checkpoint.npz") as z:
        assert bool(z["ds_in_chunk"])        # the chunk was half done
    monkeypatch.setattr(silo.Discharge, "save_checkpoint", save)
    assert main(["dem", "run", "--resume", str(out), "--no-progress"]) == 0
    same_record(load_record(out), ref04)


# -- clog dem show --------------------------------------------------------------------

def test_show_without_a_record_is_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine\n")
    one_line(capsys, main(["dem", "show", str(tmp_path)]), "dem show", "record.json")
    one_line(capsys, main(["dem", "show", str(tmp_path / "none")]), "dem show", "none")
    assert os.listdir(tmp_path) == ["notes.txt"]


def test_show_with_a_broken_snapshot_is_one_line(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["dem", "run", *ARGS, "--duration", "0.02", "--snapshot-every", "0.01",
                 "--snapshot-formats", "npz", "--out", str(out)]) == 0
    capsys.readouterr()
    snaps = sorted((out / "snapshots").glob("*.npz"))
    _truncate(snaps[-1])
    one_line(capsys, main(["dem", "show", str(out)]), "dem show", snaps[-1].name)
    one_line(capsys, main(["dem", "show", str(out), "--time", "nan"]), "dem show", "--time")


def test_the_early_dt_check_knows_the_species_present(tmp_path, capsys):
    """Without hard grains the stable limit is the soft species' (as in the run), so a
    dt above the hard grains' limit is not refused early."""
    soft = ["--set", "silo.width=0.04", "--set", "fill.grains=40", "--set", "mixture.x_hf=0"]
    assert main(["dem", "run", *soft, "--dt", "2e-5", "--duration", "0.005", "--no-progress",
                 "--out", str(tmp_path / "soft")]) == 0
    one_line(capsys, main(["dem", "run", "--set", "silo.width=0.04", "--set", "fill.grains=40",
                           "--dt", "2e-5", "--out", str(tmp_path / "mixed")]), "dem run",
             "dem.dt")


def test_a_checkpoint_of_the_layout_before_the_relaxing_law_resumes(tmp_path):
    """A checkpoint whose scene was written before the relaxing law (no relax field:
    elastic) continues an elastic run, bit-identical; one of another scene is refused."""
    from clogmodel import Scene, SceneError
    from clogmodel.scenefile import load_scene_file
    from dem_reference.silo import Discharge, fill
    scene, _ = load_scene_file(None, [a for a in SCENE if a != "--set"])
    scene = scene.elastic()
    packing = fill(scene, 1)
    whole = Discharge(scene, packing, 0.2).run()
    ck = tmp_path / "checkpoint.npz"
    first = Discharge(scene, packing, 0.1, checkpoint=ck, checkpoint_every=0.05)
    first.run()
    with np.load(ck) as z:
        arrays = {k: z[k] for k in z.files}
    fp = json.loads(str(arrays["fingerprint"]))
    for t in fp["scene"]["species"].values():
        t.pop("relax_time", None), t.pop("relaxed_fraction", None)
    arrays["fingerprint"] = np.array(json.dumps(fp, sort_keys=True))
    with open(ck, "wb") as f:
        np.savez(f, **arrays)
    again = Discharge(scene, packing, 0.2, checkpoint=ck, checkpoint_every=0.05)
    assert again.resumed
    same_record(again.run(), whole)
    with pytest.raises(SceneError, match="another scene or seed"):
        Discharge(Scene().replace(silo=scene.silo, grains=scene.grains), packing, 0.2,
                  checkpoint=ck, checkpoint_every=0.05).run()
