"""The DEM trade table runs its levels and refers them to the reference level."""
import math

import numpy as np
import pandas as pd
import pytest

from calibration.tradeoff_dem import DEM_LEVELS, dem_level_scene, dem_tradeoff, tabulate
from clogmodel import Scene, Silo

TINY = Scene(silo=Silo(width=0.05, orifice=0.012), grains=40)


def test_levels_change_only_what_they_say():
    s, f, k = dem_level_scene("hard_Y/10", TINY)
    assert s.hard.youngs_modulus == TINY.hard.youngs_modulus / 10 and f == 1.0 and k == 1
    assert s.soft == TINY.soft and s.silo == TINY.silo
    s, f, k = dem_level_scene("reference", TINY)
    assert s == TINY and f == 0.5 and k == 1
    s, f, k = dem_level_scene("multirate", TINY)
    assert s == TINY and f == 1.0 and k is None
    s, _, _ = dem_level_scene("width x2", TINY)
    assert s.silo.width == 0.1 and s.grains == 80
    s, f, k = dem_level_scene("elastic", TINY)
    assert TINY.soft.relaxes and s == TINY.elastic() and not s.soft.relaxes and k == 1


def test_tabulate_against_hand_computed_errors():
    """Errors and standard errors of the table from runs whose answer is known by hand.
    Reference flow rates 1.0 and 1.2 (mean 1.1), the level's 1.3 and 1.5 (mean 1.4) on
    the same seeds: err = 1.4/1.1 - 1 (signed), and the paired delta-method se, with
    z_s = x_s - (1.4/1.1) r_s = 1.3 - 1.2727 and 1.5 - 1.5273 (sd 0.0386 ...), se =
    sd(z)/(sqrt 2 x 1.1). Clogs 1.0 against 2.0: err -0.5, no spread: se 0, resolved;
    pressure equal: err 0, unresolved (se 0 is not below 0)."""
    runs = pd.DataFrame({
        "level": ["reference", "reference", "paper", "paper"], "seed": [1, 2, 1, 2],
        "dt": [1e-6, 1e-6, 2e-6, 2e-6], "wall_per_sim_s": [10.0, 12.0, 5.0, 7.0],
        "flow_rate": [1.0, 1.2, 1.3, 1.5], "clog_rate": [2.0, 2.0, 1.0, 1.0],
        "pressure": [100.0, 100.0, 100.0, 100.0]})
    t = tabulate(runs, ("reference", "paper")).set_index("level")
    q = 1.4 / 1.1
    z = np.array([1.3 - q * 1.0, 1.5 - q * 1.2])
    assert t.loc["paper", "err_flow_rate"] == pytest.approx(q - 1)
    assert t.loc["paper", "se_flow_rate"] == pytest.approx(z.std(ddof=1) / (math.sqrt(2) * 1.1))
    assert t.loc["paper", "resolved_flow_rate"]          # 0.027 < 0.273 / 3
    assert t.loc["paper", "err_clog_rate"] == pytest.approx(-0.5)
    assert t.loc["paper", "se_clog_rate"] == 0.0 and t.loc["paper", "resolved_clog_rate"]
    assert t.loc["paper", "err_pressure"] == 0.0 and not t.loc["paper", "resolved_pressure"]
    assert t.loc["reference", "err_flow_rate"] == 0.0
    assert t.loc["paper", "wall_per_sim_s"] == 6.0 and t.loc["paper", "dt"] == 2e-6
    assert list(t["runs"]) == [2, 2]
    # unpaired seeds do not count: a level run on seed 3 only has no reference to pair
    lone = pd.concat([runs, runs.iloc[[2]].assign(level="hard_Y/10", seed=3)])
    t3 = tabulate(lone, ("reference", "hard_Y/10")).set_index("level")
    assert np.isnan(t3.loc["hard_Y/10", "err_flow_rate"])


def test_tiny_table(tmp_path):
    df = dem_tradeoff(TINY, seeds=(1,), duration=0.05,
                      levels=("reference", "paper", "multirate", "hard_Y/10"), workers=2)
    t = df.set_index("level")
    # a softer hard species allows a larger stable time step: cheaper per simulated second
    assert t.loc["hard_Y/10", "dt"] > t.loc["paper", "dt"] > t.loc["reference", "dt"]
    # multirate: the step of the slow contacts, several of the paper level's steps
    assert t.loc["multirate", "dt"] >= 2 * t.loc["paper", "dt"]


def test_width_levels():
    s, _, _ = dem_level_scene("width x4", TINY)
    assert s.silo.width == 0.2 and s.grains == 160 and s.species == TINY.species
