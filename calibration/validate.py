"""``clog validate``: compare records with the model run at fitted parameters.

For every record the model is run on the record's scene with the fitted parameters
(``n_seeds`` seeds from ``seed``); the pooled distributions are compared per
observable, each with a test at the 5 % level:

avalanche sizes   two-sample Kolmogorov-Smirnov (stops >= analysis.stop_threshold [s])
X_hf in arches    the simulated share lies inside the data's 95 % Wilson interval
clog durations    log-rank test (statsmodels survdiff); flushed/blocked = censored [s]
W(h)              flow rate during avalanches per 10 cm fill-height bin: a t test per
                  bin (the model's run-to-run spread stands for the records'),
                  Bonferroni-corrected over the bins [kg/s]
P(h)              orifice pressure against fill height (records' series): relative
                  error below REL_TOL at every height both cover [Pa]
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from clogmodel import analysis
from clogmodel.engines import engine
from clogmodel.params import Params
from clogmodel.record import Record
from clogmodel.seeds import derive_seeds

__all__ = ["validate", "model_runs", "compare", "plot_overlays"]

ALPHA = 0.05
REL_TOL = 0.10


def _durations(recs):
    t, e = [], []
    for r in recs:
        c = r.clogs
        t.append(c["duration"].to_numpy(float))
        e.append((c["ended"] == "released").to_numpy(int))
    return (np.concatenate(t), np.concatenate(e)) if t else (np.zeros(0), np.zeros(0, int))


def model_runs(records: list[Record], params: Params, n_seeds: int = 5,
               seed: int = 0) -> list[Record]:
    """The reduced model (the ``clogmodel`` engine of :mod:`clogmodel.engines`) on each
    record's scene, n_seeds seeds each (derived from seed)."""
    simulate = engine("clogmodel").simulate
    sims = []
    for i, r in enumerate(records):
        for s in derive_seeds(seed + i, n_seeds):
            sims.append(simulate(r.scene, params, seed=s))
    return sims


def validate(records: list[Record], params: Params, n_seeds: int = 5, seed: int = 0) -> list:
    """Rows (observable, statistic, p_value or None, passed, note); passed is None
    when the observable cannot be compared (too little data)."""
    return compare(records, model_runs(records, params, n_seeds, seed))


def compare(records: list[Record], sims: list[Record]) -> list:
    """The comparison of :func:`validate` between records and model runs."""
    rows = []
    a = np.concatenate([analysis.avalanche_sizes(r) for r in records])
    b = np.concatenate([analysis.avalanche_sizes(r) for r in sims])
    if a.size >= 5 and b.size >= 5:
        ks = stats.ks_2samp(a, b)
        rows.append(("avalanche sizes", f"KS D = {ks.statistic:.3f} (n = {a.size}, {b.size})",
                     float(ks.pvalue), bool(ks.pvalue >= ALPHA), ""))
    else:
        rows.append(("avalanche sizes", "-", None, None, "fewer than 5 avalanches"))
    hd = [analysis.hard_fraction_in_arches(r) for r in records]
    hs = [analysis.hard_fraction_in_arches(r) for r in sims]
    kd, nd = sum(h["hard"] for h in hd), sum(h["grains"] for h in hd)
    ks_, ns = sum(h["hard"] for h in hs), sum(h["grains"] for h in hs)
    if nd and ns:
        lo, hi = analysis.binomial_ci(kd, nd)
        xs = ks_ / ns
        rows.append(("X_hf in arches", f"data {kd / nd:.3f} [{lo:.3f}, {hi:.3f}], model {xs:.3f}",
                     None, bool(lo <= xs <= hi), ""))
    else:
        rows.append(("X_hf in arches", "-", None, None, "no arch compositions"))
    td, ed = _durations(records)
    ts, es = _durations(sims)
    if ed.sum() >= 5 and es.sum() >= 5:
        from statsmodels.duration.survfunc import survdiff
        chi2, p = survdiff(np.concatenate([td, ts]), np.concatenate([ed, es]),
                           np.concatenate([np.zeros(td.size), np.ones(ts.size)]))
        rows.append(("clog durations", f"log-rank chi2 = {chi2:.2f} (n = {td.size}, {ts.size})",
                     float(p), bool(p >= ALPHA), ""))
    else:
        rows.append(("clog durations", "-", None, None, "fewer than 5 released clogs"))
    rows.append(_ztest_row("W(h)", [_w_of_h(r) for r in records], [_w_of_h(r) for r in sims]))
    rows.append(_profile_row("P(h)", [_p_of_h(r) for r in records], [_p_of_h(r) for r in sims]))
    return rows


def _w_of_h(r: Record) -> dict:
    f = analysis.flow_rate_vs_height(r, bin_width=0.1)
    return dict(zip(np.round(f["h"], 3), f["W"]))


def _p_of_h(r: Record) -> dict:
    s = r.series
    if len(s) < 2 or not np.isfinite(s["pressure"]).all() or (s["pressure"] == 0).all():
        return {}
    h = s["fill_height"].to_numpy()
    o = np.argsort(h)
    grid = np.round(np.arange(0.05, h.max(), 0.1), 3)
    return dict(zip(grid, np.interp(grid, h[o], s["pressure"].to_numpy()[o])))


def _ztest_row(name, data, model):
    keys = sorted({k for d in data for k in d} & {k for d in model for k in d})
    zs = []
    for k in keys:
        dv = np.array([d[k] for d in data if k in d and np.isfinite(d[k])])
        mv = np.array([d[k] for d in model if k in d and np.isfinite(d[k])])
        if dv.size < 1 or mv.size < 2 or mv.std(ddof=1) == 0:
            continue
        z = (dv.mean() - mv.mean()) / (mv.std(ddof=1) * math.sqrt(1 / dv.size + 1 / mv.size))
        zs.append((abs(z), k, mv.size - 1))
    if len(zs) < 2:
        return (name, "-", None, None, "fewer than 2 comparable height bins")
    zmax, where, dof = max(zs)
    # the spread is estimated from the model runs: Student t; Bonferroni over the bins
    p = min(1.0, len(zs) * 2 * stats.t.sf(zmax, dof))
    return (name, f"max |t| = {zmax:.2f} at h = {where:g} m over {len(zs)} bins", float(p),
            bool(p >= ALPHA), "")


def _profile_row(name, data, model):
    def mean(dicts):
        keys = sorted({k for d in dicts for k in d})
        return {k: np.nanmean([d.get(k, np.nan) for d in dicts]) for k in keys}
    d, m = mean(data), mean(model)
    common = [k for k in d if k in m and np.isfinite(d[k]) and d[k] > 0 and np.isfinite(m[k])]
    if len(common) < 2:
        return (name, "-", None, None, "fewer than 2 comparable height bins")
    rel = np.array([abs(m[k] / d[k] - 1) for k in common])
    worst = common[int(rel.argmax())]
    return (name, f"max relative error {rel.max():.3f} at h = {worst:g} m over {len(common)} "
            f"bins (tolerance {REL_TOL:g})", None, bool(rel.max() <= REL_TOL), "")


def cmd_validate(args) -> int:
    """Exit 0 when every comparable observable passes, 1 when one fails, 2 bad input."""
    import sys

    from clogmodel.scenefile import load_scene_file

    from clogmodel.scene import SceneError

    from .data import DataError, load_records
    try:   # the parameter file first: a scene file given as one is refused at once
        _, params = load_scene_file(None, (), args.params)
        records = load_records(args.rundirs)
    except (DataError, SceneError) as e:
        print(f"clog validate: error: {e}", file=sys.stderr)
        return 2
    sims = model_runs(records, params, n_seeds=args.seeds, seed=args.seed)
    rows = compare(records, sims)
    if args.plots:
        for p in plot_overlays(records, sims, args.plots):
            print(f"  plot {p}")
    print(f"clog validate: {len(records)} record(s) against {args.params} "
          f"({args.seeds} model runs each)")
    for name, stat, p, ok, note in rows:
        verdict = "n/a" if ok is None else ("pass" if ok else "FAIL")
        ps = "" if p is None else f"  p = {p:.3g}"
        print(f"  {name:<16} {verdict:<5} {stat}{ps}{'  ' + note if note else ''}")
    return 1 if any(ok is False for *_, ok, _n in rows) else 0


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
        w = [_w_of_h(r) for r in recs]
        keys = sorted({k for d in w for k in d})
        axs[0, 1].plot(keys, [1e3 * np.nanmean([d.get(k, np.nan) for d in w]) for k in keys],
                       style, marker="o", ms=3, label=label)
        t, e = _durations(recs)
        d = np.sort(t[e == 1])
        if d.size:
            axs[1, 0].loglog(d, 1 - np.arange(d.size) / d.size, style, label=label)
        p = [_p_of_h(r) for r in recs]
        keys = sorted({k for q in p for k in q})
        if keys:
            axs[1, 1].plot(keys, [np.nanmean([q.get(k, np.nan) for q in p]) for k in keys],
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
