"""The per-grain pieces that the DEM's loops inline (``inline="always"``) into their
parallel bodies: the forces of the walls on a grain (front and back plates, side walls,
the bottom blocks with the orifice's edges), its body forces (gravity, the fill's drag,
the air flush), the force of one pair slot, and a grain's half kick and drift with the
flags the serial scans read. They apply the pure contact laws of
:mod:`dem_reference.contact` with the species factors of ``Materials``; the loops
that call them are :mod:`dem_reference.kernels` (one rate) and
:mod:`dem_reference.multirate` (the stiff sub-steps). Every array they write is passed
in by a local name (see the kernels' module docstring). SI units: [m], [s], [N], [kg].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contact import (contact_kinematics, hertz_scaled, normal_force, relax_decay,
                      relaxing_contact, tangential_force)
from .state import ESCAPED, F_EXIT, F_MOVED, F_NOT_FINITE, OVERLAP, SIDE_BITS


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


@njit(cache=True)
def _drift_flag(x, y, z, v0, v1, v2, x0, y0, z0, y_exit, margin2):
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
            and math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2)):
        return F_NOT_FINITE
    if y < y_exit:
        return F_EXIT
    d0 = x - x0
    d1 = y - y0
    d2 = z - z0
    if d0 * d0 + d1 * d1 + d2 * d2 > margin2:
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
def _store_kick_drift(pos, vel, omg, flag, xref, margin2, C, i, x0, x1, x2, v0, v1, v2,
                      w0, w1, w2):
    """Write the kicked and drifted grain i back, with its flag (F_* bits) for the
    serial scan: F_MOVED once it is its margin (NB.margin2) from where the list was
    built (the arrays P.pos, P.vel, P.omg, NB.flag, NB.xref, NB.margin2, passed by
    name: see _pair_forces)."""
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
                          C.y_exit, margin2[i])
