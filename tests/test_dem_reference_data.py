"""The stored DEM reference record loads and reads like any record."""
from pathlib import Path

from clogmodel import analysis as A, load_record

REF = Path(__file__).parents[1] / "dem_reference" / "data" / "ref3000"


def test_reference_record():
    r = load_record(REF)
    assert r.engine == "dem_reference" and r.seed == 1 and r.n_grains == 3000
    assert r.scene.silo.width == 0.2 and r.scene.silo.orifice == 0.012
    s = A.summary(r)
    assert s["grains_out"] == len(r.exits) > 100
    # grain count: in the silo + exited + removed by flushes = N
    assert r.meta["grains_left"] + r.n_out + r.meta["removed"] == 3000
    assert (r.clogs["duration"] >= 1.0).all()   # the protocol only sees stops >= 1 s
