"""The exported LIGGGHTS deck end to end: it pours every grain in
batches (or stops with an error), and its discharge files read back as a Record.
Skipped when LIGGGHTS is not installed (`apt-get install -y liggghts`)."""
import re
import shutil
import subprocess

import numpy as np
import pytest

from clogmodel import Scene, Silo, load_record
from dem_reference.liggghts import DeckSettings, read_liggghts_run, write_deck

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None,
                                reason="LIGGGHTS is not installed (apt-get install -y liggghts)")

# 200 grains in a 5 cm silo (bed 12 cm), 12 mm slit
SMALL = Scene(silo=Silo(width=0.05, orifice=0.012, height=0.3), grains=200).elastic()   # LIGGGHTS has the elastic law


def _run(d, log="log.liggghts"):
    return subprocess.run(["liggghts", "-in", "in.silo", "-log", log], cwd=d,
                          capture_output=True, text=True, errors="replace", timeout=300)


def test_every_grain_is_poured(tmp_path):
    write_deck(SMALL, tmp_path, seed=2, settings=DeckSettings(
        dt=2e-5, settle_time=0.002, discharge_time=0.002, thermo_every=1000))
    r = _run(tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "POURED 200 of 200 grains" in r.stdout
    batches = re.findall(r"inserted (\d+) particle templates", r.stdout)
    assert len(batches) > 1                       # in batches, as our pour
    loops = re.findall(r"Loop time of \S+ on \d+ procs for (\d+) steps with (\d+) atoms",
                       r.stdout)
    assert int(loops[-2][1]) == 200               # the settle run holds all of them


def test_short_pour_fails_loudly(tmp_path):
    deck = write_deck(SMALL, tmp_path, seed=2, settings=DeckSettings(dt=2e-5))
    text = deck.read_text()
    assert re.search(r"^variable batch loop \d+$", text, re.M)
    deck.write_text(re.sub(r"^variable batch loop \d+$", "variable batch loop 1", text,
                           flags=re.M))           # one batch (50 grains) allowed
    r = _run(tmp_path)
    assert r.returncode != 0
    assert re.search(r"ERROR: LIGGGHTS inserted only \d+ of 200 grains", r.stdout)


def test_discharge_reads_as_a_record(tmp_path):
    write_deck(SMALL, tmp_path, seed=1, settings=DeckSettings(
        dt=2e-5, settle_time=0.2, discharge_time=0.5, thermo_every=5000))
    r = _run(tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rec = read_liggghts_run(tmp_path, SMALL)
    deleted = sum(int(x) for x in re.findall(r"^Deleted (\d+) atoms", r.stdout, re.M))
    assert rec.engine == "liggghts"
    assert len(rec.exits) > 0 and len(rec.exits) == deleted == rec.meta["deleted_in_log"]
    assert rec.exits.grain.is_unique and rec.exits.grain.between(1, 200).all()
    t = rec.exits.t.to_numpy()
    assert (np.diff(t) >= 0).all() and t[0] > 0 and t[-1] <= 0.5 + 1e-9
    assert set(rec.exits.species.astype(str)) <= {"hyd", "hf"}
    assert (rec.exits.v_exit < 0).all()
    ser = rec.series
    assert ser.grains_left.iloc[0] == 200 and ser.t.iloc[-1] == pytest.approx(0.5)
    assert 200 - ser.grains_left.iloc[-1] <= len(rec.exits)
    assert (ser.bottom_force > 0).any()
    assert rec.meta["grains_left"] == 200 - len(rec.exits)
    assert "unknown" in rec.meta["completing"]
    # stops >= the threshold are the clogs; none shorter
    st = read_liggghts_run(tmp_path, SMALL, stop_threshold=0.02)
    gaps = np.diff(np.concatenate([[0.0], t, [0.5]]))
    assert len(st.clogs) == int((gaps >= 0.02).sum())
    assert st.clogs.completing.isna().all()
    back = load_record(rec.save(tmp_path / "rec"))
    assert len(back.exits) == len(rec.exits) and back.engine == "liggghts"


def test_clog_check_flushes(tmp_path):
    """An 8.5 mm slit (1.4 d) clogs within a window of 0.2 s: the deck's clog check
    flushes (removes the grains at the orifice, blows the rest up) and the reader marks
    those stops "flushed"; every grain is in the cell, out, or removed by a flush."""
    from dem_reference.silo import Protocol
    scene = Scene(silo=Silo(width=0.05, orifice=0.0085, height=0.3), grains=200).elastic()
    deck = write_deck(scene, tmp_path, seed=1, protocol=Protocol(check_interval=0.2),
                      settings=DeckSettings(dt=2e-5, settle_time=0.2, discharge_time=1.0,
                                            thermo_every=5000)).read_text()
    assert "region rem cylinder z 0.025 0 0.005" in deck
    assert "addforce 0.0 v_fair 0.0 region air" in deck
    r = _run(tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    n_flush = r.stdout.count("FLUSH t = ")
    assert n_flush >= 1
    rec = read_liggghts_run(tmp_path, scene, stop_threshold=0.1)
    assert len(rec.meta["flushes"]) == n_flush
    assert (rec.clogs.ended == "flushed").sum() >= 1
    assert len(rec.exits) == rec.meta["deleted_in_log"]
    left = int(rec.series.grains_left.iloc[-1])
    assert len(rec.exits) + rec.meta["removed"] + left == 200
    assert rec.t_end == pytest.approx(1.0, abs=0.11)   # ends with the window or flush
