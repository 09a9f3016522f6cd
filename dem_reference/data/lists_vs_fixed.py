"""Silo statistics of the adaptive neighbour lists against the fixed ones, on the same
packings.

    NUMBA_THREADING_LAYER=omp NUMBA_NUM_THREADS=1 \
        python dem_reference/data/lists_vs_fixed.py [--jobs 2] [--work DIR]

The adaptive lists (DEMSettings.neighbor_lists, the default since 2026-12-25) change
the order in which each grain's pair forces are summed, nothing of the physics
(tests/test_dem_lists.py: the same state's forces agree to 1e-12); the runs then part
as any two runs do after a rounding difference. This asks whether anything shows above
that seed-to-seed noise: every mixture run shipped in paper/dem_data (600 grains,
10 cm, x_hf 0.05 and 0.10, mu_hyd-hf 0.05-0.3, D 11-13 mm, 3-8 s, fill seeds 1-7) made
twice from its shipped fill with the default multirate step, once with the fixed lists
and once with the adaptive ones, into ``--work`` (default bench/.cache/lists; a rerun
skips what exists), and compared run by run as
``multirate_vs_single.py`` compares its two sets (paired differences with a 95 % t
interval and the Wilcoxon test for flow rate, grains out per second, clogs per 1000
and bar pressure; the two-proportion z test for X_hf in arches; the KS test for the
passing times; size 5 % each). The power: a paired test on 29 runs resolves a
systematic difference of about the interval's half width (the flow rate's: a few %).
Writes lists_vs_fixed.json beside this script and prints it.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


HERE = Path(__file__).resolve().parent
KINDS = ("fixed", "adaptive")


def _script(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _mvs():
    """multirate_vs_single.py: the shipped runs, their observables and the paired test."""
    return _script(HERE / "multirate_vs_single.py")


def remake(args):
    """One shipped mixture run made again, multirate, with the lists ``kind``."""
    run, work, kind = args
    from dataclasses import replace

    from dem_reference.silo import discharge, fill
    m = _mvs()._make_dem_data()
    name, x, mu, D, dur, seed = run
    out = Path(work) / kind / name
    if (out / "record.json").exists():
        return name, kind, 0.0
    sc = m.scene(x, mu, D)
    t0 = time.perf_counter()
    pk = fill(sc, seed, m.settings(), method="lattice")      # the shipped packing
    rec = discharge(sc, seed, dur, packing=pk,
                    settings=replace(m.settings(), substeps=None, neighbor_lists=kind))
    rec.save(out)
    return name, kind, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--work", default=str(HERE.parents[1] / "bench" / ".cache" / "lists"),
                    help="where the remade records go (default bench/.cache/lists)")
    a = ap.parse_args(argv)

    from clogmodel import load_record
    mvs = _mvs()
    runs = [r for r in mvs._make_dem_data().runs() if r[1] > 0]
    t0 = time.perf_counter()
    import multiprocessing
    jobs = [(r, a.work, k) for r in runs for k in KINDS]
    with ProcessPoolExecutor(a.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        for name, kind, wall in pool.map(remake, jobs):
            print(f"{name} ({kind}): {wall:.0f} s", flush=True)
    obs = {k: [mvs.observables(load_record(Path(a.work) / k / r[0])) for r in runs]
           for k in KINDS}
    fx, ad = obs["fixed"], obs["adaptive"]
    # the remakes already in --work are not run again: this call's time, not theirs
    res = {"runs": len(runs), "wall_s_this_call": time.perf_counter() - t0}
    names = {"single": "fixed", "multirate": "adaptive"}    # paired()'s two sides
    for k in ("flow_rate", "out_per_s", "clogs_per_1000", "pressure"):
        pr = mvs.paired([s[k] for s in fx], [x[k] for x in ad])
        res[k] = {names.get(key, key): v for key, v in pr.items()}
    res.update(mvs.arches_and_gaps(fx, ad, ("fixed", "adaptive")))
    res["rebuilds"] = {k: int(sum(load_record(Path(a.work) / k / r[0]).meta["rebuilds"]
                                  for r in runs)) for k in KINDS}
    (HERE / "lists_vs_fixed.json").write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
