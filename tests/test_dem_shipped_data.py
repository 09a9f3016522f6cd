"""Shipped DEM data cannot drift from the code: a shipped record is made again by the
script that made it (paper/dem_data/make_dem_data.py) and compared bit for bit
(exits, clogs, series and every meta value but wall times and dates)."""
import importlib.util
from pathlib import Path

import pytest

from clogmodel import load_record

DATA = Path(__file__).parents[1] / "paper" / "dem_data"
VOLATILE = {"created", "wall_time", "fill_wall_time", "version", "commit"}


def _script():
    spec = importlib.util.spec_from_file_location("make_dem_data", DATA / "make_dem_data.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _remake(name, tmp_path):
    m = _script()
    run = {r[0]: r for r in m.runs()}[name]
    m.do_discharge(*run, out_dir=tmp_path)
    return load_record(tmp_path / name), load_record(DATA / name)


def _same(new, old):
    assert new.exits.equals(old.exits)
    assert new.clogs.equals(old.clogs)
    assert new.series.equals(old.series)
    a = {k: v for k, v in new.meta.items() if k not in VOLATILE}
    b = {k: v for k, v in old.meta.items() if k not in VOLATILE}
    assert a == b


def test_pure_hydrogel_record_is_what_the_code_makes(tmp_path):
    """pure_D13 (600 grains, 3 s; a few seconds of computing)."""
    _same(*_remake("pure_D13", tmp_path))


@pytest.mark.slow
def test_mixture_record_is_what_the_code_makes(tmp_path):
    """x10_mu0.2_D13 (10 % hard grains: the hard contacts' small time step; about a
    minute)."""
    _same(*_remake("x10_mu0.2_D13", tmp_path))
