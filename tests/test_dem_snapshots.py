"""Snapshots: npz round trip, VTK that meshio reads back, a LAMMPS dump, a PNG."""
import numpy as np
import pytest

from dem_reference.snapshots import list_snapshots, read_snapshot, render_png, write_snapshot


def packing(n=50, seed=0):
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(0.003, 0.097, n), rng.uniform(0.003, 0.05, n),
                         np.full(n, 3.06e-3)])
    return {"t": 1.25, "id": np.arange(n), "species": (rng.random(n) < 0.1).astype(np.int8),
            "x": x, "v": rng.normal(size=(n, 3)) * 0.01, "radius": np.full(n, 3e-3),
            "f": rng.normal(size=(n, 3)) * 1e-3, "pressure": rng.random(n) * 100}


BOX = ((0.0, 0.1), (-0.1, 0.8), (0.0, 6.12e-3))


def test_all_formats(tmp_path):
    s = packing()
    paths = write_snapshot(tmp_path / "snapshots", 1200, s, BOX, formats=("npz", "vtk", "dump"))
    assert [p.suffix for p in paths] == [".npz", ".vtu", ".dump"]
    back = read_snapshot(paths[0])
    for k in ("x", "v", "radius", "species", "id", "f", "pressure"):
        np.testing.assert_array_equal(back[k], s[k])
    assert back["step"] == 1200 and float(back["t"]) == 1.25
    meshio = pytest.importorskip("meshio")
    m = meshio.read(paths[1])
    np.testing.assert_allclose(m.points, s["x"])
    np.testing.assert_allclose(m.point_data["velocity"], s["v"])
    np.testing.assert_array_equal(m.point_data["species"], s["species"])
    lines = paths[2].read_text().splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and lines[1] == "1200" and lines[3] == "50"
    assert lines[8].startswith("ITEM: ATOMS id type x y z vx vy vz radius fx fy fz pressure")
    row = lines[9].split()
    assert int(row[1]) == s["species"][0] + 1 and float(row[2]) == pytest.approx(s["x"][0, 0])
    assert list_snapshots(tmp_path) == [paths[0]]
    assert not list((tmp_path / "snapshots").glob(".*tmp"))


def test_mismatched_arrays_refused(tmp_path):
    s = packing()
    s["radius"] = s["radius"][:-1]
    with pytest.raises(ValueError, match="radius: 49 entries for 50 grains"):
        write_snapshot(tmp_path, 0, s, BOX)


def test_png(tmp_path):
    s = packing(200)
    s["box"] = np.asarray(BOX)
    p = render_png(s, tmp_path / "silo.png", orifice=0.012)
    assert p.read_bytes()[:4] == b"\x89PNG"


def test_dem_run_snapshots_show_refuse_and_export(tmp_path, capsys):
    from clogmodel.cli import main
    out = tmp_path / "run"
    tiny = ["--set", "silo.width=0.05", "--set", "fill.grains=40", "--set",
            "silo.orifice=0.012"]
    assert main(["dem", "run", *tiny, "--duration", "0.1", "--snapshot-every", "0.05",
                 "--out", str(out), "--no-progress"]) == 0
    snaps = list_snapshots(out)
    assert len(snaps) == 3 and float(read_snapshot(snaps[0])["t"]) == 0.0
    assert len(list((out / "snapshots").glob("*.vtu"))) == 3
    assert len(list((out / "snapshots").glob("*.dump"))) == 3
    assert not list(tmp_path.glob(".*"))  # the staging directory is gone
    assert main(["dem", "show", str(out), "--time", "0.05", "--out",
                 str(tmp_path / "s.png")]) == 0
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"
    # a finished run is not overwritten unless told to
    assert main(["dem", "run", *tiny, "--duration", "0.05", "--out", str(out),
                 "--no-progress"]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert main(["dem", "export-liggghts", *tiny, "--out", str(tmp_path / "deck")]) == 0
    deck = (tmp_path / "deck" / "in.silo").read_text()
    assert "nparticles 40 " in deck and 'if "${na} >= 40" then' in deck  # every grain poured
