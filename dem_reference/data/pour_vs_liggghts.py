"""The poured 600-grain fill against LIGGGHTS' pours of the same scene.

    NUMBA_NUM_THREADS=1 python dem_reference/data/pour_vs_liggghts.py [--method pour|lattice]
        [--seeds 1 2 3 4 5] [--x 0 0.1]

The 10 cm cell (gap 6.12 mm, 80 cm high, D = 12 mm closed), 600 grains, the paper's
materials, filled by dem_reference.silo.fill (pour: 100 grains every 0.06 s at 1.5 m/s
from 30-40 cm, then settle, as LIGGGHTS was run). Per seed and x_hf it prints one JSON
line: the bed height (silo.fill_height) [m], F_bottom / W (the bottom force averaged over
0.2 s of the settled, closed column, over its weight), grain-grain contacts per grain
(2 N_contacts / N), the largest overlap / d and the fill's wall time [s]; then the mean
+- sd over seeds per x_hf beside LIGGGHTS' figures (5 seeds each):
h = 0.1780 m (pure) and 0.1800 m (10 % hard), F_bottom / W = 0.999 +- 0.010 at 10 %.
"""
import argparse
import json
import time

import numpy as np

from clogmodel import Scene, Silo
from dem_reference import kernels as K
from dem_reference.silo import fill, fill_height
from dem_reference.system import System

LIGGGHTS = {0.0: {"h": 0.1780}, 0.1: {"h": 0.1800, "F/W": (0.999, 0.010)}}


def measure(x, seed, method):
    sc = Scene(silo=Silo(width=0.1, orifice=0.012), grains=600, x_hf=x).elastic()
    t0 = time.perf_counter()
    pk = fill(sc, seed, method=method)
    wall = time.perf_counter() - t0
    s = System(sc, pk.pos, pk.species, vel=pk.vel, omega=pk.omega, closed=True, top=0.8)
    h = fill_height(s)
    z = 2 * len(s.contacts()) / sc.grains
    ov, _ = s.max_overlap()
    s.acc[:] = 0.0
    k = int(round(0.2 / s.dt))
    s.step(k)
    F = float(s.acc[K.A_BOTTOM] / (k * s.dt))
    W = float(np.sum(s.P.mass) * sc.silo.gravity)
    return {"x_hf": x, "seed": seed, "method": method, "h": h, "F/W": F / W,
            "contacts_per_grain": z, "max_overlap": ov, "settled": pk.settled,
            "settle_time": pk.settle_time, "wall_time": wall}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--method", default="pour")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--x", type=float, nargs="+", default=[0.0, 0.1])
    a = ap.parse_args()
    rows = []
    for x in a.x:
        for seed in a.seeds:
            r = measure(x, seed, a.method)
            rows.append(r)
            print(json.dumps(r), flush=True)
    for x in a.x:
        sel = [r for r in rows if r["x_hf"] == x]
        summ = {k: (float(np.mean([r[k] for r in sel])), float(np.std([r[k] for r in sel],
                                                                        ddof=1)))
                for k in ("h", "F/W", "contacts_per_grain", "max_overlap", "wall_time")}
        print(json.dumps({"x_hf": x, "method": a.method, "n": len(sel), "mean_sd": summ,
                          "liggghts": LIGGGHTS.get(x)}), flush=True)


if __name__ == "__main__":
    main()
