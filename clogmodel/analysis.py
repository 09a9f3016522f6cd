"""Analysis of discharge records, shared by every engine (reads the record only).

All functions take a :class:`~clogmodel.record.Record`. ``threshold`` is the stop
length [s] that separates avalanches (the paper's 1 s); by default it is read from
the record's parameters (``analysis.stop_threshold``) or taken as 1 s.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .clogs import BLOCKED, FLUSHED, RELEASED, STOP_THRESHOLD
from .laws import eq2_ratio
from .record import Record

__all__ = ["avalanche_sizes", "trimmed_mass_curve", "exit_masses", "flow_rate_vs_height",
           "flow_rate_vs_hard_near", "significant_clogs", "survival", "clog_survival",
           "arch_size_histogram", "hard_fraction_in_arches", "p_ratio_eq2", "passing_times",
           "thomas_durian", "summary", "summary_arrays", "binomial_ci", "stop_threshold",
           "stop_mask", "counts", "COUNT_DEFINITIONS", "kaplan_meier", "km_median",
           "bed_fall_after_stops", "restart_delays"]


def stop_threshold(record: Record, threshold: float | None = None) -> float:
    """The stop threshold [s] a record's analysis uses: ``threshold`` where given, else
    the record's ``analysis.stop_threshold``, else the paper's 1 s."""
    if threshold is not None:
        return float(threshold)
    return float(record.meta.get("params", {}).get("analysis", {}).get("stop_threshold", STOP_THRESHOLD))


def exit_masses(record: Record) -> np.ndarray:
    """Mass of each exiting grain [kg], from the scene's species."""
    scene = record.scene
    masses = {s.name: s.mass for s in scene.species}
    sp = record.exits["species"]
    codes = np.asarray(sp.cat.codes) if hasattr(sp, "cat") else None
    if codes is not None:
        lut = np.array([masses[c] for c in sp.cat.categories])
        return lut[codes]
    return np.array([masses[s] for s in sp])


def avalanche_sizes(record: Record, threshold: float | None = None, *,
                    include_last: bool | None = None) -> np.ndarray:
    """Grains per avalanche; avalanches are separated by stops >= threshold [s].

    The final avalanche counts only if a stop >= threshold ended it (the silo did
    not simply run empty), unless ``include_last`` says otherwise."""
    thr = stop_threshold(record, threshold)
    return _sizes_from_times(record.exits["t"].to_numpy(), thr, record.t_end,
                             record.meta.get("end_reason") == "blocked", include_last)


def _sizes_from_times(t, thr, t_end, ended_blocked, include_last=None) -> np.ndarray:
    if t.size == 0:
        return np.zeros(0, np.int64)
    cuts = np.flatnonzero(np.diff(t) >= thr) + 1
    edges = np.concatenate([[0], cuts, [t.size]])
    sizes = np.diff(edges)
    if include_last is None:
        include_last = (t_end - t[-1]) >= thr or ended_blocked
    return sizes if include_last else sizes[:-1]


def passing_times(record: Record, threshold: float | None = None) -> np.ndarray:
    """Time between successive exits within avalanches (stops < threshold) [s]."""
    thr = stop_threshold(record, threshold)
    dt = np.diff(record.exits["t"].to_numpy())
    return dt[dt < thr]


def trimmed_mass_curve(record: Record, threshold: float | None = None) -> pd.DataFrame:
    """Discharged mass against time with stops >= threshold removed (Fig. 4c).

    Columns: ``t`` [s] (real time), ``t_trimmed`` [s], ``m`` [kg]. A removed stop is
    replaced by the median passing time, so the curve keeps its local slope."""
    thr = stop_threshold(record, threshold)
    t = record.exits["t"].to_numpy()
    m = np.cumsum(exit_masses(record)) if t.size else np.zeros(0)
    if t.size == 0:
        return pd.DataFrame({"t": t, "t_trimmed": t, "m": m})
    dt = np.diff(t, prepend=0.0)
    short = dt[dt < thr]
    fill = float(np.median(short)) if short.size else 0.0
    dt = np.where(dt >= thr, fill, dt)
    return pd.DataFrame({"t": t, "t_trimmed": np.cumsum(dt), "m": m})


def _height_at_exits(record: Record) -> np.ndarray:
    s = record.series
    t = record.exits["t"].to_numpy()
    if len(s) == 0:
        return np.full(t.size, np.nan)
    return np.interp(t, s["t"].to_numpy(), s["fill_height"].to_numpy())


def flow_rate_vs_height(record: Record, bin_width: float = 0.05,
                        threshold: float | None = None, min_grains: int = 20,
                        by_grains_left: bool = False) -> pd.DataFrame:
    """Flow rate W [kg/s] during avalanches (slope of the trimmed curve) in fill-height
    bins of ``bin_width`` [m]. Columns: h [m] (bin centre), W [kg/s], grains.

    The height at each exit is the record's series fill height, or with
    ``by_grains_left`` the grains left times the scene's height per grain [m]: the one
    measure two engines share (a DEM's measured surface stands 10-15 % above it in the
    last 5 cm, where the bed is a heap)."""
    tr = trimmed_mass_curve(record, threshold)
    if by_grains_left:
        n = len(record.exits)
        h = record.scene.height_per_grain * (record.n_grains - np.arange(1, n + 1)
                                             ).astype(float)
    else:
        h = _height_at_exits(record)
    if len(tr) == 0:
        return pd.DataFrame({"h": [], "W": [], "grains": []})
    b = np.floor(h / bin_width).astype(np.int64)
    rows = []
    mass = exit_masses(record)
    tt = tr["t_trimmed"].to_numpy()
    for key in np.unique(b):
        idx = np.flatnonzero(b == key)
        if idx.size < min_grains:
            continue
        span = tt[idx[-1]] - tt[idx[0]]
        if span <= 0:
            continue
        rows.append(((key + 0.5) * bin_width, mass[idx[1:]].sum() / span, idx.size))
    return pd.DataFrame(rows, columns=["h", "W", "grains"])


def flow_rate_vs_hard_near(record: Record, min_height: float = 0.0,
                           max_height: float = math.inf,
                           threshold: float | None = None) -> pd.DataFrame:
    """Flow rate [kg/s] against the hard grains near the orifice (Fig. 6), over exits
    at fill heights in [min_height, max_height) [m]. Columns: hard_near, W [kg/s],
    grains."""
    thr = stop_threshold(record, threshold)
    ex = record.exits
    t = ex["t"].to_numpy()
    if t.size < 2:
        return pd.DataFrame({"hard_near": [], "W": [], "grains": []})
    dt = np.diff(t)
    near = ex["hard_near"].to_numpy()[1:]
    h = _height_at_exits(record)[1:]
    mass = exit_masses(record)[1:]
    ok = (dt < thr) & (h >= min_height) & (h < max_height) & (near >= 0)
    df = pd.DataFrame({"hard_near": near[ok], "dt": dt[ok], "m": mass[ok]})
    g = df.groupby("hard_near")
    out = pd.DataFrame({"W": g["m"].sum() / g["dt"].sum(), "grains": g.size()})
    return out.reset_index()


def significant_clogs(record: Record, threshold: float | None = None) -> pd.DataFrame:
    """The clogs of the stops: those after which the flow stayed stopped for at least
    threshold [s], from the clog's start to the next exit (to the end of the run, or
    for ever when it ended blocked): :func:`stop_mask`, the definition the summary's
    counts use (a record without its exits: a clog of at least threshold [s], or one
    that did not release)."""
    return record.clogs[stop_mask(record, threshold)]


def survival(durations) -> pd.DataFrame:
    """Empirical P(T > tau) of the given durations [s]: columns tau, P."""
    d = np.sort(np.asarray(durations, float))
    n = d.size
    return pd.DataFrame({"tau": d, "P": 1.0 - np.arange(1, n + 1) / n if n else d})


def kaplan_meier(durations, ended) -> pd.DataFrame:
    """Kaplan-Meier P(T > tau) of durations [s] of which only those with ``ended`` true
    were seen to end (the others censored there: flushed, or still running at the end
    of the run): columns tau (the distinct ending times) and P."""
    d = np.asarray(durations, float)
    e = np.asarray(ended, bool)
    if d.shape != e.shape:
        raise ValueError(f"durations {d.shape} and ended {e.shape} differ in shape")
    taus = np.unique(d[e])
    at_risk = np.array([(d >= t).sum() for t in taus], float)
    events = np.array([(e & (d == t)).sum() for t in taus], float)
    return pd.DataFrame({"tau": taus, "P": np.cumprod(1.0 - events / np.maximum(at_risk, 1))})


def km_median(durations, ended) -> float:
    """The Kaplan-Meier median duration [s] (nan when the curve never falls to 1/2)."""
    km = kaplan_meier(durations, ended)
    below = km["tau"][km["P"] <= 0.5]
    return float(below.iloc[0]) if len(below) else math.nan


def bed_fall_after_stops(record: Record, hold: float = 3.0, min_stop: float = 4.0
                         ) -> np.ndarray:
    """Fig. 6b, the bed's motion after a clog: the fall of the fill height [m] over the
    first ``hold`` [s] of each stop of at least ``min_stop`` [s] (the record's series)."""
    s = record.series
    c = significant_clogs(record)
    c = c[c["duration"] >= min_stop]
    t, h = s["t"].to_numpy(float), s["fill_height"].to_numpy(float)
    return np.array([np.interp(a, t, h) - np.interp(a + hold, t, h) for a in c["start"]])


def restart_delays(record: Record, fall: float = 1e-3) -> np.ndarray:
    """Fig. 6a, the upper bed's delay after an opening: for each stop that ended by
    itself, the time [s] from its first exit to the fill height's first fall by
    ``fall`` [m] (stops after which the series never falls so far are left out)."""
    s = record.series
    t, h = s["t"].to_numpy(float), s["fill_height"].to_numpy(float)
    out = []
    for r in significant_clogs(record).itertuples():
        if r.ended != "released":
            continue
        t0 = r.start + r.duration
        k0 = int(np.searchsorted(t, t0))
        if k0 >= len(t):
            continue
        below = np.flatnonzero(h[k0:] <= h[k0] - fall)
        if len(below):
            out.append(t[k0 + below[0]] - t0)
    return np.array(out)


def clog_survival(record: Record, split_by_hard_near: bool = False) -> dict:
    """P(T > tau) of the durations of clogs that released by themselves (Fig. 8b).

    With ``split_by_hard_near``: {"no hard near": ..., "hard near": ...}, where hard
    near means a hard grain in the arch or the next shell."""
    c = record.clogs[record.clogs["ended"] == "released"]
    if not split_by_hard_near:
        return {"all": survival(c["duration"])}
    near = (c["arch_hard"] + c["shell_hard"]) > 0
    return {"no hard near": survival(c.loc[~near, "duration"]),
            "hard near": survival(c.loc[near, "duration"])}


def arch_size_histogram(record: Record, threshold: float | None = None) -> pd.Series:
    """Share of arch sizes 2..6 among the significant clogs (Fig. 10)."""
    c = significant_clogs(record, threshold)
    sizes = c["arch_size"][c["arch_size"] > 0]
    counts = sizes.value_counts().reindex(range(2, 7), fill_value=0)
    total = counts.sum()
    return counts / total if total else counts.astype(float)


def binomial_ci(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial share k/n (nan, nan when n = 0)."""
    if n == 0:
        return (math.nan, math.nan)
    from statistics import NormalDist

    from .stats import wilson
    lo, hi = wilson(float(k), float(n), NormalDist().inv_cdf(0.5 + level / 2))
    return (float(lo), float(hi))


def hard_fraction_in_arches(record: Record, size: int | None = None,
                            threshold: float | None = None) -> dict:
    """X_hf: share of hard grains among arch grains of significant clogs (Fig. 11),
    optionally for one arch size. Returns X, ci (95 % Wilson), hard, grains, clogs,
    and the same for the next shell (shell_X)."""
    c = significant_clogs(record, threshold)
    c = c[c["arch_size"] > 0]
    if size is not None:
        c = c[c["arch_size"] == size]
    hard, grains = int(c["arch_hard"].sum()), int(c["arch_size"].sum())
    sh, sg = int(c["shell_hard"].sum()), int(c["shell_size"].sum())
    return {"X": hard / grains if grains else math.nan, "ci": binomial_ci(hard, grains),
            "hard": hard, "grains": grains, "clogs": len(c),
            "shell_X": sh / sg if sg else math.nan, "shell_ci": binomial_ci(sh, sg)}


def p_ratio_eq2(record: Record, size: int | None = None,
                threshold: float | None = None) -> dict:
    """p_hf/p_hyd from the arch composition by Eq. 2, with the interval that the
    95 % interval of X_hf maps to. nan when x_hf is 0 or 1 or there are no arches."""
    x = record.scene.x_hf
    hx = hard_fraction_in_arches(record, size, threshold)
    lo, hi = hx["ci"]
    return {"ratio": float(eq2_ratio(hx["X"], x)),
            "ci": (float(eq2_ratio(lo, x)), float(eq2_ratio(hi, x))), "X": hx["X"], "x": x}


def thomas_durian(sizes) -> dict:
    """Blocking probability p from avalanche sizes (Appendix A).

    Returns p_mle = 1/<s> (the maximum-likelihood estimate for p_s = (1-p)^(s-1) p)
    with a 95 % interval, and p_fit from a least-squares fit of the exponent of the
    cumulative distribution Pi(S) = (1-p)^S. nan without avalanches."""
    from scipy import stats  # imported here: scipy.stats costs 0.3 s at import
    s = np.asarray(sizes, float)
    n = s.size
    if n == 0:
        return {"p_mle": math.nan, "ci": (math.nan, math.nan), "p_fit": math.nan, "n": 0,
                "mean": math.nan}
    mean = s.mean()
    p = 1.0 / mean
    # the total T = sum(s) is negative binomial: P(T <= t) = I_p(n, t - n + 1), which
    # gives an exact (Clopper-Pearson-like) interval
    total = s.sum()
    lo = stats.beta.ppf(0.025, n, total - n + 1)
    hi = stats.beta.ppf(0.975, n, total - n) if total > n else 1.0
    S = np.sort(s)
    Pi = 1.0 - np.arange(1, n + 1) / n
    ok = Pi > 0
    if ok.sum() >= 2:
        # log Pi(S) = S log(1 - p): slope through the origin
        slope = np.sum(S[ok] * np.log(Pi[ok])) / np.sum(S[ok] ** 2)
        p_fit = 1.0 - math.exp(slope)
    else:
        p_fit = math.nan
    return {"p_mle": p, "ci": (float(lo), float(hi)), "p_fit": p_fit, "n": n, "mean": mean}


def summary(record: Record, threshold: float | None = None) -> dict:
    """Headline statistics of one discharge (what ``clog run`` prints): counts, times
    [s], shares [-], ``flow_rate`` = mass out / time spent flowing (pauses below the
    threshold only) [kg/s]. One definition of a stop for every count
    (:mod:`clogmodel.stats`, :data:`COUNT_DEFINITIONS`): ``clogs`` = stops >=
    threshold, ``released_share`` / ``flushed`` = those that ended by themselves /
    that a flush ended, ``avalanches`` = the runs of exits a stop ended,
    ``mean_avalanche`` their mean size [grains], ``X_hf`` over the arches of the
    stops, ``clogs_all`` = arches of any length."""
    thr = stop_threshold(record, threshold)
    c = record.clogs
    out = {"engine": record.engine, "seed": record.seed, "grains": record.n_grains,
           "grains_out": record.n_out, "t_end": record.t_end,
           "end_reason": record.meta.get("end_reason", ""), "clogs_all": len(c)}
    out.update(summary_arrays(
        record.exits["t"].to_numpy(), exit_masses(record), record.t_end,
        record.meta.get("end_reason") == "blocked", c["start"].to_numpy(),
        c["duration"].to_numpy(),
        (c["ended"] == "released").to_numpy(), (c["ended"] == "flushed").to_numpy(),
        c["n_out"].to_numpy(), c["arch_size"].to_numpy(), c["arch_hard"].to_numpy(),
        record.scene.x_hf, thr))
    out["wall_time"] = record.meta.get("wall_time", math.nan)
    return out


# the counts of a discharge (summary, record meta "counts"), each with its definition
COUNT_DEFINITIONS = {
    "stop_threshold": "[s] the shortest pause of the outflow that is a stop",
    "stops": "pauses of the outflow of at least stop_threshold: between two exits, from "
             "the opening to the first, or from the last to the end of the run (that one "
             "also when the run ended blocked)",
    "stops_released": "stops that ended by themselves (none of their arches flushed or "
                      "still blocking)",
    "stops_flushed": "stops a flush ended (an arch of the stop was flushed)",
    "stops_blocked": "stops still blocked when the run ended",
    "avalanches": "runs of exits that a stop ended (the grains that ran out with the silo "
                  "at the end are not one)",
    "mean_avalanche": "[grains] mean exits per avalanche",
    "arches_in_stops": "arches (rows of the clogs table) after which the flow stayed "
                       "stopped for at least stop_threshold to the next exit; X_hf is the "
                       "hard share of their grains",
    "arches": "arches of any length: every blocking event, also those the flow passed "
              "within stop_threshold",
    "flow_rate": "[kg/s] mass out while flowing / time spent flowing (pauses shorter than "
                 "stop_threshold)",
}


def counts(record: Record, threshold: float | None = None, s: dict | None = None) -> dict:
    """The counts the summary prints, under the names of the record's meta "counts":
    stop_threshold [s], stops (and stops_released / stops_flushed / stops_blocked),
    avalanches, mean_avalanche [grains], arches_in_stops, arches, flow_rate [kg/s],
    and ``definitions`` (:data:`COUNT_DEFINITIONS`). One definition of a stop for all
    (:mod:`clogmodel.stats`). ``s``: the record's :func:`summary` if at hand."""
    thr = stop_threshold(record, threshold)
    s = summary(record, thr) if s is None else s
    n = int(s["clogs"])
    rel = int(round(s["released_share"] * n)) if n else 0
    fl = int(s["flushed"])
    return {"stop_threshold": thr, "stops": n, "stops_released": rel, "stops_flushed": fl,
            "stops_blocked": n - rel - fl, "avalanches": int(s["avalanches"]),
            "mean_avalanche": s["mean_avalanche"],
            "arches_in_stops": int(stop_mask(record, thr).sum()),
            "arches": int(len(record.clogs)), "flow_rate": s["flow_rate"],
            "definitions": dict(COUNT_DEFINITIONS)}


def summary_arrays(t, masses, t_end, ended_blocked, start, duration, released, flushed,
                   n_out, arch_size, arch_hard, x_hf, thr) -> dict:
    """The statistics of :func:`summary` from plain arrays (exit times [s] and masses
    [kg]; per clog: start [s], duration [s], released/flushed flags, exits before it,
    arch size, hard grains in it). The sums come from
    :func:`clogmodel.stats.summary_stats`, the jitted reduction the model's batch path
    runs too, so both paths give the same numbers."""
    from . import stats as S
    st = np.empty(S.N_STATS)
    S.summary_stats(np.ascontiguousarray(t, float), np.ascontiguousarray(masses, float),
                    float(t_end), bool(ended_blocked), np.ascontiguousarray(start, float),
                    np.ascontiguousarray(duration, float), _ended_codes(released, flushed),
                    np.ascontiguousarray(n_out, np.int64), np.asarray(arch_size, np.int64),
                    np.asarray(arch_hard, np.int64), float(thr), st)
    return row_from_columns(S.finish(st, x_hf), 0)


def _ended_codes(released, flushed) -> np.ndarray:
    released = np.asarray(released, bool)
    return np.where(released, RELEASED,
                    np.where(np.asarray(flushed, bool), FLUSHED, BLOCKED)).astype(np.int64)


def stop_mask(record: Record, threshold: float | None = None) -> np.ndarray:
    """bool per row of ``record.clogs``: whether the clog belongs to a stop (the flow
    stayed stopped >= threshold [s] from its start to the next exit; see
    :mod:`clogmodel.stats`): the one definition every count uses."""
    from . import stats as S
    thr = stop_threshold(record, threshold)
    c = record.clogs
    return S.clogs_in_stops(
        np.ascontiguousarray(record.exits["t"].to_numpy(), float), float(record.t_end),
        record.meta.get("end_reason") == "blocked",
        np.ascontiguousarray(c["start"].to_numpy(), float),
        np.ascontiguousarray(c["duration"].to_numpy(), float),
        _ended_codes((c["ended"] == "released").to_numpy(), (c["ended"] == "flushed").to_numpy()),
        np.ascontiguousarray(c["n_out"].to_numpy(), np.int64), thr)


from .stats import row_from_columns  # noqa: E402,F401  (its home is stats: no pandas)
