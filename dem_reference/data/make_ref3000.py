"""The DEM reference run kept in dem_reference/data/ref3000/ (its record).

    NUMBA_THREADING_LAYER=omp python dem_reference/data/make_ref3000.py [DURATION] [OUT]

A 20 cm wide silo with 3000 grains (10 % hard, D = 12 mm, the paper's materials), fill
seed 1, discharged until it is empty or DURATION [s] of simulated time have passed. The
overlap guard is raised to 30 % of d: the settled 3000-grain packing has contacts at
20-21 % of d near the bottom (LIGGGHTS 3.8 gives the same on the same packing:
dem_reference/data/peer3000.json), which stops a run at the default 20 %. The run
checkpoints every 5 s of simulated time into OUT.checkpoint.npz: run the same command
again after a crash and it continues (the fill is deterministic from its seed).

The committed record: ``NUMBA_NUM_THREADS=2 python dem_reference/data/make_ref3000.py 120``
(2026-12-14, code of commit 2c680ea). The silo emptied: the last grain left at 78.1 s
and the run ended "stalled" at 80.0 s with 2996 grains out and 4 in the dead zones of
the flat bottom. There were 21 stops of at least 1 s, all cleared by the flush, and
X_hf = 0.27 in their arches. Wall time on the 2-core dev box (2 threads, other jobs
running): 26 s fill + 1051 s discharge, 8.4e6 grain-steps/s.
"""
import sys
import time
from pathlib import Path

from clogmodel import Scene, Silo
from dem_reference.silo import discharge, fill
from dem_reference.system import DEMSettings

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
out = Path(sys.argv[2] if len(sys.argv) > 2 else "dem_reference/data/ref3000")
scene = Scene(silo=Silo(width=0.2, orifice=0.012), grains=3000, x_hf=0.10).elastic()
settings = DEMSettings(max_overlap=0.3, substeps=1,   # single rate, fixed lists: as made
                       neighbor_lists="fixed")
t = time.perf_counter()
pk = fill(scene, 1, settings, method="lattice")   # the fill ref3000 was made with
print("fill", time.perf_counter() - t, pk.settled, flush=True)
ckpt = out.with_name(out.name + ".checkpoint.npz")
rec = discharge(scene, 1, duration, packing=pk, settings=settings, progress=True,
                checkpoint=ckpt, checkpoint_every=5.0)
rec.save(out)
ckpt.unlink(missing_ok=True)
print("done", time.perf_counter() - t, rec.n_out, rec.meta["end_reason"], rec.t_end, flush=True)
