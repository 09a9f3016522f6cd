"""Thread-count independence of the DEM reference: the same run, bit for bit, on
one and two numba threads. Kept tiny and last in the file order: on a loaded
2-core machine every parallel region of a two-thread step waits for a time slice."""
import numba
import numpy as np
import pandas as pd
import pytest

from dem_reference.system import DEMSettings, System

from test_dem_neighbors import box_scene, loose_grains

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                reason="numba has one thread")


def test_state_identical_on_one_and_two_threads():
    sc = box_scene()
    pos, vel, codes = loose_grains(40, seed=2)
    out = []
    for th in (1, 2):
        s = System(sc, pos, codes, vel=vel * 10, top=0.1, settings=DEMSettings(threads=th))
        s.step(300)
        out.append((s.P.pos.copy(), s.P.vel.copy(), s.P.omg.copy(), s.NB.hist.copy(),
                    s.P.whist.copy(), s.acc.copy()))
    numba.set_num_threads(1)
    assert len(s.contacts()) > 10
    for a, b in zip(*out):
        assert np.array_equal(a, b)


def test_discharge_record_identical_on_one_and_two_threads():
    from test_dem_silo import tiny_scene
    from dem_reference.silo import discharge, fill
    sc = tiny_scene(grains=30)
    pk = fill(sc, seed=3)
    recs = [discharge(sc, duration=0.06, packing=pk, settings=DEMSettings(threads=th))
            for th in (1, 2)]
    numba.set_num_threads(1)
    assert len(recs[0].exits) > 0
    pd.testing.assert_frame_equal(recs[0].exits, recs[1].exits)
    pd.testing.assert_frame_equal(recs[0].series, recs[1].series)
