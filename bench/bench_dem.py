"""DEM throughput against the peer, LIGGGHTS 3.8, on the same grains; one JSON line.

    python bench/bench_dem.py [--grains 600] [--steps 2000] [--packing FILE.npz]

Fills a silo (10 cm wide per 600 grains, D = 12 mm, 10 % hard, the paper's materials)
with our DEM once (or loads ``--packing``), then runs the discharge phase (orifice
open; ``--closed``: the packed silo with the orifice plugged) from that packing for
``--steps`` steps in both codes, with the same time step and neighbour skin:
  - ours on 1 and 2 numba threads (threading layer omp unless NUMBA_THREADING_LAYER
    is set; TBB was measured 5x slower here);
  - LIGGGHTS (``apt-get install -y liggghts``) on 1 and 2 MPI ranks, from a deck of the
    same packing (dem_reference.liggghts.write_packing_deck), timed by its own
    "Loop time" line.
Figures: particle-steps per second for each, and the ratios ours/LIGGGHTS at equal
cores. The machines this runs on are shared and noisy (rates swing by tens of per
cent over minutes), so each code is measured ``--repeat`` times (default 3), ours
and the peer one after the other, at each core count: the rates are medians, and
each ratio is the median over the (ours, peer) pairs measured back to back, with
their range (``ratio_1core_range`` ...). Each measurement is also cut into
``--segments`` parts (default 5; LIGGGHTS: as many ``run`` commands, each with its own
Loop time) timed apart, and ``*_best`` gives each code's best part and
``ratio_1core_best``/``ratio_2core_best`` their ratio: the two codes as they run when
nothing else disturbs them. Memory per grain of our state is reported
too. Without LIGGGHTS the peer figures are null and say why.

    python bench/bench_dem.py ... --cpu-time

adds the one-core figures in CPU time, which a shared, loaded machine disturbs far
less than wall time: ours from the process CPU time of the timed steps (1 thread),
LIGGGHTS from the CPU time of two runs of the deck, ``steps`` and 2 ``steps`` long
(their difference is ``steps`` steps without the set-up): ``ours_1t_cpu``,
``liggghts_1r_cpu`` [particle-steps per CPU second], ``ratio_1core_cpu``.

    python bench/bench_dem.py --packing FILE.npz --profile [--threads 1]

times each kernel of our step separately on the packing (best of 5, microseconds):
the pair pass (walls, body forces and each pair force once, kernels._pair_forces),
the gather (kernels._gather: per-grain sums of the pair slots), a neighbour
rebuild, and a whole step (two parallel regions: pair pass, then gather fused with
the half kicks and the drift; serial flag scans between), with the rest (kicks,
drift, scans, launches) as the difference.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "omp")


def _liggghts(deck_dir, ranks: int):
    exe = shutil.which("liggghts")
    if exe is None:
        return None, "liggghts not installed"
    cmd = [exe, "-in", "in.packing", "-log", "none"]
    if ranks > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            return None, "mpirun not installed"
        cmd = [mpirun, "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    r = subprocess.run(cmd, cwd=deck_dir, capture_output=True, text=True, timeout=3600)
    m = re.findall(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                   r.stdout)
    if r.returncode != 0 or not m:
        return None, (r.stdout + r.stderr)[-300:]
    rates = [int(steps) * int(atoms) / float(t) for t, _, steps, atoms in m]
    return rates, ""


def _segmented(deck_dir, segments: int):
    """Split the deck's final ``run N`` into ``segments`` runs (each prints its own
    Loop time; the later ones skip the set-up: ``pre no post no``)."""
    path = Path(deck_dir) / "in.packing"
    lines = path.read_text().rstrip("\n").split("\n")
    n = int(lines[-1].split()[1])
    k = n // segments
    lines[-1] = f"run {k}"
    lines += [f"run {k} pre no post no"] * (segments - 1)
    path.write_text("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=600)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--packing", help="a saved packing (npz) to start from")
    ap.add_argument("--max-overlap", type=float, default=None,
                    help="DEM guard: largest overlap / d before the run stops (default: "
                    "the guard from the physics, dem_reference.system.overlap_limits)")
    ap.add_argument("--profile", action="store_true",
                    help="instead: time each kernel of our step on --packing (or a fill)")
    ap.add_argument("--threads", type=int, default=1, help="numba threads of --profile")
    ap.add_argument("--cpu-time", action="store_true",
                    help="also the one-core figures in CPU time (see above)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="measurements of each code, ours and the peer in turn; rates and "
                    "ratios are medians, with the range of the ratios (default 3)")
    ap.add_argument("--closed", action="store_true",
                    help="the packed silo with the orifice plugged instead of the "
                    "discharge phase")
    ap.add_argument("--segments", type=int, default=5,
                    help="each measurement in this many equal parts, timed apart: the "
                    "best part of each code is reported too, *_best (default 5)")
    ap.add_argument("--scaling", action="store_true",
                    help="instead: cost per step against N = 500 .. 40,000 (loose lattices "
                    "falling under gravity), the fitted exponent and bytes per grain")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat {a.repeat}: must be at least 1")
    if a.segments < 1 or a.steps // a.segments < 1:
        ap.error(f"--segments {a.segments}: must be between 1 and --steps")
    if a.scaling:
        return scaling()
    import numba
    import numpy as np

    from clogmodel import Scene, Silo
    from dem_reference.liggghts import DeckSettings, write_packing_deck
    from dem_reference.silo import Packing, fill

    t0 = time.perf_counter()
    if a.packing:  # the packing's own scene
        from clogmodel.scene import scene_from_dict
        pk = Packing.load(a.packing)
        sc = scene_from_dict(pk.scene)
    else:
        width = max(0.1, 0.1 * a.grains / 600)
        sc = Scene(silo=Silo(width=width, orifice=0.012, height=0.8), grains=a.grains)
        pk = fill(sc, a.seed)
    if a.profile:
        return profile(sc, pk, a.threads, a.max_overlap)
    out = {"bench": "dem", "grains": sc.grains, "width_m": sc.silo.width, "steps": a.steps,
           "phase": "packed, orifice closed" if a.closed else "discharge",
           "repeat": a.repeat, "threading_layer": os.environ["NUMBA_THREADING_LAYER"],
           "fill_wall_s": time.perf_counter() - t0}
    runs = {k: [] for k in ("ours_1t", "ours_1t_cpu", "ours_2t", "liggghts_1r",
                            "liggghts_1r_cpu", "liggghts_2r")}
    best = {k: [] for k in runs}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(a.repeat):   # ours and the peer in turn: a slow spell hits both
            for th in (1, 2):
                if th > numba.config.NUMBA_NUM_THREADS:
                    continue
                wall, cpu, s = _ours(sc, pk, th, a.steps, a.max_overlap, a.segments,
                                     a.closed)
                _record(runs, best, f"ours_{th}t", wall)
                if th == 1:
                    _record(runs, best, "ours_1t_cpu", cpu)
                    out["dt"] = s.dt
                    out["skin"] = s.config.skin
                    state = sum(v.nbytes for v in s.P) + sum(v.nbytes for v in s.NB)
                    out["state_bytes_per_grain"] = state / s.n
                numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
                write_packing_deck(sc, pk.pos, pk.species, d, a.steps,
                                   DeckSettings(dt=out["dt"], skin=out["skin"],
                                                thermo_every=max(1, a.steps)), vel=pk.vel,
                                   closed=a.closed)
                _segmented(d, a.segments)
                rates, why = _liggghts(d, th)
                if why:
                    out[f"liggghts_{th}r_note"] = why
                elif rates:
                    _record(runs, best, f"liggghts_{th}r", rates)
                if th == 1 and a.cpu_time and rates:
                    _record(runs, best, "liggghts_1r_cpu",
                            [_liggghts_cpu_rate(sc, pk, d, a.steps, out, a.closed)])
    for k, v in runs.items():
        if k.endswith("_cpu") and not a.cpu_time:
            continue
        out[k] = float(np.median(v)) if v else None
        out[k + "_best"] = float(max(best[k])) if best[k] else None
    # ratios of each (ours, peer) pair measured one after the other (medians of their
    # segments): median and range; and the ratio of the best segments of each code
    for key, ours_k, peer_k in (("ratio_1core", "ours_1t", "liggghts_1r"),
                                ("ratio_2core", "ours_2t", "liggghts_2r"),
                                ("ratio_1core_cpu", "ours_1t_cpu", "liggghts_1r_cpu")):
        if key.endswith("_cpu") and not a.cpu_time:
            continue
        r = [o / p for o, p in zip(runs[ours_k], runs[peer_k]) if o and p]
        out[key] = float(np.median(r)) if r else None
        if len(r) > 1:
            out[key + "_range"] = [float(f"{min(r):.4g}"), float(f"{max(r):.4g}")]
        if not key.endswith("_cpu"):
            ob, pb = out.get(ours_k + "_best"), out.get(peer_k + "_best")
            out[key + "_best"] = ob / pb if ob and pb else None
    print(json.dumps({k: (float(f"{v:.4g}") if isinstance(v, float) else v)
                      for k, v in out.items()}))


def _record(runs, best, key, segment_rates):
    """One measurement: the median of its segments, and each segment for the best."""
    import numpy as np
    runs[key].append(float(np.median(segment_rates)))
    best[key].extend(segment_rates)


def _ours(sc, pk, threads, steps, max_overlap, segments=1, closed=False):
    """Grain-steps per wall second and per CPU second of our DEM on the packing's
    discharge phase (``closed``: orifice plugged, the packed silo) after 100 untimed
    steps, for each of ``segments`` equal parts of ``steps``; and the System."""
    from dem_reference.system import DEMSettings, System
    s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=closed,
               settings=DEMSettings(threads=threads, max_overlap=max_overlap), top=0.8)
    s.step(100)
    k = steps // segments
    wall, cpu = [], []
    for _ in range(segments):
        n0 = int(s.alive.sum())
        t0 = time.perf_counter()
        c0 = time.process_time()
        s.step(k)
        w = time.perf_counter() - t0
        c = time.process_time() - c0
        gs = 0.5 * (n0 + int(s.alive.sum())) * k
        wall.append(gs / w)
        cpu.append(gs / c)
    return wall, cpu, s


def _liggghts_cpu_rate(sc, pk, d, steps, out, closed=False):
    """LIGGGHTS 1-rank grain-steps per CPU second: the CPU time of a deck of
    2 x steps steps less that of one of steps (the set-up cancels)."""
    from dem_reference.liggghts import DeckSettings, write_packing_deck
    cpu = []
    for k in (1, 2):
        write_packing_deck(sc, pk.pos, pk.species, d, k * steps,
                           DeckSettings(dt=out["dt"], skin=out["skin"],
                                        thermo_every=max(1, k * steps)), vel=pk.vel,
                           closed=closed)
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        _liggghts(d, 1)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime)
    return len(pk.pos) * steps / (cpu[1] - cpu[0])


def profile(sc, pk, threads, max_overlap, reps=5):
    """Per-kernel times [us] of the discharge phase from a packing."""
    from dem_reference import kernels as K
    from dem_reference.system import DEMSettings, System
    s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=False,
               settings=DEMSettings(threads=threads, max_overlap=max_overlap), top=0.8)
    s.step(100)

    def best(f, inner):
        b = float("inf")
        for _ in range(reps):
            t = time.perf_counter()
            for _ in range(inner):
                f()
            b = min(b, (time.perf_counter() - t) / inner)
        return 1e6 * b
    r0, s0 = int(s.counters[K.C_REBUILDS]), int(s.counters[K.C_STEPS])
    step = best(lambda: s.step(200), 1) / 200
    per = (int(s.counters[K.C_REBUILDS]) - r0) / (int(s.counters[K.C_STEPS]) - s0)
    out = {"bench": "dem_profile", "grains": int(s.alive.sum()), "threads": threads,
           "step_us": step,
           "pair_us": best(lambda: K._pair_forces(s.P, s.NB, s.M, s.config, 0.0), 40),
           "gather_us": best(lambda: K._gather(s.P, s.NB, s.config, 0, s.t), 40),
           "rebuild_us": best(lambda: K.build_neighbors(s.P, s.NB, s.config), 5),
           "rebuilds_per_step": per}
    out["rest_us"] = (step - out["pair_us"] - out["gather_us"]
                      - out["rebuild_us"] * per)
    out["grain_steps_per_s"] = out["grains"] / step * 1e6
    print(json.dumps({k: (float(f"{v:.4g}") if isinstance(v, float) else v)
                      for k, v in out.items()}))


def scaling(ns=(500, 2000, 8000, 40000), steps=200):
    """Seconds per step against N on 1 thread; fits cost ~ N^b."""
    import numpy as np

    from clogmodel import Scene, Silo
    from dem_reference.silo import insertion_positions
    from dem_reference.system import DEMSettings, System
    out = {"bench": "dem_scaling", "steps": steps, "N": [], "s_per_step": [],
           "bytes_per_grain": []}
    for n in ns:
        sc = Scene(silo=Silo(width=0.1 * n / 600, orifice=0.012, height=0.8), grains=n)
        pos, vel, codes = insertion_positions(sc, 1)
        s = System(sc, pos, codes, vel=vel, settings=DEMSettings(threads=1),
                   top=float(pos[:, 1].max()) + 0.01)
        s.step(20)
        t = time.perf_counter()
        s.step(steps)
        out["N"].append(n)
        out["s_per_step"].append((time.perf_counter() - t) / steps)
        out["bytes_per_grain"].append((sum(v.nbytes for v in s.P) + sum(v.nbytes for v in s.NB))
                                      / n)
    b, _ = np.polyfit(np.log(out["N"]), np.log(out["s_per_step"]), 1)
    out["fitted_exponent"] = float(b)
    out["grain_steps_per_s"] = [n / t for n, t in zip(out["N"], out["s_per_step"])]
    print(json.dumps({k: ([float(f"{x:.4g}") for x in v] if isinstance(v, list) else
                          (float(f"{v:.4g}") if isinstance(v, float) else v))
                      for k, v in out.items()}))


if __name__ == "__main__":
    main()
