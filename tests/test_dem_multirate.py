"""Multirate time steps (DEMSettings.substeps; kernels ``_substeps``): the hard grains'
stiff contacts (hard-hard, hard-wall) in sub-steps inside the step of the slow ones.

The step policy; the kernel against a plain-Python version of the scheme; head-on
collisions against single rate; energy of an elastic gas; a settled silo that comes to
rest as in single rate (the hard grains' mean velocity seen by the slow contacts).
Bits at any thread count and across a checkpoint: tests/test_dem_resume.py and
tests/test_dem_threading.py run the default scene (10 % hard), which is multirate.
"""
import math

import numpy as np
import pytest

from clogmodel import Scene, SceneError, Silo
from dem_reference.system import (DEMSettings, DEMSettingsError, System, resolve_steps,
                                  slow_step_limit, time_step_limit)
from test_dem_contact import V0, make_scene, slow_force


# -- the step policy -----------------------------------------------------------------

def test_policy_on_the_paper_materials():
    sc = Scene()
    fine = time_step_limit(sc)
    slow = slow_step_limit(sc)
    assert fine["stiffest"] == "hf-hf" and slow["stiffest"] == "hyd-hf"
    dt, k = resolve_steps(sc, DEMSettings())
    assert k == math.floor(slow["limit"] / fine["limit"]) == 8
    assert dt == pytest.approx(k * fine["limit"]) and dt <= slow["limit"]
    # one species: nothing to sub-step
    assert resolve_steps(sc, DEMSettings(), [0]) == (time_step_limit(sc, species=[0])["limit"], 1)
    assert resolve_steps(sc, DEMSettings(), [1]) == (fine["limit"], 1)
    assert resolve_steps(sc, DEMSettings(substeps=1)) == (fine["limit"], 1)
    assert resolve_steps(sc, DEMSettings(substeps=3)) == (pytest.approx(3 * fine["limit"]), 3)


def test_policy_refusals_are_one_line_with_the_limit():
    sc = Scene()
    slow = slow_step_limit(sc)
    with pytest.raises(DEMSettingsError) as ei:
        resolve_steps(sc, DEMSettings(substeps=9))
    msg = str(ei.value)
    assert f"{slow['limit']:.6g}" in msg and "at most 8" in msg and "\n" not in msg
    assert isinstance(ei.value, SceneError)
    with pytest.raises(DEMSettingsError, match="one species"):
        resolve_steps(sc, DEMSettings(substeps=2), [0])
    for bad in (0, -1, 2.5, True, 1001):
        with pytest.raises(DEMSettingsError, match="dem.substeps"):
            DEMSettings(substeps=bad)


def test_system_runs_multirate_by_default_when_both_species_are_present():
    sc = make_scene()
    s = System(sc, [[0.03, 0.05, 0.05], [0.07, 0.05, 0.05]], [0, 1])
    assert s.substeps == s.config.nsub == 8
    assert System(sc, [[0.03, 0.05, 0.05], [0.07, 0.05, 0.05]], [1, 1]).substeps == 1


# -- the kernel against plain Python ---------------------------------------------------

def multirate_reference(sc, pos, vel, omg, codes, dt, k, nsteps):
    """The scheme in plain Python (no walls): soft grains velocity Verlet of dt; hard
    grains k sub-steps of dt / k under their hard-hard forces plus the slow force held
    from the step's start, then the closing kick dt/2 (F(t + dt) - F(t)) / m, the slow
    forces seeing the hard grains' mean drift velocity over the sub-steps. Returns
    (x, v, w, slow contacts seen, stiff contacts seen)."""
    x = [np.array(p, float) for p in pos]
    v = [np.array(p, float) for p in vel]
    w = [np.array(p, float) for p in omg]
    n = len(x)
    R = [sc.species[c].radius for c in codes]
    m = [sc.species[c].mass for c in codes]
    inertia = [0.4 * m[i] * R[i] ** 2 for i in range(n)]
    hard = [i for i in range(n) if codes[i] == 1]
    stiff = lambda i, j: codes[i] == 1 and codes[j] == 1   # noqa: E731
    slow = lambda i, j: not stiff(i, j)                     # noqa: E731
    hist = {}
    seen = [0, 0]

    def forces(which, vv, ww, hdt):
        F, T = slow_force(sc, x, vv, ww, R, m, codes, hist, hdt, keep=which)
        return F, T

    Fs, Ts = forces(slow, v, w, 0.0)
    Ff, Tf = forces(stiff, v, w, 0.0)
    h = dt / k
    for _ in range(nsteps):
        for i in range(n):
            if codes[i] == 0:
                v[i] = v[i] + 0.5 * dt * Fs[i] / m[i]
                w[i] = w[i] + 0.5 * dt * Ts[i] / inertia[i]
                x[i] = x[i] + dt * v[i]
        vm = {i: np.zeros(3) for i in hard}
        wm = {i: np.zeros(3) for i in hard}
        for _sub in range(k):
            for i in hard:
                v[i] = v[i] + 0.5 * h * (Ff[i] + Fs[i]) / m[i]
                w[i] = w[i] + 0.5 * h * (Tf[i] + Ts[i]) / inertia[i]
                x[i] = x[i] + h * v[i]
                vm[i] += v[i]
                wm[i] += w[i]
            Ff, Tf = forces(stiff, v, w, h)
            seen[1] += any(np.any(f != 0) for f in Ff)
            for i in hard:
                v[i] = v[i] + 0.5 * h * (Ff[i] + Fs[i]) / m[i]
                w[i] = w[i] + 0.5 * h * (Tf[i] + Ts[i]) / inertia[i]
        for i in hard:
            v[i] = v[i] - 0.5 * dt * Fs[i] / m[i]
            w[i] = w[i] - 0.5 * dt * Ts[i] / inertia[i]
        vs = [vm[i] / k if i in vm else v[i] for i in range(n)]
        ws = [wm[i] / k if i in wm else w[i] for i in range(n)]
        Fs, Ts = forces(slow, vs, ws, dt)
        seen[0] += any(np.any(f != 0) for f in Fs)
        for i in range(n):
            v[i] = v[i] + 0.5 * dt * Fs[i] / m[i]
            w[i] = w[i] + 0.5 * dt * Ts[i] / inertia[i]
    return np.array(x), np.array(v), np.array(w), seen[0], seen[1]


@pytest.mark.parametrize("mu", [0.0, 0.4])
def test_kernel_matches_plain_python_scheme(mu):
    """Two hard and two soft grains, oblique impacts with spin (hard-hard, hyd-hf and
    hyd-hyd contacts), 4 sub-steps: kernel == plain Python to rounding."""
    sc = make_scene(mu=mu)
    c = 0.05
    pos = [[c, c, c], [c + 0.00602, c + 0.0025, c + 0.0004], [c - 0.0059, c - 0.002, c],
           [c + 0.0006, c + 0.0062, c + 0.0003]]
    vel = [[0.2, 0.05, 0.0], [-0.3, 0.0, 0.02], [0.25, 0.1, -0.01], [0.0, -0.2, 0.0]]
    omg = [[0, 0, 30.0], [5.0, 0, -10.0], [0, 8.0, 0], [0, 0, -20.0]]
    codes = [1, 1, 0, 0]
    s = System(sc, pos, codes, vel=vel, omega=omg, gravity=0.0,
               settings=DEMSettings(dt_safety=0.5, substeps=4))
    assert s.substeps == 4
    n = 120
    xs, vs, ws, slow_seen, stiff_seen = multirate_reference(sc, pos, vel, omg, codes, s.dt, 4, n)
    assert slow_seen > 10 and stiff_seen > 10      # both kinds of contact were exercised
    s.step(n)
    assert np.abs(s.P.pos - xs).max() < 1e-12
    assert np.abs(s.P.vel - vs).max() < 1e-9 * np.abs(vs).max()
    assert np.abs(s.P.omg - ws).max() < 1e-9 * np.abs(ws).max()


# -- collisions ------------------------------------------------------------------------

def collide(sc, a, b, substeps, gap0, wall=False, v=V0):
    """Head-on collision at speed v in a system with both species (a resting grain of
    the other species far away), gravity off. Returns (restitution, contact time [s],
    sub-steps): the contact's start and end from the free flight before and after it,
    so the contact time is resolved below the step."""
    sp = sc.species
    R = [sp[a].radius, sp[b if b is not None else a].radius]
    c = 0.05
    if wall:
        pos, vel, codes = [[R[0] + gap0, c, c]], [[-v, 0, 0]], [a]
    else:
        ma, mb = sp[a].mass, sp[b].mass
        pos = [[c, c, c], [c + R[0] + R[1] + gap0, c, c]]
        vel = [[v * mb / (ma + mb), 0, 0], [-v * ma / (ma + mb), 0, 0]]
        codes = [a, b]
    other = 1 - a if (wall or a == b) else a
    pos.append([0.09, 0.09, c])
    vel.append([0, 0, 0])
    codes.append(other)
    s = System(sc, pos, codes, vel=vel, gravity=0.0, settings=DEMSettings(substeps=substeps))

    def gap():
        return s.P.pos[0, 0] - R[0] if wall else s.P.pos[1, 0] - s.P.pos[0, 0] - R[0] - R[1]

    def rel():
        return s.P.vel[0, 0] if wall else s.P.vel[1, 0] - s.P.vel[0, 0]
    g0, t0, r0 = gap(), s.t, rel()
    t_in = None
    for _ in range(100000):
        s.step(1)
        g = gap()
        if g < 0 and t_in is None:
            t_in = t0 + g0 / -r0
        if t_in is not None and g > 0:
            return rel() / v if wall else rel() / v, s.t - g / rel() - t_in, s.substeps
        g0, t0, r0 = g, s.t, rel()
    raise AssertionError("the collision did not end")


SOFT_CASES = {"hyd-hyd": (0, 0, False), "hyd-hf": (0, 1, False), "hyd-wall": (0, None, True)}
PHASES = (1.0e-4, 1.4e-4, 1.8e-4, 2.2e-4, 2.6e-4)   # where in a step the contact begins


@pytest.mark.parametrize("name", list(SOFT_CASES))
def test_soft_contacts_restitution_and_contact_time(name):
    """The slow contacts, over five impact phases: at the default step (8 sub-steps)
    the mean e within 1 % of the set value (measured -0.5 to -0.7 %, single contacts
    spread +-0.8 %: a pure hydrogel scene at its own limit gives -1.1 %), at 4
    sub-steps within 0.5 % (-0.3 to -0.45 %); contact time within 2 % of single rate
    (measured -0.7 to -0.9 % at 8)."""
    a, b, wall = SOFT_CASES[name]
    sc = make_scene()
    e_set = (sc.walls[sc.species[a].name].restitution if wall
             else sc.pair(sc.species[a].name, sc.species[b].name).restitution)
    e1, t1, k1 = collide(sc, a, b, 1, PHASES[0], wall)
    assert k1 == 1
    for substeps, tol in ((None, 0.01), (4, 0.005)):
        runs = [collide(sc, a, b, substeps, g, wall) for g in PHASES]
        assert runs[0][2] == (8 if substeps is None else 4)
        e = np.mean([r[0] for r in runs])
        assert abs(e / e_set - 1) < tol, (substeps, e)
        for r in runs:
            assert abs(r[1] / t1 - 1) < 0.02, (substeps, r[1], t1)


@pytest.mark.parametrize("a,wall", [(1, False), (1, True)], ids=["hf-hf", "hf-wall"])
def test_stiff_contacts_are_single_rate_exactly(a, wall):
    """A collision of stiff contacts only: the sub-steps are single rate's steps."""
    sc = make_scene()
    e1, t1, _ = collide(sc, a, None if wall else a, 1, 1.3e-4, wall)
    e8, t8, k = collide(sc, a, None if wall else a, None, 1.3e-4, wall)
    assert k == 8
    assert e8 == pytest.approx(e1, rel=1e-12)
    assert t8 == pytest.approx(t1, rel=1e-9)


# -- energy and rest -------------------------------------------------------------------

def test_energy_of_an_elastic_gas_over_ten_thousand_steps():
    """e = 1, mu = 0, a mixed gas in a closed box (grain pairs of every kind and the
    walls), 1e4 multirate steps: the energy error stays below the bound single rate's
    test uses (1e-3) and shows no drift."""
    box = Silo(width=0.04, gap=0.0065, height=0.04, orifice=0.01)
    sc = make_scene(e=1.0, mu=0.0, e_wall=1.0, mu_wall=0.0, silo=box)
    rng = np.random.default_rng(1)
    xs, ys = np.meshgrid(np.arange(4) * 0.009 + 0.006, np.arange(4) * 0.009 + 0.006)
    n = xs.size
    pos = np.c_[xs.ravel(), ys.ravel(), np.full(n, 0.00325)]
    vel = np.c_[rng.normal(0, 0.2, (n, 2)), np.zeros(n)]
    codes = np.r_[np.ones(4, int), np.zeros(n - 4, int)]
    s = System(sc, pos, codes, vel=vel, gravity=0.0)
    assert s.substeps == 8
    e0 = s.kinetic_energy() + s.elastic_energy()
    errs = []
    for _ in range(100):
        s.step(100)
        errs.append((s.kinetic_energy() + s.elastic_energy() - e0) / e0)
    errs = np.abs(errs)
    print("worst energy error", errs.max())
    assert errs.max() < 1e-3
    assert np.median(errs[-20:]) < 3 * np.median(errs[:20]) + 1e-6   # no drift


@pytest.fixture(scope="module")
def settled():
    from dem_reference.silo import fill
    sc = Scene(silo=Silo(width=0.05, orifice=0.013), grains=200, x_hf=0.2).elastic()   # at rest: the elastic law (a relaxing bed creeps)
    return sc, fill(sc, 2, DEMSettings(substeps=1))


def test_settled_silo_comes_to_rest_as_in_single_rate(settled):
    """A poured 200-grain silo, 20 % hard, orifice closed, 0.4 s: multirate comes to rest
    like single rate (kinetic energy, bottom force, largest overlap). Without the mean
    velocity of the hard grains in the slow forces it kept spinning soft grains."""
    sc, pk = settled
    out = {}
    for k in (1, None):
        s = System(sc, pk.pos, pk.species, vel=pk.vel, omega=pk.omega, closed=True,
                   settings=DEMSettings(substeps=k))
        s.run_for(0.4)
        s.acc[:] = 0
        steps = int(round(0.01 / s.dt))
        s.step(steps)
        out[k] = (s.kinetic_energy(), s.acc[1] / (steps * s.dt), s.max_overlap()[0],
                  np.abs(s.P.omg).max())
    weight = sum(sc.species[c].mass for c in pk.species) * sc.silo.gravity
    (ke1, fb1, ov1, w1), (ke8, fb8, ov8, w8) = out[1], out[None]
    print(out)
    # still creeping in both (1.65e-9 J, 2.8 rad/s at most), by the same amounts
    assert ke8 < 1.2 * ke1 + 1e-12 and w8 < 1.2 * w1 + 1e-3
    assert fb8 == pytest.approx(fb1, rel=2e-3) and fb1 == pytest.approx(weight, rel=0.05)
    assert ov8 == pytest.approx(ov1, rel=2e-3)


@pytest.mark.slow
def test_silo_statistics_agree_with_single_rate_on_the_same_packings(tmp_path):
    """Eight shipped single-rate mixture records (paper/dem_data) made again multirate
    from the same fills: the paired differences of the avalanche flow rate and the bar
    pressure pass the Wilcoxon signed-rank test at 1 % (size 1 %; with eight runs it
    detects systematic shifts above ~13 %, the full comparison of 29 runs,
    dem_reference/data/multirate_vs_single.py, above ~5 %). About 2 minutes."""
    from pathlib import Path

    from clogmodel import load_record
    path = Path(__file__).parents[1] / "dem_reference" / "data" / "multirate_vs_single.py"
    from script_loader import load_script
    mvs = load_script(path, "mvs")
    runs = [r for r in mvs._make_dem_data().runs() if r[1] > 0 and r[4] <= 3.0][:8]
    single, multi = [], []
    for r in runs:
        mvs.remake((r, tmp_path))
        single.append(mvs.observables(load_record(mvs.DATA / r[0])))
        multi.append(mvs.observables(load_record(tmp_path / r[0])))
        assert load_record(tmp_path / r[0]).meta["params"]["dem"]["substeps"] == 8
    for k in ("flow_rate", "pressure"):
        res = mvs.paired([s[k] for s in single], [m[k] for m in multi])
        print(k, res)
        assert res["wilcoxon_p"] > 0.01, (k, res)
