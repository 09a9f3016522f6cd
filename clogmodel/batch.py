"""Many discharges of one (scene, params) in one jitted call, each reduced to the
headline statistics of :func:`clogmodel.analysis.summary` as it ends.

This is the sweep's inner loop. The Python cost of a run (preparing the tables,
allocating buffers, building a record, summarising it with numpy) is larger than
the kernel itself for a 10,000-grain discharge (about 0.1-0.2 ms), so a sweep point
runs all its repetitions here: the buffers are allocated once, the statistics are
computed by :func:`summary_stats` inside the same nogil call, and Python only sees
one small array per batch. The record path (:func:`clogmodel.analysis.summary`) calls
the same :func:`summary_stats`, so both give the same numbers.

Units: times [s], masses [kg], flow rates [kg/s].
"""
from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
from numba import njit

from . import kernel as K
from .physics import eq2_ratio

# columns of the statistics array written by summary_stats
S_SIG, S_REL, S_FLUSHED, S_AVAL, S_AVAL_SUM, S_HARD, S_GRAINS, S_SPAN, S_MFLOW = range(9)
N_STATS = 9
# extra columns of discharge_batch: grains out, end time [s], status, clogs (all)
B_OUT, B_TEND, B_STATUS, B_CLOGS = range(N_STATS, N_STATS + 4)
N_BATCH = N_STATS + 4


@njit(cache=True, nogil=True)
def summary_stats(t, m, t_end, blocked, duration, ended, arch_size, arch_hard, thr, out):
    """Reduce one discharge to the sums behind its summary; writes out[:N_STATS].

    t: exit times [s] (sorted); m: exit masses [kg]; t_end: end of the run [s];
    blocked: the run ended blocked; per clog: duration [s], ended (kernel code:
    RELEASED, FLUSHED, STILL_BLOCKED), arch_size, arch_hard (hard grains in it);
    thr: the stop threshold [s]. A clog is significant if it lasted at least thr or
    did not release by itself. Avalanches are the runs of exits between stops >= thr;
    the last one counts only if the run ended blocked or stopped >= thr after it.
    Flow rate sums: span = time spent flowing (gaps < thr) [s], mflow = mass that
    left at the end of those gaps [kg]."""
    n_sig = 0
    n_rel = 0
    n_fl = 0
    hard = 0
    grains = 0
    for c in range(duration.shape[0]):
        rel = ended[c] == K.RELEASED
        if duration[c] >= thr or not rel:
            n_sig += 1
            if rel:
                n_rel += 1
            if ended[c] == K.FLUSHED:
                n_fl += 1
            if arch_size[c] > 0:
                hard += arch_hard[c]
                grains += arch_size[c]
    n = t.shape[0]
    n_aval = 0
    s_aval = 0
    span = 0.0
    mflow = 0.0
    if n > 0:
        start = 0
        for i in range(1, n):
            dt = t[i] - t[i - 1]
            if dt >= thr:
                n_aval += 1
                s_aval += i - start
                start = i
            else:
                span += dt
                mflow += m[i]
        if blocked or (t_end - t[n - 1]) >= thr:
            n_aval += 1
            s_aval += n - start
    out[S_SIG] = n_sig
    out[S_REL] = n_rel
    out[S_FLUSHED] = n_fl
    out[S_AVAL] = n_aval
    out[S_AVAL_SUM] = s_aval
    out[S_HARD] = hard
    out[S_GRAINS] = grains
    out[S_SPAN] = span
    out[S_MFLOW] = mflow


@njit(cache=True, nogil=True)
def discharge_batch(k, tables, rngs, state, buf, sp_mass, thr, out):
    """Run one discharge per row of rngs (uint64[R, 4] start states), reusing
    ``state`` and ``buf`` (a kernel State and Buffers with exits recorded), and write
    per run the statistics of :func:`summary_stats` and grains out, end time [s],
    status and clog count into out[R, N_BATCH]. A run whose clog buffer filled up
    gets status RUNNING and no statistics: the caller reruns it with growing
    buffers. sp_mass: mass per species code [kg]."""
    N = k.n_grains
    masses = np.empty(N)
    ints, floats = state.ints, state.floats
    for r in range(rngs.shape[0]):
        for j in range(4):
            state.rng[j] = rngs[r, j]
        ints[:] = 0
        ints[K.I_PENDING] = -1
        ints[K.I_FIRST] = 1
        ints[K.I_RES_N] = -1
        floats[:] = 0.0
        status = K.discharge(k, tables, state, buf)
        out[r, :] = math.nan
        out[r, B_STATUS] = status
        if status == K.RUNNING:
            continue
        n_out = ints[K.I_OUT]
        n_clogs = ints[K.I_CLOGS]
        for i in range(n_out):
            masses[i] = sp_mass[buf.exit_sp[i]]
        t_end = floats[K.F_T]
        summary_stats(buf.exit_t[:n_out], masses[:n_out], t_end, status == K.BLOCKED,
                      buf.clog_t[:n_clogs, 1], buf.clog_i[:n_clogs, K.C_ENDED],
                      buf.clog_i[:n_clogs, K.C_SIZE], buf.clog_i[:n_clogs, K.C_ARCH_HARD],
                      thr, out[r])
        out[r, B_OUT] = n_out
        out[r, B_TEND] = t_end
        out[r, B_CLOGS] = n_clogs


_Z95 = NormalDist().inv_cdf(0.975)
FINISH_COLUMNS = ("clogs", "released_share", "flushed", "avalanches", "mean_avalanche",
                  "X_hf", "X_hf_lo", "X_hf_hi", "p_ratio_eq2", "p_ratio_lo", "p_ratio_hi",
                  "flow_rate")
_INT_COLUMNS = ("clogs", "flushed", "avalanches")


@njit(cache=True, nogil=True)
def wilson(k, n, z):
    """Wilson score interval (lo, hi) of a binomial share k/n at normal quantile z;
    (nan, nan) when n = 0."""
    if n <= 0:
        return math.nan, math.nan
    p = k / n
    z2 = z * z
    den = 1 + z2 / n
    c = (p + z2 / (2 * n)) / den
    w = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / den
    return max(0.0, c - w), min(1.0, c + w)


@njit(cache=True, nogil=True)
def _finish(s, x_hf, z, out):
    """Rows of summary_stats -> rows of FINISH_COLUMNS (nan where undefined)."""
    nan = math.nan
    for r in range(s.shape[0]):
        n_sig, nav, grains, span = s[r, S_SIG], s[r, S_AVAL], s[r, S_GRAINS], s[r, S_SPAN]
        out[r, 0] = n_sig
        out[r, 1] = s[r, S_REL] / n_sig if n_sig > 0 else nan
        out[r, 2] = s[r, S_FLUSHED]
        out[r, 3] = nav
        out[r, 4] = s[r, S_AVAL_SUM] / nav if nav > 0 else nan
        X = s[r, S_HARD] / grains if grains > 0 else nan
        lo, hi = wilson(s[r, S_HARD], grains, z)  # its Wilson score interval
        out[r, 5], out[r, 6], out[r, 7] = X, lo, hi
        out[r, 8] = eq2_ratio(X, x_hf)
        out[r, 9] = eq2_ratio(lo, x_hf)
        out[r, 10] = eq2_ratio(hi, x_hf)
        out[r, 11] = s[r, S_MFLOW] / span if span > 0 else nan


def finish(stats: np.ndarray, x_hf: float) -> dict:
    """The summary columns (arrays, one value per run) from summary_stats rows:
    clogs, released_share [-], flushed, avalanches, mean_avalanche [grains], X_hf [-]
    with its 95 % Wilson interval X_hf_lo/X_hf_hi, p_ratio_eq2 [-] (Eq. 2) with
    p_ratio_lo/p_ratio_hi, flow_rate [kg/s]; nan where undefined."""
    s = np.ascontiguousarray(np.atleast_2d(np.asarray(stats, float)))
    out = np.empty((s.shape[0], len(FINISH_COLUMNS)))
    _finish(s, float(x_hf), _Z95, out)
    # counts of rows without statistics (a batch run to be rerun) read -1
    return {k: (np.nan_to_num(out[:, i], nan=-1).astype(np.int64) if k in _INT_COLUMNS
                else out[:, i]) for i, k in enumerate(FINISH_COLUMNS)}
