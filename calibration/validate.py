"""``clog validate``: compare records with the model run at given parameters.

What is compared, and how the size of the test is kept:

* The records are grouped by scene (the scene of each record's ``record.json``,
  exactly); each group is compared on its own, never pooled across scenes.
* Each record gets ``n_seeds`` model runs on its scene, over its own span: the model
  runs for up to SPAN_TIME times the record's duration (``run.max_time``), so that a
  slower model still covers its heights, and is cut at the record's grains out (the
  heights it covered). Stopped at the record's duration instead, the runs slower than
  the record lose its last, low-bed grains: on 20 whole discharges of the model at 11
  mm with `--params dem` (its strong emptying slowdown) they read the mean avalanche
  flow rate 6 % high and X_hf 0.007 high (with the built-in set 0.4 %).
  A replicate of a group is
  one such run per record of the group. The command line reads each record up to the end of
  its discharge (``calibration.data.without_tail``: a DEM silo's empty-bed stalls are
  not clogs), and the model follows the record's clog protocol (DEM records: no
  self-release, a flush 1-2 check intervals after the last exit;
  :func:`protocol_changes`).
* Scalar observables of a group (below) are compared with the model's replicates by
  a prediction t test: t = (data - mean of the replicates) / (their standard deviation
  sqrt(1 + 1/n)), Student t with n - 1 degrees of freedom. Under the right model the
  data are one more replicate, so the test includes both the records' noise and the
  model's own sampling noise, and its size is the nominal one for normal statistics.
  A mean over the records (the flow rate, W(h) in a bin) of 3 records or more takes
  as its spread the larger of the replicates' and the records' own s/sqrt(n) (then
  with n_records - 1 degrees of freedom): a test of the mean, which does not fail a
  model for fill-to-fill noise narrower than the records' (a DEM's flow rate
  scatters 3.2 % a record, the model's runs 2.2 %: the DEM's short self-ending
  stops, which the model under the DEM protocol does not have); under the right
  model it is conservative.
* All the tests of all groups are combined by Holm's step-down correction at
  ``ALPHA`` (5 %): the whole validation passes with probability >= 95 % under the
  right parameters (family-wise). Each row reports its raw p and Holm's adjusted p.

Observables (per group; [units]):

flow rate          mass out / time flowing (stops below the threshold only) [kg/s],
                   mean over the records
soft clogs         clogs of >= analysis.stop_threshold completed by a soft grain per
                   1000 soft grains out [-] (all clogs per 1000 grains when the
                   record does not tell the completing grain)
hard clogs         the same for hard grains (mixtures only)
X_hf in arches     hard grains among the arch grains of those clogs [-]
W(h)               flow rate during avalanches per 5 cm fill-height bin [kg/s], the
                   height from the grains left (the one measure both engines share):
                   in each bin the records with flow there against their own model
                   runs; a t test per bin, Bonferroni over the bins
clog durations     log-rank test of the durations [s] (flushed/blocked censored),
                   records against all model runs
avalanche sizes    two-sample Kolmogorov-Smirnov, records against all model runs
P(h)               orifice pressure against fill height [Pa], the mean of the series
                   within 2.5 cm of each 5 cm step (against the model at the samples'
                   mean height), only at heights the record's series covers: the mean
                   relative error over those heights within REL_TOL (a tolerance, not a
                   test: the reduced model's pressure law is deterministic). Not each
                   window: a DEM record's 5 cm windows of bar pressure scatter by 15-25 %
                   from fill seed to fill seed (measured on the width study's 3 seeds),
                   so a per-window tolerance would fail the DEM against itself; on the
                   held-out DEM scenes the fitted law is off by -5 to +6 % on average,
                   paper-magnitudes' by -11 to -15 % (its hard screening length, 4 cm
                   against the DEM's 20 cm, at 7-10 % hard)

Size and power, measured (``python calibration/validate_power.py``: 100 trials, each
16 model-made records of the paper's 10,000-grain scene at the built-in parameters and
20 model runs per record; 30 min on 2 busy cores, 14 min on 2 quiet ones; remeasured
after the DEM-protocol changes, same result): the true parameters pass 96 of 100
times (95 % Wilson interval 0.90-0.98; the 4 failures: clog durations 2, W(h) 1, flow
rate 1), and a +20 % change fails 100/100 times for p_hyd_ref, 98/100 for p_hf_ref
(0.93-0.99) and 100/100 for beverloo_c. With fewer records the power against p_hf_ref
falls (about 30 significant hard-completed clogs per record). After a mean's test took
the records' own spread, 30 trials (11 min): the truth passes 29 of 30
(0.83-0.99; the failure: clog durations), a +20 % change fails 30/30 for p_hyd_ref,
28/30 for p_hf_ref (0.79-0.98) and 30/30 for beverloo_c. With every record covered over
its heights (100 trials, 25 min on 2 cores): the truth passes 97 of 100 (0.92-0.99; the
failures: W(h), clog durations and flow rate, 1 each), a +20 % change fails 100/100 for
p_hyd_ref, 96/100 for p_hf_ref (0.90-0.98) and 100/100 for beverloo_c.
"""
from __future__ import annotations

import json
import math

import numpy as np
from scipy import stats

from clogmodel import analysis
from clogmodel.engines import engine
from clogmodel.params import Params
from clogmodel.record import Record, hydrogel_law
from clogmodel.seeds import derive_seeds

from .data import end_height, flowing_series, protocol_changes, series_height

__all__ = ["validate", "model_runs", "record_params", "protocol_changes", "compare", "plot_overlays", "group_by_scene", "span",
           "holm", "ALPHA", "REL_TOL", "W_BIN", "DEFAULT_SEEDS"]

ALPHA = 0.05
REL_TOL = 0.10
W_BIN = 0.05          # [m]
DEFAULT_SEEDS = 20    # model runs per record
SPAN_TIME = 4.0       # the model may take this many times a record's duration to cover it


# ------------------------------------------------------------------ groups and span
def scene_key(r: Record) -> str:
    return json.dumps(r.meta.get("scene", {}), sort_keys=True, default=str)


def scene_label(r: Record) -> str:
    """A scene named by its conditions: orifice D [mm], x_hf, the soft-hard friction
    mu, the cell width [cm], the grains (and the relaxing hydrogel law where a DEM ran
    it)."""
    sc = r.scene
    try:
        mu = f", mu {sc.pair(sc.soft.name, sc.hard.name).friction:g}" if sc.x_hf > 0 else ""
    except (AttributeError, KeyError, ValueError):
        mu = ""
    law = hydrogel_law(r.meta) if r.meta.get("engine") == "dem_reference" else None
    relax = f", relaxing DEM (tau {law[0]:g} s)" if law else ""   # the law a DEM ran
    return (f"D {sc.silo.orifice * 1e3:g} mm, x_hf {sc.x_hf:g}{mu}, "
            f"W {sc.silo.width * 100:g} cm, {sc.grains} grains{relax}")


def scene_labels(records: list[Record], groups: list[list[int]]) -> list[str]:
    """:func:`scene_label` of each group, numbered where two groups' conditions read
    alike (scenes that differ elsewhere)."""
    labels = [scene_label(records[g[0]]) for g in groups]
    return [lb if labels.count(lb) == 1 else f"{lb} (scene {i + 1})"
            for i, lb in enumerate(labels)]


def group_by_scene(records: list[Record]) -> list[list[int]]:
    """Indices of the records, grouped by identical scene (first-seen order)."""
    groups: dict = {}
    for i, r in enumerate(records):
        groups.setdefault(scene_key(r), []).append(i)
    return list(groups.values())


def span(sim: Record, ref: Record) -> Record:
    """``sim`` cut to the grains out of ``ref`` (the heights ``ref`` covers): its first
    ref.n_out exits, the clogs before the last of them and the series up to it."""
    n = ref.n_out
    if sim.n_out <= n or len(sim.exits) <= n or n < 1:
        return sim
    ex = sim.exits.iloc[:n]
    t_last = float(ex["t"].iloc[-1])
    c = sim.clogs[sim.clogs["n_out"] < n]
    s = sim.series[sim.series["t"] <= t_last]
    meta = dict(sim.meta, n_out=n, n_clogs=len(c), t_end=t_last, end_reason="span")
    return Record(ex, c, s, meta)


def model_runs(records: list[Record], params: Params, n_seeds: int = DEFAULT_SEEDS,
               seed: int = 0) -> list[list[Record]]:
    """The reduced model (the ``clogmodel`` engine of :mod:`clogmodel.engines`) on each
    record's scene over the record's span, its heights: ``run.max_time`` = SPAN_TIME
    times the record's t_end [s], cut at its grains out (:func:`span`), under the
    record's clog protocol
    (:func:`protocol_changes`); n_seeds runs per record, seeds
    ``derive_seeds(seed + i, n_seeds)`` for record i. Returns one list per record."""
    simulate = engine("clogmodel").simulate
    out = []
    for i, r in enumerate(records):
        p = record_params(r, params)
        out.append([span(simulate(r.scene, p, seed=int(s)), r)
                    for s in derive_seeds(seed + i, n_seeds)])
    return out


def record_params(r: Record, params: Params) -> Params:
    """``params`` as the model runs on record r's span: under its clog protocol
    (:func:`protocol_changes`), over its heights (``run.max_time`` = SPAN_TIME times its
    t_end [s], the run then cut at its grains out by :func:`span`), with the emptying
    measured from its end (:func:`calibration.data.end_height`: a DEM bed slows as it
    nears the heap it leaves)."""
    proto = protocol_changes(r)
    p = params.with_changes(proto) if proto else params
    end = end_height(r)
    if p.flow.emptying_boost and end != p.flow.emptying_end:
        p = p.with_changes({"flow": {"emptying_end": end}})
    if math.isfinite(r.t_end) and r.t_end > 0:
        # the record's heights, however long the model takes to cover them (a model
        # that clogs more or flows slower, stopped at the record's duration, would cover
        # only the upper, faster part of the bed: a DEM's, an experiment's or the
        # model's own record alike)
        p = p.with_changes({"run": {"max_time": float(r.t_end) * SPAN_TIME}})
    return p


# -------------------------------------------------------------------- observables
def observables(r: Record) -> dict:
    """The per-record quantities the comparison aggregates (see the module docstring)."""
    s = analysis.summary(r)
    thr = analysis.stop_threshold(r)
    c = analysis.significant_clogs(r, thr)
    sc = r.scene
    sp = r.exits["species"].astype(str).to_numpy()
    known = r.meta.get("species_known", True) is not False
    comp = c["completing"].astype(str).to_numpy()
    n_hard = int((sp == sc.hard.name).sum()) if known else 0
    n_soft = int(len(sp) - n_hard)
    k_hard = int((comp == sc.hard.name).sum())
    k_soft = int((comp == sc.soft.name).sum())
    tells = known and (k_hard + k_soft == len(c))
    h = analysis.hard_fraction_in_arches(r, threshold=thr)
    w = analysis.flow_rate_vs_height(r, bin_width=W_BIN, threshold=thr, by_grains_left=True)
    return {"flow_rate": s["flow_rate"], "tells": tells, "n_soft": n_soft, "n_hard": n_hard,
            "k_soft": k_soft, "k_hard": k_hard, "clogs": len(c), "grains_out": len(sp),
            "arch_hard": h["hard"], "arch_grains": h["grains"],
            "W_h": dict(zip(np.round(w["h"].to_numpy() / W_BIN - 0.5).astype(int),
                            w["W"].to_numpy()))}


def _group_stats(obs: list[dict], x_hf: float, by_species: bool | None = None) -> dict:
    """Scalar statistics of a group of records (one replicate, or the data).
    ``by_species``: clogs per completing species (None: when every record tells it);
    False: all clogs together, as the data's when the records do not tell it."""
    out = {}
    fr = [o["flow_rate"] for o in obs if np.isfinite(o["flow_rate"])]
    out["flow rate"] = float(np.mean(fr)) if fr else math.nan
    if by_species is None:
        by_species = all(o["tells"] for o in obs)
    if by_species:
        ns, ks = sum(o["n_soft"] for o in obs), sum(o["k_soft"] for o in obs)
        out["soft clogs"] = 1e3 * ks / ns if ns else math.nan
        if x_hf > 0:
            nh, kh = sum(o["n_hard"] for o in obs), sum(o["k_hard"] for o in obs)
            out["hard clogs"] = 1e3 * kh / nh if nh else math.nan
    else:
        n, k = sum(o["grains_out"] for o in obs), sum(o["clogs"] for o in obs)
        out["clogs"] = 1e3 * k / n if n else math.nan
    if x_hf > 0:
        g, h = sum(o["arch_grains"] for o in obs), sum(o["arch_hard"] for o in obs)
        out["X_hf in arches"] = h / g if g else math.nan
    return out


UNITS = {"flow rate": "g/s", "soft clogs": "per 1000 soft grains",
         "hard clogs": "per 1000 hard grains", "clogs": "per 1000 grains",
         "X_hf in arches": ""}
SCALE = {"flow rate": 1e3}


def _no_data_note(key: str, dv: float, d_obs: list[dict]) -> str:
    """Why a scalar row is not compared: the records lack it, or the model runs do."""
    if math.isfinite(dv):
        return "too few model runs with a value"
    if key == "X_hf in arches" and not any(o["arch_grains"] for o in d_obs):
        return "no arches in the records (an engine that does not find them, or no clogs)"
    return "no data in the records"


def _pred_t(data: float, reps: np.ndarray, values=None):
    """(t, p, dof) of the prediction t test of one value against the replicates. With
    ``values`` (the records' own values of which ``data`` is the mean, 3 or more), the
    data mean's spread is the larger of the replicates' and the records' own s/sqrt(n),
    with n - 1 degrees of freedom where the records' is the larger: a test of the mean,
    whose size does not rest on the model reproducing the records' fill-to-fill noise
    (a DEM's flow rate scatters 3.2 % a record from fill to fill, the model's runs 2.2 %:
    the DEM's short self-ending stops)."""
    reps = reps[np.isfinite(reps)]
    if not math.isfinite(data) or reps.size < 3:
        return None
    sd = float(reps.std(ddof=1))
    dof = reps.size - 1
    v = np.asarray([] if values is None else values, float)
    v = v[np.isfinite(v)]
    sd_data = sd
    if v.size >= 3:
        own = float(v.std(ddof=1)) / math.sqrt(v.size)
        if own > sd:
            sd_data, dof = own, v.size - 1
    if sd == 0 and sd_data == 0:
        return (0.0, 1.0, dof) if data == reps.mean() else (math.inf, 0.0, dof)
    t = (data - float(reps.mean())) / math.sqrt(sd_data ** 2 + sd ** 2 / reps.size)
    return t, float(2 * stats.t.sf(abs(t), dof)), dof


def _durations(recs):
    t, e = [], []
    for r in recs:
        c = r.clogs
        t.append(c["duration"].to_numpy(float))
        e.append((c["ended"] == "released").to_numpy(int))
    return (np.concatenate(t), np.concatenate(e)) if t else (np.zeros(0), np.zeros(0, int))


def _p_of_h(r: Record) -> dict:
    """The record's orifice pressure in 5 cm windows of fill height: {window centre [m]:
    (mean fill height [m], mean pressure [Pa]) of the series samples within 2.5 cm of
    it}, only where the series has samples (a DEM's bar pressure fluctuates from
    sample to sample; the mean height, not the centre, is where the mean holds, as the
    samples crowd where the flow is slow). Only samples of the flowing bed
    (:func:`calibration.data.flowing_series`): the model's P(h) is the flowing bed's,
    and a stopped DEM bed presses 1.3 times harder. The unmeasured zero at t = 0 of a
    DEM series is left out."""
    s = flowing_series(r)
    if len(s) < 2 or not np.isfinite(s["pressure"]).all() or (s["pressure"] == 0).all():
        return {}
    h = series_height(r, s)
    P = s["pressure"].to_numpy(float)
    keep = ~((s["t"].to_numpy(float) == 0) & (P == 0))
    h, P = h[keep], P[keep]
    if h.size < 2:
        return {}
    grid = np.round(np.arange(math.ceil(h.min() / W_BIN) * W_BIN, h.max() + 1e-12, W_BIN), 3)
    out = {}
    for g in grid:
        sel = np.abs(h - g) <= W_BIN / 2
        if sel.any():
            out[round(float(g), 3)] = (float(h[sel].mean()), float(P[sel].mean()))
    return out


def _p_at(r: Record, h: float) -> float:
    """The record's series pressure [Pa] interpolated at fill height h [m] (nan outside
    the heights it covers): for the model's smooth law (its flowing samples)."""
    s = flowing_series(r)
    x, y = series_height(r, s), s["pressure"].to_numpy(float)
    if x.size < 2 or not x.min() - 1e-9 <= h <= x.max() + 1e-9:
        return math.nan
    o = np.argsort(x)
    return float(np.interp(h, x[o], y[o]))


def holm(pvals: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values (reject where adjusted p < alpha)."""
    m = len(pvals)
    order = np.argsort(pvals)
    adj = np.empty(m)
    run = 0.0
    for rank, i in enumerate(order):
        run = max(run, min(1.0, (m - rank) * pvals[i]))
        adj[i] = run
    return adj.tolist()


# ---------------------------------------------------------------------- comparison
def validate(records: list[Record], params: Params, n_seeds: int = DEFAULT_SEEDS,
             seed: int = 0) -> list:
    """Rows (observable, statistic, p_value or None, passed, note); passed is None
    when the observable cannot be compared (too little data). p_value is Holm's
    adjusted p (the raw one is in the statistic)."""
    return compare(records, model_runs(records, params, n_seeds, seed))


def compare(records: list[Record], sims: list[list[Record]]) -> list:
    """The comparison of :func:`validate` between records and their model runs
    (``sims[i]``: the runs for record i, all of the same length)."""
    if len(sims) != len(records):
        raise ValueError("compare: one list of model runs per record")
    groups = group_by_scene(records)
    rows, tests = [], []          # tests: (row index, raw p)
    names = scene_labels(records, groups)
    for gi, idx in enumerate(groups):
        label = "" if len(groups) == 1 else f"[{names[gi]}: {len(idx)} record(s)] "
        recs = [records[i] for i in idx]
        x_hf = recs[0].scene.x_hf
        n_rep = min(len(sims[i]) for i in idx)
        d_obs = [observables(r) for r in recs]
        r_obs = [[observables(sims[i][j]) for i in idx] for j in range(n_rep)]
        d_st = _group_stats(d_obs, x_hf)
        # the model's clogs counted as the data's: all together when the records do not
        # tell the completing species (a LIGGGHTS record, a mass curve)
        r_st = [_group_stats(o, x_hf, by_species="soft clogs" in d_st) for o in r_obs]
        for key, dv in d_st.items():
            reps = np.array([s.get(key, math.nan) for s in r_st], float)
            # a mean over the records: tested against its own spread too
            res = _pred_t(dv, reps, [o["flow_rate"] for o in d_obs]
                          if key == "flow rate" else None)
            sc = SCALE.get(key, 1.0)
            if res is None:
                rows.append((label + key, "-", None, None, _no_data_note(key, dv, d_obs)))
                continue
            t, p, dof = res
            rows.append((label + key, f"data {sc * dv:.4g}, model {sc * np.nanmean(reps):.4g} "
                         f"+- {sc * np.nanstd(reps, ddof=1):.2g} {UNITS[key]} (t = {t:.2f}, "
                         f"{dof} dof, raw p = {p:.3g})", p, None, ""))
            tests.append((len(rows) - 1, p))
        # W(h): in each bin, the records that have flow there, against their own runs
        bins = set().union(*[set(o["W_h"]) for o in d_obs]) if d_obs else set()
        pb = []
        for b in sorted(bins):
            have = [j for j, o in enumerate(d_obs) if b in o["W_h"]]
            dv = float(np.mean([d_obs[j]["W_h"][b] for j in have]))
            reps = np.array([np.mean([ro[j]["W_h"].get(b, np.nan) for j in have])
                             for ro in r_obs])
            res = _pred_t(dv, reps, [d_obs[j]["W_h"][b] for j in have])
            if res is not None:
                pb.append((res[1], b, res[0]))
        if len(pb) >= 1:
            pmin, b, t = min(pb)
            p = min(1.0, len(pb) * pmin)
            rows.append((label + "W(h)", f"worst bin h = {(b + 0.5) * W_BIN:.3g} m: t = {t:.2f} "
                         f"over {len(pb)} bins of {W_BIN * 100:g} cm (Bonferroni p = {p:.3g})",
                         p, None, ""))
            tests.append((len(rows) - 1, p))
        else:
            rows.append((label + "W(h)", "-", None, None, "no height bin with flow in the "
                         "records and in every model run"))
        # durations: log-rank, records against all the model runs
        flat = [s for i in idx for s in sims[i][:n_rep]]
        td, ed = _durations(recs)
        ts, es = _durations(flat)
        if ed.sum() >= 5 and es.sum() >= 5:
            from statsmodels.duration.survfunc import survdiff
            chi2, p = survdiff(np.concatenate([td, ts]), np.concatenate([ed, es]),
                               np.concatenate([np.zeros(td.size), np.ones(ts.size)]))
            rows.append((label + "clog durations", f"log-rank chi2 = {chi2:.2f} (n = {td.size}, "
                         f"{ts.size}; raw p = {p:.3g})", float(p), None, ""))
            tests.append((len(rows) - 1, float(p)))
        else:
            rows.append((label + "clog durations", "-", None, None,
                         "fewer than 5 released clogs"))
        a = np.concatenate([analysis.avalanche_sizes(r) for r in recs])
        b_ = np.concatenate([analysis.avalanche_sizes(r) for r in flat]) if flat else a[:0]
        if a.size >= 5 and b_.size >= 5:
            ks = stats.ks_2samp(a, b_)
            rows.append((label + "avalanche sizes", f"KS D = {ks.statistic:.3f} (n = {a.size}, "
                         f"{b_.size}; raw p = {ks.pvalue:.3g})", float(ks.pvalue), None, ""))
            tests.append((len(rows) - 1, float(ks.pvalue)))
        else:
            rows.append((label + "avalanche sizes", "-", None, None, "fewer than 5 avalanches"))
        rows.append(_p_row(label, recs, [sims[i][:n_rep] for i in idx]))
    if tests:
        adj = holm([p for _, p in tests])
        for (k, _), pa in zip(tests, adj):
            name, st, _p, _ok, note = rows[k]
            rows[k] = (name, st, float(pa), bool(pa >= ALPHA), note)
    return rows


def _p_row(label, recs, sims_per_rec):
    errs = []
    # a series whose pressure is not the orifice pressure (meta pressure_measured false:
    # a mass curve's law, LIGGGHTS' bottom-plate stress) is not compared
    other = [r for r in recs if r.meta.get("pressure_measured", True) is False]
    for r, ss in zip(recs, sims_per_rec):
        if r.meta.get("pressure_measured", True) is False:
            continue
        d = _p_of_h(r)
        for g, (hm, pm) in sorted(d.items()):
            vals = [v for v in (_p_at(q, hm) for q in ss) if np.isfinite(v)]
            if vals and pm > 0:
                errs.append((float(np.mean(vals)) / pm - 1, g))
    if len(errs) < 2:
        why = "fewer than 2 comparable heights"
        if other:
            engines = ", ".join(sorted({r.engine or "?" for r in other}))
            why += (f"; {len(other)} of {len(recs)} record(s) ({engines}) have no orifice "
                    "pressure, not compared")
        return (label + "P(h)", "-", None, None, why)
    bias = float(np.mean([e for e, _ in errs]))
    e, g = max(errs, key=lambda x: abs(x[0]))
    return (label + "P(h)", f"mean relative error {bias:+.3f} over {len(errs)} heights "
            f"(tolerance {REL_TOL:g}; largest {e:+.3f} at h = {g:g} m)", None,
            bool(abs(bias) <= REL_TOL), "")


def passed(rows) -> bool:
    """The verdict: no row failed (Holm-corrected tests and the P(h) tolerance)."""
    return not any(r[3] is False for r in rows)


def cmd_validate(args) -> int:
    """Exit 0 when every comparable observable passes, 1 when one fails, 2 bad input."""
    import sys

    from clogmodel.scenefile import load_scene_file

    from clogmodel.scene import SceneError

    from .data import DataError, load_records
    try:   # the parameter file first: a scene file given as one is refused at once
        _, params = load_scene_file(None, (), args.params)
        records = load_records(args.rundirs)
        if args.seeds < 3:
            raise DataError(f"--seeds {args.seeds}: at least 3 model runs per record are "
                            "needed for their spread (default 20)")
    except (DataError, SceneError) as e:
        print(f"clog validate: error: {e}", file=sys.stderr)
        return 2
    sims = model_runs(records, params, n_seeds=args.seeds, seed=args.seed)
    rows = compare(records, sims)
    if args.plots:
        for p in plot_overlays(records, [s for ss in sims for s in ss], args.plots):
            print(f"  plot {p}")
    groups = group_by_scene(records)
    print(f"clog validate: {len(records)} record(s) of {len(groups)} scene(s) against "
          f"{args.params} ({args.seeds} model runs per record over its own span; tests "
          f"Holm-corrected at {ALPHA:g})")
    n_dem = sum(1 for r in records if protocol_changes(r).get("release", {}).get(
        "enabled") is False)
    n_wait = sum(1 for r in records if protocol_changes(r)) - n_dem
    if n_dem:
        print(f"  {n_dem} record(s) with the paper's DEM clog protocol: the model runs there "
              "without its release law (the DEM flushes every clog at once) and flushes 1.5 "
              "check intervals after the last exit, as the DEM does on average")
    if n_wait:
        print(f"  {n_wait} record(s) with the experiment's flush wait: the model keeps its "
              "release law and flushes half a check interval after the record's wait, as "
              "the DEM does on average")
    cut = [r.meta["tail_cut"] for r in records if "tail_cut" in r.meta]
    if cut:
        print(f"  {len(cut)} record(s) cut at the end of their discharge "
              f"({sum(c['stops'] for c in cut)} stops of the empty bed dropped: {cut[0]['rule']})")
    for name, stat, p, ok, note in rows:
        verdict = "n/a" if ok is None else ("pass" if ok else "FAIL")
        ps = "" if p is None else f"  Holm p = {p:.3g}"
        print(f"  {name:<16} {verdict:<5} {stat}{ps}{'  ' + note if note else ''}")
    print(verdict_line(rows, len(groups)))
    return 0 if passed(rows) else 1


def verdict_line(rows, n_scenes: int) -> str:
    """The overall verdict in one line: passed when no comparable row failed, with the
    counts of rows that passed, failed and could not be compared, and the failed rows
    named."""
    ok = [r for r in rows if r[3] is True]
    bad = [r for r in rows if r[3] is False]
    na = len(rows) - len(ok) - len(bad)
    head = "clog validate: verdict: " + ("passed" if not bad else "FAILED")
    tail = f" ({len(ok)} of {len(ok) + len(bad)} compared rows pass over {n_scenes} " \
           f"scene(s); {na} not comparable)"
    return head + tail + ("" if not bad else ": " + "; ".join(r[0] for r in bad))


def plot_overlays(records: list[Record], sims: list[Record], out_dir) -> list:
    """Overlays of records (data) and model runs: avalanche-size CCDF, W(h), P(T > tau)
    of released clogs and P(h); one PNG in ``out_dir``."""
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, axs = plt.subplots(2, 2, figsize=(9, 7), constrained_layout=True)
    for recs, label, style in ((records, "records", "k-"), (sims, "model", "C1--")):
        a = np.sort(np.concatenate([analysis.avalanche_sizes(r) for r in recs]))
        if a.size:
            axs[0, 0].loglog(a, 1 - np.arange(a.size) / a.size, style, label=label)
        w = [observables(r)["W_h"] for r in recs]
        keys = sorted({k for d in w for k in d})
        axs[0, 1].plot([(k + 0.5) * W_BIN for k in keys],
                       [1e3 * np.nanmean([d.get(k, np.nan) for d in w]) for k in keys],
                       style, marker="o", ms=3, label=label)
        t, e = _durations(recs)
        d = np.sort(t[e == 1])
        if d.size:
            axs[1, 0].loglog(d, 1 - np.arange(d.size) / d.size, style, label=label)
        p = [_p_of_h(r) for r in recs]
        keys = sorted({k for q in p for k in q})
        if keys:
            nan2 = (np.nan, np.nan)
            axs[1, 1].plot(keys, [np.nanmean([q.get(k, nan2)[1] for q in p]) for k in keys],
                           style, marker="o", ms=3, label=label)
    axs[0, 0].set(xlabel="avalanche size S [grains]", ylabel="P(size >= S)")
    axs[0, 1].set(xlabel="fill height h [m]", ylabel="W [g/s]")
    axs[1, 0].set(xlabel="clog duration tau [s]", ylabel="P(T > tau), released clogs")
    axs[1, 1].set(xlabel="fill height h [m]", ylabel="orifice pressure P [Pa]")
    for ax in axs.flat:
        ax.legend(fontsize=8)
    path = out / "validate_overlays.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
