"""The numba kernel of the reduced-order discharge model.

One call runs one discharge (or resumes it) from explicit state: the random stream
(uint64[4], see :mod:`clogmodel.rng`), counters and the local reservoir. It returns a
status code; ``RUNNING`` means an output buffer filled up and the caller should grow
it and call again with the same state. Everything that depends on the fill height
(mean passing time, soft blocking probability, pressure) is tabulated by the caller
over the number of grains left, so the loop does no transcendental work.

The generative process, per arriving grain:
  1. the arriving grain is drawn from the reservoir near the orifice (or is the next
     grain of the bulk sequence);
  2. unless it is the first grain of an avalanche, it completes a blocking arch with
     probability p_soft(fill) or p_hf (times the local friction factor of the hard
     grains in the reservoir, where the friction acts locally);
  3. if it passes, the clock advances by a passing time (mean from Beverloo, shape
     from the quantile table, slower when crowded, faster for the first grains after
     the opening) and it is recorded as an exit;
  4. if it blocks, an arch is drawn (size, species and sites of its grains, hard
     grains in the next shell), and the clog is released after a Lomax time, flushed
     after the flush wait, or blocks for good.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .rng import uniform, uniform4

# status codes
RUNNING, EMPTY, TIME_LIMIT, BLOCKED = 0, 1, 2, 3
STATUS_NAMES = {EMPTY: "empty", TIME_LIMIT: "time_limit", BLOCKED: "blocked"}

# how clogs end (one home: clogmodel.clogs); BLOCKED above is the run's status
from .clogs import BLOCKED as STILL_BLOCKED, FLUSHED, RELEASED  # noqa: E402

# integer state slots
I_OUT, I_CLOGS, I_BULK, I_BULK_HARD, I_RES_N, I_RES_HARD, I_PENDING, I_PEND_ID, \
    I_PEND_SP, I_SERIES, I_STATUS, I_FIRST, I_SINCE = range(13)
N_ISTATE = 13
# I_SINCE before the first stop: no restart yet (beyond any restart table)
NO_RESTART = 1 << 62
# float state slots: time and its Kahan compensation
F_T, F_COMP = 0, 1
N_FSTATE = 2

# integer clog columns
C_NOUT, C_ENDED, C_SIZE, C_COMPLETING, C_ARCH_HARD, C_ARCH_HARD_LAT, C_SHELL_HARD, \
    C_SHELL_SIZE, C_NEAR, C_LEFT = range(10)
N_CLOG_INT = 10
MAX_ARCH = 6


class KParams(NamedTuple):
    """Scalar parameters of one discharge, in kernel units (SI)."""
    n_grains: int          # grains in the fill
    n_hard: int            # hard grains among them
    stride: int            # grains per table bin
    p_hf: float            # blocking probability of a hard grain [-]
    lateral_weight: float  # lateral-site weight of a hard arch grain [-]
    site_ratio: float      # p_hf/p_hyd of the other arch sites [-], 0: p_hf/p_soft
    perm_soft: float       # permanence of an arch without hard grains [-]
    perm_per_hard: float   # added permanence per hard arch grain [-]
    rel_scale: float       # Lomax scale [s]
    rel_hard_factor: float  # scale factor per hard grain near [-]
    rel_shell_weight: float  # weight of the next shell's hard grains in that count [-]
    rel_alpha: float       # Lomax tail exponent [-], inf: the exponential
    flush_wait: float      # wait before an air flush [s], inf = never
    max_time: float        # end of the run [s], inf = none
    crowd_threshold: int   # hard grains in the reservoir above which flow slows
    crowd_factor: float    # passing-time multiplier when crowded [-]
    crowd_min_left: int    # crowding only with at least this many grains left
    reservoir_size: int    # grains in the reservoir
    use_reservoir: bool
    use_arch: bool
    use_release: bool
    use_crowding: bool
    record_exits: bool
    series_stride: int     # one series sample every this many exits
    stop_threshold: float = 1.0  # a stop this long [s] restarts the flow (Tables.restart)


class Tables(NamedTuple):
    """fill: float64[2, nbins] rows (mean passing time [s], p_soft [-]) by
    grains-left // stride; quantiles: float64[nq] passing-time factors (mean 1) at
    equally spaced probabilities; size_cdf: float64[5] CDF of arch sizes 2..6;
    opening: float64[n] passing-time factors of the first n grains out (the opening
    transient; empty: none); local: float64[R + 1] blocking factors by the hard grains
    in the reservoir (the friction acting locally; empty: none); site_pressure:
    float64[nbins] factors of the arch sites' ratio by grains-left // stride (empty:
    none); restart: float64[n] blocking factors of the grains arriving when 0, 1, ...
    grains have left since the last stop >= KParams.stop_threshold ended (empty:
    none)."""
    fill: np.ndarray
    quantiles: np.ndarray
    size_cdf: np.ndarray
    opening: np.ndarray
    local: np.ndarray
    site_pressure: np.ndarray
    restart: np.ndarray = np.zeros(0)


class State(NamedTuple):
    """rng: uint64[4]; ints: int64[N_ISTATE]; floats: float64[N_FSTATE];
    res_id: int64[R], res_sp: int8[R] the reservoir."""
    rng: np.ndarray
    ints: np.ndarray
    floats: np.ndarray
    res_id: np.ndarray
    res_sp: np.ndarray


class Buffers(NamedTuple):
    """Outputs. Exits (length N, or 0 when not recorded); clogs (capacity rows);
    series: float64[n, 2] (time [s], grains left)."""
    exit_t: np.ndarray
    exit_id: np.ndarray
    exit_sp: np.ndarray
    exit_near: np.ndarray
    clog_t: np.ndarray     # float64[cap, 2]: start [s], duration [s]
    clog_i: np.ndarray     # int64[cap, N_CLOG_INT]
    clog_arch: np.ndarray  # int8[cap, MAX_ARCH]: species by site, -1 empty
    series: np.ndarray


@njit(cache=True)
def reset_ints(ints):
    """The integer state of a fresh discharge: nothing out, no grain pending, the next
    one the first of an avalanche, the reservoir not yet filled, no stop yet."""
    ints[:] = 0
    ints[I_PENDING] = -1
    ints[I_FIRST] = 1
    ints[I_RES_N] = -1  # reservoir not yet filled
    ints[I_SINCE] = NO_RESTART


def new_state(rng: np.ndarray, reservoir_size: int) -> State:
    """Fresh state for a discharge; the reservoir is filled on the first call."""
    ints = np.zeros(N_ISTATE, np.int64)
    reset_ints(ints)
    return State(rng.copy(), ints, np.zeros(N_FSTATE), np.zeros(max(reservoir_size, 1), np.int64),
                 np.zeros(max(reservoir_size, 1), np.int8))


@njit(cache=True, inline="always")
def _draw_bulk(k, rng, ints):
    """Next grain of the bulk: hard with probability (hard left)/(grains left), which
    makes the bulk order a uniformly random permutation of the fill."""
    n = ints[I_BULK]
    left = k.n_grains - n
    hard_left = k.n_hard - ints[I_BULK_HARD]
    sp = 0
    if hard_left > 0 and uniform(rng) * left < hard_left:
        sp = 1
        ints[I_BULK_HARD] += 1
    ints[I_BULK] = n + 1
    return n, sp


@njit(inline="always")
def _kahan_add(t, comp, dt):
    """Kahan-compensated t += dt: returns (t, comp). Times stay accurate over 1e8
    passages."""
    y = dt - comp
    tn = t + y
    return tn, (tn - t) - y


@njit(inline="always")
def _bulk_species(s0, s1, s2, s3, n_bulk, bulk_hard, N, n_hard):
    """Species of the next bulk grain, hard with probability (hard left)/(grains left)
    (so the bulk order is a uniformly random permutation of the fill): returns
    (species, bulk_hard, s0, s1, s2, s3)."""
    sp = 0
    hard_left = n_hard - bulk_hard
    if hard_left > 0:
        u, s0, s1, s2, s3 = uniform4(s0, s1, s2, s3)
        # branch-free: the species is a coin the predictor cannot learn
        sp = np.int64(u * (N - n_bulk) < hard_left)
        bulk_hard += sp
    return sp, bulk_hard, s0, s1, s2, s3


@njit(cache=True)
def _draw_arch(k, tables, rng, row, completing_sp, x_local, p_soft, ratio, arch):
    """Arch of a new clog into arch[:] (species by site, -1 empty) and row[] counts.
    The completing grain takes a site; each other site is hard with the weight of
    Eq. 1 at the local hard fraction (with the ratio ``ratio``, the site ratio at the
    clog's pressure, or p_hf/p_soft when site_ratio is 0); hard grains prefer the two
    lateral sites."""
    for j in range(MAX_ARCH):
        arch[j] = -1
    if k.site_ratio > 0.0:
        num = x_local * ratio
        den = num + (1.0 - x_local)
    else:
        num = x_local * k.p_hf
        den = num + (1.0 - x_local) * p_soft
    big_x = num / den if den > 0.0 else x_local
    u = uniform(rng)
    size = 2
    while size < 6 and u >= tables.size_cdf[size - 2]:
        size += 1
    n_hard = completing_sp
    for j in range(size - 1):
        if uniform(rng) < big_x:
            n_hard += 1
    # place the hard grains: lateral sites 0 and size-1 weigh lateral_weight
    for j in range(size):
        arch[j] = 0
    n_lat = 0
    for h in range(n_hard):
        total = 0.0
        for j in range(size):
            if arch[j] == 0:
                total += k.lateral_weight if (j == 0 or j == size - 1) else 1.0
        u = uniform(rng) * total
        acc = 0.0
        pick = -1
        for j in range(size):
            if arch[j] == 0:
                pick = j
                acc += k.lateral_weight if (j == 0 or j == size - 1) else 1.0
                if u < acc:
                    break
        arch[pick] = 1
        if pick == 0 or pick == size - 1:
            n_lat += 1
    shell_size = size + 1
    shell_hard = 0
    for j in range(shell_size):
        if uniform(rng) < x_local:
            shell_hard += 1
    row[C_SIZE] = size
    row[C_ARCH_HARD] = n_hard
    row[C_ARCH_HARD_LAT] = n_lat
    row[C_SHELL_HARD] = shell_hard
    row[C_SHELL_SIZE] = shell_size


@njit(cache=True)
def _release_time(k, rng, arch_hard, near_hard):
    """Lifetime of a clog [s]: inf if permanent, else Lomax (the exponential of mean
    scale for alpha = inf, its limit) with a scale that grows with the hard grains in
    the arch and, by the shell weight, in the next shell (near_hard: arch + shell)."""
    if not k.use_release:
        return np.inf
    stay = (1.0 - k.perm_soft) * (1.0 - k.perm_per_hard) ** arch_hard
    if uniform(rng) >= stay:
        return np.inf
    if k.rel_shell_weight == 1.0:      # the arch and the whole shell (integer power)
        scale = k.rel_scale * k.rel_hard_factor ** near_hard
    else:
        n = arch_hard + k.rel_shell_weight * (near_hard - arch_hard)
        scale = k.rel_scale * k.rel_hard_factor ** n
    u = uniform(rng)
    if k.rel_alpha == np.inf:
        return -scale * np.log1p(-u)
    return scale * ((1.0 - u) ** (-1.0 / k.rel_alpha) - 1.0)


@njit(cache=True, nogil=True)
def discharge(k, tables, state, out):
    """Run (or resume) one discharge. Returns a status code (module constants).

    The hot state (counters, clock, random stream) lives in local variables so that
    it stays in registers; it is written back to ``state`` before every return and
    around the (rare) clog events, which use the array form of the stream. The loop
    is compiled once per (reservoir on/off, passing times sampled or regular), each
    copy without the other's branches and live variables."""
    rng, ints = state.rng, state.ints
    res_id, res_sp = state.res_id, state.res_sp
    N = k.n_grains
    if ints[I_RES_N] < 0:  # first call: fill the reservoir from the bulk
        ints[I_RES_N] = 0
        if k.use_reservoir:
            m = min(k.reservoir_size, N)
            for j in range(m):
                gid, sp = _draw_bulk(k, rng, ints)
                res_id[j] = gid
                res_sp[j] = sp
                ints[I_RES_HARD] += sp
            ints[I_RES_N] = m
    sampled = tables.quantiles.shape[0] > 1
    if k.use_reservoir:
        if sampled:
            return _loop(k, tables, state, out, True, True)
        return _loop(k, tables, state, out, True, False)
    if sampled:
        return _loop(k, tables, state, out, False, True)
    return _loop(k, tables, state, out, False, False)


@njit(inline="always")
def _loop(k, tables, state, out, use_reservoir, sampled):
    """The discharge loop of :func:`discharge`; use_reservoir and sampled are
    constants at each call site, so each copy keeps only its own branches.

    Why it is one long function: it loads the run's state (the RNG words, counters,
    time and its Kahan compensation, ~25 scalars) into locals once, so that LLVM keeps
    them in registers for the whole loop, and stores them back once. Split into
    per-event functions, every event would pass that state through memory or through
    two dozen arguments; the rare event (a clog) is already apart in :func:`_clog`, and
    the draws in :func:`_draw_bulk`, :func:`_draw_arch` and :func:`_release_time`."""
    rng, ints, floats = state.rng, state.ints, state.floats
    res_id, res_sp = state.res_id, state.res_sp
    N = k.n_grains
    cap = out.clog_t.shape[0]
    fill = tables.fill
    tau_b = fill[0]
    psoft_b = fill[1]
    q = tables.quantiles
    opening = tables.opening
    n_open = opening.shape[0]
    restart = tables.restart
    n_restart = restart.shape[0]
    stop_threshold = k.stop_threshold
    local = tables.local
    use_local = use_reservoir and local.shape[0] > 0
    nq1 = q.shape[0] - 1
    nq1f = float(nq1)
    # -- load the state into locals
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    n_out = ints[I_OUT]
    n_clogs = ints[I_CLOGS]
    n_bulk = ints[I_BULK]
    bulk_hard = ints[I_BULK_HARD]
    res_n = ints[I_RES_N]
    res_nf = float(res_n)
    res_hard = ints[I_RES_HARD]
    pending = ints[I_PENDING]
    pend_id = ints[I_PEND_ID]
    pend_sp = ints[I_PEND_SP]
    n_series = ints[I_SERIES]
    series_cap = out.series.shape[0]
    first = ints[I_FIRST]
    since = ints[I_SINCE]
    t = floats[F_T]
    comp = floats[F_COMP]
    n_hard = k.n_hard
    stride = k.stride
    p_hf = k.p_hf
    max_time = k.max_time
    record_exits = k.record_exits
    use_crowding = k.use_crowding
    crowd_threshold = k.crowd_threshold
    crowd_min_left = k.crowd_min_left
    crowd_factor = k.crowd_factor
    series_stride = k.series_stride
    # exits until the next series sample
    next_sample = (series_stride - n_out % series_stride) % series_stride
    # the table bin b = n_left // stride, kept by counting down (no division per grain)
    n_left = N - n_out
    b = n_left // stride
    bin_lo = b * stride
    status = RUNNING
    if n_clogs >= cap:
        N = n_out  # no loop, status RUNNING: the caller grows the buffers and calls again
    while n_out < N:
        # 1. the arriving grain
        slot = -1
        if use_reservoir:
            if pending >= 0:
                slot = pending
            else:
                u, s0, s1, s2, s3 = uniform4(s0, s1, s2, s3)
                slot = int(u * res_nf)
            gid = res_id[slot]
            sp = np.int64(res_sp[slot])
            near = res_hard
        else:
            if pending >= 0:
                gid = pend_id
                sp = pend_sp
            else:
                gid = n_bulk
                sp, bulk_hard, s0, s1, s2, s3 = _bulk_species(s0, s1, s2, s3, n_bulk,
                                                              bulk_hard, N, n_hard)
                n_bulk += 1
            near = -1
        pending = -1
        # 2. does it complete an arch?
        if first == 0:
            p_soft = psoft_b[b]
            p = p_soft if sp == 0 else p_hf  # a select, not a branch
            if use_local:
                p *= local[near]
            if since < n_restart:
                p *= restart[since]
            u, s0, s1, s2, s3 = uniform4(s0, s1, s2, s3)
            if u < p:
                # a clog (rare): hand the stream to the array form for the cold path
                rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
                status, life = _clog(k, tables, rng, out, n_clogs, t, n_out, sp, near,
                                     n_left, b, res_hard, res_n, bulk_hard, n_bulk,
                                     use_reservoir)
                s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
                n_clogs += 1
                if life >= stop_threshold:
                    since = 0     # the flow restarts after a stop
                # the completing grain waits at the orifice and passes first
                first = 1
                if use_reservoir:
                    pending = slot
                else:
                    pending = 1
                    pend_id = gid
                    pend_sp = sp
                if status != RUNNING:
                    t = t + life
                    comp = 0.0
                    break
                t, comp = _kahan_add(t, comp, life)
                if n_clogs >= cap:
                    break  # status RUNNING: the caller grows the buffers and calls again
                continue
        first = 0
        # 3. it passes
        dt = tau_b[b]
        if sampled:
            u, s0, s1, s2, s3 = uniform4(s0, s1, s2, s3)
            x = u * nq1f
            j = int(x)
            f = x - j
            dt *= q[j] * (1.0 - f) + q[j + 1] * f
        if use_crowding and near > crowd_threshold and n_left >= crowd_min_left:
            dt *= crowd_factor
        if n_out < n_open:
            dt *= opening[n_out]
        if t + dt > max_time:
            # the grain would pass after the end of the run: it stays
            if use_reservoir:
                pending = slot
            else:
                pending = 1
                pend_id = gid
                pend_sp = sp
            t = max_time
            comp = 0.0
            status = TIME_LIMIT
            break
        t, comp = _kahan_add(t, comp, dt)
        if record_exits:
            out.exit_t[n_out] = t
            out.exit_id[n_out] = gid
            out.exit_sp[n_out] = sp
            out.exit_near[n_out] = near
        n_out += 1
        n_left -= 1
        since += 1
        if n_left < bin_lo:
            b -= 1
            bin_lo -= stride
        if next_sample == 0:
            if n_series < series_cap:
                out.series[n_series, 0] = t
                out.series[n_series, 1] = n_left
                n_series += 1
            next_sample = series_stride
        next_sample -= 1
        # refill the reservoir slot from the bulk
        if use_reservoir:
            res_hard -= sp
            if n_bulk < N:
                nsp, bulk_hard, s0, s1, s2, s3 = _bulk_species(s0, s1, s2, s3, n_bulk,
                                                               bulk_hard, N, n_hard)
                res_id[slot] = n_bulk
                res_sp[slot] = nsp
                res_hard += nsp
                n_bulk += 1
            else:
                last = res_n - 1
                res_id[slot] = res_id[last]
                res_sp[slot] = res_sp[last]
                res_n = last
                res_nf = float(last)
    N = k.n_grains
    if status == RUNNING and n_out >= N:
        status = EMPTY
    # -- write the state back
    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
    ints[I_OUT] = n_out
    ints[I_CLOGS] = n_clogs
    ints[I_BULK] = n_bulk
    ints[I_BULK_HARD] = bulk_hard
    ints[I_RES_N] = res_n
    ints[I_RES_HARD] = res_hard
    ints[I_PENDING] = pending
    ints[I_PEND_ID] = pend_id
    ints[I_PEND_SP] = pend_sp
    ints[I_SERIES] = n_series
    ints[I_FIRST] = first
    ints[I_SINCE] = since
    ints[I_STATUS] = status
    floats[F_T] = t
    floats[F_COMP] = comp
    return status


@njit(cache=True)
def _clog(k, tables, rng, out, i, start, n_out, sp, near, n_left, b, res_hard, res_n,
          bulk_hard, n_bulk, use_reservoir):
    """Record clog i (the cold path of the loop: not inlined, so that the hot loop
    keeps its registers): its arch, how and when it ends. Returns (status, life):
    RUNNING or the run's end (TIME_LIMIT, BLOCKED) and the clog's duration [s]."""
    N = k.n_grains
    row = out.clog_i[i]
    row[C_NOUT] = n_out
    row[C_COMPLETING] = sp
    row[C_NEAR] = near
    row[C_LEFT] = n_left
    if use_reservoir:
        x_local = res_hard / res_n
    else:
        x_local = (k.n_hard - bulk_hard + sp) / (N - n_bulk + 1)
    p_soft = tables.fill[1, b]
    if k.use_arch:
        ratio = k.site_ratio
        if tables.site_pressure.shape[0] > 0:
            ratio *= tables.site_pressure[b]
        _draw_arch(k, tables, rng, row, sp, x_local, p_soft, ratio, out.clog_arch[i])
        near_hard = row[C_ARCH_HARD] + row[C_SHELL_HARD]
    else:
        for j in range(MAX_ARCH):
            out.clog_arch[i, j] = -1
        row[C_SIZE] = 0
        row[C_ARCH_HARD] = sp
        row[C_ARCH_HARD_LAT] = 0
        row[C_SHELL_HARD] = 0
        row[C_SHELL_SIZE] = 0
        near_hard = sp
    life = _release_time(k, rng, row[C_ARCH_HARD], near_hard)
    ended = RELEASED
    status = RUNNING
    if life >= k.flush_wait:
        life = k.flush_wait
        ended = FLUSHED
    if start + life > k.max_time:  # covers life = inf with a finite max_time
        life = max(k.max_time - start, 0.0)
        ended = STILL_BLOCKED
        status = TIME_LIMIT
    elif life == np.inf:
        life = 0.0  # the record ends at the clog
        ended = STILL_BLOCKED
        status = BLOCKED
    out.clog_t[i, 0] = start
    out.clog_t[i, 1] = life
    row[C_ENDED] = ended
    return status, life


def _drop_stale_caches():
    """numba checks a cached kernel against its own file only: an edit of the random
    numbers, the clog codes, the laws or the statistics must recompile the reduced
    model's kernels (this module's and clogmodel.batch's; clogmodel.jitcache)."""
    import sys
    from pathlib import Path

    from .jitcache import invalidate_stale
    here = Path(__file__).parent
    invalidate_stale(sys.modules[__name__], [here / f"{m}.py" for m in JIT_MODULES],
                     "clogmodel")


# the modules whose code the reduced model's kernels compile (kernel.py, batch.py)
JIT_MODULES = ("clogs", "rng", "laws", "stats", "kernel", "batch")
_drop_stale_caches()
