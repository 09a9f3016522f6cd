"""Janssen screening needs the wall friction mobilised: settle a column with the
orifice closed, lower the bottom plate by 0.1 d in small steps (done here by lifting
every grain, which is the same thing: the walls do not depend on y), let it settle,
and measure the bottom force. Hard frictional grains (mu = 0.6) saturate; the paper's
slippery hydrogel stays near hydrostatic."""
import numpy as np
import pytest

from clogmodel import Scene, Silo
from dem_reference import kernels as K
from dem_reference.silo import fill
from dem_reference.system import System


def bottom_force(x_hf, n, seed=1):
    """(bottom force [N], weight [N], column height [m]) of an n-grain column 5 cm wide."""
    sc = Scene(silo=Silo(width=0.05, orifice=0.012, height=0.8), grains=n, x_hf=x_hf)
    pk = fill(sc, seed)
    s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=True, top=0.8)
    steps = 50
    for _ in range(steps):              # lower the plate by 0.1 d in 50 steps of 12 um
        s.P.pos[s.alive, 1] += 0.1 * sc.diameter / steps
        s.refresh()
        s.run_for(0.004)
    s.run_for(0.1)
    s.acc[:] = 0.0
    k = int(round(0.05 / s.dt))
    s.step(k)
    F = s.acc[K.A_BOTTOM] / (k * s.dt)
    W = float(np.sum(s.P.mass[s.alive]) * sc.silo.gravity)
    return F, W, float(np.max(s.P.pos[s.alive, 1]))


@pytest.fixture(scope="module")
def columns():
    return {x: [bottom_force(x, n) for n in (80, 240, 480)] for x in (1.0, 0.0)}


def test_hard_frictional_column_saturates(columns):
    (f1, w1, h1), (f2, w2, h2), (f3, w3, h3) = columns[1.0]
    assert h3 > 0.3
    assert f2 / w2 < 0.8 and f3 / w3 < 0.5       # the walls carry most of the weight
    assert f3 / f2 < 1.25                         # twice the grains, nearly the same force
    assert f2 > f1                                # but it rises at first


def test_hydrogel_column_stays_near_hydrostatic(columns):
    for f, w, h in columns[0.0]:
        assert f / w > 0.85
    (_, _, _), (f2, _, _), (f3, _, _) = columns[0.0]
    assert f3 / f2 > 1.8
