"""Silo statistics of multirate against single rate, on the same packings.

    NUMBA_THREADING_LAYER=omp NUMBA_NUM_THREADS=1 \
        python dem_reference/data/multirate_vs_single.py [--jobs 2] [--work DIR]

The single-rate side is the shipped reduced-scene records (paper/dem_data/*, every
mixture run: 600 grains, 10 cm, x_hf 0.05 and 0.10, mu_hyd-hf 0.05-0.3, D 11-13 mm,
3-8 s, fill seeds 1-7; made with dem.substeps = 1). Each is made again from the same
fill (paper/dem_data/make_dem_data.py's lattice fill, single rate, so the packing is the
shipped one's) with the DEM's default multirate step (8 sub-steps), into ``--work``
(default bench/.cache/multirate; a rerun skips what exists). Then, per observable, the
two sets are compared run by run:

- flow rate during avalanches (analysis.summary ``flow_rate``), grains out per second,
  clogs per 1000 grains out, mean pressure on the 4 cm bar: paired differences over the
  runs, their mean with a 95 % t interval, and the Wilcoxon signed-rank test (size 5 %);
- X_hf (hard grains among the arch grains, pooled): the two-proportion z test;
- passing times (intervals between exits during avalanches, below the 1 s stop
  threshold, pooled): the two-sample Kolmogorov-Smirnov test.

Clogging is chaotic: a run and its remake part after the first few collisions, so the
paired differences are seed-to-seed noise plus any systematic difference; the tests ask
whether the systematic part shows above the noise. Writes multirate_vs_single.json
beside this script and prints it.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / "paper" / "dem_data"


def _make_dem_data():
    spec = importlib.util.spec_from_file_location("make_dem_data", DATA / "make_dem_data.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def remake(args):
    """One shipped mixture run made again with the default multirate step."""
    run, work = args
    from dataclasses import replace

    from dem_reference.silo import discharge, fill
    m = _make_dem_data()
    name, x, mu, D, dur, seed = run
    out = Path(work) / name
    if (out / "record.json").exists():
        return name, 0.0
    sc = m.scene(x, mu, D)
    t0 = time.perf_counter()
    pk = fill(sc, seed, m.settings(), method="lattice")      # the shipped packing
    multirate = replace(m.settings(), substeps=None)
    rec = discharge(sc, seed, dur, packing=pk, settings=multirate)
    rec.save(out)
    return name, time.perf_counter() - t0


def observables(rec):
    from clogmodel import analysis as A
    s = A.summary(rec)
    out = max(s["grains_out"], 1)
    p = rec.series["pressure"].to_numpy()
    t = np.sort(rec.exits["t"].to_numpy())
    gaps = np.diff(t)
    arch_n = int(rec.clogs["arch_size"].sum()) if len(rec.clogs) else 0
    arch_h = int(rec.clogs["arch_hard"].sum()) if len(rec.clogs) else 0
    return {"flow_rate": s["flow_rate"], "out_per_s": s["grains_out"] / rec.t_end,
            "clogs_per_1000": 1000.0 * s["clogs_all"] / out,
            "pressure": float(np.mean(p[1:])) if p.size > 1 else math.nan,
            "arch_grains": arch_n, "arch_hard": arch_h, "gaps": gaps[gaps < 1.0],
            "wall_time": float(rec.meta.get("wall_time", math.nan))}


def paired(a, b):
    """Mean of b - a with a 95 % t interval, relative to the mean of a, and the
    Wilcoxon signed-rank p value."""
    from scipy import stats
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    d = b - a
    n = d.size
    half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n)
    ref = a.mean()
    p = stats.wilcoxon(a, b).pvalue if np.any(d != 0) else 1.0
    return {"n": int(n), "single": float(ref), "multirate": float(b.mean()),
            "diff_rel": float(d.mean() / ref), "ci95_rel": [float((d.mean() - half) / ref),
                                                           float((d.mean() + half) / ref)],
            "sd_rel_between_runs": float(a.std(ddof=1) / ref), "wilcoxon_p": float(p)}


def arches_and_gaps(first, second, names):
    """Two sides' X_hf in arches (pooled arch grains, two-proportion z test) and passing
    times (two-sample KS) from their :func:`observables`; ``names``: the two sides' keys."""
    from scipy import stats
    n1, h1 = sum(s["arch_grains"] for s in first), sum(s["arch_hard"] for s in first)
    n2, h2 = sum(x["arch_grains"] for x in second), sum(x["arch_hard"] for x in second)
    pp = (h1 + h2) / (n1 + n2)
    z = (h2 / n2 - h1 / n1) / math.sqrt(pp * (1 - pp) * (1 / n1 + 1 / n2))
    g1 = np.concatenate([s["gaps"] for s in first])
    g2 = np.concatenate([x["gaps"] for x in second])
    ks = stats.ks_2samp(g1, g2)
    return {"X_hf": {names[0]: h1 / n1, names[1]: h2 / n2, "arch_grains": [n1, n2],
                     "z_test_p": float(2 * stats.norm.sf(abs(z)))},
            "passing_times": {"n": [int(g1.size), int(g2.size)],
                              "median_s": [float(np.median(g1)), float(np.median(g2))],
                              "ks_p": float(ks.pvalue), "ks_D": float(ks.statistic)}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--work", default=str(HERE.parents[1] / "bench" / ".cache" / "multirate"),
                    help="where the multirate records go (default bench/.cache/multirate)")
    a = ap.parse_args(argv)

    from clogmodel import load_record
    m = _make_dem_data()
    runs = [r for r in m.runs() if r[1] > 0]
    t0 = time.perf_counter()
    import multiprocessing
    with ProcessPoolExecutor(a.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        for name, wall in pool.map(remake, [(r, a.work) for r in runs]):
            print(f"{name}: {wall:.0f} s", flush=True)
    single = [observables(load_record(DATA / r[0])) for r in runs]
    multi = [observables(load_record(Path(a.work) / r[0])) for r in runs]
    res = {"runs": len(runs), "remake_wall_s": time.perf_counter() - t0}
    for k in ("flow_rate", "out_per_s", "clogs_per_1000", "pressure"):
        res[k] = paired([s[k] for s in single], [x[k] for x in multi])
    res.update(arches_and_gaps(single, multi, ("single", "multirate")))
    res["wall_time_s"] = {"single": float(np.nansum([s["wall_time"] for s in single])),
                          "multirate": float(np.nansum([x["wall_time"] for x in multi]))}
    (HERE / "multirate_vs_single.json").write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
