"""The jitted loops of the DEM: neighbour list, forces, velocity Verlet.

Kernels take NamedTuples of arrays (:class:`Particles`, :class:`Neighbors`,
:class:`Materials`) and one NamedTuple of scalars (:class:`Config`), so that
the number of distinct compiled signatures stays one per kernel. Nothing is
allocated in the step loop. The force loop is a race-free per-grain gather over
a full neighbour list: each pair is evaluated by both its grains in the same
canonical order (lower index first), so that the two evaluations, and the two
copies of the tangential history, agree bit for bit. Reductions are serial, so
a run gives the same numbers on any thread count.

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
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .contact import hertz_coefficients, normal_force, tangential_force

# status codes of a run (counters[C_STATUS])
OK, OVERLAP, ESCAPED, NOT_FINITE, NEIGHBOR_OVERFLOW = 0, 1, 2, 3, 4
STATUS_TEXT = {OVERLAP: "overlap above the allowed fraction of the diameter",
               ESCAPED: "escaped through a wall",
               NOT_FINITE: "position or velocity not finite",
               NEIGHBOR_OVERFLOW: "more neighbours than max_neighbors"}
# counters layout
C_STATUS, C_BAD, C_EXITS, C_REBUILDS, C_STEPS, C_PARTNER = 0, 1, 2, 3, 4, 5
N_COUNTERS = 6
# accumulators layout: impulses [N s] on the bar and on the whole bottom, max overlap / d
A_BAR, A_BOTTOM, A_MAXOVL = 0, 1, 2
N_ACC = 3
N_WALLS = 6   # front, back, left, right, bottom-left block, bottom-right block


class Particles(NamedTuple):
    """Structure-of-arrays state of N grains (SI units)."""
    pos: np.ndarray      # (N, 3) centre [m]
    vel: np.ndarray      # (N, 3) [m/s]
    omg: np.ndarray      # (N, 3) angular velocity [rad/s]
    frc: np.ndarray      # (N, 3) total force incl. gravity [N]
    trq: np.ndarray      # (N, 3) torque [N m]
    rad: np.ndarray      # (N,) radius [m]
    mass: np.ndarray     # (N,) [kg]
    inertia: np.ndarray  # (N,) moment of inertia 2/5 m R^2 [kg m^2]
    spc: np.ndarray      # (N,) int64 species code (0 soft, 1 hard)
    alive: np.ndarray    # (N,) int64: 1 in the silo, 0 gone
    moved: np.ndarray    # (N,) last time the speed exceeded Config.v_moving [s]
    fbot: np.ndarray     # (N,) y force of the bottom blocks on the grain [N]
    fbar: np.ndarray     # (N,) part of fbot with the contact point on the bar [N]
    err: np.ndarray      # (N,) int64 error code found in the force loop
    partner: np.ndarray  # (N,) int64 partner (grain id, or -1-wall) of that error
    whist: np.ndarray    # (N, 6, 3) tangential spring with each wall [m]


class Neighbors(NamedTuple):
    """Verlet list with skin; history keyed by partner id, kept over rebuilds."""
    idx: np.ndarray       # (N, M) int64 partner ids
    cnt: np.ndarray       # (N,) int64
    hist: np.ndarray      # (N, M, 3) tangential spring of grain i against idx[i, k] [m]
    idx_old: np.ndarray
    cnt_old: np.ndarray
    hist_old: np.ndarray
    xref: np.ndarray      # (N, 3) positions at the last build [m]
    head: np.ndarray      # (ncells,) int64 cell list heads
    nxt: np.ndarray       # (N,) int64 cell list links


class Materials(NamedTuple):
    """Pair and wall constants, indexed by species code."""
    p_ystar: np.ndarray   # (S, S) [Pa]
    p_gstar: np.ndarray   # (S, S) [Pa]
    p_beta: np.ndarray    # (S, S) [-]
    p_mu: np.ndarray      # (S, S) [-]
    w_ystar: np.ndarray   # (S,) [Pa]
    w_gstar: np.ndarray   # (S,) [Pa]
    w_beta: np.ndarray    # (S,) [-]
    w_mu: np.ndarray      # (S,) plates and side walls [-]
    w_mub: np.ndarray     # (S,) bottom blocks and orifice edges [-]


class Config(NamedTuple):
    """Scalars of a run (SI units)."""
    width: float          # [m]
    gap: float            # [m]
    xl: float             # left orifice edge [m]
    xr: float             # right orifice edge [m]
    gravity: float        # [m/s^2]
    dt: float             # [s]
    skin: float           # [m]
    cell: float           # cell size [m]
    nx: int
    ny: int
    y0: float             # lower edge of the cell grid [m]
    closed: int           # 1: orifice closed (bottom is a full plane)
    y_exit: float         # grains below this height exit [m]
    max_overlap: float    # allowed overlap / (R_i + R_j) [-]
    flush_rate: float     # air flush: drag rate towards the upward air speed [1/s] (0: off)
    flush_speed: float    # air flush: upward air speed [m/s]
    flush_radius: float   # radius around (xc, 0) pushed by the flush [m]
    bar_half: float       # half length of the pressure bar [m]
    v_moving: float       # speed above which a grain counts as moving [m/s]
    near_radius: float    # radius of the half circle for hard_near [m]
    hard_code: int        # species code of the hard species
    drag: float           # linear drag -m drag v on every grain [1/s] (filling only; 0: off)


@njit(cache=True)
def _cell_of(C, x, y):
    cx = int(math.floor(x / C.cell))
    cy = int(math.floor((y - C.y0) / C.cell))
    if cx < 0:
        cx = 0
    elif cx >= C.nx:
        cx = C.nx - 1
    if cy < 0:
        cy = 0
    elif cy >= C.ny:
        cy = C.ny - 1
    return cx, cy


@njit(cache=True, parallel=True)
def build_neighbors(P, NB, C):
    """Rebuild the Verlet list (cutoff R_i + R_j + skin); copy the history of
    pairs that were already listed. Returns the first overflowing grain or -1."""
    n = P.pos.shape[0]
    pos = P.pos
    rad = P.rad
    alive = P.alive
    err = P.err
    idx = NB.idx
    ncnt = NB.cnt
    hist = NB.hist
    idx_old = NB.idx_old
    cnt_old = NB.cnt_old
    hist_old = NB.hist_old
    xref = NB.xref
    head = NB.head
    nxt = NB.nxt
    c_skin = C.skin
    c_nx = C.nx
    c_ny = C.ny
    m = idx.shape[1]
    # keep the old list for the history look-up
    for i in prange(n):
        c = ncnt[i]
        cnt_old[i] = c
        for k in range(c):
            idx_old[i, k] = idx[i, k]
            hist_old[i, k, 0] = hist[i, k, 0]
            hist_old[i, k, 1] = hist[i, k, 1]
            hist_old[i, k, 2] = hist[i, k, 2]
    # cell list (serial, by index: deterministic order)
    head[:] = -1
    for i in range(n - 1, -1, -1):
        if alive[i] == 0:
            continue
        cx, cy = _cell_of(C, pos[i, 0], pos[i, 1])
        c = cy * c_nx + cx
        nxt[i] = head[c]
        head[c] = i
    for i in prange(n):
        ncnt[i] = 0
        xref[i, 0] = pos[i, 0]
        xref[i, 1] = pos[i, 1]
        xref[i, 2] = pos[i, 2]
        if alive[i] == 0:
            continue
        cx, cy = _cell_of(C, pos[i, 0], pos[i, 1])
        cc = 0
        for ddy in range(-1, 2):
            yy = cy + ddy
            if yy < 0 or yy >= c_ny:
                continue
            for ddx in range(-1, 2):
                xx = cx + ddx
                if xx < 0 or xx >= c_nx:
                    continue
                j = head[yy * c_nx + xx]
                while j >= 0:
                    if j != i:
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        dz = pos[j, 2] - pos[i, 2]
                        rc = rad[i] + rad[j] + c_skin
                        if dx * dx + dy * dy + dz * dz < rc * rc:
                            if cc < m:
                                idx[i, cc] = j
                                h0 = 0.0
                                h1 = 0.0
                                h2 = 0.0
                                for k in range(cnt_old[i]):
                                    if idx_old[i, k] == j:
                                        h0 = hist_old[i, k, 0]
                                        h1 = hist_old[i, k, 1]
                                        h2 = hist_old[i, k, 2]
                                        break
                                hist[i, cc, 0] = h0
                                hist[i, cc, 1] = h1
                                hist[i, cc, 2] = h2
                            cc += 1
                    j = nxt[j]
        if cc > m:
            err[i] = NEIGHBOR_OVERFLOW
            cc = m
        ncnt[i] = cc
    bad = -1
    for i in range(n):
        if err[i] == NEIGHBOR_OVERFLOW:
            bad = i
            break
    return bad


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


@njit(cache=True, parallel=True)
def compute_forces(P, NB, M, C, hist_dt, t):
    """Forces and torques on every grain at the current positions and velocities.

    hist_dt: time step used to advance the tangential springs [s] (0 to evaluate
    without changing them). Writes P.frc, P.trq, P.fbot, P.fbar, P.err and the
    histories; reads nothing another grain writes."""
    n = P.pos.shape[0]
    pos = P.pos
    vel = P.vel
    omg = P.omg
    frc = P.frc
    trq = P.trq
    rad = P.rad
    mass = P.mass
    spc = P.spc
    alive = P.alive
    fbot = P.fbot
    fbar = P.fbar
    err = P.err
    partner = P.partner
    whist = P.whist
    idx = NB.idx
    cnt = NB.cnt
    hist = NB.hist
    p_ystar = M.p_ystar
    p_gstar = M.p_gstar
    p_beta = M.p_beta
    p_mu = M.p_mu
    w_ystar = M.w_ystar
    w_gstar = M.w_gstar
    w_beta = M.w_beta
    w_mu = M.w_mu
    w_mub = M.w_mub
    c_max_overlap = C.max_overlap
    c_gravity = C.gravity
    c_flush_rate = C.flush_rate
    c_flush_speed = C.flush_speed
    c_flush_radius = C.flush_radius
    c_xl = C.xl
    c_xr = C.xr
    c_bar_half = C.bar_half
    c_gap = C.gap
    c_width = C.width
    c_closed = C.closed
    c_drag = C.drag
    for i in prange(n):
        frc[i, 0] = 0.0
        frc[i, 1] = 0.0
        frc[i, 2] = 0.0
        trq[i, 0] = 0.0
        trq[i, 1] = 0.0
        trq[i, 2] = 0.0
        fbot[i] = 0.0
        fbar[i] = 0.0
        if alive[i] == 0:
            continue
        si = spc[i]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        # -- grain-grain: canonical order p < q, force on p ------------------------
        for k in range(cnt[i]):
            j = idx[i, k]
            if alive[j] == 0:
                hist[i, k, 0] = 0.0
                hist[i, k, 1] = 0.0
                hist[i, k, 2] = 0.0
                continue
            if i < j:
                p = np.int64(i)
                q = j
                sgn = 1.0
            else:
                p = j
                q = np.int64(i)
                sgn = -1.0
            dx = pos[q, 0] - pos[p, 0]
            dy = pos[q, 1] - pos[p, 1]
            dz = pos[q, 2] - pos[p, 2]
            rsum = rad[p] + rad[q]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= rsum * rsum:
                hist[i, k, 0] = 0.0
                hist[i, k, 1] = 0.0
                hist[i, k, 2] = 0.0
                continue
            r = math.sqrt(r2)
            delta = rsum - r
            if delta > c_max_overlap * rsum and err[i] == 0:
                err[i] = OVERLAP
                partner[i] = j
            nx = dx / r
            ny = dy / r
            nz = dz / r
            ap = r * rad[p] / rsum
            aq = r * rad[q] / rsum
            # omega x n for both
            wp0 = omg[p, 1] * nz - omg[p, 2] * ny
            wp1 = omg[p, 2] * nx - omg[p, 0] * nz
            wp2 = omg[p, 0] * ny - omg[p, 1] * nx
            wq0 = omg[q, 1] * nz - omg[q, 2] * ny
            wq1 = omg[q, 2] * nx - omg[q, 0] * nz
            wq2 = omg[q, 0] * ny - omg[q, 1] * nx
            vr0 = (vel[p, 0] - vel[q, 0]) + (ap * wp0 + aq * wq0)
            vr1 = (vel[p, 1] - vel[q, 1]) + (ap * wp1 + aq * wq1)
            vr2 = (vel[p, 2] - vel[q, 2]) + (ap * wp2 + aq * wq2)
            vapp = vr0 * nx + vr1 * ny + vr2 * nz
            vt0 = vr0 - vapp * nx
            vt1 = vr1 - vapp * ny
            vt2 = vr2 - vapp * nz
            # spring of p against q, rotated into the tangent plane, advanced
            x0 = sgn * hist[i, k, 0]
            x1 = sgn * hist[i, k, 1]
            x2 = sgn * hist[i, k, 2]
            xn = x0 * nx + x1 * ny + x2 * nz
            x0 = x0 - xn * nx + vt0 * hist_dt
            x1 = x1 - xn * ny + vt1 * hist_dt
            x2 = x2 - xn * nz + vt2 * hist_dt
            sp = spc[p]
            sq = spc[q]
            rstar = rad[p] * rad[q] / rsum
            mstar = mass[p] * mass[q] / (mass[p] + mass[q])
            kn, kt, gn, gt = hertz_coefficients(p_ystar[sp, sq], p_gstar[sp, sq], rstar,
                                                mstar, p_beta[sp, sq], delta)
            fn = normal_force(kn, gn, delta, vapp)
            f0, f1, f2, x0, x1, x2, _s = tangential_force(kt, gt, p_mu[sp, sq], fn,
                                                          x0, x1, x2, vt0, vt1, vt2)
            hist[i, k, 0] = sgn * x0
            hist[i, k, 1] = sgn * x1
            hist[i, k, 2] = sgn * x2
            # force on p: -fn n + ft ; torque on p: ap n x ft ; on q: aq n x ft
            c0 = ny * f2 - nz * f1
            c1 = nz * f0 - nx * f2
            c2 = nx * f1 - ny * f0
            if i == p:
                fx += -fn * nx + f0
                fy += -fn * ny + f1
                fz += -fn * nz + f2
                tx += ap * c0
                ty += ap * c1
                tz += ap * c2
            else:
                fx -= -fn * nx + f0
                fy -= -fn * ny + f1
                fz -= -fn * nz + f2
                tx += aq * c0
                ty += aq * c1
                tz += aq * c2
        # -- walls ---------------------------------------------------------------------
        xi_ = pos[i, 0]
        yi_ = pos[i, 1]
        zi_ = pos[i, 2]
        ri = rad[i]
        for w in range(6):
            cxp, cyp, czp, on, inside = _wall_point(w, xi_, yi_, zi_, c_width, c_gap, c_closed, c_xl, c_xr)
            if not on:
                whist[i, w, 0] = 0.0
                whist[i, w, 1] = 0.0
                whist[i, w, 2] = 0.0
                continue
            dx = cxp - xi_
            dy = cyp - yi_
            dz = czp - zi_
            r2 = dx * dx + dy * dy + dz * dz
            if inside or r2 == 0.0:
                if err[i] == 0:
                    err[i] = ESCAPED
                    partner[i] = -1 - w
                continue
            if r2 >= ri * ri:
                whist[i, w, 0] = 0.0
                whist[i, w, 1] = 0.0
                whist[i, w, 2] = 0.0
                continue
            r = math.sqrt(r2)
            delta = ri - r
            if delta > c_max_overlap * 2.0 * ri and err[i] == 0:
                err[i] = OVERLAP
                partner[i] = -1 - w
            nx = dx / r
            ny = dy / r
            nz = dz / r
            a = r
            vr0 = vel[i, 0] + a * (omg[i, 1] * nz - omg[i, 2] * ny)
            vr1 = vel[i, 1] + a * (omg[i, 2] * nx - omg[i, 0] * nz)
            vr2 = vel[i, 2] + a * (omg[i, 0] * ny - omg[i, 1] * nx)
            vapp = vr0 * nx + vr1 * ny + vr2 * nz
            vt0 = vr0 - vapp * nx
            vt1 = vr1 - vapp * ny
            vt2 = vr2 - vapp * nz
            x0 = whist[i, w, 0]
            x1 = whist[i, w, 1]
            x2 = whist[i, w, 2]
            xn = x0 * nx + x1 * ny + x2 * nz
            x0 = x0 - xn * nx + vt0 * hist_dt
            x1 = x1 - xn * ny + vt1 * hist_dt
            x2 = x2 - xn * nz + vt2 * hist_dt
            mu = w_mu[si] if w < 4 else w_mub[si]
            kn, kt, gn, gt = hertz_coefficients(w_ystar[si], w_gstar[si], ri, mass[i],
                                                w_beta[si], delta)
            fn = normal_force(kn, gn, delta, vapp)
            f0, f1, f2, x0, x1, x2, _s = tangential_force(kt, gt, mu, fn,
                                                          x0, x1, x2, vt0, vt1, vt2)
            whist[i, w, 0] = x0
            whist[i, w, 1] = x1
            whist[i, w, 2] = x2
            gx = -fn * nx + f0
            gy = -fn * ny + f1
            gz = -fn * nz + f2
            fx += gx
            fy += gy
            fz += gz
            tx += a * (ny * f2 - nz * f1)
            ty += a * (nz * f0 - nx * f2)
            tz += a * (nx * f1 - ny * f0)
            if w >= 4:
                fbot[i] += gy
                if abs(cxp - 0.5 * (c_xl + c_xr)) <= c_bar_half:
                    fbar[i] += gy
        # -- body forces -------------------------------------------------------------------
        fy -= mass[i] * c_gravity
        if c_drag > 0.0:
            fx -= mass[i] * c_drag * vel[i, 0]
            fy -= mass[i] * c_drag * vel[i, 1]
            fz -= mass[i] * c_drag * vel[i, 2]
        if c_flush_rate > 0.0:
            ex = xi_ - 0.5 * (c_xl + c_xr)
            if ex * ex + yi_ * yi_ < c_flush_radius * c_flush_radius:
                # drag of an upward air stream: pushes at most m rate speed, and never
                # faster than the air
                fy += mass[i] * c_flush_rate * (c_flush_speed - vel[i, 1])
        frc[i, 0] = fx
        frc[i, 1] = fy
        frc[i, 2] = fz
        trq[i, 0] = tx
        trq[i, 1] = ty
        trq[i, 2] = tz


@njit(cache=True)
def _scan_errors(P, counters):
    n = P.pos.shape[0]
    for i in range(n):
        if P.err[i] != 0:
            counters[C_STATUS] = P.err[i]
            counters[C_BAD] = i
            counters[C_PARTNER] = P.partner[i]
            return True
    return False


@njit(cache=True, parallel=True)
def advance(P, NB, M, C, nsteps, t0, ex_t, ex_id, ex_near, counters, acc):
    """Advance nsteps velocity-Verlet steps of C.dt from time t0 [s].

    P.frc/P.trq must hold the forces of the current state (see
    :func:`compute_forces` with hist_dt = 0). Exits (centre below C.y_exit) are
    appended to ex_t [s], ex_id, ex_near (hard grains within near_radius above
    the orifice centre when it left) at counters[C_EXITS] and removed. Stops at
    the first error: counters[C_STATUS] != 0, counters[C_BAD] the grain.
    acc[A_BAR], acc[A_BOTTOM] accumulate the impulses [N s] on the bar and the
    whole bottom, acc[A_MAXOVL] nothing (reserved). Returns the steps done."""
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
    fbot = P.fbot
    fbar = P.fbar
    spc = P.spc
    xref = NB.xref
    v_moving = C.v_moving
    dt = C.dt
    hdt = 0.5 * dt
    xc = 0.5 * (C.xl + C.xr)
    half_skin2 = 0.25 * C.skin * C.skin
    for s in range(nsteps):
        t = t0 + (s + 1) * dt
        for i in prange(n):
            if alive[i] == 0:
                continue
            im = 1.0 / mass[i]
            ii = 1.0 / inertia[i]
            for a in range(3):
                vel[i, a] += hdt * frc[i, a] * im
                omg[i, a] += hdt * trq[i, a] * ii
                pos[i, a] += dt * vel[i, a]
        # exits, finiteness, displacement since the last build (serial)
        maxd2 = 0.0
        for i in range(n):
            if alive[i] == 0:
                continue
            x = pos[i, 0]
            y = pos[i, 1]
            z = pos[i, 2]
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
                    and math.isfinite(vel[i, 0]) and math.isfinite(vel[i, 1])
                    and math.isfinite(vel[i, 2])):
                counters[C_STATUS] = NOT_FINITE
                counters[C_BAD] = i
                counters[C_PARTNER] = -1
                return s
            if y < C.y_exit:
                k = counters[C_EXITS]
                ex_t[k] = t
                ex_id[k] = i
                near = 0
                r2n = C.near_radius * C.near_radius
                for j in range(n):
                    if alive[j] == 1 and j != i and spc[j] == C.hard_code:
                        ex = pos[j, 0] - xc
                        ey = pos[j, 1]
                        if ey > 0.0 and ex * ex + ey * ey < r2n:
                            near += 1
                ex_near[k] = near
                counters[C_EXITS] = k + 1
                alive[i] = 0
                continue
            d0 = x - xref[i, 0]
            d1 = y - xref[i, 1]
            d2 = z - xref[i, 2]
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if dd > maxd2:
                maxd2 = dd
        if maxd2 > half_skin2:
            bad = build_neighbors(P, NB, C)
            counters[C_REBUILDS] += 1
            if bad >= 0:
                counters[C_STATUS] = NEIGHBOR_OVERFLOW
                counters[C_BAD] = bad
                counters[C_PARTNER] = -1
                return s
        compute_forces(P, NB, M, C, dt, t)
        for i in prange(n):
            if alive[i] == 0:
                continue
            im = 1.0 / mass[i]
            ii = 1.0 / inertia[i]
            v2 = 0.0
            for a in range(3):
                vel[i, a] += hdt * frc[i, a] * im
                omg[i, a] += hdt * trq[i, a] * ii
                v2 += vel[i, a] * vel[i, a]
            if v2 > v_moving * v_moving:
                moved[i] = t
        if _scan_errors(P, counters):
            return s + 1
        fb = 0.0
        fba = 0.0
        for i in range(n):
            fb += fbot[i]
            fba += fbar[i]
        acc[A_BAR] += fba * dt
        acc[A_BOTTOM] += fb * dt
        counters[C_STEPS] += 1
    return nsteps


@njit(cache=True)
def contact_forces(P, NB, M):
    """Diagnostic: every grain-grain contact with its stored spring, evaluated at
    the current state without changing anything. Returns (pairs (n, 2) int64,
    vals (n, 4): normal force [N], |tangential force| before the cap [N],
    friction mu [-], overlap [m]). Tangential force = -kt xi - gamma_t v_t."""
    n = P.pos.shape[0]
    total = 0
    for i in range(n):
        total += NB.cnt[i]
    pairs = np.empty((total, 2), np.int64)
    vals = np.empty((total, 4))
    c = 0
    for i in range(n):
        if P.alive[i] == 0:
            continue
        for k in range(NB.cnt[i]):
            j = NB.idx[i, k]
            if j <= i or P.alive[j] == 0:
                continue
            dx = P.pos[j, 0] - P.pos[i, 0]
            dy = P.pos[j, 1] - P.pos[i, 1]
            dz = P.pos[j, 2] - P.pos[i, 2]
            rsum = P.rad[i] + P.rad[j]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= rsum * rsum:
                continue
            r = math.sqrt(r2)
            delta = rsum - r
            nx = dx / r
            ny = dy / r
            nz = dz / r
            ap = r * P.rad[i] / rsum
            aq = r * P.rad[j] / rsum
            vr = np.empty(3)
            wn_i0 = P.omg[i, 1] * nz - P.omg[i, 2] * ny
            wn_i1 = P.omg[i, 2] * nx - P.omg[i, 0] * nz
            wn_i2 = P.omg[i, 0] * ny - P.omg[i, 1] * nx
            wn_j0 = P.omg[j, 1] * nz - P.omg[j, 2] * ny
            wn_j1 = P.omg[j, 2] * nx - P.omg[j, 0] * nz
            wn_j2 = P.omg[j, 0] * ny - P.omg[j, 1] * nx
            vr[0] = P.vel[i, 0] - P.vel[j, 0] + ap * wn_i0 + aq * wn_j0
            vr[1] = P.vel[i, 1] - P.vel[j, 1] + ap * wn_i1 + aq * wn_j1
            vr[2] = P.vel[i, 2] - P.vel[j, 2] + ap * wn_i2 + aq * wn_j2
            vapp = vr[0] * nx + vr[1] * ny + vr[2] * nz
            si = P.spc[i]
            sj = P.spc[j]
            rstar = P.rad[i] * P.rad[j] / rsum
            mstar = P.mass[i] * P.mass[j] / (P.mass[i] + P.mass[j])
            kn, kt, gn, gt = hertz_coefficients(M.p_ystar[si, sj], M.p_gstar[si, sj], rstar,
                                                mstar, M.p_beta[si, sj], delta)
            fn = normal_force(kn, gn, delta, vapp)
            f0 = -kt * NB.hist[i, k, 0] - gt * (vr[0] - vapp * nx)
            f1 = -kt * NB.hist[i, k, 1] - gt * (vr[1] - vapp * ny)
            f2 = -kt * NB.hist[i, k, 2] - gt * (vr[2] - vapp * nz)
            pairs[c, 0] = i
            pairs[c, 1] = j
            vals[c, 0] = fn
            vals[c, 1] = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            vals[c, 2] = M.p_mu[si, sj]
            vals[c, 3] = delta
            c += 1
    return pairs[:c], vals[:c]
