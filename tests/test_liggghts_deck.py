"""The Scene as a LIGGGHTS deck: well-formed, and run for a few hundred steps when
LIGGGHTS is installed (`apt-get install -y liggghts`)."""
import re
import shutil
import subprocess

import pytest

from clogmodel import Scene, SceneError, Silo
from dem_reference.liggghts import DeckSettings, liggghts_timestep_limit, write_deck

SMALL = Scene(silo=Silo(width=0.1, orifice=0.012), grains=300).elastic()   # LIGGGHTS has the elastic law


def test_deck_carries_the_scene(tmp_path):
    deck = write_deck(SMALL, tmp_path, seed=3).read_text()
    assert "pair_style gran model hertz tangential history" in deck
    assert "nparticles 300" in deck
    assert "youngsModulus peratomtype 100000 5e+07" in deck
    # friction matrix: hyd-hyd 0.02, hyd-hf 0.2, hf-hf 0.6, hyd-bottom 0.2, hf-plates 0.6
    m = re.search(r"coefficientFriction peratomtypepair 4 (.*)", deck).group(1).split()
    mu = [[float(m[4 * i + j]) for j in range(4)] for i in range(4)]
    assert mu[0][0] == 0.02 and mu[0][1] == mu[1][0] == 0.2 and mu[1][1] == 0.6
    assert mu[0][2] == 0.02 and mu[0][3] == 0.2 and mu[1][2] == 0.6
    # settling: the plane y = 0 alone; the slit mesh is a wall only once the plug is gone
    # (a grain on the plate never feels two bottoms)
    assert deck.index("unfix plug") < deck.index("meshes bottom")
    stl = (tmp_path / "bottom.stl").read_text()
    assert stl.count("facet normal") == 4  # two plates beside the slit, two triangles each
    xs = sorted({float(v.split()[1]) for v in stl.splitlines() if "vertex" in v})
    assert xs == pytest.approx([0.0, 0.044, 0.056, 0.1])


def test_timestep_above_limit_refused(tmp_path):
    limit = liggghts_timestep_limit(SMALL)
    with pytest.raises(SceneError, match=f"{limit:.3g}"):
        write_deck(SMALL, tmp_path, settings=DeckSettings(dt=2 * limit))


@pytest.mark.skipif(shutil.which("liggghts") is None,
                    reason="LIGGGHTS is not installed (apt-get install -y liggghts)")
def test_liggghts_runs_the_deck(tmp_path):
    write_deck(SMALL, tmp_path, seed=1, settings=DeckSettings(
        settle_time=0.002, discharge_time=0.001, thermo_every=100))
    r = subprocess.run(["liggghts", "-in", "in.silo", "-log", "none"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "ERROR" not in r.stdout
    loops = re.findall(r"Loop time of \S+ on \d+ procs for (\d+) steps with (\d+) atoms",
                       r.stdout)
    assert "POURED 300 of 300 grains" in r.stdout      # batches until every grain is in
    assert int(loops[-1][1]) == 300 and int(loops[-2][0]) == 200   # settle, then discharge
