"""The Verlet neighbour list of the DEM (half list, pairs in compressed rows): cell
list, partners within R_i + R_j + skin, pair slots with their contact memory carried
over from the last build, reverse lists. Serial prefix sums and parallel passes over
grains, so a build gives the same bits on any thread count. See
:class:`dem_reference.state.Neighbors`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .state import NEIGHBOR_OVERFLOW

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
def _keep_old_pairs(NB, n):
    """Copy the pair slots of the last build (for the spring look-up)."""
    off = NB.off
    pj = NB.pj
    hist = NB.hist
    off_old = NB.off_old
    pj_old = NB.pj_old
    hist_old = NB.hist_old
    for i in prange(n + 1):
        off_old[i] = off[i]
    hw = hist.shape[1]
    for p in prange(off[n]):
        pj_old[p] = pj[p]
        for c in range(hw):
            hist_old[p, c] = hist[p, c]


@njit(cache=True)
def _cell_list(P, NB, C):
    """Cell list of the living grains (serial, by index: deterministic order)."""
    head = NB.head
    nxt = NB.nxt
    pos = P.pos
    alive = P.alive
    head[:] = -1
    for i in range(P.pos.shape[0] - 1, -1, -1):
        if alive[i] == 0:
            continue
        cx, cy = _cell_of(C, pos[i, 0], pos[i, 1])
        c = cy * C.nx + cx
        nxt[i] = head[c]
        head[c] = i


@njit(cache=True, parallel=True)
def _find_partners(P, NB, C):
    """Every partner within R_i + R_j + skin [m] of each grain, forward ones (j > i)
    first, then reverse ones (into NB.idx, NB.nf, NB.cnt); NB.xref := the positions.
    A grain with more than max_neighbors gets P.err = NEIGHBOR_OVERFLOW."""
    n = P.pos.shape[0]
    pos = P.pos
    rad = P.rad
    alive = P.alive
    err = P.err
    idx = NB.idx
    ncnt = NB.cnt
    nf = NB.nf
    xref = NB.xref
    head = NB.head
    nxt = NB.nxt
    c_skin = C.skin
    c_nx = C.nx
    c_ny = C.ny
    m = idx.shape[1]
    for i in prange(n):
        ncnt[i] = 0
        nf[i] = 0
        xref[i, 0] = pos[i, 0]
        xref[i, 1] = pos[i, 1]
        xref[i, 2] = pos[i, 2]
        if alive[i] == 0:
            continue
        cx, cy = _cell_of(C, pos[i, 0], pos[i, 1])
        cf = 0   # forward partners, written from slot 0 up
        cr = 0   # reverse partners, written from slot m - 1 down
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
                            if j > i:
                                if cf + cr < m:
                                    idx[i, cf] = j
                                cf += 1
                            else:
                                if cf + cr < m:
                                    idx[i, m - 1 - cr] = j
                                cr += 1
                    j = nxt[j]
        if cf + cr > m:
            err[i] = NEIGHBOR_OVERFLOW
            cr = min(cr, m)
            cf = m - cr
        # the reverse block [m - cr, m) moves down behind the forward one
        for r in range(cr):
            idx[i, cf + r] = idx[i, m - cr + r]
        nf[i] = cf
        ncnt[i] = cf + cr


@njit(cache=True, parallel=True)
def _fill_pair_slots(P, NB):
    """Pair slots and reverse lists from NB.idx (serial prefix sums; the capacity only
    binds on an overflow, flagged in P.err); the spring of a pair already listed at
    the last build is carried over, a new pair starts at zero."""
    n = P.pos.shape[0]
    err = P.err
    idx = NB.idx
    ncnt = NB.cnt
    nf = NB.nf
    off = NB.off
    pj = NB.pj
    hist = NB.hist
    roff = NB.roff
    rl = NB.rl
    off_old = NB.off_old
    pj_old = NB.pj_old
    hist_old = NB.hist_old
    cap = pj.shape[0]
    off[0] = 0
    roff[0] = 0
    for i in range(n):
        a = nf[i]
        b = ncnt[i] - nf[i]
        if off[i] + a > cap or roff[i] + b > cap:
            err[i] = NEIGHBOR_OVERFLOW
            a = min(a, cap - off[i])
            b = min(b, cap - roff[i])
        off[i + 1] = off[i] + a
        roff[i + 1] = roff[i] + b
    hw = hist.shape[1]
    for i in prange(n):
        o = off[i]
        o0 = off_old[i]
        o1 = off_old[i + 1]
        for k in range(off[i + 1] - o):
            j = idx[i, k]
            pj[o + k] = j
            found = -1
            for q in range(o0, o1):
                if pj_old[q] == j:
                    found = q
                    break
            for c in range(hw):
                hist[o + k, c] = hist_old[found, c] if found >= 0 else 0.0
    for i in prange(n):
        ro = roff[i]
        for r in range(roff[i + 1] - ro):
            j = idx[i, nf[i] + r]
            rl[ro + r] = -1   # only with an overflow (the run stops)
            for q in range(off[j], off[j + 1]):
                if pj[q] == i:
                    rl[ro + r] = q
                    break


@njit(cache=True)
def _hard_pairs(i, spc, hard, NB, a, b, write):
    """Scan grain i's lists for hard partners: its forward slots and the slots of its
    reverse pairs, in list order; with ``write`` stored into NB.hs from a and NB.hrs from
    b. Returns the ends (a, b)."""
    off = NB.off
    pj = NB.pj
    rl = NB.rl
    first = NB.nf[i]
    r0 = NB.roff[i]
    for k in range(np.uint64(off[i]), np.uint64(off[i + 1])):
        if spc[np.uint64(pj[k])] == hard:
            if write:
                NB.hs[a] = k
            a += 1
    for r in range(r0, NB.roff[i + 1]):
        if rl[r] >= 0 and spc[np.uint64(NB.idx[i, first + r - r0])] == hard:
            if write:
                NB.hrs[b] = rl[r]
            b += 1
    return a, b


@njit(cache=True, parallel=True)
def hard_slots(P, NB, C):
    """The hard-hard pairs of each hard grain, in the order of its lists: the forward
    slots with a hard partner (NB.hs from NB.hoff[i]) and the slots of its reverse pairs
    with a hard partner (NB.hrs from NB.hroff[i]); what the multirate sub-steps read
    instead of scanning every neighbour (the same pairs in the same order: the same
    bits). Empty lists for soft grains, and for every grain in single rate. Counted,
    summed in index order, then written."""
    n = P.pos.shape[0]
    spc = P.spc
    hard = C.hard_code
    hoff = NB.hoff
    hroff = NB.hroff
    multi = C.nsub > 1
    for i in prange(n):
        a, b = 0, 0
        if multi and spc[i] == hard:
            a, b = _hard_pairs(i, spc, hard, NB, 0, 0, False)
        hoff[i + 1] = a
        hroff[i + 1] = b
    hoff[0] = 0
    hroff[0] = 0
    for i in range(n):
        hoff[i + 1] += hoff[i]
        hroff[i + 1] += hroff[i]
    for i in prange(n):
        if hoff[i + 1] > hoff[i] or hroff[i + 1] > hroff[i]:
            _hard_pairs(i, spc, hard, NB, hoff[i], hroff[i], True)


@njit(cache=True)
def build_neighbors(P, NB, C):
    """Rebuild the Verlet list (cutoff R_i + R_j + skin): forward partners (j > i)
    first, then reverse ones; the pair slots and the reverse lists; the spring of
    pairs that were already listed is kept. Returns the first overflowing grain
    or -1."""
    n = P.pos.shape[0]
    _keep_old_pairs(NB, n)
    _cell_list(P, NB, C)
    _find_partners(P, NB, C)
    _fill_pair_slots(P, NB)
    hard_slots(P, NB, C)
    err = P.err
    for i in range(n):
        if err[i] == NEIGHBOR_OVERFLOW:
            return i
    return -1
