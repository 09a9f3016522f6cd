"""The half neighbour list of the DEM reference: every pair stored once, reverse
lists consistent, and the kernel (each pair force computed once, then gathered)
equal to a plain-Python loop over all pairs of a 50-grain cluster."""
import numpy as np
import pytest

from dem_reference import kernels as K
from dem_reference.system import DEMSettings, System

from test_dem_contact import make_scene, slow_force, slow_run


def cluster(n=50, seed=4, spacing=0.00595):
    """A jittered cubic lattice of touching grains in the middle of the 10 cm box."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    pos = 0.05 + spacing * (np.stack([k % 4, (k // 4) % 4, k // 16], 1) - 1.5)
    pos += rng.uniform(-2e-5, 2e-5, pos.shape)
    vel = rng.normal(0, 0.1, (n, 3))
    omg = rng.normal(0, 20.0, (n, 3))
    codes = (rng.random(n) < 0.3).astype(int)
    return pos, vel, omg, codes


def test_pairs_once_and_reverse_lists():
    pos, vel, omg, codes = cluster()
    s = System(make_scene(mu=0.5), pos, codes, vel=vel, omega=omg, gravity=0.0)
    s.step(50)
    P, NB = s.P, s.NB
    cut = P.rad[:, None] + P.rad[None, :] + s.config.skin
    d = np.linalg.norm(NB.xref[:, None] - NB.xref[None], axis=2)
    n = s.n
    slots = {}
    for i in range(n):
        fwd = NB.pj[NB.off[i]:NB.off[i + 1]]
        assert list(fwd) == list(NB.idx[i, :NB.nf[i]])
        assert set(fwd) == {j for j in range(i + 1, n) if d[i, j] < cut[i, j]}
        for p in range(NB.off[i], NB.off[i + 1]):
            slots[(i, int(NB.pj[p]))] = p
    assert len(slots) > 2 * n                  # a real cluster
    for j in range(n):
        got = [int(p) for p in NB.rl[NB.roff[j]:NB.roff[j + 1]]]
        want = [slots[(int(i), j)] for i in NB.idx[j, NB.nf[j]:NB.cnt[j]]]
        assert got == want and all(NB.pj[p] == j for p in got)
        assert set(NB.idx[j, NB.nf[j]:NB.cnt[j]]) == {i for i in range(j) if d[i, j] < cut[i, j]}


@pytest.mark.parametrize("substeps", [1, None], ids=["single-rate", "multirate"])
def test_forces_equal_plain_pairwise_sum(substeps):
    """Multirate: the slow part (P.frc) and the stiff part (P.sfrc) add up to the plain
    sum: every contact is in exactly one of them."""
    pos, vel, omg, codes = cluster()
    sc = make_scene(mu=0.5)
    s = System(sc, pos, codes, vel=vel, omega=omg, gravity=0.0,
               settings=DEMSettings(substeps=substeps))
    assert s.substeps == (1 if substeps == 1 else 8)
    R = list(s.P.rad)
    m = list(s.P.mass)
    F, T = slow_force(sc, list(pos), list(vel), list(omg), R, m, codes, {}, 0.0)
    F, T = np.array(F), np.array(T)
    assert np.abs(F).max() > 0
    assert np.abs(s.P.frc + s.P.sfrc - F).max() < 1e-9 * np.abs(F).max()
    assert np.abs(s.P.trq + s.P.strq - T).max() < 1e-9 * np.abs(T).max()
    if substeps is None:   # both parts are there: a hard-hard contact is stiff
        assert np.abs(s.P.sfrc).max() > 0.01 * np.abs(F).max()


def test_cluster_run_matches_plain_python():
    pos, vel, omg, codes = cluster()
    sc = make_scene(mu=0.5)
    s = System(sc, pos, codes, vel=vel, omega=omg, gravity=0.0,
               settings=DEMSettings(skin=2e-4, substeps=1))   # several rebuilds on the way;
    # multirate against plain Python: tests/test_dem_multirate.py
    nsteps = 60
    xs, vs, ws = slow_run(sc, pos, vel, omg, codes, s.dt, nsteps)
    s.step(nsteps)
    assert s.counters[K.C_REBUILDS] >= 1
    assert np.abs(s.P.pos - xs).max() < 1e-12
    assert np.abs(s.P.vel - vs).max() < 1e-9 * np.abs(vs).max()
    assert np.abs(s.P.omg - ws).max() < 1e-9 * np.abs(ws).max()
