"""The Python face of the reduced model: validate, tabulate, run the kernel, pack the record.

>>> from clogmodel import Scene, analysis, simulate
>>> rec = simulate(Scene(), seed=1)          # the paper's 10 % mixture, D = 11 mm
>>> analysis.summary(rec)["mean_avalanche"]   # grains per avalanche (stops >= 1 s)
"""
from __future__ import annotations

import datetime as _dt
import functools
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from . import kernel as K
from . import physics
from .laws import width_flow_factor
from .params import Params, default_params
from .rng import seed_state, seed_states
from .scene import Scene, SceneError
from .seeds import check_seed, derive_seeds
from .stats import N_STATS, finish

if TYPE_CHECKING:     # the annotation only: record is imported where it is used
    from .record import Record

__all__ = ["simulate", "simulate_many", "simulate_summary", "derive_seeds", "MAX_TABLE_BINS"]

ENGINE = "clogmodel"
MAX_TABLE_BINS = 65536      # fill tables are exact per grain up to this many grains
# the clock must resolve the shortest passing time to this fraction of itself, so that
# exit gaps, stops (gap >= threshold) and flow rates keep their values: a time T in
# float64 is resolved to T / 2**52, so times are bounded by TIME_RESOLUTION * 2**52 *
# the shortest passing time (time_bound)
TIME_RESOLUTION = 1e-6
N_QUANTILES = 4097
MAX_SERIES = 2000


def _version() -> str:
    from . import __version__
    return __version__


@functools.lru_cache(maxsize=64)
def passing_quantiles(sigma: float) -> np.ndarray:
    """Quantile table of the passing-time factor (log-normal, mean exactly 1 under
    linear interpolation) at equally spaced probabilities; [1.0] when sigma = 0."""
    if sigma == 0.0:
        return np.ones(1)
    from statistics import NormalDist  # (scipy.special would cost 0.1 s of import)
    n = N_QUANTILES
    u = np.clip(np.linspace(0.0, 1.0, n), 0.5 / n, 1.0 - 0.5 / n)
    ppf = NormalDist().inv_cdf
    q = np.exp(sigma * np.array([ppf(v) for v in u]))
    mean = (q.sum() - 0.5 * (q[0] + q[-1])) / (n - 1)
    q = q / mean
    q.setflags(write=False)
    return q


class Prepared:
    """Everything the kernel needs for one (scene, params), computed once."""

    def __init__(self, scene: Scene, params: Params, record_exits: bool):
        if not isinstance(scene, Scene):
            raise SceneError(f"scene = {scene!r}: must be a clogmodel.Scene")
        if not isinstance(params, Params):
            raise SceneError(f"params = {params!r}: must be clogmodel.Params")
        fp, bp, rp, ap, lp = params.flow, params.blocking, params.reservoir, params.arch, \
            params.release
        if fp.crowding and not rp.enabled:
            raise SceneError("flow.crowding = true needs reservoir.enabled = true "
                             "(the hard grains near the orifice are reservoir state): "
                             "switch it off with the reservoir, --set flow.crowding=false")
        if bp.friction_local and (bp.friction_gain or bp.orifice_length_friction) \
                and not rp.enabled:
            raise SceneError("blocking.friction_local = true needs reservoir.enabled = true "
                             "(the hard grains near the orifice are reservoir state): "
                             "switch it off with the reservoir, "
                             "--set blocking.friction_local=false")
        if bp.near_hard_gain and not rp.enabled:
            raise SceneError("blocking.near_hard_gain needs reservoir.enabled = true (the "
                             "hard grains near the orifice are reservoir state): switch it "
                             "off with the reservoir, --set blocking.near_hard_gain=0")
        if fp.width_gain and width_flow_factor(fp.width_gain, scene.silo.width,
                                               fp.reference_width) <= 0:
            raise SceneError(
                f"flow.width_gain = {fp.width_gain:g} gives no flow in a cell of silo.width "
                f"= {scene.silo.width:g} m (1 + b (reference_width / W - 1) = "
                f"{width_flow_factor(fp.width_gain, scene.silo.width, fp.reference_width):.3g}"
                f" <= 0; reference_width = {fp.reference_width:g} m)")
        self.scene, self.params = scene, params
        N = scene.grains
        self.no_flow = scene.silo.orifice <= fp.beverloo_k * scene.diameter
        stride = max(1, -(-(N + 1) // MAX_TABLE_BINS))
        nb = N // stride + 1
        left = np.arange(nb, dtype=float) * stride + 0.5 * (stride - 1)
        self.stride = stride
        self.h = physics.fill_height(scene, np.minimum(left, N))
        self.P = physics.orifice_pressure(scene, params.pressure, self.h)
        tau = physics.mean_passing_time(scene, fp, self.P)
        slow = physics.emptying_factors(fp, self.h)
        if slow is not None:
            tau = tau * slow
        ps = physics.p_soft(scene, bp, self.P)
        self.p_hf = physics.p_hard(scene, bp)
        fill = np.ascontiguousarray(np.vstack([tau, ps]))
        sizes = physics.arch_size_weights(scene, ap)
        cdf = np.cumsum(sizes)
        cdf[-1] = 1.0
        R = physics.reservoir_size(scene, rp.radius) if rp.enabled else 0
        if R > 32767:
            raise SceneError(f"reservoir.radius = {rp.radius!r}: holds {R} grains, at most "
                             "32767 are supported [m]")
        self.tables = K.Tables(fill, passing_quantiles(fp.passing_sigma), cdf,
                               physics.opening_factors(fp, N),
                               physics.local_friction_factors(scene, bp, R),
                               physics.site_pressure_factors(ap, bp, self.P),
                               physics.restart_factors(bp, N))
        self.reservoir_size = R
        crowd_left = int(math.ceil(fp.crowding_min_height / scene.height_per_grain))
        self.kparams = K.KParams(
            n_grains=N, n_hard=scene.n_hard, stride=stride, p_hf=self.p_hf,
            lateral_weight=ap.lateral_weight,
            site_ratio=physics.site_ratio(scene, ap, params.blocking),
            perm_soft=lp.permanent_soft,
            perm_per_hard=lp.permanent_per_hard, rel_scale=lp.scale,
            rel_hard_factor=lp.hard_factor, rel_shell_weight=lp.shell_weight,
            rel_alpha=lp.tail_exponent,
            flush_wait=lp.flush_wait, max_time=params.run.max_time,
            crowd_threshold=int(fp.crowding_threshold),
            crowd_factor=1.0 / (1.0 - fp.crowding_slowdown),
            crowd_min_left=min(crowd_left, N + 1), reservoir_size=R,
            use_reservoir=rp.enabled, use_arch=ap.enabled, use_release=lp.enabled,
            use_crowding=fp.crowding and rp.enabled, record_exits=bool(record_exits),
            series_stride=max(1, N // MAX_SERIES),
            stop_threshold=float(params.analysis.stop_threshold))
        # the shortest passing time [s] and the longest time the clock resolves it in
        self.tau_min = (float(tau.min()) * float(passing_quantiles(fp.passing_sigma).min())
                        * min(1.0, float(self.tables.opening.min())
                              if self.tables.opening.size else 1.0))
        self.time_bound = math.inf if self.no_flow else time_bound(self.tau_min)
        check_times(params, self.time_bound, self.tau_min)
        p_max = max(float(ps.max()) if ps.size else 0.0, self.p_hf)
        # a first guess; the kernel stops when it is full and the buffers grow
        self.clog_capacity = int(min(N + 1, 1.5 * N * p_max + 64, 1 << 20))
        self.record_exits = bool(record_exits)
        self.masses = np.array([s.mass for s in scene.species])


def time_bound(tau_min: float) -> float:
    """The longest simulated time [s] at which float64 still resolves ``tau_min``, the
    shortest passing time [s], to TIME_RESOLUTION of itself: 2**52 * 1e-6 * tau_min
    (inf when tau_min is not a positive finite time)."""
    if not (math.isfinite(tau_min) and tau_min > 0):
        return math.inf
    return TIME_RESOLUTION * 2.0 ** 52 * tau_min


def _bound_reason(bound: float, tau_min: float) -> str:
    return (f"beyond {bound:.3g} s the float64 clock is coarser than {TIME_RESOLUTION:g} of "
            f"the shortest passing time ({tau_min:.3g} s; a time T is resolved to "
            "T/2^52), so exit times, stops and avalanches would be wrong")


def check_times(params: Params, bound: float, tau_min: float) -> None:
    """Refuse model times the float64 clock cannot carry (:func:`time_bound`): a finite
    release.flush_wait, release.scale or analysis.stop_threshold above ``bound`` [s]
    (inf, never, stays allowed for flush_wait)."""
    if not math.isfinite(bound):
        return
    for key, v in (("release.flush_wait", params.release.flush_wait),
                   ("release.scale", params.release.scale if params.release.enabled else 0.0),
                   ("analysis.stop_threshold", params.analysis.stop_threshold)):
        if math.isfinite(v) and v > bound:
            hint = ", or inf for never" if key == "release.flush_wait" else ""
            raise SceneError(f"{key} = {v:g} s: too long for the simulated clock: "
                             f"{_bound_reason(bound, tau_min)}; give at most {bound:.3g} s"
                             f"{hint}")


def check_t_end(prep: "Prepared", t_end: float) -> None:
    """Refuse a run whose clock went past :func:`time_bound` (many long flushes)."""
    if t_end > prep.time_bound and math.isfinite(prep.time_bound):
        raise SceneError(f"the run reached t = {t_end:.3g} s: "
                         f"{_bound_reason(prep.time_bound, prep.tau_min)}; shorten "
                         "release.flush_wait or set run.max_time below "
                         f"{prep.time_bound:.3g} s")


def compile_notice(prefix: str = "clogmodel", batch: bool = False) -> bool:
    """One line to stderr when the model's kernels are not in numba's cache yet (the
    first run after an install or an edit compiles them, ~20-30 s, once):
    :func:`clogmodel.jitcache.say_if_compiling`. ``batch``: the sweep's batch path too.
    Returns whether it printed."""
    from . import batch as B
    from . import stats as S
    from .jitcache import say_if_compiling
    entries = [K.discharge, S.summary_stats, S._finish]
    if batch:
        from .rng import seed_states
        entries += [B.discharge_batch, seed_states]
    return say_if_compiling("the reduced model's sweep kernels" if batch
                            else "the reduced model's kernels", entries, "20-30 s", prefix)


def _run_kernel(prep: Prepared, seed: int):
    k = prep.kparams
    N = k.n_grains
    state = K.new_state(seed_state(seed), prep.reservoir_size)
    cap = prep.clog_capacity
    out = _new_buffers(k, N if prep.record_exits else 0, cap)
    while True:
        status = K.discharge(k, prep.tables, state, out)
        if status != K.RUNNING:
            break
        cap *= 2  # the clog buffers filled up: grow them and resume from the state
        n = int(state.ints[K.I_CLOGS])
        out = out._replace(clog_t=_grow(out.clog_t, cap, n), clog_i=_grow(out.clog_i, cap, n),
                           clog_arch=_grow(out.clog_arch, cap, n))
    return status, state, out


def _new_buffers(k: K.KParams, m: int, cap: int) -> K.Buffers:
    """Kernel output buffers: m exit rows, cap clog rows, the fill series."""
    return K.Buffers(np.empty(m), np.empty(m, np.int64), np.empty(m, np.int8),
                     np.empty(m, np.int16), np.empty((cap, 2)),
                     np.empty((cap, K.N_CLOG_INT), np.int64),
                     np.empty((cap, K.MAX_ARCH), np.int8),
                     np.empty((k.n_grains // k.series_stride + 2, 2)))


def _grow(a, cap, n):
    b = np.empty((cap,) + a.shape[1:], a.dtype)
    b[:n] = a[:n]
    return b


def simulate(scene: Scene | None = None, params: Params | None = None, seed: int = 0, *,
             record_exits: bool = True) -> Record:
    """Simulate one discharge of ``scene`` with the reduced model.

    scene: the silo, fill and mixture (default: the paper's, :class:`Scene`).
    params: model parameters (default: :func:`clogmodel.default_params`).
    seed: non-negative integer; the same seed gives the same record bit for bit.
    record_exits: keep one row per exiting grain (False for very long runs: the
        clogs and the fill series are still recorded).
    Returns a :class:`Record` (times [s], heights [m], pressures [Pa]).
    """
    import pandas as pd  # (here, not at import: the summary paths never need it)

    from .record import Record, empty_tables, make_clogs_frame
    scene = Scene() if scene is None else scene
    params = default_params() if params is None else params
    seed = check_seed(seed)
    t0 = time.perf_counter()
    prep = Prepared(scene, params, record_exits)
    compile_notice()
    names = [s.name for s in scene.species]
    if prep.no_flow:
        exits, clogs, series = empty_tables(names)
        return Record(exits, clogs, series,
                      _meta(prep, seed, "no_flow", 0, 0, 0.0, time.perf_counter() - t0))
    status, state, out = _run_kernel(prep, seed)
    N = scene.grains
    ints = state.ints
    n_out, n_clogs, n_series = int(ints[K.I_OUT]), int(ints[K.I_CLOGS]), int(ints[K.I_SERIES])
    m = n_out if prep.record_exits else 0
    exits = pd.DataFrame({
        "t": out.exit_t[:m], "grain": out.exit_id[:m],
        "species": pd.Categorical.from_codes(out.exit_sp[:m], names),
        "hard_near": out.exit_near[:m]})
    ci = out.clog_i[:n_clogs]
    bins = ci[:, K.C_LEFT] // prep.stride
    clogs = make_clogs_frame(out.clog_t[:n_clogs, 0], out.clog_t[:n_clogs, 1], ci,
                             out.clog_arch[:n_clogs], prep.h[bins], prep.P[bins], names)
    t_end = float(state.floats[K.F_T])
    check_t_end(prep, t_end)
    # the series is sampled every series_stride exits; close it with the final state
    ser = np.vstack([out.series[:n_series], [[t_end, N - n_out]]])
    left = ser[:, 1].astype(np.int64)
    h = physics.fill_height(scene, left)
    series = pd.DataFrame({"t": ser[:, 0], "grains_left": left, "fill_height": h,
                           "pressure": physics.orifice_pressure(scene, params.pressure, h)})
    meta = _meta(prep, seed, K.STATUS_NAMES[status], n_out, n_clogs, t_end,
                 time.perf_counter() - t0)
    return Record(exits, clogs, series, meta)


def simulate_summary(scene: Scene | None = None, params: Params | None = None,
                     seed: int = 0) -> dict:
    """The statistics of :func:`clogmodel.analysis.summary` for one discharge, computed
    straight from the kernel's buffers (no record is built): the lean path for sweeps.
    Gives the same values as ``analysis.summary(simulate(scene, params, seed))``."""
    scene = Scene() if scene is None else scene
    params = default_params() if params is None else params
    t0 = time.perf_counter()
    prep = Prepared(scene, params, True)
    compile_notice()
    return summary_prepared(prep, seed, t0)


def summary_prepared(prep: "Prepared", seed: int, t0: float | None = None) -> dict:
    """:func:`simulate_summary` for an already prepared (scene, params): sweeps reuse
    one preparation for every repetition of a point."""
    from .analysis import summary_arrays
    t0 = time.perf_counter() if t0 is None else t0
    seed = check_seed(seed)
    scene, params = prep.scene, prep.params
    base = {"engine": ENGINE, "seed": seed, "grains": scene.grains}
    thr = params.analysis.stop_threshold
    if prep.no_flow:
        z = np.zeros(0)
        out = {**base, "grains_out": 0, "t_end": 0.0, "end_reason": "no_flow", "clogs_all": 0}
        out.update(summary_arrays(z, z, 0.0, False, z, z, z.astype(bool), z.astype(bool),
                                  z.astype(int), z.astype(int), z.astype(int), scene.x_hf, thr))
        out["wall_time"] = time.perf_counter() - t0
        return out
    status, state, buf = _run_kernel(prep, seed)
    n_out, n_clogs = int(state.ints[K.I_OUT]), int(state.ints[K.I_CLOGS])
    ci = buf.clog_i[:n_clogs]
    masses = prep.masses[buf.exit_sp[:n_out]]
    end = K.STATUS_NAMES[status]
    t_end = float(state.floats[K.F_T])
    check_t_end(prep, t_end)
    out = {**base, "grains_out": n_out, "t_end": t_end, "end_reason": end,
           "clogs_all": n_clogs}
    out.update(summary_arrays(buf.exit_t[:n_out], masses, t_end, end == "blocked",
                              buf.clog_t[:n_clogs, 0], buf.clog_t[:n_clogs, 1],
                              ci[:, K.C_ENDED] == K.RELEASED, ci[:, K.C_ENDED] == K.FLUSHED,
                              ci[:, K.C_NOUT], ci[:, K.C_SIZE], ci[:, K.C_ARCH_HARD],
                              scene.x_hf, thr))
    out["wall_time"] = time.perf_counter() - t0
    return out


def summaries_prepared(prep: "Prepared", seeds: Sequence[int]) -> list[dict]:
    """:func:`summary_prepared` for many seeds of one (scene, params) in one jitted,
    nogil call (:func:`clogmodel.batch.discharge_batch`): the sweep's inner loop.
    Same values as one :func:`summary_prepared` per seed; ``wall_time`` is the batch's
    wall time divided by the runs [s]."""
    from . import batch as B
    from .stats import row_from_columns
    t0 = time.perf_counter()
    seeds = [check_seed(s) for s in seeds]
    if not prep.record_exits:
        raise ValueError("summaries_prepared needs a preparation with record_exits=True "
                         "(the statistics are computed from the exits)")
    if prep.no_flow or not seeds:
        return [summary_prepared(prep, s) for s in seeds]
    k = prep.kparams
    N = k.n_grains
    if max(seeds) < 1 << 64:
        rngs = seed_states(np.array(seeds, np.uint64))  # one nogil call, no Python per seed
    else:
        rngs = np.stack([seed_state(s) for s in seeds])
    state = K.new_state(rngs[0], prep.reservoir_size)
    cap = prep.clog_capacity
    buf = _new_buffers(k, N, cap)
    res = np.empty((len(seeds), B.N_BATCH))
    B.discharge_batch(k, prep.tables, rngs, state, buf, prep.masses,
                      float(prep.params.analysis.stop_threshold), res)
    # plain lists: a row is then built from Python numbers, not numpy scalars
    cols = {c: v.tolist() for c, v in finish(res[:, :N_STATS], prep.scene.x_hf).items()}
    out_l, tend_l, status_l, clogs_l = (res[:, c].tolist() for c in
                                        (B.B_OUT, B.B_TEND, B.B_STATUS, B.B_CLOGS))
    check_t_end(prep, max(tend_l))
    wall = (time.perf_counter() - t0) / len(seeds)
    base = {"engine": ENGINE, "grains": prep.scene.grains}
    rows = []
    for r, seed in enumerate(seeds):
        status = int(status_l[r])
        if status == K.RUNNING:  # its clog buffer filled up: rerun it with growing buffers
            rows.append(summary_prepared(prep, seed))
            continue
        row = {**base, "seed": seed, "grains_out": int(out_l[r]),
               "t_end": float(tend_l[r]), "end_reason": K.STATUS_NAMES[status],
               "clogs_all": int(clogs_l[r])}
        row.update(row_from_columns(cols, r))
        row["wall_time"] = wall
        rows.append(row)
    return rows


@functools.lru_cache(maxsize=8)
def _builtin_set(name: str) -> Params:
    from .params import params_from_dict
    from .scenefile import read_params_file
    return params_from_dict(read_params_file(name))


def param_set_label(params: Params) -> str:
    """The name of the built-in parameter set ``params`` equals ("paper-magnitudes",
    "dem"), else "custom" (a file, or a set with changes: the command line names
    those itself)."""
    from .params import param_set_names
    for name in param_set_names():
        try:
            if params == _builtin_set(name):
                return name
        except SceneError:
            continue
    return "custom"


def _meta(prep: Prepared, seed, end_reason, n_out, n_clogs, t_end, wall) -> dict:
    return {
        "engine": ENGINE, "version": _version(), "seed": seed,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "scene": prep.scene.to_dict(), "params": prep.params.to_dict(),
        "param_set": param_set_label(prep.params),
        "n_grains": prep.scene.grains, "n_out": n_out, "n_arches": n_clogs,
        "t_end": t_end, "end_reason": end_reason, "wall_time": wall,
        "reservoir_size": prep.reservoir_size, "exits_recorded": prep.record_exits,
        "p_hf": prep.p_hf,
    }


class _NoBar:
    """tqdm's face when no bar is shown (tqdm costs 50 ms to import)."""

    def __init__(self, iterable=None, **kw):
        self.iterable = iterable

    def __iter__(self):
        return iter(self.iterable)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        pass


def _same(a, b) -> bool:
    return a is b or a == b


def simulate_many(scenes: Scene | Sequence[Scene] | None = None, seeds: Iterable[int] = (0,),
                  params: Params | Sequence[Params] | None = None, *, workers: int | None = None,
                  record_exits: bool = True, progress: bool | None = None,
                  reduce=None, summary_only: bool = False) -> list:
    """Run many discharges across cores; returns one result per (scene, seed) pair.

    scenes: one Scene (used for every seed) or a sequence, one per seed.
    seeds: the seeds, one per run (see :func:`derive_seeds`).
    params: one Params for all or a sequence, one per run.
    workers: threads (default: all cores); results do not depend on it.
    reduce: optional function Record -> value applied in the worker (e.g.
        ``clogmodel.analysis.summary``) so that only the reduced values are kept.
    summary_only: return :func:`simulate_summary` dicts (no records built; fastest).
    """
    seeds = [check_seed(s) for s in seeds]
    n = len(seeds)
    if scenes is None or isinstance(scenes, Scene):
        scenes = [scenes or Scene()] * n
    scenes = list(scenes)
    if params is None or isinstance(params, Params):
        params = [params or default_params()] * n
    params = list(params)
    if len(scenes) != n or len(params) != n:
        raise SceneError(f"simulate_many: {len(scenes)} scenes and {len(params)} params "
                         f"for {n} seeds; give one, or one per seed")
    workers = workers or os.cpu_count() or 1
    if n:
        compile_notice(batch=summary_only)

    show = progress if progress is not None else n >= 200
    if show:
        from tqdm.auto import tqdm
    else:
        tqdm = _NoBar
    if summary_only:
        # runs of the same (scene, params) go to the kernel in batches, small enough
        # that every worker gets some (at most 64 runs each)
        size = max(1, min(64, -(-n // workers)))
        batches, j = [], 0
        preps: list = []  # one preparation per run of equal (scene, params), shared
        while j < n:
            e = j + 1
            while (e < n and e - j < size and _same(scenes[e], scenes[j])
                   and _same(params[e], params[j])):
                e += 1
            if not (batches and _same(scenes[j], scenes[batches[-1][0]])
                    and _same(params[j], params[batches[-1][0]])):
                preps.append([None])
            batches.append((j, e, preps[-1]))
            j = e

        def batch(be):
            j, e, box = be
            prep = box[0]
            if prep is None:  # a benign race: two threads may both prepare it
                prep = box[0] = Prepared(scenes[j], params[j], True)
            return summaries_prepared(prep, seeds[j:e])

        out: list = []
        with ThreadPoolExecutor(max_workers=workers) as pool, \
                tqdm(total=n, disable=not show, desc="discharges", unit="run") as bar:
            for rows in pool.map(batch, batches):
                out.extend(rows)
                bar.update(len(rows))
        return out

    def one(i):
        r = simulate(scenes[i], params[i], seeds[i], record_exits=record_exits)
        return reduce(r) if reduce is not None else r

    with ThreadPoolExecutor(max_workers=workers) as pool:
        it = pool.map(one, range(n))
        return list(tqdm(it, total=n, disable=not show, desc="discharges", unit="run"))
