"""DEM steps beside a busy process: one JSON line.

    python bench/bench_dem_loaded.py [--grains 3000] [--steps 300] [--packing FILE.npz]

Fills a packed 20 cm silo (10 % hard, seed 1; kept in /tmp for the next run) or loads
``--packing``, then times the same steps on 1 thread and on
2 threads while one other process keeps a core busy, with GNU OpenMP's waiting threads
spinning (OMP_WAIT_POLICY=ACTIVE), sleeping (PASSIVE) and spinning at most
GOMP_SPINCOUNT = 10000 turns, then sleeping (BOUNDED), and the same on a quiet
machine. A DEM run on more than one thread picks ACTIVE or PASSIVE by the machine's
load (dem_reference.kernels.wait_policy) unless the user chose. Each measurement is a fresh process (the wait
policy is read when numba loads OpenMP). Prints microseconds per step and the ratios
to 1 thread: a ratio far above 1 is threads fighting for a core.
"""
import argparse
import json
import os
import subprocess
import sys
import time

STEP = r'''
import sys, time
from clogmodel import Scene, Silo
from dem_reference.silo import Packing, fill
from dem_reference.system import System, DEMSettings
from pathlib import Path
grains, steps, threads, path = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
from clogmodel.scene import scene_from_stored
st = DEMSettings()   # the overlap guard from the physics
if Path(path).exists():
    pk = Packing.load(path)
    sc = scene_from_stored(pk.scene) if isinstance(pk.scene, dict) else pk.scene
else:
    sc = Scene(silo=Silo(width=0.2, orifice=0.012), grains=grains, x_hf=0.1)
    pk = fill(sc, 1, st)
    pk.save(path)
s = System(sc, pk.pos, pk.species, vel=pk.vel, settings=DEMSettings(threads=threads),
           closed=True, top=sc.silo.height)
s.step(100)
t = time.perf_counter()
s.step(steps)
print((time.perf_counter() - t) / steps * 1e6)
'''

BUSY = "while True: pass"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grains", type=int, default=3000)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--packing", metavar="FILE.npz", help="a saved packing (default: fill)")
    a = ap.parse_args(argv)
    path = a.packing or f"/tmp/bench_dem_loaded_{a.grains}.npz"

    def us(threads, policy):
        env = {k: v for k, v in os.environ.items()
               if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
        if policy == "BOUNDED":    # spin up to GOMP_SPINCOUNT, then sleep
            env["GOMP_SPINCOUNT"] = "10000"
        else:
            env["OMP_WAIT_POLICY"] = policy
        out = subprocess.run([sys.executable, "-c", STEP, str(a.grains), str(a.steps),
                              str(threads), path], capture_output=True, text=True, env=env,
                             check=True)
        return float(out.stdout.strip().splitlines()[-1])
    us(1, "PASSIVE")   # fill once, compile
    busy = subprocess.Popen([sys.executable, "-c", BUSY])
    try:
        time.sleep(0.5)
        r = {"grains": a.grains, "steps": a.steps, "busy_processes": 1,
             "us_1thread": us(1, "PASSIVE"), "us_2threads_spinning": us(2, "ACTIVE"),
             "us_2threads_passive": us(2, "PASSIVE"),
             "us_2threads_bounded": us(2, "BOUNDED")}
    finally:
        busy.kill()
    r.update(us_quiet_1thread=us(1, "PASSIVE"), us_quiet_2threads_passive=us(2, "PASSIVE"),
             us_quiet_2threads_bounded=us(2, "BOUNDED"))
    for k in ("spinning", "passive", "bounded"):
        r[f"ratio_{k}"] = round(r[f"us_2threads_{k}"] / r["us_1thread"], 2)
    for k in ("passive", "bounded"):
        r[f"ratio_quiet_{k}"] = round(r[f"us_quiet_2threads_{k}"] / r["us_quiet_1thread"], 2)
    print(json.dumps(r))


if __name__ == "__main__":
    main()
