"""Benchmark of `clog sweep`; prints one JSON line of figures.

    python bench/bench_sweep.py [--points N] [--repetitions R] [--no-dask]

A sweep of N runs (default 10,000: N/R grid points x R = 100 repetitions; R = 1 makes
10,000 distinct points) of the reduced model on the default 10,000-grain scene, run
  - with local threads on all cores (the default of `clog sweep`),
  - on a dask.distributed LocalCluster (one process worker per core), which gives the
    dask overhead per task,
against the bare kernel time of the same runs (the discharge kernel alone, summed over
the runs and divided by the cores). Figures: points_per_s_local, points_per_s_dask,
ratio_local_to_bare_kernel (goal <= 2; it needs the cores to be free),
ratio_1worker_to_bare_kernel (one worker against the summed kernel time: the sweep's
own overhead, insensitive to what else runs), dask_overhead_per_task_ms.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=10_000)
    ap.add_argument("--repetitions", type=int, default=100,
                    help="seeds per point (default 100; 1 makes every run a point of its own)")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    from clogmodel import kernel as K
    from clogmodel import model as M
    from clogmodel.rng import seed_state
    from clogmodel.sweep import Sweep, run_seed, run_sweep

    reps = max(1, min(args.repetitions, args.points))
    n_grid = max(1, args.points // reps)
    Ds = np.linspace(0.0105, 0.014, int(np.ceil(np.sqrt(n_grid))))
    xs = np.linspace(0.0, 0.2, int(np.ceil(n_grid / len(Ds))))
    points = tuple({"silo.orifice": float(D), "mixture.x_hf": float(x)}
                   for D in Ds for x in xs)[:n_grid]
    sweep = Sweep(base={}, points=points, repetitions=reps, seed=1)
    cores = os.cpu_count() or 1
    out = {"bench": "sweep", "cores": cores, "points": sweep.n_runs}

    # bare kernel time of the same runs
    from clogmodel.sweep import _build
    M.simulate_summary()  # compile
    kernel_total = 0.0
    for i, p in enumerate(points):
        scene, params = _build({}, p)
        prep = M.Prepared(scene, params, True)
        if prep.no_flow:
            continue
        buf = M._new_buffers(prep.kparams, prep.kparams.n_grains, 1 << 16)
        for rep in range(reps):
            state = K.new_state(seed_state(run_seed(1, sweep.point_key(i), rep)),
                                prep.reservoir_size)
            t = time.perf_counter()
            K.discharge(prep.kparams, prep.tables, state, buf)  # the kernel call alone
            kernel_total += time.perf_counter() - t
    out["bare_kernel_s_per_core"] = kernel_total / cores

    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        run_sweep(sweep, Path(d) / "local", chunk=256, progress=False)
        local = time.perf_counter() - t
    out["local_s"] = local
    out["points_per_s_local"] = sweep.n_runs / local
    out["ratio_local_to_bare_kernel"] = local / out["bare_kernel_s_per_core"]
    # one worker against the summed kernel time: the sweep's own overhead per run,
    # whatever else the machine's cores are doing
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        run_sweep(sweep, Path(d) / "local1", chunk=256, progress=False, workers=1)
        local1 = time.perf_counter() - t
    out["local_1worker_s"] = local1
    out["ratio_1worker_to_bare_kernel"] = local1 / kernel_total

    if not args.no_dask:
        from distributed import Client, LocalCluster
        with LocalCluster(n_workers=cores, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            client.run(lambda: __import__("clogmodel").simulate_summary())  # warm workers
            chunk = 256
            n_tasks = -(-sweep.n_runs // chunk)
            with tempfile.TemporaryDirectory() as d:
                t = time.perf_counter()
                run_sweep(sweep, Path(d) / "dask", scheduler=cluster.scheduler_address,
                          chunk=chunk, progress=False)
                dask_s = time.perf_counter() - t
        out["dask_s"] = dask_s
        out["points_per_s_dask"] = sweep.n_runs / dask_s
        out["dask_tasks"] = n_tasks
        out["dask_overhead_per_task_ms"] = 1e3 * (dask_s - local) / n_tasks
    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in out.items()}))


if __name__ == "__main__":
    main()
