"""The DEM's neighbour lists (DEMSettings.neighbor_lists, dem_reference.neighbors):
the adaptive lists give a fast grain a wider margin and so rebuild less often, and,
their partners in index order, they give the bits of the index-ordered lists with one
skin: a pair missing from them would change the forces, so equal bits mean every
touching pair was listed. The fixed lists (the DEM before 2026-12-25) are the
relax campaign's DEM bit for bit (tests/test_campaign_bits.py) and make the shipped
records again (tests/test_dem_shipped_data.py); index order changes only the order of
each grain's force sums (agreement to rounding, below)."""
import numpy as np
import pytest

from clogmodel import Scene, Silo
from dem_reference import kernels as K
from dem_reference.silo import discharge, fill
from dem_reference.system import DEMSettings, DEMSettingsError, System

SCENE = Scene(silo=Silo(width=0.1, orifice=0.013), grains=600, x_hf=0.1).elastic()


@pytest.fixture(scope="module")
def packing():
    return fill(SCENE, 3, DEMSettings(), method="lattice")


def _run(packing, lists, duration=0.4):
    return discharge(SCENE, 3, duration, packing=packing,
                     settings=DEMSettings(neighbor_lists=lists))


@pytest.fixture(scope="module")
def records(packing):
    return {k: _run(packing, k) for k in ("index", "adaptive")}


def test_adaptive_lists_give_the_index_lists_bits_with_fewer_rebuilds(records):
    a, b = records["index"], records["adaptive"]
    assert len(a.exits) > 40                      # grains flowed out, fast ones among them
    assert a.exits.equals(b.exits) and a.series.equals(b.series) and a.clogs.equals(b.clogs)
    assert a.meta["params"]["dem"]["neighbor_lists"] == "index"
    assert b.meta["params"]["dem"]["neighbor_lists"] == "adaptive"
    assert b.meta["rebuilds"] < 0.6 * a.meta["rebuilds"], (a.meta["rebuilds"],
                                                           b.meta["rebuilds"])


def _flowing(packing, lists):
    s = System(SCENE, packing.pos, packing.species, vel=packing.vel, closed=False,
               settings=DEMSettings(neighbor_lists=lists))
    s.step(3000)          # the orifice open: grains falling through it
    return s


def _cells(C, x):
    cx = np.clip(np.floor(x[:, 0] / C.cell), 0, C.nx - 1)
    cy = np.clip(np.floor((x[:, 1] - C.y0) / C.cell), 0, C.ny - 1)
    return cx, cy


def test_every_pair_within_the_two_margins_is_listed_once(packing):
    """At ten builds of a discharge, against all pairs by brute force; some of the
    listed pairs lie two cells apart, which only a fast grain's wide search finds."""
    s = _flowing(packing, "adaptive")
    P, NB, C = s.P, s.NB, s.config
    fast_total = far = 0
    for _ in range(10):
        s.step(150)
        K.build_neighbors(P, NB, C)               # a build now, from the grains' speeds
        margin = np.sqrt(NB.margin2)
        fast_total += int(((margin > 0.5 * C.skin) & (P.alive == 1)).sum())
        assert margin.max() <= C.margin_max * (1 + 1e-12)
        x = NB.xref
        cx, cy = _cells(C, x)
        alive = np.flatnonzero(P.alive == 1)
        for i in alive:
            d = np.linalg.norm(x[alive] - x[i], axis=1)
            near = alive[(d < P.rad[i] + P.rad[alive] + (margin[i] + margin[alive]))
                         & (alive != i)]
            fwd = list(NB.pj[NB.off[i]:NB.off[i + 1]])
            rev = list(NB.idx[i, NB.nf[i]:NB.cnt[i]])
            assert fwd == sorted(j for j in near if j > i)   # index order, each once
            assert rev == sorted(j for j in near if j < i)
            far += int(np.sum(np.maximum(abs(cx[near] - cx[i]), abs(cy[near] - cy[i])) >= 2))
    assert fast_total >= 10 and far >= 1      # the wide search and the mirror were needed


def test_index_order_changes_only_the_order_of_the_sums(packing):
    """The same state's forces with the cells' order and with index order agree to
    rounding (a few ulps of the largest force), not bit for bit."""
    s = _flowing(packing, "fixed")
    st = s.state()
    t = System(SCENE, packing.pos, packing.species, vel=packing.vel, closed=False,
               settings=DEMSettings(neighbor_lists="index"))
    t.restore(st)
    t.config = t.config._replace(lists=K.LISTS_INDEX)
    for u in (s, t):
        K.build_neighbors(u.P, u.NB, u.config)
        K.compute_forces(u.P, u.NB, u.M, u.config, 0.0, u.t)
    f, g = s.P.frc + s.P.sfrc, t.P.frc + t.P.sfrc
    scale = np.abs(f).max()
    assert np.abs(f - g).max() <= 1e-12 * scale
    assert not np.array_equal(s.NB.idx, t.NB.idx)      # the orders did differ


def test_resume_of_an_adaptive_run_is_the_uninterrupted_run(packing):
    a = _flowing(packing, "adaptive")
    b = System(SCENE, packing.pos, packing.species, vel=packing.vel, closed=False,
               settings=DEMSettings(neighbor_lists="adaptive"))
    b.restore(a.state())
    a.step(500)
    b.step(500)
    assert np.array_equal(a.P.pos, b.P.pos) and np.array_equal(a.NB.margin2, b.NB.margin2)
    assert a.counters[K.C_REBUILDS] == b.counters[K.C_REBUILDS]


def test_a_checkpoint_from_before_the_setting_resumes_on_the_fixed_lists(packing):
    a = _flowing(packing, "fixed")
    st = a.state()
    del st["NB_margin2"]
    st["config"] = st["config"][:-4]          # written before lists, margin_*, wide
    b = System(SCENE, packing.pos, packing.species, vel=packing.vel, closed=False)
    b.restore(st)
    assert b.neighbor_lists == "fixed"
    a.step(300)
    b.step(300)
    assert np.array_equal(a.P.pos, b.P.pos)


def test_an_unknown_list_kind_is_refused_in_one_line():
    with pytest.raises(DEMSettingsError, match="neighbor_lists = 'cells'.*'adaptive'"):
        DEMSettings(neighbor_lists="cells")
