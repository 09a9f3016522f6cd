"""The jitted loops of the DEM: forces, velocity Verlet, multirate sub-steps (the
neighbour list: :mod:`dem_reference.neighbors`; the state NamedTuples and codes:
:mod:`dem_reference.state`; threading: :mod:`dem_reference.threads`; all re-exported
here).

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
(:func:`_plates`, :func:`_sides`, :func:`_wall_force`, :func:`_body_force`,
:func:`_pair_slot`) inlined into the parallel loop (``inline="always"``: as calls,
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
ones; see the section "multirate" below and tests/test_dem_multirate.py.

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

from .contact import (contact_kinematics, hertz_coefficients, hertz_scaled, normal_force,
                      relax_decay, relaxing_contact, tangential_force)
from .neighbors import build_neighbors, hard_slots  # noqa: F401  (re-exported: K.build_neighbors)
from .state import (A_BAR, A_BOTTOM, A_MAXOVL, C_BAD, C_EXITS, C_PARTNER,  # noqa: F401
                    C_REBUILDS, C_STATUS, C_STEPS, ESCAPED, F_EXIT, F_MOVED, F_NOT_FINITE,
                    HIST_ELASTIC, HIST_RELAX, N_ACC, N_COUNTERS, N_WALLS, NB_SCRATCH,
                    NEIGHBOR_OVERFLOW, NOT_FINITE, OK, OVERLAP, P_MULTIRATE, SIDE_BITS,
                    STATUS_TEXT, Config, Exits, Materials, Neighbors, Particles)
from .threads import prefer_openmp, wait_policy  # noqa: F401  (re-exported)




@njit(cache=True)
def _wall_point(w, x, y, z, width, gap, closed, xl, xr):
    """Nearest point of wall w to (x, y, z); ok = False if the wall is off,
    inside = True if the centre is inside the solid."""
    if w == 0:
        return x, y, 0.0, True, z < 0.0
    if w == 1:
        return x, y, gap, True, z > gap
    if w == 2:
        return 0.0, y, z, True, x < 0.0
    if w == 3:
        return width, y, z, True, x > width
    if closed == 1:
        if w == 4:
            return x, 0.0, z, True, y < 0.0
        return x, y, z, False, False
    if w == 4:
        return min(x, xl), min(y, 0.0), z, True, (x <= xl and y <= 0.0)
    return max(x, xr), min(y, 0.0), z, True, (x >= xr and y <= 0.0)


@njit(cache=True, inline="always")
def _zero_spring(whist, i, w):
    """Forget the memory of grain i's contact with wall w (spring and relaxing law)."""
    for c in range(whist.shape[2]):
        whist[i, w, c] = 0.0


@njit(cache=True, inline="always")
def _flag(err, partner, i, code, other):
    """Record the first error of grain i (code, partner: a grain or -1 - wall)."""
    if err[i] == 0:
        err[i] = code
        partner[i] = other


@njit(cache=True, inline="always")
def _decay(vrow, hist_dt, dt):
    """The relaxing law's decay exp(-hist_dt / tau) of a step of hist_dt [s]: the
    precomputed one of the run's step dt (Materials.p_vis / w_vis column 2), 1 for an
    evaluation without advance (hist_dt = 0), else computed."""
    if hist_dt == dt:
        return vrow[2]
    if hist_dt == 0.0:
        return 1.0
    return relax_decay(hist_dt, vrow[3])


@njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")
def _wall_force(P, M, C, whist, err, partner, i, w, r, nx, ny, nz, mu, hist_dt, plate,
                fx, fy, fz, tx, ty, tz):
    """Add the force [N] and torque [N m] of wall w on the living grain i to the sums
    (fx .. tz): centre at distance r [m] (0 < r < R) from its nearest point of the wall,
    unit normal n from the grain to the wall, friction mu [-], lever arm r. Advances the
    spring P.whist[i, w] by hist_dt [s] (the caller sets bit w of the wall mask) and
    flags an overlap above M.w_ovl. Returns the new sums and the y force of this
    wall [N] (for the bottom sums). plate: w is a plate (a constant of the caller:
    the branches on it fold away)."""
    ri = P.rad[i]
    si = P.spc[i]
    delta = ri - r
    if delta > M.w_ovl[si] * 2.0 * ri:
        _flag(err, partner, i, OVERLAP, -1 - w)
    vel = P.vel
    omg = P.omg
    # the plates (n = (0, 0, nz), spring without z part) take the plates' version of
    # the kinematics and of the sums below: the same values, without the terms that
    # vanish there
    if plate:
        vapp, vt0, vt1, vt2, x0, x1, x2 = contact_kinematics(
            vel[i, 0], vel[i, 1], vel[i, 2], omg[i, 0], omg[i, 1], omg[i, 2], r, None, None,
            nz, whist[i, w, 0], whist[i, w, 1], 0.0, hist_dt)
    else:
        vapp, vt0, vt1, vt2, x0, x1, x2 = contact_kinematics(
            vel[i, 0], vel[i, 1], vel[i, 2], omg[i, 0], omg[i, 1], omg[i, 2], r, nx, ny, nz,
            whist[i, w, 0], whist[i, w, 1], whist[i, w, 2], hist_dt)
    kn, kt, gn, gt = hertz_scaled(M.w_kn0[si], M.w_kt0[si], M.w_gn0[si], M.w_gt0[si], delta)
    if C.visco != 0 and M.w_vis[si, 0] + M.w_vis[si, 1] > 0.0:
        vrow = M.w_vis[si]
        fn, f0, f1, f2, x0, x1, x2, rm, z0, z1, z2 = relaxing_contact(
            kn, kt, gn, gt, mu, delta, vapp, vt0, vt1, vt2, x0, x1, x2, nx, ny, nz,
            whist[i, w, 3], whist[i, w, 4], whist[i, w, 5], whist[i, w, 6], vrow[0], vrow[1],
            _decay(vrow, hist_dt, C.dt))
        whist[i, w, 3] = rm
        whist[i, w, 4] = z0
        whist[i, w, 5] = z1
        whist[i, w, 6] = z2
    else:
        fn = normal_force(kn, gn, delta, vapp)
        f0, f1, f2, x0, x1, x2, _s = tangential_force(kt, gt, mu, fn, x0, x1, x2,
                                                      vt0, vt1, vt2)
    whist[i, w, 0] = x0
    whist[i, w, 1] = x1
    if plate:
        whist[i, w, 2] = 0.0
        fx += f0
        fy += f1
        fz += -fn * nz
        tx += r * (-nz * f1)
        ty += r * (nz * f0)
        return fx, fy, fz, tx, ty, tz, f1
    whist[i, w, 2] = x2
    gy = -fn * ny + f1
    fx += -fn * nx + f0
    fy += gy
    fz += -fn * nz + f2
    tx += r * (ny * f2 - nz * f1)
    ty += r * (nz * f0 - nx * f2)
    tz += r * (nx * f1 - ny * f0)
    return fx, fy, fz, tx, ty, tz, gy


@njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")
def _plates(P, M, C, whist, err, partner, i, wm, hist_dt):
    """Forces of the front and back plates (z = 0, z = gap) on the living grain i:
    (fx, fy, fz, tx, ty, tz, wall mask). With gap >= 2 R only the nearer plate can
    touch (chosen without a branch), and the spring of the other is forgotten."""
    zi = P.pos[i, 2]
    ri = P.rad[i]
    gap = C.gap
    zf = gap - zi
    if gap >= 2.0 * ri:
        w0 = np.int64(zf < zi)
        nw = 1
        wfar = 1 - w0
        if (wm >> wfar) & 1:
            _zero_spring(whist, i, wfar)
            wm &= ~(1 << wfar)
    else:
        w0 = 0
        nw = 2
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for w in range(w0, w0 + nw):
        r = zf if w == 1 else zi
        if r >= ri:
            if (wm >> w) & 1:
                _zero_spring(whist, i, w)
                wm &= ~(1 << w)
            continue
        if r <= 0.0:
            _flag(err, partner, i, ESCAPED, -1 - w)
            continue
        sz = 1.0 if w == 1 else -1.0    # normal (0, 0, sz) towards the plate
        fx, fy, fz, tx, ty, tz, _gy = _wall_force(P, M, C, whist, err, partner, i, w, r,
                                                  0.0, 0.0, sz, M.w_mu[P.spc[i]], hist_dt,
                                                  True, fx, fy, fz, tx, ty, tz)
        wm |= 1 << w
    return fx, fy, fz, tx, ty, tz, wm


@njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")
def _sides(P, M, C, whist, err, partner, fbot, fbar, i, wm, hist_dt, fx, fy, fz, tx, ty, tz):
    """Add the forces of the side walls (x = 0, x = width) and the bottom blocks on
    the living grain i to the sums, and its bottom forces to P.fbot, P.fbar [N].
    Most grains are far from all four and hold no spring with them: skipped.
    Returns the sums and the wall mask."""
    xi = P.pos[i, 0]
    yi = P.pos[i, 1]
    zi = P.pos[i, 2]
    ri = P.rad[i]
    near_side = xi < ri or C.width - xi < ri or yi < ri
    for w in range(2, 6 if near_side or (wm & SIDE_BITS) != 0 else 2):
        if w == 2:
            reach = xi < ri
        elif w == 3:
            reach = C.width - xi < ri
        else:
            reach = yi < ri
        if not reach:
            if (wm >> w) & 1:
                _zero_spring(whist, i, w)
                wm &= ~(1 << w)
            continue
        cxp, cyp, czp, on, inside = _wall_point(w, xi, yi, zi, C.width, C.gap, C.closed,
                                                C.xl, C.xr)
        if not on:
            _zero_spring(whist, i, w)
            continue
        dx = cxp - xi
        dy = cyp - yi
        dz = czp - zi
        r2 = dx * dx + dy * dy + dz * dz
        if inside or r2 == 0.0:
            _flag(err, partner, i, ESCAPED, -1 - w)
            continue
        if r2 >= ri * ri:
            _zero_spring(whist, i, w)
            continue
        r = math.sqrt(r2)
        ir = 1.0 / r
        si = P.spc[i]
        mu = M.w_mu[si] if w < 4 else M.w_mub[si]
        fx, fy, fz, tx, ty, tz, gy = _wall_force(P, M, C, whist, err, partner, i, w, r,
                                                 dx * ir, dy * ir, dz * ir, mu, hist_dt,
                                                 False, fx, fy, fz, tx, ty, tz)
        wm |= 1 << w
        if w >= 4:
            fbot[i] += gy
            if abs(cxp - 0.5 * (C.xl + C.xr)) <= C.bar_half:
                fbar[i] += gy
    return fx, fy, fz, tx, ty, tz, wm


@njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")
def _body_force(P, C, i, fx, fy, fz):
    """Add gravity, the fill drag and the air flush on grain i to its force [N]."""
    m = P.mass[i]
    fy -= m * C.gravity
    if C.drag > 0.0:
        fx -= m * C.drag * P.vel[i, 0]
        fy -= m * C.drag * P.vel[i, 1]
        fz -= m * C.drag * P.vel[i, 2]
    if C.flush_rate > 0.0:
        ex = P.pos[i, 0] - 0.5 * (C.xl + C.xr)
        yi = P.pos[i, 1]
        if ex * ex + yi * yi < C.flush_radius * C.flush_radius:
            # drag of an upward air stream: pushes at most m rate speed, and never
            # faster than the air
            fy += m * C.flush_rate * (C.flush_speed - P.vel[i, 1])
    return fx, fy, fz


@njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")
def _pair_slot(P, NB, M, C, hist, pf, err, partner, i, ri, si, k, xi, vi, wi, hist_dt):
    """Force of the pair in slot k (grain i, alive, with ri, si its radius [m] and
    species, xi, vi, wi its centre [m], velocity [m/s] and angular velocity [rad/s],
    and j = NB.pj[k] > i) into NB.pf[k]:
    force on i [N], n x F_t [N], lever arms of i and j [m]; zeros, and the spring
    forgotten, if they do not touch or j is gone. Advances NB.hist[k] by hist_dt [s]
    and flags an overlap above the pair guard (its p_tab row, column 7) on grain i."""
    pos = P.pos
    j = NB.pj[k]
    ju = np.uint64(j)
    dx = pos[ju, 0] - xi[0]
    dy = pos[ju, 1] - xi[1]
    dz = pos[ju, 2] - xi[2]
    rsum = ri + P.rad[ju]
    r2 = dx * dx + dy * dy + dz * dz
    if r2 >= rsum * rsum or P.alive[ju] == 0:
        for a in range(hist.shape[1]):
            hist[k, a] = 0.0
        for a in range(8):
            pf[k, a] = 0.0
        return
    r = math.sqrt(r2)
    delta = rsum - r
    tab = M.p_tab[np.uint64(si), np.uint64(P.spc[ju])]   # one row of pair constants
    if delta > tab[7] * rsum:
        _flag(err, partner, i, OVERLAP, j)
    ir = 1.0 / r
    nx = dx * ir
    ny = dy * ir
    nz = dz * ir
    ap = r * tab[5]
    aq = r * tab[6]
    omg = P.omg
    vel = P.vel
    # relative velocity at the contact: v_i - v_j + (ap w_i + aq w_j) x n
    vapp, vt0, vt1, vt2, x0, x1, x2 = contact_kinematics(
        vi[0] - vel[ju, 0], vi[1] - vel[ju, 1], vi[2] - vel[ju, 2],
        ap * wi[0] + aq * omg[ju, 0], ap * wi[1] + aq * omg[ju, 1],
        ap * wi[2] + aq * omg[ju, 2], 1.0, nx, ny, nz, hist[k, 0], hist[k, 1], hist[k, 2],
        hist_dt)
    kn, kt, gn, gt = hertz_scaled(tab[0], tab[1], tab[2], tab[3], delta)
    vrow = M.p_vis[np.uint64(si), np.uint64(P.spc[ju])]
    if C.visco != 0 and vrow[0] + vrow[1] > 0.0:
        fn, f0, f1, f2, x0, x1, x2, rm, z0, z1, z2 = relaxing_contact(
            kn, kt, gn, gt, tab[4], delta, vapp, vt0, vt1, vt2, x0, x1, x2, nx, ny, nz,
            hist[k, 3], hist[k, 4], hist[k, 5], hist[k, 6], vrow[0], vrow[1],
            _decay(vrow, hist_dt, C.dt))
        hist[k, 3] = rm
        hist[k, 4] = z0
        hist[k, 5] = z1
        hist[k, 6] = z2
    else:
        fn = normal_force(kn, gn, delta, vapp)
        f0, f1, f2, x0, x1, x2, _s = tangential_force(kt, gt, tab[4], fn,
                                                      x0, x1, x2, vt0, vt1, vt2)
    hist[k, 0] = x0
    hist[k, 1] = x1
    hist[k, 2] = x2
    # force on i: -fn n + ft; torque on i: ap n x ft, on j: aq n x ft
    pf[k, 0] = -fn * nx + f0
    pf[k, 1] = -fn * ny + f1
    pf[k, 2] = -fn * nz + f2
    pf[k, 3] = ny * f2 - nz * f1
    pf[k, 4] = nz * f0 - nx * f2
    pf[k, 5] = nx * f1 - ny * f0
    pf[k, 6] = ap
    pf[k, 7] = aq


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


@njit(cache=True)
def _gather_one(i, NB):
    """Pair force and torque on grain i: its own pair slots, then its reverse
    ones, in list order."""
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
            _store_kick_drift(pos, vel, omg, flag, xref, C, i, x0, x1, x2, v0, v1, v2,
                              w0, w1, w2)
        else:
            vel[i, 0] = v0
            vel[i, 1] = v1
            vel[i, 2] = v2
            omg[i, 0] = w0
            omg[i, 1] = w1
            omg[i, 2] = w2


@njit(cache=True)
def _drift_flag(x, y, z, v0, v1, v2, x0, y0, z0, y_exit, half_skin2):
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
            and math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2)):
        return F_NOT_FINITE
    if y < y_exit:
        return F_EXIT
    d0 = x - x0
    d1 = y - y0
    d2 = z - z0
    if d0 * d0 + d1 * d1 + d2 * d2 > half_skin2:
        return F_MOVED
    return 0


@njit(cache=True, error_model="numpy", inline="always")
def _kick_drift_one(x0, x1, x2, v0, v1, v2, w0, w1, w2, f0, f1, f2, t0, t1, t2, im, ii, dt):
    """First half kick and drift of one grain: velocity [m/s] and angular velocity
    [rad/s] kicked by dt / 2 [s] with force f [N] and torque t [N m] (im, ii: inverse
    mass [1/kg] and moment of inertia), then the centre x [m] drifted by dt. Returns
    (x, v, w) as nine scalars."""
    hdt = 0.5 * dt
    v0 += hdt * f0 * im
    v1 += hdt * f1 * im
    v2 += hdt * f2 * im
    w0 += hdt * t0 * ii
    w1 += hdt * t1 * ii
    w2 += hdt * t2 * ii
    return (x0 + dt * v0, x1 + dt * v1, x2 + dt * v2, v0, v1, v2, w0, w1, w2)


@njit(cache=True, error_model="numpy", inline="always")
def _store_kick_drift(pos, vel, omg, flag, xref, C, i, x0, x1, x2, v0, v1, v2, w0, w1, w2):
    """Write the kicked and drifted grain i back, with its flag (F_* bits) for the
    serial scan (the arrays P.pos, P.vel, P.omg, NB.flag, NB.xref, passed by name:
    see _pair_forces)."""
    pos[i, 0] = x0
    pos[i, 1] = x1
    pos[i, 2] = x2
    vel[i, 0] = v0
    vel[i, 1] = v1
    vel[i, 2] = v2
    omg[i, 0] = w0
    omg[i, 1] = w1
    omg[i, 2] = w2
    flag[i] = _drift_flag(x0, x1, x2, v0, v1, v2, xref[i, 0], xref[i, 1], xref[i, 2],
                          C.y_exit, 0.25 * C.skin * C.skin)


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
        _store_kick_drift(pos, vel, omg, flag, xref, C, i, x0, x1, x2, v0, v1, v2,
                          w0, w1, w2)


# -- multirate: the stiff contacts in sub-steps ------------------------------------------
# Multiple time steps for the force of a hard grain (Config.nsub > 1): its contacts with
# hard grains and with the walls are stiff (contact times ~0.2 ms), all the rest (soft
# partners, gravity, drag, flush) is slow (2-3 ms). The soft contacts are evaluated once
# per step of dt, the stiff ones once per sub-step of dt / nsub.
#   soft grain: velocity Verlet of dt (it has no stiff force);
#   hard grain: nsub velocity-Verlet sub-steps under stiff force + the slow force F(t)
#     held over the step, then the closing kick dt/2 (F(t + dt) - F(t)).
# Without stiff forces this is velocity Verlet of dt exactly (constant force over the
# sub-steps gives x(t) + v dt + F dt^2 / 2m; the closing kick makes the velocity
# v + dt (F(t) + F(t + dt)) / 2m), so a hard grain's slow contacts are integrated as a
# soft grain's. Unlike impulse r-RESPA (the slow force as two half kicks at the step's
# ends), a hard grain held by its stiff contacts against a steady load gets no impulse
# each step, only the change of the load. The slow forces see a hard grain's mean
# velocity over the sub-steps (_swap_mean): without it a settled 600-grain silo at 10 %
# hard never came to rest (3.5e-7 J of soft-grain spin, up to 14 rad/s, fed by the
# hard grains' ringing sampled at the step's end); with it the kinetic energy decays
# from 3e-7 J to 3.2e-17 J in 0.5 s as in single rate (3.5e-17 J), and the bottom
# force and the largest overlap agree with single rate to 5 digits (nsub = 8).

@njit(cache=True)
def stiff_grains(P, C):
    """The grains whose walls and hard partners are stiff contacts (int64 ids, in
    order): the hard grains in a multirate run (C.nsub > 1), none otherwise."""
    if C.nsub <= 1:
        return np.zeros(0, np.int64)
    return np.nonzero(P.spc == C.hard_code)[0].astype(np.int64)


@njit(cache=True, inline="always")
def _mean_add(smean, i, keep, v0, v1, v2, w0, w1, w2):
    """smean[i] := keep smean[i] + (v, w) (keep 0: start the sums, 1: add)."""
    smean[i, 0] = keep * smean[i, 0] + v0
    smean[i, 1] = keep * smean[i, 1] + v1
    smean[i, 2] = keep * smean[i, 2] + v2
    smean[i, 3] = keep * smean[i, 3] + w0
    smean[i, 4] = keep * smean[i, 4] + w1
    smean[i, 5] = keep * smean[i, 5] + w2


@njit(cache=True)
def _swap_mean(P, ids):
    """Swap the velocities of the hard grains ids with their means over the sub-steps
    (P.smean), and back: the slow forces see a hard grain's mean motion over the step.
    A hard grain rings in its stiff contacts within a step; its velocity at the step's
    end is a sample of that ringing, and the slow contacts (damping, tangential spring
    increment v_t dt) would alias it into the soft grains (measured: a settled 600-grain
    silo kept 3.5e-7 J of soft-grain spin, up to 14 rad/s, instead of coming to rest).
    The mean of the drift velocities is (x(t + dt) - x(t)) / dt, which without stiff
    forces is the half-step velocity v + dt F / 2m single rate uses."""
    vel = P.vel
    omg = P.omg
    sm = P.smean
    for q in range(ids.shape[0]):
        i = ids[q]
        if P.alive[i] == 0:
            continue
        for a in range(3):
            x = vel[i, a]
            vel[i, a] = sm[i, a]
            sm[i, a] = x
            x = omg[i, a]
            omg[i, a] = sm[i, 3 + a]
            sm[i, 3 + a] = x


@njit(cache=True, parallel=True, fastmath={"contract"}, error_model="numpy")
def _stiff_forces(P, NB, M, C, ids, hist_dt):
    """Multirate, first half of a stiff-force evaluation (see :func:`_pair_forces`):
    per hard grain ids[q] its wall forces (into P.sfrc, P.strq, P.sfbot, P.sfbar) and
    the force of each forward pair with a hard grain into its slot of NB.pf; advances
    those springs by hist_dt [s]."""
    pos = P.pos
    vel = P.vel
    omg = P.omg
    spc = P.spc
    alive = P.alive
    sfrc = P.sfrc
    strq = P.strq
    sfbot = P.sfbot
    sfbar = P.sfbar
    wmask = P.wmask
    whist = P.whist
    err = P.err
    partner = P.partner
    pf = NB.pf
    hist = NB.hist
    hoff = NB.hoff
    hs = NB.hs
    for q in prange(ids.shape[0]):
        i = ids[q]
        sfbot[i] = 0.0
        sfbar[i] = 0.0
        if alive[i] == 0:
            for a in range(3):
                sfrc[i, a] = 0.0
                strq[i, a] = 0.0
            continue
        fx, fy, fz, tx, ty, tz, wm = _plates(P, M, C, whist, err, partner, i, wmask[i],
                                             hist_dt)
        fx, fy, fz, tx, ty, tz, wm = _sides(P, M, C, whist, err, partner, sfbot, sfbar, i,
                                            wm, hist_dt, fx, fy, fz, tx, ty, tz)
        wmask[i] = wm
        sfrc[i, 0] = fx
        sfrc[i, 1] = fy
        sfrc[i, 2] = fz
        strq[i, 0] = tx
        strq[i, 1] = ty
        strq[i, 2] = tz
        xi = (pos[i, 0], pos[i, 1], pos[i, 2])
        vi = (vel[i, 0], vel[i, 1], vel[i, 2])
        wi = (omg[i, 0], omg[i, 1], omg[i, 2])
        ri = P.rad[i]
        si = spc[i]
        for h in range(hoff[i], hoff[i + 1]):     # its forward slots with hard partners
            _pair_slot(P, NB, M, C, hist, pf, err, partner, i, ri, si, hs[h], xi, vi, wi,
                       hist_dt)


@njit(cache=True)
def _gather_stiff_one(i, NB):
    """Stiff pair force and torque on hard grain i: its slots with hard partners, own
    ones then reverse ones, in list order (as :func:`_gather_one`; NB.hs and NB.hrs,
    neighbors.hard_slots)."""
    pf = NB.pf
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for h in range(NB.hoff[i], NB.hoff[i + 1]):
        p = np.uint64(NB.hs[h])
        a = pf[p, 6]
        fx += pf[p, 0]
        fy += pf[p, 1]
        fz += pf[p, 2]
        tx += a * pf[p, 3]
        ty += a * pf[p, 4]
        tz += a * pf[p, 5]
    for h in range(NB.hroff[i], NB.hroff[i + 1]):
        q = np.uint64(NB.hrs[h])
        a = pf[q, 7]
        fx -= pf[q, 0]
        fy -= pf[q, 1]
        fz -= pf[q, 2]
        tx += a * pf[q, 3]
        ty += a * pf[q, 4]
        tz += a * pf[q, 5]
    return fx, fy, fz, tx, ty, tz


@njit(cache=True, parallel=True, error_model="numpy")
def _stiff_gather(P, NB, C, ids, mode, h):
    """Multirate, second half of a stiff-force evaluation, per hard grain: its stiff
    pair slots summed with its wall forces into P.sfrc, P.strq. mode 0: nothing else;
    mode 1: the second half kick of the last sub-step of h [s] (with the step's closing
    correction, see :func:`_substeps`); mode 2: the second half kick, then the first
    half kick and the drift of the next sub-step, with NB.flag set (F_* bits). The
    kicks are by the stiff force plus the slow force P.frc held over the step."""
    pos = P.pos
    vel = P.vel
    omg = P.omg
    frc = P.frc
    trq = P.trq
    sfrc = P.sfrc
    strq = P.strq
    smean = P.smean     # by a local name, as every array stored to in a prange body
    flag = NB.flag
    xref = NB.xref
    hh = 0.5 * h
    hstep = 0.5 * C.dt
    for q in prange(ids.shape[0]):
        i = ids[q]
        if P.alive[i] == 0:
            continue
        fx, fy, fz, tx, ty, tz = _gather_stiff_one(i, NB)
        fx += sfrc[i, 0]
        fy += sfrc[i, 1]
        fz += sfrc[i, 2]
        tx += strq[i, 0]
        ty += strq[i, 1]
        tz += strq[i, 2]
        sfrc[i, 0] = fx
        sfrc[i, 1] = fy
        sfrc[i, 2] = fz
        strq[i, 0] = tx
        strq[i, 1] = ty
        strq[i, 2] = tz
        if mode == 0:
            continue
        im = 1.0 / P.mass[i]
        ii = 1.0 / P.inertia[i]
        # total force: stiff (now) + slow (held)
        gx = fx + frc[i, 0]
        gy = fy + frc[i, 1]
        gz = fz + frc[i, 2]
        ux = tx + trq[i, 0]
        uy = ty + trq[i, 1]
        uz = tz + trq[i, 2]
        v0 = vel[i, 0] + hh * gx * im
        v1 = vel[i, 1] + hh * gy * im
        v2 = vel[i, 2] + hh * gz * im
        w0 = omg[i, 0] + hh * ux * ii
        w1 = omg[i, 1] + hh * uy * ii
        w2 = omg[i, 2] + hh * uz * ii
        if mode == 2:
            x0, x1, x2, v0, v1, v2, w0, w1, w2 = _kick_drift_one(
                pos[i, 0], pos[i, 1], pos[i, 2], v0, v1, v2, w0, w1, w2,
                gx, gy, gz, ux, uy, uz, im, ii, h)
            _store_kick_drift(pos, vel, omg, flag, xref, C, i, x0, x1, x2, v0, v1, v2,
                              w0, w1, w2)
            _mean_add(smean, i, 1.0, v0, v1, v2, w0, w1, w2)
        else:
            # the closing correction's first half: - dt/2 F_slow(t) (the step's end adds
            # + dt/2 F_slow(t + dt), in _gather)
            vel[i, 0] = v0 - hstep * frc[i, 0] * im
            vel[i, 1] = v1 - hstep * frc[i, 1] * im
            vel[i, 2] = v2 - hstep * frc[i, 2] * im
            omg[i, 0] = w0 - hstep * trq[i, 0] * ii
            omg[i, 1] = w1 - hstep * trq[i, 1] * ii
            omg[i, 2] = w2 - hstep * trq[i, 2] * ii


@njit(cache=True, parallel=True, error_model="numpy")
def _stiff_kick_drift(P, NB, C, ids, h):
    """Multirate: the first half kick (stiff force + held slow force) and drift of the
    first sub-step of h [s] of the hard grains, with NB.flag; P.smean := the drift
    velocities."""
    smean = P.smean
    pos = P.pos
    vel = P.vel
    omg = P.omg
    frc = P.frc
    trq = P.trq
    sfrc = P.sfrc
    strq = P.strq
    flag = NB.flag
    xref = NB.xref
    for q in prange(ids.shape[0]):
        i = ids[q]
        if P.alive[i] == 0:
            continue
        x0, x1, x2, v0, v1, v2, w0, w1, w2 = _kick_drift_one(
            pos[i, 0], pos[i, 1], pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2],
            omg[i, 0], omg[i, 1], omg[i, 2], sfrc[i, 0] + frc[i, 0], sfrc[i, 1] + frc[i, 1],
            sfrc[i, 2] + frc[i, 2], strq[i, 0] + trq[i, 0], strq[i, 1] + trq[i, 1],
            strq[i, 2] + trq[i, 2], 1.0 / P.mass[i], 1.0 / P.inertia[i], h)
        _store_kick_drift(pos, vel, omg, flag, xref, C, i, x0, x1, x2, v0, v1, v2,
                          w0, w1, w2)
        _mean_add(smean, i, 0.0, v0, v1, v2, w0, w1, w2)


@njit(cache=True)
def _substeps(P, NB, M, C, ids, counters, acc):
    """The C.nsub sub-steps of dt / nsub of one multirate step: the hard grains ids
    move under their stiff forces plus their slow force held from the step's start
    (velocity Verlet), the last sub-step ending with - dt/2 F_slow / m (the first half
    of the closing kick; see the section's comment); the neighbour list is rebuilt when
    one of them has moved half the skin; the stiff bottom impulses [N s] go to acc.
    Returns 0, or the error status (counters[C_STATUS], C_BAD, C_PARTNER set)."""
    nsub = C.nsub
    h = C.dt / nsub
    flag = NB.flag
    err = P.err
    _stiff_kick_drift(P, NB, C, ids, h)
    for s in range(nsub):
        rebuild = False
        for q in range(ids.shape[0]):
            f = flag[ids[q]]
            if f == F_NOT_FINITE:
                counters[C_STATUS] = NOT_FINITE
                counters[C_BAD] = ids[q]
                counters[C_PARTNER] = -1
                return NOT_FINITE
            if f == F_MOVED:
                rebuild = True
        if rebuild:
            bad = build_neighbors(P, NB, C)
            counters[C_REBUILDS] += 1
            if bad >= 0:
                counters[C_STATUS] = NEIGHBOR_OVERFLOW
                counters[C_BAD] = bad
                counters[C_PARTNER] = -1
                return NEIGHBOR_OVERFLOW
            for q in range(ids.shape[0]):
                if flag[ids[q]] == F_MOVED:
                    flag[ids[q]] = 0
        _stiff_forces(P, NB, M, C, ids, h)
        bad = -1
        fb = 0.0
        fba = 0.0
        for q in range(ids.shape[0]):
            i = ids[q]
            if err[i] != 0 and bad < 0:
                bad = i
            fb += P.sfbot[i]
            fba += P.sfbar[i]
        if bad >= 0:
            counters[C_STATUS] = err[bad]
            counters[C_BAD] = bad
            counters[C_PARTNER] = P.partner[bad]
            return err[bad]
        _stiff_gather(P, NB, C, ids, 2 if s < nsub - 1 else 1, h)
        acc[A_BAR] += fba * h
        acc[A_BOTTOM] += fb * h
    inv = 1.0 / nsub
    for q in range(ids.shape[0]):
        for a in range(6):
            P.smean[ids[q], a] *= inv
    return 0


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
