"""Throughput of the DEM reference: grain-steps per second of a settled small silo
discharging, on 1 and 2 numba threads.

    /work/venv/bin/python bench/bench_dem.py [--grains 600] [--steps 3000] [--threads 1 2]

Fills a 10 cm silo (D = 12 mm, 10 % hard, the paper's materials) once, then for
each thread count opens the orifice and times ``steps`` steps (after a warm-up).
"""
from __future__ import annotations

import argparse
import time

import numba


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=600)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    from clogmodel import Scene, Silo
    from dem_reference.silo import fill
    from dem_reference.system import DEMSettings, System
    width = max(0.1, 0.1 * a.grains / 600)
    sc = Scene(silo=Silo(width=width, orifice=0.012, height=0.4), grains=a.grains)
    t0 = time.perf_counter()
    pk = fill(sc, a.seed)
    print(f"fill: {a.grains} grains, {pk.settle_time:.2f} s simulated in "
          f"{time.perf_counter() - t0:.1f} s wall (incl. compile)")
    for th in a.threads:
        if th > numba.config.NUMBA_NUM_THREADS:
            print(f"{th} threads: skipped (numba has {numba.config.NUMBA_NUM_THREADS})")
            continue
        s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=False,
                   settings=DEMSettings(threads=th), top=0.4)
        s.step(200)
        t0 = time.perf_counter()
        s.step(a.steps)
        wall = time.perf_counter() - t0
        n = int(s.alive.sum())
        print(f"{th} thread(s): {n} grains x {a.steps} steps (dt {s.dt:.3g} s) in {wall:.2f} s"
              f" -> {n * a.steps / wall:.3g} grain-steps/s, "
              f"{a.steps * s.dt / wall:.3g} simulated s per wall s")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


if __name__ == "__main__":
    main()
