"""Neighbour list, contact history over rebuilds, Coulomb cap in a sheared
packing, and thread-count independence of the DEM reference."""
import dataclasses

import numpy as np
import pytest

from clogmodel import PairProps, Scene, Silo, WallProps
from dem_reference import kernels as K
from dem_reference.system import DEMSettings, System


def box_scene(mu=0.3):
    silo = Silo(width=0.03, gap=6.12e-3, height=0.1, orifice=0.01)
    sc = Scene(silo=silo, grains=2)
    sc = sc.replace(species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=2e6)))
    pairs = {k: PairProps(0.5, mu) for k in sc.pairs}
    walls = {k: WallProps(mu, mu, 0.5) for k in sc.walls}
    return sc.replace(pairs=pairs, walls=walls)


def loose_grains(n=40, seed=0, width=0.03):
    rng = np.random.default_rng(seed)
    cols = int(width // 0.0068)
    pos = np.array([[0.0035 + 0.0068 * (k % cols) + rng.uniform(-3e-4, 3e-4),
                     0.0035 + 0.0068 * (k // cols) + rng.uniform(-3e-4, 3e-4),
                     3.06e-3 + rng.uniform(-3e-5, 3e-5)] for k in range(n)])
    vel = rng.normal(0, 0.05, (n, 3)) * [1, 1, 0]
    codes = (rng.random(n) < 0.3).astype(int)
    return pos, vel, codes


@pytest.fixture(scope="module")
def settled():
    sc = box_scene()
    pos, vel, codes = loose_grains()
    s = System(sc, pos, codes, vel=vel, top=0.1)
    s.run_for(0.4)
    return sc, s.P.pos.copy(), codes


def test_neighbor_list_matches_brute_force(settled):
    sc, pos, codes = settled
    s = System(sc, pos, codes, top=0.1)
    P, NB, C = s.P, s.NB, s.config
    for i in range(s.n):
        d = np.linalg.norm(P.pos - P.pos[i], axis=1)
        want = set(np.flatnonzero((d < P.rad + P.rad[i] + C.skin) & (np.arange(s.n) != i)))
        assert set(NB.idx[i, :NB.cnt[i]]) == want


def shear(s, rate=20.0):
    """Impose a shear flow v_x = rate (y - y_mean) on a packing."""
    y = s.P.pos[:, 1]
    s.P.vel[:, 0] += rate * (y - y.mean())
    s.refresh()


@pytest.mark.parametrize("lists", ["adaptive", "fixed"])
def test_history_survives_rebuilds(settled, lists):
    """A small skin (rebuild every few steps) gives the same run as a huge one: bit for
    bit with the partners in index order (the default lists), to rounding in the cells'
    order (the fixed lists: the sums' order follows the cells)."""
    sc, pos, codes = settled
    runs = []
    for skin in (2e-4, 0.04):
        s = System(sc, pos, codes, top=0.1, settings=DEMSettings(
            skin=skin, max_neighbors=64, neighbor_lists=lists))
        shear(s)
        s.step(1500)
        runs.append((s.P.pos.copy(), s.P.omg.copy(), int(s.counters[K.C_REBUILDS])))
    (p1, w1, nreb), (p2, w2, nreb2) = runs
    assert nreb > 20 and nreb2 == 0
    if lists == "fixed":
        assert np.abs(p1 - p2).max() < 1e-10
        assert np.abs(w1 - w2).max() < 1e-6 * np.abs(w2).max()
    else:
        assert np.array_equal(p1, p2) and np.array_equal(w1, w2)


def test_friction_cap_holds_at_every_contact_of_a_sheared_packing(settled):
    sc, pos, codes = settled
    # single rate: the half-step velocities below are single rate's
    s = System(sc, pos, codes, top=0.1, settings=DEMSettings(substeps=1))
    shear(s, rate=30.0)
    sliding = total = 0
    for _ in range(30):
        s.step(50)
        # the forces of the last step were evaluated at the half-step velocities
        P = s.P
        half = P._replace(vel=P.vel - 0.5 * s.dt * P.frc / P.mass[:, None],
                          omg=P.omg - 0.5 * s.dt * P.trq / P.inertia[:, None])
        pairs, vals = K.contact_forces(half, s.NB, s.M)
        fn, ft, mu = vals[:, 0], vals[:, 1], vals[:, 2]
        assert np.all(ft <= mu * np.abs(fn) * (1 + 1e-9) + 1e-15)
        sliding += int(np.sum(ft >= mu * np.abs(fn) * (1 - 1e-9)))
        total += len(fn)
    assert total > 100
    assert sliding > 10        # the cap was active: the check is not vacuous


def _hard_slots_by_hand(s):
    """The hard-hard pairs of each hard grain from the lists themselves, in order."""
    NB, spc, hard = s.NB, s.P.spc, s.config.hard_code
    fwd, rev = {}, {}
    for i in range(len(spc)):
        if spc[i] != hard:
            continue
        fwd[i] = [k for k in range(NB.off[i], NB.off[i + 1]) if spc[NB.pj[k]] == hard]
        rev[i] = [NB.rl[r] for r in range(NB.roff[i], NB.roff[i + 1])
                  if NB.rl[r] >= 0 and spc[NB.idx[i, NB.nf[i] + r - NB.roff[i]]] == hard]
    return fwd, rev


def test_hard_slots_are_the_hard_pairs_in_list_order(settled):
    """The multirate sub-steps read each hard grain's hard-hard pairs from NB.hs and
    NB.hrs (neighbors.hard_slots): the same pairs, in the same order, as a scan of
    every neighbour; rebuilt with the list, and after a checkpoint's restore."""
    sc, pos, codes = settled
    s = System(sc, pos, codes, top=0.1)
    assert s.substeps > 1 and (codes == 1).sum() > 3
    for when in ("built", "restored"):
        fwd, rev = _hard_slots_by_hand(s)
        assert sum(map(len, fwd.values())) > 0 and sum(map(len, rev.values())) > 0
        for i in range(len(codes)):
            got_f = list(s.NB.hs[s.NB.hoff[i]:s.NB.hoff[i + 1]])
            got_r = list(s.NB.hrs[s.NB.hroff[i]:s.NB.hroff[i + 1]])
            assert got_f == fwd.get(i, []) and got_r == rev.get(i, []), (when, i)
        st = s.state()
        s.run_for(0.05)
        s.NB.hs[:] = -7
        s.NB.hrs[:] = -7
        s.restore(st)
    one = System(sc, pos, codes, top=0.1, settings=DEMSettings(substeps=1))
    assert one.NB.hoff[-1] == 0 and one.NB.hroff[-1] == 0     # single rate: none
