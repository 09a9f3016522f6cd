import pytest

from clogmodel import Scene, Silo, default_params


@pytest.fixture
def bare_params():
    """Every ingredient off: constant p, no pressure, regular flow, no reservoir,
    no arch composition, no release (every clog permanent, flushed after 2 s)."""
    return default_params().with_changes({
        "pressure": {"model": "none"},
        "flow": {"passing_sigma": 0.0, "crowding": False},
        "blocking": {"pressure_dependence": False, "reference_orifice": 0.011},
        "reservoir": {"enabled": False},
        "arch": {"enabled": False},
        "release": {"enabled": False, "flush_wait": 2.0},
    })


@pytest.fixture
def small_scene():
    return Scene(silo=Silo(orifice=0.011), grains=2000)
