"""Multirate time integration of the DEM (Config.nsub > 1, DEMSettings.substeps): the
hard grains' stiff contacts (hard-hard, hard-wall) in nsub sub-steps of dt / nsub inside
each step dt of the slow ones. The loops here are called by
:func:`dem_reference.kernels.advance` and :func:`~dem_reference.kernels.compute_forces`;
the per-grain pieces they inline are :mod:`dem_reference.pergrain`. Tests:
tests/test_dem_multirate.py. SI units: [m], [s], [N], [kg].
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .neighbors import build_neighbors
from .pergrain import _kick_drift_one, _pair_slot, _plates, _sides, _store_kick_drift
from .state import (A_BAR, A_BOTTOM, C_BAD, C_PARTNER, C_REBUILDS, C_STATUS, F_MOVED,
                    F_NOT_FINITE, NEIGHBOR_OVERFLOW, NOT_FINITE)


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


@njit(cache=True, inline="always")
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
    margin2 = NB.margin2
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
            _store_kick_drift(pos, vel, omg, flag, xref, margin2, C, i, x0, x1, x2, v0, v1,
                              v2, w0, w1, w2)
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
    margin2 = NB.margin2
    for q in prange(ids.shape[0]):
        i = ids[q]
        if P.alive[i] == 0:
            continue
        x0, x1, x2, v0, v1, v2, w0, w1, w2 = _kick_drift_one(
            pos[i, 0], pos[i, 1], pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2],
            omg[i, 0], omg[i, 1], omg[i, 2], sfrc[i, 0] + frc[i, 0], sfrc[i, 1] + frc[i, 1],
            sfrc[i, 2] + frc[i, 2], strq[i, 0] + trq[i, 0], strq[i, 1] + trq[i, 1],
            strq[i, 2] + trq[i, 2], 1.0 / P.mass[i], 1.0 / P.inertia[i], h)
        _store_kick_drift(pos, vel, omg, flag, xref, margin2, C, i, x0, x1, x2, v0, v1,
                          v2, w0, w1, w2)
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
