"""Benchmark of the reduced model; prints one JSON line of figures.

    python bench/bench_clogmodel.py [--quick]

Figures (all measured in this run, on this machine):
  peer_bernoulli_per_s    a serial numba loop of Bernoulli draws (np.random), the
                          random-number limit the kernel is compared against
  kernel_passages_per_s_1t / _2t
                          grain passages per second in the discharge kernel, full
                          model (all ingredients on), 1 thread / 2 concurrent threads
  kernel_bare_passages_per_s_1t
                          the same with every ingredient off
  ratio_kernel_to_peer    kernel_passages_per_s_1t / peer_bernoulli_per_s
  discharge_with_record_ms
                          one default 10,000-grain discharge incl. building its record
                          (median of repeats)
  batch_runs, batch_s, batch_runs_per_s
                          discharges over an (x_hf, D) grid on all cores, each reduced
                          to its summary (simulate_many(summary_only=True))
  second_process_first_result_s
                          a fresh Python process: import + first simulate() (cached
                          compilation), and its total wall time
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
from numba import njit


@njit(cache=True)
def _peer_bernoulli(n, p, seed):
    np.random.seed(seed)
    k = 0
    for _ in range(n):
        if np.random.random() < p:
            k += 1
    return k


def _best(f, repeats=3):
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def kernel_rate(scene, params, threads: int) -> float:
    """Passages per second of the kernel alone, `threads` discharges at once."""
    from clogmodel import model as M
    from clogmodel import kernel as K
    from clogmodel.rng import seed_state

    preps = [M.Prepared(scene, params, True) for _ in range(threads)]

    def run(i, box):
        prep = preps[i]
        k = prep.kparams
        N = k.n_grains
        state = K.new_state(seed_state(i), prep.reservoir_size)
        cap = prep.clog_capacity
        out = K.Buffers(np.empty(N), np.empty(N, np.int64), np.empty(N, np.int8),
                        np.empty(N, np.int16), np.empty((cap, 2)),
                        np.empty((cap, K.N_CLOG_INT), np.int64),
                        np.empty((cap, K.MAX_ARCH), np.int8),
                        np.empty((N // k.series_stride + 2, 2)))
        t = time.perf_counter()
        K.discharge(k, prep.tables, state, out)
        box[i] = (time.perf_counter() - t, int(state.ints[K.I_OUT] + state.ints[K.I_CLOGS]))

    run(0, {})  # warm
    box = {}
    ths = [threading.Thread(target=run, args=(i, box)) for i in range(threads)]
    t = time.perf_counter()
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    wall = time.perf_counter() - t
    return sum(v[1] for v in box.values()) / wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a few seconds)")
    args = ap.parse_args()
    from clogmodel import Scene, Silo, default_params, simulate, simulate_many

    n_kernel = 2_000_000 if args.quick else 20_000_000
    n_batch = 1000 if args.quick else 10_000
    out = {"bench": "clogmodel", "cores": os.cpu_count()}

    _peer_bernoulli(10, 0.5, 0)
    n_peer = 10_000_000
    out["peer_bernoulli_per_s"] = n_peer / _best(lambda: _peer_bernoulli(n_peer, 0.01, 1))

    full = default_params().with_changes({"release": {"flush_wait": 2.0}})
    # a scene that clogs rarely, so that passages dominate (the rate counts passages
    # and clogs alike)
    big = Scene(silo=Silo(orifice=0.013), grains=n_kernel)
    out["kernel_passages_per_s_1t"] = kernel_rate(big, full, 1)
    out["kernel_passages_per_s_2t"] = kernel_rate(big, full, 2)
    bare = full.with_changes({"pressure": {"model": "none"},
                              "flow": {"passing_sigma": 0.0, "crowding": False},
                              "blocking": {"pressure_dependence": False},
                              "reservoir": {"enabled": False}, "arch": {"enabled": False},
                              "release": {"enabled": False}})
    out["kernel_bare_passages_per_s_1t"] = kernel_rate(big, bare, 1)
    out["ratio_kernel_to_peer"] = out["kernel_passages_per_s_1t"] / out["peer_bernoulli_per_s"]

    simulate(Scene(), seed=0)
    times = []
    for s in range(21):
        t = time.perf_counter()
        simulate(Scene(), seed=s)
        times.append(time.perf_counter() - t)
    out["discharge_with_record_ms"] = 1e3 * float(np.median(times))

    xs = np.linspace(0.0, 0.2, 10)
    Ds = np.linspace(0.0105, 0.014, 10)
    scenes = [Scene(silo=Silo(orifice=float(D)), x_hf=float(x)) for x in xs for D in Ds]
    reps = n_batch // len(scenes)
    all_scenes = [s for s in scenes for _ in range(reps)]
    t = time.perf_counter()
    res = simulate_many(all_scenes, range(len(all_scenes)), summary_only=True,
                        progress=False)
    dt = time.perf_counter() - t
    out.update(batch_runs=len(res), batch_s=dt, batch_runs_per_s=len(res) / dt)

    code = ("import time; t=time.perf_counter(); from clogmodel import simulate; simulate(); "
            "print(time.perf_counter()-t)")
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    out["second_process_total_s"] = time.perf_counter() - t
    out["second_process_first_result_s"] = float(r.stdout.strip())
    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in out.items()}))


if __name__ == "__main__":
    main()
