"""The DEM trade table runs its levels and refers them to the reference level."""
import math

from calibration.tradeoff_dem import DEM_LEVELS, dem_level_scene, dem_tradeoff
from clogmodel import Scene, Silo

TINY = Scene(silo=Silo(width=0.05, orifice=0.012), grains=40)


def test_levels_change_only_what_they_say():
    s, f = dem_level_scene("hard_Y/10", TINY)
    assert s.hard.youngs_modulus == TINY.hard.youngs_modulus / 10 and f == 1.0
    assert s.soft == TINY.soft and s.silo == TINY.silo
    s, f = dem_level_scene("reference", TINY)
    assert s == TINY and f == 0.5
    s, _ = dem_level_scene("width x2", TINY)
    assert s.silo.width == 0.1 and s.grains == 80


def test_tiny_table(tmp_path):
    df = dem_tradeoff(TINY, seeds=(1,), duration=0.05, levels=DEM_LEVELS[:3], workers=2)
    t = df.set_index("level")
    assert t.loc["reference", "err_flow_rate"] == 0 or math.isnan(t.loc["reference",
                                                                       "err_flow_rate"])
    # a softer hard species allows a larger stable time step: cheaper per simulated second
    assert t.loc["hard_Y/10", "dt"] > t.loc["paper", "dt"] > t.loc["reference", "dt"]


def test_width_levels():
    s, _ = dem_level_scene("width x4", TINY)
    assert s.silo.width == 0.2 and s.grains == 160 and s.species == TINY.species
