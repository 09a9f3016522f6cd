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

import numpy as np
from numba import njit

from . import kernel as K
from .stats import N_STATS, summary_stats

# extra columns of discharge_batch: grains out, end time [s], status, clogs (all)
B_OUT, B_TEND, B_STATUS, B_CLOGS = range(N_STATS, N_STATS + 4)
N_BATCH = N_STATS + 4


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
        K.reset_ints(ints)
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
                      buf.clog_t[:n_clogs, 0], buf.clog_t[:n_clogs, 1],
                      buf.clog_i[:n_clogs, K.C_ENDED], buf.clog_i[:n_clogs, K.C_NOUT],
                      buf.clog_i[:n_clogs, K.C_SIZE], buf.clog_i[:n_clogs, K.C_ARCH_HARD],
                      thr, out[r])
        out[r, B_OUT] = n_out
        out[r, B_TEND] = t_end
        out[r, B_CLOGS] = n_clogs
