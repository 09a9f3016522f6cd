"""Hertz-Mindlin pair law and two-grain collisions of the DEM reference.

Checks the kernel against a slow, obvious plain-Python implementation of the
same law, the restitution and contact time of head-on collisions against the
set values and Hertz theory, conservation laws, and extreme parameters.
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from clogmodel import PairProps, Scene, SceneError, Silo, WallProps
from dem_reference.contact import (damping_beta, effective_shear, effective_youngs,
                                   hertz_contact_time)
from dem_reference.system import DEMSettings, DEMSettingsError, System, time_step_limit

BOX = Silo(width=0.1, gap=0.1, height=0.1, orifice=0.012)
V0 = 0.5  # impact speed [m/s]


def make_scene(e=None, mu=None, y_hard=None, e_wall=None, mu_wall=None, silo=BOX):
    """The paper's materials in a roomy box, with optional uniform e and mu."""
    sc = Scene(silo=silo, grains=2).elastic()   # the elastic law (LIGGGHTS')
    if y_hard is not None:
        sc = sc.replace(species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=y_hard)))
    pairs = {k: PairProps(e if e is not None else p.restitution,
                          mu if mu is not None else p.friction) for k, p in sc.pairs.items()}
    walls = {k: WallProps(mu_wall if mu_wall is not None else w.friction,
                          mu_wall if mu_wall is not None else w.bottom_friction,
                          e_wall if e_wall is not None else w.restitution)
             for k, w in sc.walls.items()}
    return sc.replace(pairs=pairs, walls=walls)


def reduced_props(sc, a, b=None):
    """(Y*, R*, m*) of species codes a, b (b None: a wall, which has the elastic
    constants of the stiffest species)."""
    A = sc.species[a]
    if b is None:
        W = max(sc.species, key=lambda s: s.youngs_modulus)
        return (effective_youngs(A.youngs_modulus, A.poisson_ratio, W.youngs_modulus,
                                 W.poisson_ratio), A.radius, A.mass)
    B = sc.species[b]
    return (effective_youngs(A.youngs_modulus, A.poisson_ratio, B.youngs_modulus,
                             B.poisson_ratio),
            A.radius * B.radius / (A.radius + B.radius), A.mass * B.mass / (A.mass + B.mass))


def damped_hertz(ystar, rstar, mstar, e, v):
    """Accurate ODE solution of the same normal law: (restitution, contact time [s])."""
    beta = damping_beta(e)

    def f(t, s):
        x, u = s
        x = max(x, 0.0)
        sq = math.sqrt(rstar * x)
        gn = -2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * ystar * sq * mstar)
        return [u, (-(4 / 3) * ystar * sq * x - gn * u) / mstar]
    ev = lambda t, s: s[0]   # noqa: E731
    ev.terminal, ev.direction = True, -1
    tc = hertz_contact_time(mstar, rstar, ystar, v)
    r = solve_ivp(f, [0, 10 * tc], [0.0, v], events=ev, rtol=1e-11, atol=1e-16 * v * tc,
                  first_step=tc * 1e-6)
    return -r.y_events[0][0][1] / v, r.t_events[0][0]


def collide(sc, a, b, v=V0, dt_safety=0.02, wall=False):
    """Head-on collision at relative speed v; returns (restitution, contact time [s], system)."""
    R = [sc.species[a].radius, sc.species[b if b is not None else a].radius]
    gap0 = 2e-5
    c = 0.05
    if wall:   # grain flying at the left side wall x = 0
        pos = [[R[0] + gap0, c, c]]
        vel = [[-v, 0, 0]]
        codes = [a]
    else:
        pos = [[c, c, c], [c + R[0] + R[1] + gap0, c, c]]
        ma, mb = sc.species[a].mass, sc.species[b].mass
        vel = [[v * mb / (ma + mb), 0, 0], [-v * ma / (ma + mb), 0, 0]]
        codes = [a, b]
    s = System(sc, pos, codes, vel=vel, gravity=0.0, settings=DEMSettings(dt_safety=dt_safety))
    t_first = t_last = None
    for k in range(200000):
        s.step(1)
        if wall:
            touching = s.P.pos[0, 0] < R[0]
        else:
            touching = s.P.pos[1, 0] - s.P.pos[0, 0] < R[0] + R[1]
        if touching and t_first is None:
            t_first = s.t
        if t_first is not None and not touching:
            t_last = s.t
            break
    assert t_last is not None, "collision did not end"
    if wall:
        e = s.P.vel[0, 0] / v
    else:
        e = (s.P.vel[1, 0] - s.P.vel[0, 0]) / v
    # first/last steps bracket contact: the step count gives the contact time to within dt
    return e, t_last - t_first, s


CASES = [(0, 0, False), (1, 1, False), (0, 1, False), (0, None, True), (1, None, True)]
IDS = ["hyd-hyd", "hf-hf", "hyd-hf", "hyd-wall", "hf-wall"]


@pytest.mark.parametrize("a,b,wall", CASES, ids=IDS)
def test_head_on_restitution_and_contact_time(a, b, wall):
    sc = make_scene()
    e_set = (sc.walls[sc.species[a].name].restitution if wall
             else sc.pair(sc.species[a].name, sc.species[b].name).restitution)
    e, tcon, s = collide(sc, a, b, wall=wall)
    assert abs(e / e_set - 1) < 0.005, (e, e_set)
    ys, rs, ms = reduced_props(sc, a, None if wall else b)
    e_ode, t_ode = damped_hertz(ys, rs, ms, e_set, V0)
    assert abs(e_ode / e_set - 1) < 1e-6      # the law itself gives e exactly
    assert abs(tcon - t_ode) <= 1.5 * s.dt + 1e-3 * t_ode
    # damping lengthens the contact relative to elastic Hertz theory, by a few %
    t_hertz = hertz_contact_time(ms, rs, ys, V0)
    assert t_hertz < t_ode < 1.25 * t_hertz


@pytest.mark.parametrize("a,b,wall", [CASES[0], CASES[3]], ids=["hyd-hyd", "hyd-wall"])
def test_elastic_contact_time_is_hertz(a, b, wall):
    sc = make_scene(e=1.0, e_wall=1.0)
    e, tcon, s = collide(sc, a, b, wall=wall)
    ys, rs, ms = reduced_props(sc, a, None if wall else b)
    assert abs(e - 1) < 1e-4
    # 2.87 is the rounded constant of the exact 2.868...
    assert abs(tcon / hertz_contact_time(ms, rs, ys, V0) - 1) < 0.003


# -- a slow, obvious implementation of the same law ---------------------------------

def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def slow_force(sc, x, v, w, R, m, codes, hist, dt, keep=None):
    """Forces and torques of grain-grain contacts, plain Python (no walls); keep(i, j):
    only the pairs it accepts (None: all)."""
    n = len(x)
    F = [np.zeros(3) for _ in range(n)]
    T = [np.zeros(3) for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            if keep is not None and not keep(i, j):
                continue
            d = x[j] - x[i]
            r = np.linalg.norm(d)
            delta = R[i] + R[j] - r
            if delta <= 0:
                hist.pop((i, j), None)
                continue
            nv = d / r
            ai, aj = r * R[i] / (R[i] + R[j]), r * R[j] / (R[i] + R[j])
            vrel = v[i] - v[j] + ai * _cross(w[i], nv) + aj * _cross(w[j], nv)
            vn = vrel @ nv
            vt = vrel - vn * nv
            A, B = sc.species[codes[i]], sc.species[codes[j]]
            pp = sc.pair(A.name, B.name)
            ys = 1 / ((1 - A.poisson_ratio ** 2) / A.youngs_modulus
                      + (1 - B.poisson_ratio ** 2) / B.youngs_modulus)
            gs = 1 / (2 * (2 - A.poisson_ratio) * (1 + A.poisson_ratio) / A.youngs_modulus
                      + 2 * (2 - B.poisson_ratio) * (1 + B.poisson_ratio) / B.youngs_modulus)
            rs = R[i] * R[j] / (R[i] + R[j])
            ms = m[i] * m[j] / (m[i] + m[j])
            beta = math.log(pp.restitution) / math.sqrt(math.log(pp.restitution) ** 2 + math.pi ** 2)
            kn = 4 / 3 * ys * math.sqrt(rs * delta)
            kt = 8 * gs * math.sqrt(rs * delta)
            gn = -2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * ys * math.sqrt(rs * delta) * ms)
            gt = -2 * math.sqrt(5 / 6) * beta * math.sqrt(kt * ms)
            fn = kn * delta + gn * vn
            xi = hist.get((i, j), np.zeros(3))
            xi = xi - (xi @ nv) * nv + vt * dt
            ft = -kt * xi - gt * vt
            if np.linalg.norm(ft) > pp.friction * abs(fn):
                ft = ft * pp.friction * abs(fn) / np.linalg.norm(ft)
                xi = -(ft + gt * vt) / kt
            hist[(i, j)] = xi
            f = -fn * nv + ft
            F[i] += f
            F[j] -= f
            T[i] += ai * _cross(nv, ft)
            T[j] += aj * _cross(nv, ft)
    return F, T


def slow_run(sc, pos, vel, omg, codes, dt, nsteps):
    x = [np.array(p, float) for p in pos]
    v = [np.array(p, float) for p in vel]
    w = [np.array(p, float) for p in omg]
    R = [sc.species[c].radius for c in codes]
    m = [sc.species[c].mass for c in codes]
    inertia = [0.4 * m[i] * R[i] ** 2 for i in range(len(x))]
    hist = {}
    F, T = slow_force(sc, x, v, w, R, m, codes, hist, 0.0)
    for _ in range(nsteps):
        for i in range(len(x)):
            v[i] = v[i] + 0.5 * dt * F[i] / m[i]
            w[i] = w[i] + 0.5 * dt * T[i] / inertia[i]
            x[i] = x[i] + dt * v[i]
        F, T = slow_force(sc, x, v, w, R, m, codes, hist, dt)
        for i in range(len(x)):
            v[i] = v[i] + 0.5 * dt * F[i] / m[i]
            w[i] = w[i] + 0.5 * dt * T[i] / inertia[i]
    return np.array(x), np.array(v), np.array(w)


@pytest.mark.parametrize("mu", [0.0, 0.4, 1.0])
def test_kernel_matches_slow_reference_oblique_frictional(mu):
    """Three grains, oblique impacts with spin, mu 0 to 1: kernel == plain Python."""
    sc = make_scene(mu=mu)
    c = 0.05
    pos = [[c, c, c], [c + 0.00601, c + 0.0025, c + 0.0004], [c - 0.0058, c - 0.002, c]]
    vel = [[0.2, 0.05, 0.0], [-0.3, 0.0, 0.02], [0.25, 0.1, -0.01]]
    omg = [[0, 0, 30.0], [5.0, 0, -10.0], [0, 8.0, 0]]
    codes = [0, 1, 0]
    s = System(sc, pos, codes, vel=vel, omega=omg, gravity=0.0,
               settings=DEMSettings(dt_safety=0.5, substeps=1))   # multirate: its own test
    n = 400
    xs, vs, ws = slow_run(sc, pos, vel, omg, codes, s.dt, n)
    s.step(n)
    scale_v = np.abs(vs).max()
    assert np.abs(s.P.pos - xs).max() < 1e-12
    assert np.abs(s.P.vel - vs).max() < 1e-9 * scale_v
    assert np.abs(s.P.omg - ws).max() < 1e-9 * np.abs(ws).max()
    # the impacts really happened; with friction they changed the spins
    assert np.abs(vs - np.array(vel)).max() > 0.05
    if mu > 0:
        assert np.abs(ws - np.array(omg)).max() > 1.0
    else:
        assert np.array_equal(ws, np.array(omg, float))


@pytest.mark.parametrize("substeps,l_tol", [(1, 1e-12), (None, 1e-10)],
                         ids=["single-rate", "multirate"])
def test_momentum_conserved_in_pair_contacts(substeps, l_tol):
    """Momentum exactly (equal and opposite pair forces, kicks of the same impulse);
    angular momentum to rounding in single rate; in multirate the hard grain's slow
    force is held while it moves over the step, so r x F is conserved to O(dt^2)
    (measured 2e-12 relative)."""
    sc = make_scene(mu=0.5)
    c = 0.05
    pos = [[c, c, c], [c + 0.00601, c + 0.003, c + 0.0004]]
    vel = [[0.4, 0.1, 0.0], [-0.3, -0.05, 0.02]]
    omg = [[0, 0, 50.0], [5.0, 0, -20.0]]
    s = System(sc, pos, [0, 1], vel=vel, omega=omg, gravity=0.0,
               settings=DEMSettings(dt_safety=0.5, substeps=substeps))
    P = s.P

    def moments():
        p = (P.mass[:, None] * P.vel).sum(0)
        L = (P.mass[:, None] * np.cross(P.pos, P.vel)).sum(0) + (P.inertia[:, None] * P.omg).sum(0)
        return p, L
    p0, L0 = moments()
    s.step(2000)
    p1, L1 = moments()
    assert np.abs(p1 - p0).max() < 1e-13
    assert np.abs(L1 - L0).max() < l_tol * np.abs(L0).max()
    assert abs(P.omg[0, 2] - 50.0) > 1.0     # friction acted


def test_energy_conserved_elastic_frictionless_many_collisions():
    """e = 1, mu = 0: a gas of grains in a box, hundreds of collisions, at the dt limit."""
    box = Silo(width=0.04, gap=0.0065, height=0.04, orifice=0.01)
    sc = make_scene(e=1.0, mu=0.0, e_wall=1.0, mu_wall=0.0, silo=box)
    sc = sc.replace(species=(sc.soft, dataclasses.replace(sc.hard, youngs_modulus=1e6)))
    rng = np.random.default_rng(1)
    xs, ys = np.meshgrid(np.arange(4) * 0.009 + 0.006, np.arange(4) * 0.009 + 0.006)
    n = xs.size
    pos = np.c_[xs.ravel(), ys.ravel(), np.full(n, 0.00325)]
    vel = np.c_[rng.normal(0, 0.2, (n, 2)), np.zeros(n)]
    codes = rng.integers(0, 2, n)
    s = System(sc, pos, codes, vel=vel, gravity=0.0, settings=DEMSettings(substeps=1))
    assert s.dt == pytest.approx(time_step_limit(sc)["limit"])
    e0 = s.kinetic_energy() + s.elastic_energy()
    worst = 0.0
    contacts = 0
    for _ in range(400):
        s.step(50)
        worst = max(worst, abs(s.kinetic_energy() + s.elastic_energy() - e0) / e0)
        contacts += len(s.contacts())
    assert contacts > 30
    print("energy error", worst, "contacts seen", contacts)
    assert worst < 1e-3, worst


def test_dt_above_limit_refused_with_the_limit_in_message():
    sc = make_scene()
    two = [[0.03, 0.05, 0.05], [0.07, 0.05, 0.05]]
    lim = time_step_limit(sc)["limit"]
    with pytest.raises(DEMSettingsError) as ei:
        System(sc, two, [0, 1], settings=DEMSettings(dt=1.01 * lim))
    assert f"{lim:.6g}" in str(ei.value) and "hf-hf" in str(ei.value)
    assert isinstance(ei.value, SceneError)
    System(sc, two, [0, 1], settings=DEMSettings(dt=lim))   # at the limit: ok
    # without hard grains only the soft species limits the step (12x larger)
    soft = time_step_limit(sc, species=[0])
    assert soft["limit"] > 10 * lim and soft["stiffest"] == "hyd-hyd"
    assert System(sc, two, [0, 0]).dt == pytest.approx(soft["limit"])
    with pytest.raises(DEMSettingsError, match=f"{soft['limit']:.6g}"):
        System(sc, two, [0, 0], settings=DEMSettings(dt=1.01 * soft["limit"]))


def test_time_step_limit_values():
    sc = make_scene()
    lim = time_step_limit(sc)
    hf = sc.hard
    g = hf.youngs_modulus / (2 * (1 + hf.poisson_ratio))
    assert lim["rayleigh"] == pytest.approx(math.pi * hf.radius * math.sqrt(hf.density / g)
                                            / (0.1631 * hf.poisson_ratio + 0.8766))
    assert lim["stiffest"] == "hf-hf"
    assert lim["limit"] == pytest.approx(min(0.2 * lim["rayleigh"], lim["contact_time"] / 20))


@pytest.mark.parametrize("e", [0.05, 0.999])
def test_extreme_restitution(e):
    sc = make_scene(e=e)
    for a, b in ((0, 0), (1, 1)):
        got, tcon, s = collide(sc, a, b)
        assert abs(got / e - 1) < 0.005, (a, b, got, e)


@pytest.mark.parametrize("ratio", [500, 5000])
def test_extreme_stiffness_ratio(ratio):
    sc = make_scene(y_hard=1e5 * ratio)
    got, tcon, s = collide(sc, 0, 1)
    assert abs(got / 0.5 - 1) < 0.005
    got, tcon, s = collide(sc, 1, 1, dt_safety=0.05)
    assert abs(got / 0.8 - 1) < 0.005


def test_restitution_at_the_dt_limit():
    """At the stable limit the stiffest contact present is resolved by ~23 steps at
    0.5 m/s: e within 1.5 % (measured hf-hf -0.47 %, hyd-hyd alone -1.07 %; the
    hyd-hyd contact in a mixed fill, at the hf-limited dt, -0.08 %)."""
    sc = make_scene()
    got, tcon, s = collide(sc, 1, 1, dt_safety=1.0)
    assert abs(got / 0.8 - 1) < 0.015
    got, tcon, s = collide(sc, 0, 0, dt_safety=1.0)
    assert abs(got / 0.5 - 1) < 0.015


def test_effective_moduli():
    assert effective_youngs(1e5, 0.45, 1e5, 0.45) == pytest.approx(1e5 / (2 * (1 - 0.45 ** 2)))
    assert effective_shear(1e5, 0.45, 1e5, 0.45) == pytest.approx(
        1e5 / (4 * (2 - 0.45) * (1 + 0.45)))
    assert damping_beta(1.0) == 0.0
