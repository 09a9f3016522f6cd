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

from .state import LISTS_ADAPTIVE, LISTS_FIXED, NEIGHBOR_OVERFLOW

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
def _margins(P, NB, C):
    """Each grain's margin s_i, squared, into NB.margin2 [m^2]: skin / 2 (the fixed and
    index lists; and a slow grain's), or, adaptive lists, the distance it covers in
    C.margin_steps steps at its present speed, at most C.margin_max [m]. A grain moving
    fast through the orifice then triggers a rebuild after tens of steps instead of
    a few, at the price of a few more listed partners for it alone."""
    margin2 = NB.margin2
    vel = P.vel
    base2 = 0.25 * C.skin * C.skin     # the expression of the fixed lists' drift test
    adaptive = C.lists == LISTS_ADAPTIVE
    for i in prange(P.pos.shape[0]):
        margin2[i] = base2
        if adaptive and P.alive[i] != 0:
            v = math.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
                          + vel[i, 2] * vel[i, 2])
            s = C.margin_steps * v * C.dt
            if s > 0.5 * C.skin:
                s = min(s, C.margin_max)
                margin2[i] = s * s


@njit(cache=True, inline="always")
def _listed(pos, rad, i, j, cut):
    """j within R_i + R_j + cut [m] of i (cut: the two margins, or the skin)."""
    dx = pos[j, 0] - pos[i, 0]
    dy = pos[j, 1] - pos[i, 1]
    dz = pos[j, 2] - pos[i, 2]
    rc = rad[i] + rad[j] + cut
    return dx * dx + dy * dy + dz * dz < rc * rc


@njit(cache=True, parallel=True)
def _find_partners(P, NB, C):
    """Every partner within R_i + R_j + skin [m] of each grain, forward ones (j > i)
    first, then reverse ones (into NB.idx, NB.nf, NB.cnt); NB.xref := the positions.
    Adaptive lists: a grain with a margin above skin / 2 (a fast one) searches C.wide
    cells each way for every grain within R_i + R_j + s_i + s_j; the others skip the
    fast grains, whose pairs with them :func:`_mirror_fast` adds. A grain with more
    than max_neighbors gets P.err = NEIGHBOR_OVERFLOW."""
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
    margin2 = NB.margin2
    c_skin = C.skin
    c_nx = C.nx
    c_ny = C.ny
    base2 = 0.25 * C.skin * C.skin
    adaptive = C.lists == LISTS_ADAPTIVE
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
        fast = adaptive and margin2[i] > base2
        reach = C.wide if fast else 1
        si = math.sqrt(margin2[i]) if fast else 0.0
        cf = 0   # forward partners, written from slot 0 up
        cr = 0   # reverse partners, written from slot m - 1 down
        for ddy in range(-reach, reach + 1):
            yy = cy + ddy
            if yy < 0 or yy >= c_ny:
                continue
            for ddx in range(-reach, reach + 1):
                xx = cx + ddx
                if xx < 0 or xx >= c_nx:
                    continue
                j = head[yy * c_nx + xx]
                while j >= 0:
                    if j != i:
                        if fast:
                            ok = _listed(pos, rad, i, j, si + math.sqrt(margin2[j]))
                        elif adaptive and margin2[j] > base2:
                            ok = False     # a fast partner: listed by its own search
                        else:
                            ok = _listed(pos, rad, i, j, c_skin)
                        if ok:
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


@njit(cache=True)
def _mirror_fast(P, NB, C):
    """Adaptive lists: each pair of a fast grain f with a grain j that is not fast, as
    f's search found it, into j's row too (forward if f > j, else reverse); serial, in
    index order (few grains are fast)."""
    n = P.pos.shape[0]
    idx = NB.idx
    ncnt = NB.cnt
    nf = NB.nf
    margin2 = NB.margin2
    base2 = 0.25 * C.skin * C.skin
    m = idx.shape[1]
    for f in range(n):
        if P.alive[f] == 0 or margin2[f] <= base2:
            continue
        for k in range(ncnt[f]):
            j = idx[f, k]
            if margin2[j] > base2:
                continue      # fast too: its own search listed f
            c = ncnt[j]
            if c >= m:
                P.err[j] = NEIGHBOR_OVERFLOW
                continue
            if f > j:         # forward in j's row: the reverse block moves up one
                idx[j, c] = idx[j, nf[j]]
                idx[j, nf[j]] = f
                nf[j] += 1
            else:
                idx[j, c] = f
            ncnt[j] = c + 1


@njit(cache=True, inline="always")
def _sort_ids(row, a, b):
    """Insertion sort of row[a:b] (a handful of partners)."""
    for p in range(a + 1, b):
        v = row[p]
        q = p - 1
        while q >= a and row[q] > v:
            row[q + 1] = row[q]
            q -= 1
        row[q + 1] = v


@njit(cache=True, parallel=True)
def _sort_partners(NB, n):
    """Index-ordered lists: each grain's forward and reverse partners by id, so that a
    pair's place in the force sums does not depend on the cells or the margins."""
    idx = NB.idx
    for i in prange(n):
        _sort_ids(idx[i], 0, NB.nf[i])
        _sort_ids(idx[i], NB.nf[i], NB.cnt[i])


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


# (not inline="always", unlike the gathers: inlined so, numba 0.68 made other stiff lists
# here, the relax campaign's fingerprint changed, tests/test_campaign_bits.py; 2026-12-25)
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
    """Rebuild the Verlet list (cutoff R_i + R_j + s_i + s_j, the margins of
    :func:`_margins`: skin / 2 each but for fast grains of adaptive lists): forward
    partners (j > i) first, then reverse ones, in the cells' order (fixed lists) or by
    id; the pair slots and the reverse lists; the spring of pairs that were already
    listed is kept. Returns the first overflowing grain or -1."""
    n = P.pos.shape[0]
    _keep_old_pairs(NB, n)
    _margins(P, NB, C)
    _cell_list(P, NB, C)
    _find_partners(P, NB, C)
    if C.lists == LISTS_ADAPTIVE:
        _mirror_fast(P, NB, C)
    if C.lists != LISTS_FIXED:
        _sort_partners(NB, n)
    _fill_pair_slots(P, NB)
    hard_slots(P, NB, C)
    err = P.err
    for i in range(n):
        if err[i] == NEIGHBOR_OVERFLOW:
            return i
    return -1
