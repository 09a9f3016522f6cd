"""Our DEM against the peer, LIGGGHTS 3.8, on the same grains: a settled packing held
with the orifice plugged for 0.05 s in both codes (same positions, velocities, time step
and skin) ends in the same static state, measured by one analysis of the positions.

Measured agreement (bench/peer_physics.py): 0.01-0.4 % on the 600-grain and 3000-grain
packings. The tolerance of 2 % leaves room for the chaotic divergence of the small
residual motions, and is far below what a different law would give (a factor 2 in the
wall stiffness changes the bottom overlaps by 2^(2/3), 59 %)."""
import shutil

import pytest

from clogmodel import Scene, Silo
from dem_reference.peer import hold_liggghts, hold_ours, overlap_stats
from dem_reference.silo import fill
from dem_reference.system import DEMSettings

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None,
                                reason="LIGGGHTS is not installed (apt-get install -y liggghts)")


def test_same_packing_same_static_state_as_liggghts():
    scene = Scene(silo=Silo(width=0.05, orifice=0.012), grains=150, x_hf=0.2)
    settings = DEMSettings()            # the overlap guard from the physics
    pk = fill(scene, 4, settings)       # poured, as LIGGGHTS pours
    pos, rad, _, s = hold_ours(scene, pk, 0.05, settings)
    lp, lr, _ = hold_liggghts(scene, pk, int(round(0.05 / s.config.dt)), s.config.dt,
                              s.config.skin)
    a, b = overlap_stats(pos, rad), overlap_stats(lp, lr)
    assert a["contacts_per_grain"] > 3 and a["bottom_grains"] >= 5  # a real packing
    for k in ("pair_max", "pair_p99", "pair_median", "pair_mean", "bottom_max",
              "bottom_median"):
        assert a[k] == pytest.approx(b[k], rel=0.02), (k, a[k], b[k])
    assert a["contacts_per_grain"] == pytest.approx(b["contacts_per_grain"], rel=0.02)
