"""A LIGGGHTS run as a record: `clog dem export-liggghts` writes
the scene into the deck, `clog dem import-liggghts` reads the finished run as a record
that `clog validate` takes like any other; every fault of the run directory is one
line with exit 2. Skipped when LIGGGHTS is not installed (`apt-get install -y
liggghts`). The small scene and the runner of tests/test_liggghts_run.py: ~5 s."""
import shutil
import subprocess

import pytest

from clogmodel import load_record
from clogmodel.cli import main
from dem_reference.liggghts import read_deck_scene

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None,
                                reason="LIGGGHTS is not installed (apt-get install -y liggghts)")

# 200 grains in a 5 cm silo (bed 12 cm), 12 mm slit: tests/test_liggghts_run.py's SMALL
SMALL = ["--set", "silo.width=0.05", "--set", "silo.height=0.3", "--set",
         "silo.orifice=0.012", "--set", "fill.grains=200"]
IMPORT = "clog dem import-liggghts: error: "


def _run(d, log="log.liggghts"):
    return subprocess.run(["liggghts", "-in", "in.silo", "-log", log], cwd=d,
                          capture_output=True, text=True, errors="replace", timeout=300)


@pytest.fixture(scope="module")
def deck(tmp_path_factory):
    """An exported deck of SMALL that LIGGGHTS has run (0.2 s settle, 3 s discharge:
    the bed empties past two 5 cm steps of validate's P(h) grid, in the model runs
    too)."""
    d = tmp_path_factory.mktemp("lig") / "deck"
    assert main(["dem", "export-liggghts", *SMALL, "--dt", "2e-5", "--settle-time", "0.2",
                 "--discharge-time", "3", "--out", str(d)]) == 0
    r = _run(d)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return d


def _copy(deck, tmp_path, name="run"):
    d = tmp_path / name
    shutil.copytree(deck, d)
    return d


def one_line(capsys, rc, *needles):
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and err.startswith(IMPORT), err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err
    return err


def test_the_deck_carries_its_scene(deck):
    from clogmodel.scenefile import load_scene_file
    scene, _ = load_scene_file(None, SMALL[1::2])
    back, thr = read_deck_scene(deck)
    assert back.to_dict() == scene.elastic().to_dict() and thr == 1.0   # a deck is elastic


def test_import_then_validate(deck, tmp_path, capsys):
    rec_dir = tmp_path / "rec"
    assert main(["dem", "import-liggghts", str(deck), "--out", str(rec_dir)]) == 0
    assert "grains out" in capsys.readouterr().out
    rec = load_record(rec_dir)
    assert rec.engine == "liggghts" and len(rec.exits) > 0
    assert rec.meta["deck"] == str(deck.resolve())
    assert rec.scene.to_dict() == read_deck_scene(deck)[0].to_dict()
    assert rec.clogs.completing.isna().all()          # no arches in LIGGGHTS' record
    from calibration.validate import _p_of_h
    assert len(_p_of_h(rec)) >= 2    # P(h) would be compared, were it the orifice's
    # the --out policy: a record is replaced only with --force
    one_line(capsys, main(["dem", "import-liggghts", str(deck), "--out", str(rec_dir)]),
             "pass --force")
    assert main(["dem", "import-liggghts", str(deck), "--out", str(rec_dir),
                 "--force"]) == 0
    capsys.readouterr()
    # clog validate takes it like any record: a verdict (0 pass, 1 a failure), no crash,
    # and no P(h) of the bottom plate's stress against the model's orifice pressure
    rc = main(["validate", "paper-magnitudes", str(rec_dir), "--seeds", "3"])
    out = capsys.readouterr().out
    assert rc in (0, 1), out
    assert "flow rate" in out and "nan" not in out.lower()
    p_row = next(ln for ln in out.splitlines() if ln.strip().startswith("P(h)"))
    assert "n/a" in p_row and "1 of 1 record(s) (liggghts) have no orifice pressure" in p_row
    x_row = next(ln for ln in out.splitlines() if "X_hf in arches" in ln)
    assert "no arches in the records" in x_row


def test_no_exits_dump(deck, tmp_path, capsys):
    d = _copy(deck, tmp_path)
    (d / "exits.dump").unlink()
    one_line(capsys, main(["dem", "import-liggghts", str(d), "--out", str(tmp_path / "r")]),
             "no exits.dump", "liggghts -in in.silo")
    assert not (tmp_path / "r").exists()


def test_truncated_dump(deck, tmp_path, capsys):
    d = _copy(deck, tmp_path)
    lines = (d / "exits.dump").read_text().splitlines()
    # the last frame that holds grains, cut after its ATOMS header
    i = max(k for k, ln in enumerate(lines[:-1])
            if ln.startswith("ITEM: ATOMS") and not lines[k + 1].startswith("ITEM:"))
    (d / "exits.dump").write_text("\n".join(lines[:i + 1]) + "\n")
    one_line(capsys, main(["dem", "import-liggghts", str(d), "--out", str(tmp_path / "r")]),
             "exits.dump", "truncated")
    (d / "exits.dump").write_text("\n".join(lines[:i + 1] + [lines[i + 1][:3]]) + "\n")
    one_line(capsys, main(["dem", "import-liggghts", str(d), "--out", str(tmp_path / "r")]),
             "truncated")
    assert not (tmp_path / "r").exists()


def test_no_scene(deck, tmp_path, capsys):
    d = _copy(deck, tmp_path)
    (d / "scene.toml").unlink()
    one_line(capsys, main(["dem", "import-liggghts", str(d), "--out", str(tmp_path / "r")]),
             "no scene.toml", "SCENE.toml")
    # an older deck: the scene given on the command line, checked against the header
    one_line(capsys, main(["dem", "import-liggghts", str(d), *SMALL, "--set",
                           "silo.orifice=0.011", "--out", str(tmp_path / "r")]),
             "silo.orifice = 0.012", "not the scene of this deck")
    assert not (tmp_path / "r").exists()
    assert main(["dem", "import-liggghts", str(d), *SMALL, "--out",
                 str(tmp_path / "r")]) == 0
    assert load_record(tmp_path / "r").meta["scene_from"].startswith("the built-in scene")


def test_unfinished_run_and_not_a_deck(deck, tmp_path, capsys):
    d = _copy(deck, tmp_path)
    log = d / "log.liggghts"
    log.write_text(log.read_text().split("DISCHARGED:")[0])
    one_line(capsys, main(["dem", "import-liggghts", str(d), "--out", str(tmp_path / "r")]),
             "did not finish")
    one_line(capsys, main(["dem", "import-liggghts", str(tmp_path), "--out",
                           str(tmp_path / "r")]), "no in.silo")
    one_line(capsys, main(["dem", "import-liggghts", str(tmp_path / "nowhere"), "--out",
                           str(tmp_path / "r")]), "no such directory")
    # a scene given for a deck that has its own, and not the same: refused
    one_line(capsys, main(["dem", "import-liggghts", str(deck), "--set",
                           "silo.orifice=0.011", "--out", str(tmp_path / "r")]),
             "has its own scene.toml")
    assert not (tmp_path / "r").exists()
