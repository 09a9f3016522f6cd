"""Shipped DEM data cannot drift from the code: a shipped record is made again by the
script that made it (paper/dem_data/make_dem_data.py) and compared bit for bit
(exits, clogs, series and every meta value but wall times and dates)."""
from pathlib import Path

import pytest

from clogmodel import load_record
from script_loader import load_script

DATA = Path(__file__).parents[1] / "paper" / "dem_data"
VOLATILE = {"created", "wall_time", "fill_wall_time", "version", "commit"}
# written from the tables on save (Record: the summary's counts), so equal tables give
# equal values; records shipped before it lack it
DERIVED = {"counts"}


def _script():
    return load_script(DATA / "make_dem_data.py")


def _remake(name, tmp_path):
    m = _script()
    run = {r[0]: r for r in m.runs()}[name]
    m.do_discharge(*run, out_dir=tmp_path)
    return load_record(tmp_path / name), load_record(DATA / name)


def _same(new, old):
    assert new.exits.equals(old.exits)
    assert new.clogs.equals(old.clogs)
    assert new.series.equals(old.series)
    a = {k: v for k, v in new.meta.items() if k not in VOLATILE | DERIVED | {"scene"}}
    b = {k: v for k, v in old.meta.items() if k not in VOLATILE | DERIVED | {"scene"}}
    # a record made before the setting existed was made with the fixed lists
    b["params"]["dem"].setdefault("neighbor_lists", "fixed")
    assert a == b
    # the same scene; a record written before the relaxing law lacks its (elastic) fields
    assert new.scene == old.scene and not new.scene.soft.relaxes


def test_pure_hydrogel_record_is_what_the_code_makes(tmp_path):
    """pure_D13 (600 grains, 3 s; a few seconds of computing)."""
    _same(*_remake("pure_D13", tmp_path))


@pytest.mark.slow
def test_mixture_record_is_what_the_code_makes(tmp_path):
    """x10_mu0.2_D13 (10 % hard grains: the hard contacts' small time step; about a
    minute)."""
    _same(*_remake("x10_mu0.2_D13", tmp_path))


@pytest.mark.slow
def test_ref3000_opens_as_the_code_makes_it():
    """The first 1.5 s of dem_reference/data/ref3000 (3000 grains, 20 cm; its script's
    scene, seed and settings), remade, exit for exit (about 2 minutes)."""
    from clogmodel import Scene, Silo
    from dem_reference.silo import discharge, fill
    from dem_reference.system import DEMSettings
    scene = Scene(silo=Silo(width=0.2, orifice=0.012), grains=3000, x_hf=0.10).elastic()
    settings = DEMSettings(max_overlap=0.3, substeps=1,   # single rate, fixed lists: as made
                           neighbor_lists="fixed")
    rec = discharge(scene, 1, 1.5, packing=fill(scene, 1, settings, method="lattice"),
                    settings=settings)
    ref = load_record(Path(__file__).parents[1] / "dem_reference" / "data" / "ref3000")
    head = ref.exits[ref.exits.t <= rec.t_end].reset_index(drop=True)
    assert len(head) > 100
    assert rec.exits.reset_index(drop=True).equals(head)
