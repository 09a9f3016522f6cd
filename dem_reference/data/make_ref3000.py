"""The DEM reference run kept in dem_reference/data/ref3000/ (its record).

    NUMBA_THREADING_LAYER=omp python dem_reference/data/make_ref3000.py [DURATION] [OUT]

A 20 cm wide silo with 3000 grains (10 % hard, D = 12 mm, the paper's materials), fill
seed 1, discharged for 10 s of simulated time (the committed record). The overlap
guard is raised to 30 % of d: the settled 3000-grain packing has contacts at 19-20 %
near the bottom and the walls (median 7 % at the bottom), which stopped two runs at the
default 20 % (see the DEM issue notes). Wall time on the 2-core dev box: 93 s fill +
834 s discharge (1 thread).
"""
import sys
import time

from clogmodel import Scene, Silo
from dem_reference.silo import discharge, fill
from dem_reference.system import DEMSettings

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
out = sys.argv[2] if len(sys.argv) > 2 else "dem_reference/data/ref3000"
scene = Scene(silo=Silo(width=0.2, orifice=0.012), grains=3000, x_hf=0.10)
settings = DEMSettings(max_overlap=0.3)
t = time.perf_counter()
pk = fill(scene, 1, settings)
print("fill", time.perf_counter() - t, pk.settled, flush=True)
rec = discharge(scene, 1, duration, packing=pk, settings=settings)
rec.save(out)
print("done", time.perf_counter() - t, rec.n_out, rec.meta["end_reason"], flush=True)
