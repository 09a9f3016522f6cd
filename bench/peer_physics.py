"""Physics against the peer: LIGGGHTS 3.8 and our DEM hold the same settled packing;
one JSON line of figures.

    python bench/peer_physics.py [--grains 600] [--width 0.1] [--time 0.2] [--seed 1]
                                 [--packing FILE.npz]

Our DEM fills the silo (orifice closed, D = 12 mm, 10 % hard, the paper's materials) once,
or loads ``--packing``. Both codes then hold that packing for ``--time`` more seconds with
the orifice plugged, from the same positions and velocities, with the same time step and
skin (dem_reference.peer). Both final states are analysed by the same code
(dem_reference.peer.overlap_stats, from positions only): grain-grain overlaps and the
grains on the bottom plate as fractions of the contact diameter, and the contact number.
The ratios ours/LIGGGHTS are the figures (1 is agreement); the holding wall times of both
are given too. It also answers whether the paper's "maximum overlap around 10 % of d"
is what this law gives at the paper's fill height (use a 3000-grain, 20 cm packing).
"""
from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "omp")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=600)
    ap.add_argument("--width", type=float, default=0.1, help="silo width [m]")
    ap.add_argument("--time", type=float, default=0.2, help="holding time [s]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--packing", help="a saved packing (npz) to start from")
    ap.add_argument("--max-overlap", type=float, default=None,
                    help="DEM guard, largest overlap / d (default: the guard from the physics)")
    args = ap.parse_args(argv)
    from clogmodel import Scene, Silo
    from dem_reference.peer import hold_liggghts, hold_ours, overlap_stats
    from dem_reference.silo import Packing, fill
    from dem_reference.system import DEMSettings

    scene = Scene(silo=Silo(width=args.width, orifice=0.012), grains=args.grains, x_hf=0.10)
    settings = DEMSettings(max_overlap=args.max_overlap)
    out = {"bench": "peer_physics", "grains": args.grains, "width": args.width,
           "hold_time": args.time}
    t = time.perf_counter()
    pk = Packing.load(args.packing) if args.packing else fill(scene, args.seed, settings)
    out["fill_s"] = time.perf_counter() - t
    pos, rad, out["ours_s"], s = hold_ours(scene, pk, args.time, settings)
    out["dt"] = dt = s.config.dt
    out["ours"] = overlap_stats(pos, rad)
    try:
        lp, lr, out["liggghts_loop_s"] = hold_liggghts(
            scene, pk, int(round(args.time / dt)), dt, s.config.skin)
        out["liggghts"] = overlap_stats(lp, lr)
        out["ratio"] = {k: out["ours"][k] / v if v else None
                        for k, v in out["liggghts"].items()}
    except (FileNotFoundError, RuntimeError) as e:
        out["liggghts"] = None
        out["liggghts_why"] = str(e)[-300:]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
