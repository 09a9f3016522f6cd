"""``clog validate``: compare records with the model run at fitted parameters.

For every record the model is run on the record's scene with the fitted parameters
(``n_seeds`` seeds from ``seed``); the pooled distributions are compared per
observable, each with a test at the 5 % level:

avalanche sizes   two-sample Kolmogorov-Smirnov (stops >= analysis.stop_threshold [s])
X_hf in arches    the simulated share lies inside the data's 95 % Wilson interval
clog durations    log-rank test (statsmodels survdiff); flushed/blocked = censored [s]
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from clogmodel import analysis
from clogmodel.model import derive_seeds, simulate
from clogmodel.params import Params
from clogmodel.record import Record

__all__ = ["validate"]

ALPHA = 0.05


def _durations(recs):
    t, e = [], []
    for r in recs:
        c = r.clogs
        t.append(c["duration"].to_numpy(float))
        e.append((c["ended"] == "released").to_numpy(int))
    return (np.concatenate(t), np.concatenate(e)) if t else (np.zeros(0), np.zeros(0, int))


def validate(records: list[Record], params: Params, n_seeds: int = 5, seed: int = 0) -> list:
    """Rows (observable, statistic, p_value or None, passed, note); passed is None
    when the observable cannot be compared (too little data)."""
    sims = []
    for i, r in enumerate(records):
        for s in derive_seeds(seed + i, n_seeds):
            sims.append(simulate(r.scene, params, seed=s))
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
    return rows


def cmd_validate(args) -> int:
    """Exit 0 when every comparable observable passes, 1 when one fails, 2 bad input."""
    import sys

    from clogmodel.config import load_scene_file

    from .data import DataError, load_records
    try:
        records = load_records(args.rundirs)
    except DataError as e:
        print(f"clog validate: error: {e}", file=sys.stderr)
        return 2
    _, params = load_scene_file(None, (), args.params)
    rows = validate(records, params, n_seeds=args.seeds, seed=args.seed)
    print(f"clog validate: {len(records)} record(s) against {args.params} "
          f"({args.seeds} model runs each)")
    for name, stat, p, ok, note in rows:
        verdict = "n/a" if ok is None else ("pass" if ok else "FAIL")
        ps = "" if p is None else f"  p = {p:.3g}"
        print(f"  {name:<16} {verdict:<5} {stat}{ps}{'  ' + note if note else ''}")
    return 1 if any(ok is False for *_, ok, _n in rows) else 0
