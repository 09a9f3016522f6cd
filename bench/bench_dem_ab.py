"""A/B of the DEM's step time: this checkout against another (a git commit), in
interleaved processes on the same packing; one JSON line.

    python bench/bench_dem_ab.py COMMIT [--pairs 14] [--threads 1] [--steps 100]

For one speed step of the DEM at a time (kept only where it pays): the commit is checked
out into a temporary git worktree. Each pair runs a fresh process of it, then one of
this checkout, in turn. Each process times ``--reps`` x ``--steps`` steps of the
paper's packing (bench/.cache, the elastic law or ``--law relaxing``, orifice open) and reports its fastest
repetition. The result is the median, the range and the quartiles of the per-pair
ratios new / old, how many fall below 1 with the one-sided sign-test p, and the fastest
step of each side. On these shared machines a core's speed swings by 2x within
minutes, and interleaved pairs are what a ratio can be read from.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHILD = r"""
import json, sys, time
try:
    from clogmodel.scene import scene_from_stored as load
except ImportError:           # a commit before the relaxing default
    from clogmodel.scene import scene_from_dict as load
from dem_reference.silo import Packing
from dem_reference.system import DEMSettings, System
pk = Packing.load(sys.argv[1])
sc = load(pk.scene)
if sys.argv[5] == "elastic":
    sc = sc.elastic() if hasattr(sc, "elastic") else sc
else:                         # the DEM's default hydrogel law (the packing's is elastic)
    import dataclasses
    from clogmodel import Scene
    d = Scene().soft
    soft = dataclasses.replace(sc.soft, relax_time=d.relax_time,
                               relaxed_fraction=d.relaxed_fraction)
    sc = sc.replace(species=(soft, sc.hard))
s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=False, top=0.8,
           settings=DEMSettings(threads=int(sys.argv[2])))
s.step(20)
steps, reps = int(sys.argv[3]), int(sys.argv[4])
best = float("inf")
for _ in range(reps):
    t = time.perf_counter(); s.step(steps); best = min(best, (time.perf_counter() - t) / steps)
print(json.dumps({"step_us": best * 1e6}))
"""


def _time(tree: Path, packing: Path, a) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", CHILD, str(packing), str(a.threads),
                          str(a.steps), str(a.reps), a.law], env=env, cwd=tempfile.gettempdir(),
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["step_us"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commit", help="the other side (a commit, branch or tag)")
    ap.add_argument("--pairs", type=int, default=14)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--reps", type=int, default=12)
    ap.add_argument("--law", choices=("elastic", "relaxing"), default="elastic",
                    help="the contact law (default elastic; relaxing: the DEM's default "
                    "hydrogel law)")
    a = ap.parse_args(argv)
    if a.pairs < 1 or a.steps < 1 or a.reps < 1 or a.threads < 1:
        ap.error("--pairs, --steps, --reps and --threads must be at least 1")
    packing = ROOT / "bench" / ".cache" / "paper-pour-seed1.npz"
    if not packing.exists():
        ap.error(f"{packing}: run `python bench/bench_dem.py` once to pour it")
    wt = Path(tempfile.mkdtemp(prefix="dem-ab-"))
    try:
        r = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach",
                            str(wt), a.commit], capture_output=True, text=True)
        if r.returncode:
            ap.error(f"{a.commit}: {r.stderr.strip() or 'not a commit'}")
        old, new = [], []
        for _ in range(a.pairs):
            old.append(_time(wt, packing, a))
            new.append(_time(ROOT, packing, a))
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                       capture_output=True)
        shutil.rmtree(wt, ignore_errors=True)
    ratio = sorted(n / o for n, o in zip(new, old))
    k, n = sum(x < 1 for x in ratio), len(ratio)
    p = sum(math.comb(n, j) for j in range(k, n + 1)) / 2 ** n

    def q(f):
        return ratio[min(n - 1, int(round(f * (n - 1))))]
    print(json.dumps({"bench": "dem_ab", "old": a.commit, "pairs": n, "threads": a.threads,
                      "law": a.law,
                      "ratio_new_old_median": round(q(0.5), 4),
                      "ratio_range": [round(ratio[0], 4), round(ratio[-1], 4)],
                      "ratio_quartiles": [round(q(0.25), 4), round(q(0.75), 4)],
                      "below_1": k, "sign_test_p": round(p, 4),
                      "fastest_step_us": {"old": round(min(old)), "new": round(min(new))}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
