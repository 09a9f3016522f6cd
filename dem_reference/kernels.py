"""The jitted loops of the DEM: forces, velocity Verlet (the multirate sub-steps:
:mod:`dem_reference.multirate`; the per-grain pieces the loops inline:
:mod:`dem_reference.pergrain`; the neighbour list: :mod:`dem_reference.neighbors`; the
state NamedTuples and codes: :mod:`dem_reference.state`; threading:
:mod:`dem_reference.threads`; the loops' entry points all re-exported here).

Kernels take NamedTuples of arrays (:class:`Particles`, :class:`Neighbors`,
:class:`Materials`) and one NamedTuple of scalars (:class:`Config`), so that
the number of distinct compiled signatures stays one per kernel. Nothing is
allocated in the step loop.

Half neighbour list: each pair (i < j) is stored once, in compressed rows by its
lower grain (``Neighbors.off``/``pj``), with its one tangential spring. A force
evaluation is two race-free parallel passes: :func:`_pair_forces` computes, per
grain, its wall and body forces and the force of each of its pairs once, into
the pair's slot of ``Neighbors.pf``; :func:`_gather` then sums, per grain, its own
slots and its reverse slots (``Neighbors.rl``, fixed at the rebuild) in a fixed
order, and in :func:`advance` also does the second half kick and the first half
kick and drift of the next step. No atomics and no thread-dependent sums: a run
gives the same bits on any thread count. The per-step checks (exits,
finiteness, displacement since the last rebuild, errors) are per-grain flags
written in the parallel passes and scanned serially in index order; the
bottom-force sums are serial too. The pair laws are the pure functions of
:mod:`dem_reference.contact`, with the species-pair factors precomputed
(``Materials.p_tab``, ``w_kn0`` .. ``w_gt0``); the kinematics of every contact (plate,
side wall, bottom block, pair, and the diagnostics) is its one
:func:`~dem_reference.contact.contact_kinematics`. The force pass is short helpers
(:mod:`dem_reference.pergrain`: the walls, the body forces, a pair slot, the kick and
drift of a grain) inlined into the parallel loop (``inline="always"``: as calls,
the NamedTuple arguments cost ~10x); every array they write is passed by a local
name, because numba 0.68 silently drops a store made through a tuple (``P.fbot[i] =``)
inside a prange body (tests/test_dem_kernels_split.py). The step kernels use numba's
``error_model="numpy"``: no zero-division checks in the loops (the only
divisor that can vanish, a zero centre distance, trips the overlap guard). In
the pair loops the grain and slot indices read from the lists are cast to
unsigned (``np.uint64``), which spares numba's negative-index wraparound on
every array access (same bits, fewer instructions).

Multirate (Config.nsub > 1, DEMSettings.substeps): the hard grains' stiff contacts
(hard-hard, hard-wall) are evaluated in nsub sub-steps inside each step of the slow
ones; see :mod:`dem_reference.multirate` and tests/test_dem_multirate.py.

Geometry (SI units, [m]): front/back plates z = 0 and z = gap, side walls x = 0
and x = width, a bottom plate y <= 0 with a slit xl < x < xr through it. The
bottom is two solid blocks {x <= xl, y <= 0} and {x >= xr, y <= 0}; the contact
point with a block is its nearest point, so a grain above the slit touches the
cylinder-like orifice edge (the line x = xl or xr, y = 0, along z), and a grain
in the slit touches its side face. With the orifice closed, block 4 is the
whole plane y = 0 and block 5 is off.
"""
from __future__ import annotations

import math
import numpy as np
from numba import njit, prange

from .contact import contact_kinematics, hertz_coefficients, normal_force, relaxing_contact
from .multirate import (_stiff_forces, _stiff_gather, _substeps, _swap_mean,  # noqa: F401
                        stiff_grains)     # (re-exported: K.stiff_grains, K._substeps)
from .neighbors import build_neighbors, hard_slots  # noqa: F401  (re-exported: K.build_neighbors)
from .pergrain import _body_force, _kick_drift_one, _pair_slot, _plates, _sides, _store_kick_drift
from .state import (A_BAR, A_BOTTOM, A_MAXOVL, C_BAD, C_EXITS, C_PARTNER,  # noqa: F401
                    C_REBUILDS, C_STATUS, C_STEPS, ESCAPED, F_EXIT, F_MOVED, F_NOT_FINITE,
                    HIST_ELASTIC, HIST_RELAX, LISTS_ADAPTIVE, LISTS_FIXED, LISTS_INDEX,
                    LISTS_NAMES, N_ACC, N_COUNTERS, N_WALLS, NB_SCRATCH,
                    NEIGHBOR_OVERFLOW, NOT_FINITE, OK, OVERLAP, P_MULTIRATE, SIDE_BITS,
                    STATUS_TEXT, Config, Exits, Materials, Neighbors, Particles)
from .threads import prefer_openmp, wait_policy  # noqa: F401  (re-exported)




@njit(cache=True, parallel=True, fastmath={"contract"}, error_model="numpy")
def _pair_forces(P, NB, M, C, hist_dt):
    """First half of a force evaluation: per grain its walls and body forces
    (into P.frc, P.trq, P.fbot, P.fbar), and the force of each of its forward
    pairs, evaluated once, into its slot of NB.pf (zeros if not touching). Advances
    the springs by hist_dt [s] (0: evaluate only). Reads nothing another grain
    writes."""
    n = P.pos.shape[0]
    pos = P.pos
    vel = P.vel
    omg = P.omg
    frc = P.frc
    trq = P.trq
    alive = P.alive
    fbot = P.fbot
    fbar = P.fbar
    wmask = P.wmask
    whist = P.whist
    err = P.err
    partner = P.partner
    off = NB.off
    pf = NB.pf
    hist = NB.hist
    # Every array written in the loop, by the helpers too (inlined into it), is passed
    # by a local name: numba 0.68 drops a store P.x[i] = v (through the tuple) made in
    # a prange body (tests/test_dem_kernels_split.py)
    for i in prange(n):
        fbot[i] = 0.0
        fbar[i] = 0.0
        if alive[i] == 0:
            for a in range(3):
                frc[i, a] = 0.0
                trq[i, a] = 0.0
            for p in range(off[i], off[i + 1]):
                for a in range(8):
                    pf[p, a] = 0.0
            continue
        si = P.spc[i]
        # multirate: a hard grain's walls and hard partners are stiff contacts, evaluated
        # in the sub-steps (_stiff_forces), not here
        stiff = C.nsub > 1 and si == C.hard_code
        if stiff:
            fx = 0.0
            fy = 0.0
            fz = 0.0
            tx = 0.0
            ty = 0.0
            tz = 0.0
        else:
            fx, fy, fz, tx, ty, tz, wm = _plates(P, M, C, whist, err, partner, i, wmask[i],
                                                 hist_dt)
            fx, fy, fz, tx, ty, tz, wm = _sides(P, M, C, whist, err, partner, fbot, fbar, i,
                                                wm, hist_dt, fx, fy, fz, tx, ty, tz)
            wmask[i] = wm
        fx, fy, fz = _body_force(P, C, i, fx, fy, fz)
        frc[i, 0] = fx
        frc[i, 1] = fy
        frc[i, 2] = fz
        trq[i, 0] = tx
        trq[i, 1] = ty
        trq[i, 2] = tz
        # forward pairs (i < j): force on i, torques on both, once per pair
        xi = (pos[i, 0], pos[i, 1], pos[i, 2])
        vi = (vel[i, 0], vel[i, 1], vel[i, 2])
        wi = (omg[i, 0], omg[i, 1], omg[i, 2])
        ri = P.rad[i]
        for k in range(np.uint64(off[i]), np.uint64(off[i + 1])):
            if stiff and P.spc[np.uint64(NB.pj[k])] == C.hard_code:
                for a in range(8):
                    pf[k, a] = 0.0
                continue
            _pair_slot(P, NB, M, C, hist, pf, err, partner, i, ri, si, k, xi, vi, wi,
                       hist_dt)


@njit(cache=True, inline="always")
def _gather_one(i, NB):
    """Pair force and torque on grain i: its own pair slots, then its reverse
    ones, in list order. Inlined into the parallel loop: as a call, passing the
    NamedTuple cost the whole multirate step 1.4x (bench/bench_dem_ab.py, 2026-12-25)."""
    pf = NB.pf
    rl = NB.rl
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for p in range(np.uint64(NB.off[i]), np.uint64(NB.off[i + 1])):
        a = pf[p, 6]
        fx += pf[p, 0]
        fy += pf[p, 1]
        fz += pf[p, 2]
        tx += a * pf[p, 3]
        ty += a * pf[p, 4]
        tz += a * pf[p, 5]
    for r in range(np.uint64(NB.roff[i]), np.uint64(NB.roff[i + 1])):
        p = rl[r]
        if p < 0:
            continue
        q = np.uint64(p)
        a = pf[q, 7]
        fx -= pf[q, 0]
        fy -= pf[q, 1]
        fz -= pf[q, 2]
        tx += a * pf[q, 3]
        ty += a * pf[q, 4]
        tz += a * pf[q, 5]
    return fx, fy, fz, tx, ty, tz


@njit(cache=True, parallel=True, error_model="numpy")
def _gather(P, NB, C, mode, t):
    """Second half of a force evaluation, per grain: sums its pair slots into
    P.frc, P.trq. mode 0: nothing else; mode 1: also the second half kick of the
    step that ends at t [s] (and P.moved); mode 2: also the first half kick and the
    drift of the next step, with NB.flag set (F_* bits) for the serial scan."""
    n = P.pos.shape[0]
    pos = P.pos
    vel = P.vel
    omg = P.omg
    frc = P.frc
    trq = P.trq
    mass = P.mass
    inertia = P.inertia
    alive = P.alive
    moved = P.moved
    flag = NB.flag
    xref = NB.xref
    margin2 = NB.margin2
    hdt = 0.5 * C.dt
    v_moving2 = C.v_moving * C.v_moving
    for i in prange(n):
        flag[i] = 0
        if alive[i] == 0:
            continue
        fx, fy, fz, tx, ty, tz = _gather_one(i, NB)
        fx += frc[i, 0]
        fy += frc[i, 1]
        fz += frc[i, 2]
        tx += trq[i, 0]
        ty += trq[i, 1]
        tz += trq[i, 2]
        frc[i, 0] = fx
        frc[i, 1] = fy
        frc[i, 2] = fz
        trq[i, 0] = tx
        trq[i, 1] = ty
        trq[i, 2] = tz
        if mode == 0:
            continue
        # second half kick (the same arithmetic as the first)
        im = 1.0 / mass[i]
        ii = 1.0 / inertia[i]
        v0 = vel[i, 0] + hdt * fx * im
        v1 = vel[i, 1] + hdt * fy * im
        v2 = vel[i, 2] + hdt * fz * im
        w0 = omg[i, 0] + hdt * tx * ii
        w1 = omg[i, 1] + hdt * ty * ii
        w2 = omg[i, 2] + hdt * tz * ii
        if v0 * v0 + v1 * v1 + v2 * v2 > v_moving2:
            moved[i] = t
        if mode == 2 and not (C.nsub > 1 and P.spc[i] == C.hard_code):
            # first half kick and drift of the next step
            x0, x1, x2, v0, v1, v2, w0, w1, w2 = _kick_drift_one(
                pos[i, 0], pos[i, 1], pos[i, 2], v0, v1, v2, w0, w1, w2,
                fx, fy, fz, tx, ty, tz, im, ii, C.dt)
            _store_kick_drift(pos, vel, omg, flag, xref, margin2, C, i, x0, x1, x2, v0, v1,
                              v2, w0, w1, w2)
        else:
            vel[i, 0] = v0
            vel[i, 1] = v1
            vel[i, 2] = v2
            omg[i, 0] = w0
            omg[i, 1] = w1
            omg[i, 2] = w2


@njit(cache=True, parallel=True, error_model="numpy")
def _kick_drift(P, NB, C):
    """First half kick and drift of a step, with NB.flag (as in :func:`_gather`)."""
    n = P.pos.shape[0]
    pos = P.pos
    vel = P.vel
    omg = P.omg
    frc = P.frc
    trq = P.trq
    mass = P.mass
    inertia = P.inertia
    alive = P.alive
    flag = NB.flag
    xref = NB.xref
    margin2 = NB.margin2
    dt = C.dt
    for i in prange(n):
        flag[i] = 0
        if alive[i] == 0:
            continue
        if C.nsub > 1 and P.spc[i] == C.hard_code:
            continue     # multirate: a hard grain moves in the sub-steps
        x0, x1, x2, v0, v1, v2, w0, w1, w2 = _kick_drift_one(
            pos[i, 0], pos[i, 1], pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2],
            omg[i, 0], omg[i, 1], omg[i, 2], frc[i, 0], frc[i, 1], frc[i, 2],
            trq[i, 0], trq[i, 1], trq[i, 2], 1.0 / mass[i], 1.0 / inertia[i], dt)
        _store_kick_drift(pos, vel, omg, flag, xref, margin2, C, i, x0, x1, x2, v0, v1,
                          v2, w0, w1, w2)


@njit(cache=True)
def compute_forces(P, NB, M, C, hist_dt, t):
    """Forces and torques on every grain at the current positions and velocities.

    hist_dt: time step used to advance the tangential springs [s] (0 to evaluate
    without changing them). Writes P.frc, P.trq, P.fbot, P.fbar, P.err, NB.pf and
    the springs; multirate (C.nsub > 1) the stiff part into P.sfrc, P.strq, P.sfbot,
    P.sfbar (the total force is P.frc + P.sfrc)."""
    _pair_forces(P, NB, M, C, hist_dt)
    _gather(P, NB, C, 0, t)
    ids = stiff_grains(P, C)
    if ids.shape[0] > 0:
        _stiff_forces(P, NB, M, C, ids, hist_dt)
        _stiff_gather(P, NB, C, ids, 0, 0.0)


@njit(cache=True)
def _record_exit(P, C, E, counters, i, t):
    """Grain i left at time t [s]: append it to E (time, id, vertical velocity [m/s],
    hard grains within C.near_radius above the orifice centre then) and take it out."""
    n = P.pos.shape[0]
    pos = P.pos
    alive = P.alive
    spc = P.spc
    xc = 0.5 * (C.xl + C.xr)
    r2n = C.near_radius * C.near_radius
    k = counters[C_EXITS]
    E.t[k] = t
    E.id[k] = i
    E.vy[k] = P.vel[i, 1]
    near = 0
    for j in range(n):
        if alive[j] == 1 and j != i and spc[j] == C.hard_code:
            ex = pos[j, 0] - xc
            ey = pos[j, 1]
            if ey > 0.0 and ex * ex + ey * ey < r2n:
                near += 1
    E.near[k] = near
    counters[C_EXITS] = k + 1
    alive[i] = 0


@njit(cache=True)
def _bottom_scan(P):
    """Serial scan after the pair pass: (first grain with an error or -1, bottom force
    [N], bar force [N]), summed in index order. Adding a zero changes no sum (the sums
    never hold -0.0): only grains on the bottom, or with an error, do anything."""
    err = P.err
    fbot = P.fbot
    fbar = P.fbar
    bad = -1
    fb = 0.0
    fba = 0.0
    for i in range(P.pos.shape[0]):
        if err[i] != 0 or fbot[i] != 0.0 or fbar[i] != 0.0:
            if err[i] != 0 and bad < 0:
                bad = i
            fb += fbot[i]
            fba += fbar[i]
    return bad, fb, fba


@njit(cache=True)
def advance(P, NB, M, C, nsteps, t0, k0, E, counters, acc):
    """Advance nsteps velocity-Verlet steps of C.dt: step s (from 0) ends at
    t0 + (k0 + s + 1) dt [s] (k0: steps already done since t0).

    P.frc/P.trq must hold the forces of the current state (see
    :func:`compute_forces` with hist_dt = 0). Exits (centre below C.y_exit) are
    appended to E (:class:`Exits`: time [s], grain, hard grains within near_radius
    above the orifice centre when it left, vertical velocity [m/s]) at
    counters[C_EXITS] and removed. Stops at
    the first error: counters[C_STATUS] != 0, counters[C_BAD] the grain.
    acc[A_BAR], acc[A_BOTTOM] accumulate the impulses [N s] on the bar and the
    whole bottom, acc[A_MAXOVL] nothing (reserved). Returns the steps done.

    Two parallel regions per step: the pair/wall forces, then the gather with the
    second half kick fused with the first half kick and drift of the next step;
    between them cheap serial scans of per-grain flags (exits, finiteness,
    rebuild, errors) and the bottom-force sums, in index order. Multirate
    (C.nsub > 1, both species present): each step starts with the hard grains'
    sub-steps (:func:`_substeps`), and the pass above evaluates only the slow contacts
    (P.frc, P.trq); P.sfrc, P.strq hold the stiff ones (the section "multirate")."""
    n = P.pos.shape[0]
    err = P.err
    flag = NB.flag
    dt = C.dt
    if nsteps <= 0:
        return 0
    ids = stiff_grains(P, C)   # multirate: the hard grains; single rate: none
    _kick_drift(P, NB, C)
    for s in range(nsteps):
        t = t0 + (k0 + s + 1) * dt
        if ids.shape[0] > 0 and _substeps(P, NB, M, C, ids, counters, acc) != 0:
            return s
        # exits, finiteness, displacement since the last build (flags of the drift)
        rebuild = False
        for i in range(n):
            f = flag[i]
            if f == 0:
                continue
            if f == F_NOT_FINITE:
                counters[C_STATUS] = NOT_FINITE
                counters[C_BAD] = i
                counters[C_PARTNER] = -1
                return s
            if f == F_EXIT:
                _record_exit(P, C, E, counters, i, t)
            else:
                rebuild = True
        if rebuild:
            bad = build_neighbors(P, NB, C)
            counters[C_REBUILDS] += 1
            if bad >= 0:
                counters[C_STATUS] = NEIGHBOR_OVERFLOW
                counters[C_BAD] = bad
                counters[C_PARTNER] = -1
                return s
        if ids.shape[0] > 0:
            _swap_mean(P, ids)      # the slow forces see the hard grains' mean motion
        _pair_forces(P, NB, M, C, dt)
        if ids.shape[0] > 0:
            _swap_mean(P, ids)
        bad, fb, fba = _bottom_scan(P)
        last = bad >= 0 or s == nsteps - 1
        _gather(P, NB, C, 1 if last else 2, t)
        if bad >= 0:
            counters[C_STATUS] = err[bad]
            counters[C_BAD] = bad
            counters[C_PARTNER] = P.partner[bad]
            return s + 1
        acc[A_BAR] += fba * dt
        acc[A_BOTTOM] += fb * dt
        counters[C_STEPS] += 1
    return nsteps


@njit(cache=True)
def contact_forces(P, NB, M):
    """Diagnostic: every grain-grain contact with its stored spring, evaluated at
    the current state without changing anything. Returns (pairs (n, 2) int64,
    vals (n, 4): normal force [N], |tangential force| before the cap [N],
    friction mu [-], overlap [m]). Tangential force = -kt xi - gamma_t v_t, with the
    spring xi carried into the current tangent plane (contact.contact_kinematics with
    no advance, as the force loop does); a relaxing contact's forces are its relaxed
    ones (contact.relaxing_contact without advance, the cap left out)."""
    n = P.pos.shape[0]
    total = NB.off[n]
    pairs = np.empty((total, 2), np.int64)
    vals = np.empty((total, 4))
    pos = P.pos
    vel = P.vel
    omg = P.omg
    rad = P.rad
    c = 0
    for i in range(n):
        if P.alive[i] == 0:
            continue
        for k in range(NB.off[i], NB.off[i + 1]):
            j = NB.pj[k]
            if P.alive[j] == 0:
                continue
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2]
            rsum = rad[i] + rad[j]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= rsum * rsum:
                continue
            r = math.sqrt(r2)
            delta = rsum - r
            nx = dx / r
            ny = dy / r
            nz = dz / r
            ap = r * rad[i] / rsum
            aq = r * rad[j] / rsum
            vapp, vt0, vt1, vt2, x0, x1, x2 = contact_kinematics(
                vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], vel[i, 2] - vel[j, 2],
                ap * omg[i, 0] + aq * omg[j, 0], ap * omg[i, 1] + aq * omg[j, 1],
                ap * omg[i, 2] + aq * omg[j, 2], 1.0, nx, ny, nz,
                NB.hist[k, 0], NB.hist[k, 1], NB.hist[k, 2], 0.0)
            si = P.spc[i]
            sj = P.spc[j]
            rstar = rad[i] * rad[j] / rsum
            mstar = P.mass[i] * P.mass[j] / (P.mass[i] + P.mass[j])
            kn, kt, gn, gt = hertz_coefficients(M.p_ystar[si, sj], M.p_gstar[si, sj], rstar,
                                                mstar, M.p_beta[si, sj], delta)
            vrow = M.p_vis[si, sj]
            if NB.hist.shape[1] > HIST_ELASTIC and vrow[0] + vrow[1] > 0.0:
                # the relaxing law, evaluated without advance (decay 1)
                fn, f0, f1, f2, x0, x1, x2, _r, _z0, _z1, _z2 = relaxing_contact(
                    kn, kt, gn, gt, math.inf, delta, vapp, vt0, vt1, vt2, x0, x1, x2,
                    nx, ny, nz, NB.hist[k, 3], NB.hist[k, 4], NB.hist[k, 5], NB.hist[k, 6],
                    vrow[0], vrow[1], 1.0)
            else:
                fn = normal_force(kn, gn, delta, vapp)
                f0 = -kt * x0 - gt * vt0
                f1 = -kt * x1 - gt * vt1
                f2 = -kt * x2 - gt * vt2
            pairs[c, 0] = i
            pairs[c, 1] = j
            vals[c, 0] = fn
            vals[c, 1] = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            vals[c, 2] = M.p_mu[si, sj]
            vals[c, 3] = delta
            c += 1
    return pairs[:c], vals[:c]


# numba checks a cached kernel against its own file only: one edit of a law or of a
# per-grain piece in the modules the loops call must recompile the loops too
def _drop_stale_caches():
    import sys
    from pathlib import Path

    from clogmodel.jitcache import invalidate_stale
    here = Path(__file__).parent
    invalidate_stale(sys.modules[__name__], [here / f"{m}.py" for m in JIT_MODULES],
                     "dem_reference")


# the DEM's modules whose code the kernels compile (their functions and constants)
JIT_MODULES = ("state", "contact", "pergrain", "neighbors", "multirate", "kernels")
_drop_stale_caches()
