"""The DEM's bits, as a fingerprint: a small relaxing multirate silo (600 grains, 10 cm,
10 % hard, D = 12 mm, the campaign's relaxing law) poured with seed 5 and discharged for
1 s; the sha256 of its record's tables, 16 hex digits.

    python calibration/data/relax_campaign/dem_bits.py [--check]

The campaign's records must all come from one DEM, bit for bit: run_fit_parts.sh and
run_trade.sh call this with --check and refuse to start when the fingerprint is not
CAMPAIGN_BITS (the DEM of the campaign's first records, 274f08a; the bits also depend on
the machine's CPU: ALLOW_OTHER_BITS=1 lets the scripts go on elsewhere). A DEM change that keeps
the bits (a move, a faster loop of the same arithmetic) passes; one that changes them
has the campaign run from a worktree at 274f08a instead (see PLAN.md, addendum 5).
"""
from __future__ import annotations

import argparse
import hashlib
import sys

import numpy as np

CAMPAIGN_BITS = "0e23dde260409f2f"   # 274f08a, on the campaign's 2-core AMD EPYC machines


def fingerprint() -> str:
    """16 hex digits of the sha256 of the record's tables (exits: times, grains, exit
    speeds; the series: fill height, pressure on the bar): every bit of the dynamics
    reaches them. The DEM is run by name from the engine registry (calibration names no
    engine)."""
    import inspect

    from clogmodel import Scene, Silo
    from clogmodel.engines import engine
    scene = Scene(silo=Silo(width=0.1, orifice=0.012), grains=600, x_hf=0.1)
    simulate = engine("dem_reference").simulate
    # the campaign's DEM built its neighbour lists the one way a later DEM calls "fixed"
    # (PLAN.md addendum 8); the pinned DEM (274f08a) has no such argument
    kw = ({"neighbor_lists": "fixed"}
          if "neighbor_lists" in inspect.signature(simulate).parameters else {})
    rec = simulate(scene, seed=5, duration=1.0, **kw)
    h = hashlib.sha256()
    for name in ("exits", "series", "clogs"):
        t = getattr(rec, name)
        h.update(name.encode())
        h.update(np.ascontiguousarray(t.select_dtypes("number").to_numpy(float)).tobytes())
    return h.hexdigest()[:16]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="exit 1 (one line) unless the fingerprint is the campaign's")
    a = ap.parse_args(argv)
    fp = fingerprint()
    if not a.check:
        print(fp)
        return 0
    if fp != CAMPAIGN_BITS:
        print(f"dem_bits: the DEM's bits are {fp}, the campaign's {CAMPAIGN_BITS}: this DEM "
              "would not remake the campaign's records; run the campaign from a worktree at "
              "274f08a (PLAN.md, addendum 5), or, on another kind of machine, with "
              "ALLOW_OTHER_BITS=1 and say so in the campaign's notes", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
