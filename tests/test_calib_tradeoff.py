"""The speed/accuracy table: the full level reproduces its own reference, the cheap
levels lose what they lack, --tolerance picks the cheapest level within it."""
import math

import pytest

from calibration.tradeoff import LEVELS, level_params, pick_level, tradeoff
from clogmodel import Scene, simulate


@pytest.fixture(scope="module")
def table():
    return tradeoff(Scene(grains=4000), runs=8, seed=3, progress=False)


def test_levels_switch_ingredients_only():
    scene = Scene(grains=2000)
    ref = [simulate(scene, seed=s) for s in range(2)]
    p0 = level_params("constant_p", scene, ref)
    assert p0.pressure.model == "none" and not p0.reservoir.enabled and not p0.arch.enabled
    assert not p0.release.enabled and not p0.blocking.pressure_dependence
    full = level_params("full", scene, ref)
    assert full.release.enabled and full.arch.enabled and full.reservoir.enabled


def test_full_level_matches_reference_within_noise(table):
    full = table.set_index("level").loc["full"]
    for k in ("mean_avalanche", "flow_rate", "X_hf", "released_share"):
        assert full[f"err_{k}"] < 4 * full[f"se_{k}"] + 0.02, k


def test_cheap_levels_lose_the_release_law(table):
    t = table.set_index("level")
    for level in LEVELS[:-1]:
        # without the release law no clog releases: the released share is off by ~0.5
        assert t.loc[level, "err_released_share"] > 0.3
    assert math.isnan(t.loc["constant_p", "err_X_hf"])  # arches not modelled


def test_tolerance_picks_cheapest_level(table):
    level, why = pick_level(table, {"mean_avalanche": 10.0})
    cheapest = table.sort_values("wall_per_discharge_s").level.iloc[0]
    assert level == cheapest and "cheapest" in why
    level, _ = pick_level(table, {"released_share": 0.1})
    assert level == "full"
    assert pick_level(table, {"released_share": -1})[0] is None
    with pytest.raises(ValueError, match="unknown observable"):
        pick_level(table, {"bogus": 1})
