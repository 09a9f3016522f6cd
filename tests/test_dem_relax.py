"""The relaxing hydrogel contact of the DEM (dem_reference.contact, relaxing law).

Physics tested as physics: the force at a held overlap follows the standard linear
solid's relaxation exactly (the exponential update is exact for a held overlap, at any
tau/dt), a dead load makes the overlap creep as the creep function predicts (the elastic
law's does not), collisions keep the restitution and contact time of the elastic
Hertz-Mindlin law (the LIGGGHTS law) because tau is long against a contact, a closed box
never gains energy (with the relaxing law's stored energy), the memory survives
neighbour rebuilds and checkpoints, an opened contact forgets it, and the Coulomb cap
acts on the relaxed tangential force.
"""
import dataclasses
import math
import shutil

import numpy as np
import pytest

from clogmodel import Scene, SceneError, Silo
from clogmodel.scene import scene_from_dict
from dem_reference import kernels as K
from dem_reference.contact import (creep_overlap, relaxed_force_held, relaxed_normal,
                                   relax_decay)
from dem_reference.system import DEMSettings, System

from test_dem_contact import collide, make_scene

TAU, PHI = 0.05, 0.6          # short relaxation, so that tests run in little simulated time
V_PEER = 0.5                  # impact speed of the collisions against LIGGGHTS [m/s]


def relaxing(sc, tau=TAU, phi=PHI, shear=None):
    """The scene with its soft species relaxing."""
    soft = dataclasses.replace(sc.soft, relax_time=tau, relaxed_fraction=phi,
                               shear_relaxed_fraction=shear)
    return sc.replace(species=(soft, sc.hard))


BOX = Silo(width=0.1, gap=0.1, height=0.1, orifice=0.012)


# -- the scene's fields --------------------------------------------------------------------

def test_fields_are_validated_and_cost_nothing_when_absent():
    sc = Scene().elastic()
    assert not sc.soft.relaxes and sc.to_dict()["species"]["hyd"]["relaxed_fraction"] == 1
    assert "relax_time" not in sc.to_dict()["species"]["hf"]     # the hard one never relaxes
    assert scene_from_dict(sc.to_dict()) == sc          # elastic survives today's default
    r = relaxing(sc, 2.0, 0.7)
    d = r.to_dict()["species"]["hyd"]
    assert d["relax_time"] == 2.0 and d["relaxed_fraction"] == 0.7
    assert scene_from_dict(r.to_dict()) == r            # round trip, as records store it
    for bad, msg in [(dict(relax_time=-1.0), "relax_time"),
                     (dict(relaxed_fraction=0.0), "relaxed_fraction"),
                     (dict(relaxed_fraction=1.5), "relaxed_fraction"),
                     (dict(relaxed_fraction=0.5), "needs a relaxation time"),
                     (dict(relax_time=1.0, shear_relaxed_fraction=0.0), "shear_relaxed")]:
        with pytest.raises(SceneError, match=msg):
            dataclasses.replace(sc.soft, **bad)
    hard = dataclasses.replace(sc.hard, relax_time=1.0, relaxed_fraction=0.5)
    with pytest.raises(SceneError, match="only the soft species may relax"):
        sc.replace(species=(sc.soft, hard))
    # an elastic system carries no relaxing memory; a relaxing one does
    s = System(Scene(silo=BOX, grains=2).elastic(), [[0.05, 0.05, 0.05]], [0], gravity=0.0)
    assert s.config.visco == 0 and s.NB.hist.shape[1] == K.HIST_ELASTIC
    s = System(relaxing(Scene(silo=BOX, grains=2)), [[0.05, 0.05, 0.05]], [0], gravity=0.0)
    assert s.config.visco == 1 and s.NB.hist.shape[1] == K.HIST_RELAX


def test_the_hydrogel_relaxes_by_default_and_elastic_is_one_set_away():
    from clogmodel.scene import (HYDROGEL_RELAX_TIME, HYDROGEL_RELAXED_FRACTION,
                                 scene_from_stored)
    from clogmodel.scenefile import load_scene_file
    sc = Scene()
    assert sc.soft.relaxes and not sc.hard.relaxes
    assert (sc.soft.relax_time, sc.soft.relaxed_fraction) == (HYDROGEL_RELAX_TIME,
                                                              HYDROGEL_RELAXED_FRACTION)
    el, _ = load_scene_file(None, ["species.hyd.relaxed_fraction=1"])
    assert el == sc.elastic() and el.soft.relax_time == 0.0 and not el.soft.relaxes
    # a record written before the law (no relax field anywhere) was elastic and stays so
    legacy = sc.elastic().to_dict()
    for t in legacy["species"].values():
        t.pop("relax_time", None), t.pop("relaxed_fraction", None)
    assert scene_from_dict(legacy).soft.relaxes                  # today's default fills in
    assert scene_from_stored(legacy) == sc.elastic()
    assert scene_from_stored(sc.to_dict()) == sc                 # today's records as written
    assert scene_from_stored(relaxing(sc, 3.0, 0.5).to_dict()) == relaxing(sc, 3.0, 0.5)


def test_the_fill_is_elastic_and_liggghts_decks_refuse_relaxing(tmp_path):
    from dem_reference.liggghts import write_deck
    from dem_reference.silo import fill
    sc = Scene(silo=Silo(width=0.06, orifice=0.012, height=0.3), grains=40)
    a, b = fill(sc, 1), fill(sc.elastic(), 1)
    assert np.array_equal(a.pos, b.pos) and a.scene == sc.elastic().to_dict()
    with pytest.raises(SceneError, match="no relaxing contact"):
        write_deck(sc, tmp_path)
    assert (write_deck(sc.elastic(), tmp_path) == tmp_path / "in.silo")


# -- the pure law -----------------------------------------------------------------------

def test_pure_law_held_overlap_is_the_analytic_relaxation_at_any_step():
    fe, g = 2.0e-3, 1.0 - PHI
    for h in (1e-5, 1e-2, 0.3, 5.0):                   # h / tau from 2e-4 to 100
        r, t = 0.0, 0.0
        for _ in range(int(round(10 * TAU / h)) + 1):
            f, r = relaxed_normal(fe, r, g, relax_decay(h, 1.0 / TAU))
            t += h
            assert f == pytest.approx(relaxed_force_held(fe, t, TAU, PHI), rel=1e-9)
    # unloading faster than it recovers: no tension, and the memory follows down
    f, r = relaxed_normal(fe, 0.9 * fe, g, 1.0)
    assert f == pytest.approx(0.1 * fe)
    f, r = relaxed_normal(0.5 * fe, 0.9 * fe, g, 1.0)
    assert f == 0.0 and r == 0.5 * fe


# -- single contacts in the kernels --------------------------------------------------------

def _held(sc, pos, codes, n_eval, **kw):
    """Normal force [N] on grain 0 after n_eval force evaluations that advance the memory
    by dt each, the grains held where they are (no integration)."""
    s = System(sc, pos, codes, gravity=0.0, **kw)
    out = []
    for k in range(n_eval):
        K.compute_forces(s.P, s.NB, s.M, s.config, s.dt, 0.0)
        out.append(s.P.frc[0].copy())
    return s, np.array(out)


@pytest.mark.parametrize("case", ["hyd-hyd", "hyd-hf", "hyd-wall"])
def test_kernel_force_at_a_held_overlap_follows_the_law(case):
    """Held overlap, memory advanced step by step: F(t) = F_e (phi + g exp(-t / tau)) to
    1e-9 relative; the elastic law's force stays F_e."""
    base = Scene(silo=BOX, grains=2).elastic()
    c, d = 0.05, 0.006
    delta = 3e-4
    if case == "hyd-wall":
        pos, codes, axis = [[d / 2 - delta, c, c]], [0], 0
    else:
        pos = [[c, c, c], [c + d - delta, c, c]]
        codes, axis = ([0, 0] if case == "hyd-hyd" else [0, 1]), 0
    n = int(2 * TAU / System(base, pos, codes, gravity=0.0).dt) + 1     # two tau
    _, fel = _held(base, pos, codes, n)
    s, frel = _held(relaxing(base), pos, codes, n)
    fe = fel[0, axis]
    assert np.all(fel[:, axis] == fe)                  # elastic: no relaxation
    t = s.dt * np.arange(1, n + 1)
    want = np.array([relaxed_force_held(fe, tt, TAU, PHI) for tt in t])
    assert frel[:, axis] == pytest.approx(want, rel=1e-9)
    assert abs(frel[-1, axis]) < 0.8 * abs(fe)         # it did relax, by most of g


def test_dead_load_creeps_as_the_creep_function_predicts():
    """One hydrogel grain resting on the bottom plate under gravity, released from its
    elastic static overlap: the overlap creeps as creep_overlap predicts (quasi-static:
    tau / phi = 83 ms against a contact period of ~2 ms); the elastic grain's stays."""
    sc0 = Scene(silo=Silo(width=0.05, gap=0.0065, height=0.05, orifice=0.012), grains=1).elastic()
    sc = relaxing(sc0)
    A = sc.soft
    m, R = A.mass, A.radius
    ys = System(sc0, [[0.025, R, 0.00325]], [0], closed=True).M.w_ystar[0]
    f = m * sc.silo.gravity
    delta0 = (3 * f / (4 * ys * math.sqrt(R))) ** (2 / 3)
    pos = [[0.025, R - delta0, 0.00325]]
    res = {}
    for name, scene in (("elastic", sc0), ("relax", sc)):
        s = System(scene, pos, [0], closed=True)
        ts, ds = [], []
        for _ in range(40):
            s.run_for(0.01)
            ts.append(s.t)
            ds.append(R - s.P.pos[0, 1])
        res[name] = (np.array(ts), np.array(ds))
    t, d = res["relax"]
    want = np.array([creep_overlap(delta0, tt, TAU, PHI) for tt in t])
    # error budget: the step's zero-order hold of the overlap (dt / tau ~ 3e-3 of the
    # creep) and the quasi-static assumption; a wrong retardation time (tau instead of
    # tau / phi) is off by 15 % of the creep at t = tau
    creep = want - delta0
    assert np.abs(d - want).max() < 0.02 * creep.max()
    assert d[-1] == pytest.approx(delta0 * PHI ** (-2 / 3), rel=0.01)
    te, de = res["elastic"]
    assert np.abs(de - delta0).max() < 1e-3 * delta0


# -- collisions keep the elastic law's (LIGGGHTS') restitution and contact time ---------

CASES = [(0, 0, False), (1, 1, False), (0, 1, False), (0, None, True), (1, None, True)]
IDS = ["hyd-hyd", "hf-hf", "hyd-hf", "hyd-wall", "hf-wall"]


@pytest.mark.parametrize("a,b,wall", CASES, ids=IDS)
def test_collisions_keep_restitution_and_contact_time(a, b, wall):
    """Head-on at 0.5 m/s, dt ~ 2e-7 s: with the hydrogel's default-like relaxation
    (tau = 2 s, phi = 0.7) e and the contact time are within 0.5 % and 2 % of the
    elastic law's, which is LIGGGHTS' (test_dem_contact: e as set, the ODE's contact
    time); a contact of ~2 ms relaxes by ~1e-3 of g."""
    sc = make_scene()
    e0, t0, _ = collide(sc, a, b, wall=wall)
    e1, t1, _ = collide(relaxing(sc, 2.0, 0.7), a, b, wall=wall)
    assert abs(e1 / e0 - 1) < 0.005, (e0, e1)
    assert abs(t1 / t0 - 1) < 0.02, (t0, t1)
    if a == 1 and (b in (1, None)):                     # hard-hard, hard-wall: elastic
        assert e1 == e0 and t1 == t0


# -- energy, memory over rebuilds and checkpoints, opening, the cap ------------------------

def _box_gas(scene, seed=1):
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.arange(4) * 0.0068 + 0.005, np.arange(4) * 0.0068 + 0.004)
    n = xs.size
    pos = np.c_[xs.ravel(), ys.ravel(), np.full(n, 0.00325)]
    vel = np.c_[rng.normal(0, 0.15, (n, 2)), np.zeros(n)]
    codes = np.r_[np.ones(3, int), np.zeros(n - 3, int)]
    return System(scene, pos, codes, vel=vel, closed=True)


def test_closed_box_never_gains_energy():
    """e = 1, mu = 0, gravity on, a closed box: kinetic + potential + the stored energy
    (elastic_energy: the relaxed arm's Hertz energy plus the Maxwell arm's) never rises
    above its start by more than the elastic law's own integration error (1e-3), and
    the relaxing law dissipates (the elastic one keeps its energy)."""
    box = Silo(width=0.04, gap=0.0065, height=0.06, orifice=0.01)
    sc = make_scene(e=1.0, mu=0.0, e_wall=1.0, mu_wall=0.0, silo=box)
    out = {}
    for name, scene in (("elastic", sc), ("relax", relaxing(sc))):
        s = _box_gas(scene)
        e0 = s.kinetic_energy() + s.potential_energy() + s.elastic_energy()
        ke0 = s.kinetic_energy()
        es = []
        for _ in range(60):
            s.run_for(0.005)
            es.append(s.kinetic_energy() + s.potential_energy() + s.elastic_energy())
        out[name] = (np.array(es) - e0) / ke0
    assert out["elastic"].max() < 1e-3 and abs(out["elastic"][-1]) < 1e-3
    assert out["relax"].max() < 1e-3
    assert np.all(np.diff(out["relax"]) < 1e-3)          # no step of gain either
    assert out["relax"][-1] < -0.01                       # relaxation dissipated


def test_memory_survives_rebuilds_and_checkpoints_bit_identical(tmp_path):
    """A settling relaxing gas: n1 + n2 steps with a checkpoint between give the bits of
    one run; rebuilds happen (the memory is carried) and some contacts hold memory."""
    box = Silo(width=0.04, gap=0.0065, height=0.06, orifice=0.01)
    sc = relaxing(make_scene(silo=box))
    a = _box_gas(sc)
    a.step(1500)
    st = a.state()
    a.step(1500)
    b = _box_gas(sc)
    b.restore(st)
    b.step(1500)
    assert a.counters[K.C_REBUILDS] > 2
    assert np.array_equal(a.P.pos, b.P.pos) and np.array_equal(a.NB.hist, b.NB.hist)
    assert np.array_equal(a.P.whist, b.P.whist)
    assert np.any(a.NB.hist[: a.NB.off[-1], 3] > 0) and np.any(a.P.whist[:, :, 3] > 0)
    el = _box_gas(make_scene(silo=box))
    el.step(10)
    with pytest.raises(SceneError, match="shape|contact law"):
        el.restore(st)                                  # another law: refused


def test_an_opened_contact_forgets_its_memory():
    """Two hydrogel grains pressed together then pulled apart: while touching the pair
    holds memory, once apart every column of its slot is zero."""
    sc = relaxing(Scene(silo=BOX, grains=2))
    c, d = 0.05, 0.006
    s = System(sc, [[c, c, c], [c + d - 3e-4, c, c]], [0, 0], gravity=0.0)
    for _ in range(50):
        K.compute_forces(s.P, s.NB, s.M, s.config, s.dt, 0.0)
    assert s.NB.hist[0, 3] > 0
    s.P.pos[1, 0] = c + d + 1e-4            # apart, still in the list (skin)
    s.refresh()
    K.compute_forces(s.P, s.NB, s.M, s.config, s.dt, 0.0)
    assert np.all(s.NB.hist[0] == 0.0)


def test_coulomb_cap_acts_on_the_relaxed_tangential_force():
    """A hydrogel grain pressed on the bottom and dragged sideways while its normal force
    relaxes: the tangential force never exceeds mu |F_n| of the relaxed normal force,
    and once sliding it is that cap."""
    sc0 = Scene(silo=Silo(width=0.05, gap=0.0065, height=0.05, orifice=0.012), grains=1)
    sc = relaxing(sc0, shear=0.5)
    R = sc.soft.radius
    s = System(sc, [[0.025, R - 2e-4, 0.00325]], [0], closed=True, gravity=0.0)
    mu = sc.walls["hyd"].bottom_friction
    s.P.vel[0, 0] = 1e-3                      # a slow drag, stored by the spring
    fx, fy = [], []
    for _ in range(400):
        K.compute_forces(s.P, s.NB, s.M, s.config, s.dt, 0.0)
        fx.append(s.P.frc[0, 0])
        fy.append(s.P.frc[0, 1])
    fx, fy = np.abs(fx), np.abs(fy)
    assert np.all(fx <= mu * fy * (1 + 1e-12))
    assert fx[-1] == pytest.approx(mu * fy[-1], rel=1e-9)     # it slid: capped
    assert fy[-1] < 0.8 * fy[0]                                # on the relaxed force


def test_tangential_spring_relaxes_at_a_held_displacement():
    """A hydrogel grain pressed on the bottom, its tangential spring loaded by one step of
    sliding then held (velocity zero, overlap held): the spring force relaxes exactly as
    kt xi (phi_t + g_t a^(k+1)), a = exp(-dt / tau), after k held evaluations (1e-9)."""
    sc0 = Scene(silo=Silo(width=0.05, gap=0.0065, height=0.05, orifice=0.012), grains=1)
    sc = relaxing(sc0, shear=0.4)
    R = sc.soft.radius
    s = System(sc, [[0.025, R - 2e-4, 0.00325]], [0], closed=True, gravity=0.0)
    s.P.vel[0, 0] = 1e-4
    K.compute_forces(s.P, s.NB, s.M, s.config, s.dt, 0.0)
    s.P.vel[0, 0] = 0.0
    a = math.exp(-s.dt / TAU)
    f = []
    for _ in range(300):
        K.compute_forces(s.P, s.NB, s.M, s.config, s.dt, 0.0)
        f.append(s.P.frc[0, 0])
    f = np.array(f)
    k = np.arange(1, len(f) + 1)
    want = f[0] * (0.4 + 0.6 * a ** (k + 1)) / (0.4 + 0.6 * a ** 2)
    assert f[0] != 0.0 and f == pytest.approx(want, rel=1e-9)


@pytest.mark.skipif(shutil.which("liggghts") is None,
                    reason="LIGGGHTS is not installed (apt-get install -y liggghts)")
@pytest.mark.parametrize("a,b,wall", CASES, ids=IDS)
def test_relaxing_collisions_match_liggghts(a, b, wall):
    """The five head-on collisions at 0.5 m/s, dt = 1e-6 s in both codes: our DEM with
    the relaxing hydrogel (tau = 2 s, phi = 0.7) against LIGGGHTS 3.8's elastic
    Hertz-Mindlin, e within 0.5 % and the contact time within 2 %."""
    from dem_reference.peer import collide_liggghts, head_on_start
    sc = make_scene()
    dt, steps = 1e-6, 8000
    b_ = None if wall else b
    e_l, t_l = collide_liggghts(sc, a, b_, V_PEER, dt, steps)
    pos, vel, codes, R = head_on_start(sc, a, b_, V_PEER)
    s = System(relaxing(sc, 2.0, 0.7), pos, codes, vel=vel, gravity=0.0,
               settings=DEMSettings(dt=dt, substeps=1))
    touching = 0
    for _ in range(steps):
        s.step(1)
        x = s.P.pos[:, 0]
        touching += (x[0] < R[0]) if wall else (x[1] - x[0] < R[0] + R[1])
    v = s.P.vel[:, 0]
    e = v[0] / V_PEER if wall else (v[1] - v[0]) / V_PEER
    print(f"e {e:.5f} LIGGGHTS {e_l:.5f}; contact {touching * dt:.6g} s LIGGGHTS {t_l:.6g} s")
    assert touching > 10 and e_l > 0
    assert abs(e / e_l - 1) < 0.005, (e, e_l)
    assert abs(touching * dt / t_l - 1) < 0.02, (touching * dt, t_l)


def test_a_settled_column_creeps_the_elastic_one_does_not():
    """A settled pure-hydrogel column (60 grains, 3 cm cell, orifice closed) held for
    4 tau: with the relaxing law its centre of mass sinks (every contact creeps, by about
    phi^(-2/3) - 1 = 40 % of its overlap), with the elastic law it stays put."""
    from dem_reference.silo import fill
    sc0 = Scene(silo=Silo(width=0.03, orifice=0.012), grains=60, x_hf=0.0).elastic()
    pk = fill(sc0, 3, DEMSettings(), method="lattice")
    drop = {}
    for name, scene in (("elastic", sc0), ("relax", relaxing(sc0))):
        s = System(scene, pk.pos, pk.species, vel=pk.vel, omega=pk.omega, closed=True)
        y0 = s.P.pos[:, 1].mean()
        s.run_for(4 * TAU)
        drop[name] = y0 - s.P.pos[:, 1].mean()
    ov = System(sc0, pk.pos, pk.species, closed=True).overlaps()[0]
    mean_overlap = float(ov.mean()) * sc0.soft.diameter     # [m]
    # the column's ~9 layers add their contacts' creep: its centre sinks by several mean
    # overlaps; the elastic column only finishes settling (the fill stops at rms 5 mm/s)
    assert drop["relax"] > 2 * mean_overlap
    assert abs(drop["elastic"]) < 0.01 * drop["relax"]


def test_a_run_says_its_law_and_whether_clogs_may_end_by_themselves():
    from dem_reference.cli import law_text
    from dem_reference.silo import Protocol
    sc = Scene()
    assert "relaxing (tau 2 s, phi 0.4)" in law_text(sc, Protocol())
    assert "release.flush_wait" in law_text(sc, Protocol())          # the hint
    assert law_text(sc.elastic(), Protocol(flush_wait=8.0)) == (
        "elastic Hertz-Mindlin contacts, a clog flushed once it has lasted 8 s")
