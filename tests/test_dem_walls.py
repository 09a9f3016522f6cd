"""Walls, friction and statics of the DEM reference: a grain squeezed between the
plates, a frictionless column on the bottom, unphysical states stopped."""
import dataclasses
import math

import numpy as np
import pytest

from clogmodel import PairProps, Scene, Silo, WallProps
from dem_reference.contact import effective_youngs
from dem_reference.system import DEMError, DEMSettings, System


def soft_scene(silo, mu=0.0, mu_wall=0.0, e=0.5, y_hard=1e5):
    sc = Scene(silo=silo, grains=2).elastic()
    sc = sc.replace(species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=y_hard)))
    pairs = {k: PairProps(e, mu) for k in sc.pairs}
    walls = {k: WallProps(mu_wall, mu_wall, e) for k in sc.walls}
    return sc.replace(pairs=pairs, walls=walls)


def squeeze(mu, t_run=0.15):
    """A soft grain between plates 0.1 mm closer than its diameter, under gravity."""
    d = 6e-3
    gap = d - 1e-4
    silo = Silo(width=0.05, gap=gap, height=0.1, orifice=0.01)
    sc = soft_scene(silo, mu_wall=mu)
    s = System(sc, [[0.025, 0.05, gap / 2]], [0], settings=DEMSettings(dt_safety=0.5))
    sp = sc.soft
    delta = 0.5 * (d - gap)
    ys = effective_youngs(sp.youngs_modulus, sp.poisson_ratio, sp.youngs_modulus,
                          sp.poisson_ratio)
    N = 4 / 3 * ys * math.sqrt(sp.radius * delta) * delta
    y0 = s.P.pos[0, 1]
    s.run_for(t_run)
    return s, N, sp.mass, y0


def test_squeezed_grain_holds_when_friction_suffices():
    s, N, m, y0 = squeeze(0.45)
    assert 2 * 0.45 * N > m * 9.81
    assert abs(s.P.pos[0, 1] - y0) < 1e-4      # only the tangential spring's give
    assert abs(s.P.vel[0, 1]) < 1e-3


def test_squeezed_grain_slides_when_friction_too_small():
    mu = 0.25
    s, N, m, y0 = squeeze(mu, t_run=0.02)
    assert 2 * mu * N < m * 9.81
    a_theory = 9.81 - 2 * mu * N / m
    # after the spring has loaded (~1.5 ms), the grain slides at the Coulomb limit
    v1, t1 = s.P.vel[0, 1], s.t
    s.run_for(0.05)
    a = -(s.P.vel[0, 1] - v1) / (s.t - t1)
    assert a == pytest.approx(a_theory, rel=1e-3)


def test_frictionless_column_weighs_its_weight():
    """mu = 0 everywhere: after settling the bottom carries the whole weight (1 %)."""
    silo = Silo(width=0.0305, gap=6.12e-3, height=0.2, orifice=0.01)
    sc = soft_scene(silo)
    rng = np.random.default_rng(3)
    n = 20
    cols = 4
    pos = np.array([[0.004 + 0.0075 * (k % cols) + rng.uniform(-5e-4, 5e-4),
                     0.004 + 0.0068 * (k // cols), 3.06e-3] for k in range(n)])
    s = System(sc, pos, np.zeros(n, int), settings=DEMSettings(), top=0.1)
    s.run_for(1.5)
    s.acc[:] = 0.0
    t0 = s.t
    s.run_for(0.2)
    f_bottom = s.acc[1] / (s.t - t0)
    weight = s.P.mass.sum() * 9.81
    assert s.kinetic_energy() < 1e-9
    assert f_bottom == pytest.approx(weight, rel=0.01)


def test_overlap_too_large_stops_and_names_the_grain():
    silo = Silo(width=0.05, gap=0.05, height=0.1, orifice=0.01)
    sc = soft_scene(silo)
    s = System(sc, [[0.02, 0.02, 0.025], [0.0262, 0.02, 0.025]], [0, 0],
               vel=[[3.0, 0, 0], [-3.0, 0, 0]], gravity=0.0)
    with pytest.raises(DEMError) as ei:
        s.run_for(0.01)
    assert ei.value.grain in (0, 1)
    assert "grain 0" in str(ei.value) and "overlap" in str(ei.value)


def test_not_finite_stops_and_names_the_grain():
    silo = Silo(width=0.05, gap=0.05, height=0.1, orifice=0.01)
    sc = soft_scene(silo)
    s = System(sc, [[0.02, 0.02, 0.025], [0.035, 0.02, 0.025]], [0, 0], gravity=0.0)
    s.P.vel[1, 0] = np.nan
    with pytest.raises(DEMError) as ei:
        s.step(3)
    assert ei.value.grain == 1 and "grain 1" in str(ei.value)
    assert "not finite" in str(ei.value)


def test_grain_outside_the_cell_refused():
    from clogmodel import SceneError
    silo = Silo(width=0.05, gap=0.01, height=0.1, orifice=0.01)
    with pytest.raises(SceneError, match="pos\\[0\\]"):
        System(soft_scene(silo), [[0.02, 0.02, 0.02]], [0])


def test_orifice_edge_holds_a_grain_bridge():
    """A grain wider than the slit rests on the two edges (cylinder-like contact)."""
    silo = Silo(width=0.05, gap=6.12e-3, height=0.1, orifice=4e-3)
    sc = soft_scene(silo, mu=0.0, mu_wall=0.0)
    s = System(sc, [[0.025, 0.004, 3.06e-3]], [0], closed=False)
    s.run_for(0.5)
    R = sc.soft.radius
    # rests on the two edges: centre height from the edge geometry, minus the overlap
    y_geo = math.sqrt(R ** 2 - 0.002 ** 2)
    assert 0 < y_geo - s.P.pos[0, 1] < 2e-4
    assert s.n_exits == 0
    assert s.acc[1] > 0     # bottom impulse: the edges carry it


def test_grain_sliding_on_the_bottom_ends_up_rolling_at_five_sevenths():
    """Bottom friction (walls.bottom_friction, not the plates'): a sliding sphere
    decelerates at mu_b g, then rolls at 5/7 of its initial speed."""
    silo = Silo(width=0.2, gap=0.02, height=0.1, orifice=0.01)
    sc = Scene(silo=silo, grains=2).elastic()
    sc = sc.replace(walls={"hyd": WallProps(0.0, 0.3, 0.5), "hf": WallProps(0.0, 0.3, 0.5)},
                    species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=1e5)))
    R = sc.soft.radius
    s = System(sc, [[0.03, R - 3.9e-5, 0.01]], [0], vel=[[0.3, 0, 0]], closed=True,
               settings=DEMSettings(dt_safety=0.5))
    s.run_for(0.005)       # slip ends at 0.3 / (3.5 mu g) = 0.029 s
    v1, t1 = s.P.vel[0, 0], s.t
    s.run_for(0.01)
    a = (s.P.vel[0, 0] - v1) / (s.t - t1)
    assert a == pytest.approx(-0.3 * 9.81, rel=0.02)
    s.run_for(0.1)
    assert s.P.vel[0, 0] == pytest.approx(5 / 7 * 0.3, rel=0.01)
    lever = R - s.wall_overlaps()[0, 4]          # the contact point is on the plate
    assert s.P.omg[0, 2] * lever == pytest.approx(-s.P.vel[0, 0], rel=1e-3)   # rolling


def test_grain_through_a_wall_stops_and_names_it():
    silo = Silo(width=0.05, gap=0.01, height=0.1, orifice=0.01)
    sc = soft_scene(silo)
    s = System(sc, [[0.02, 0.02, 0.005], [0.035, 0.02, 0.005]], [0, 0], gravity=0.0)
    s.P.pos[1, 0] = 0.0501          # teleported past the right wall
    with pytest.raises(DEMError) as ei:
        s.step(2)
    assert ei.value.grain == 1
    assert "escaped" in str(ei.value) and "right wall" in str(ei.value)


def test_side_wall_spring_is_forgotten_when_the_grain_leaves():
    """An oblique bounce off the left wall (no gravity, no plates within reach): the
    tangential spring loads during the contact and is zero, its wall-mask bit clear,
    once the grain has left, so a later contact starts unloaded (LIGGGHTS history)."""
    silo = Silo(width=0.05, gap=0.02, height=0.1, orifice=0.01)
    sc = Scene(silo=silo, grains=2).elastic()
    sc = sc.replace(walls={"hyd": WallProps(0.5, 0.5, 0.5), "hf": WallProps(0.5, 0.5, 0.5)},
                    species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=1e5)))
    R = sc.soft.radius
    s = System(sc, [[R + 1e-4, 0.05, 0.01]], [0], vel=[[-0.2, 0.1, 0.0]], gravity=0.0,
               settings=DEMSettings(dt_safety=0.5))
    loaded = False
    for _ in range(2000):
        s.step(5)
        if s.P.pos[0, 0] < R:
            loaded |= bool(np.any(s.P.whist[0, 2] != 0.0))
        elif loaded:
            break
    assert loaded and s.P.pos[0, 0] > R and s.P.vel[0, 0] > 0      # in, loaded, out
    assert np.all(s.P.whist[0, 2] == 0.0)
    assert s.P.wmask[0] & (1 << 2) == 0
