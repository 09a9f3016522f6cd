"""DEM speed against the peer, LIGGGHTS 3.8, on the same grains; one JSON line.

    python bench/bench_dem.py [--sim-time 0.02] [--repeat 3] [--packing FILE.npz]
                              [--grains N]

Ours runs the elastic Hertz-Mindlin law here, LIGGGHTS's (the packing's own scene,
``Scene.elastic()``). The figure is simulated seconds per wall second (grain-steps per second no longer
compares two integrators: our multirate step is 8 of single rate's). By default on the
paper's packing: 40 cm cell, 10,000 grains, 10 % hard, D = 11 mm, poured by our DEM
with seed 1 once and kept in bench/.cache/ (``--packing`` takes another, ``--grains N``
a fill of N grains in 10 cm per 600 grains, D = 12 mm). From it, the discharge phase
(orifice open; ``--closed``: plugged) runs ``--sim-time`` simulated seconds in
  - ours, multirate (the default policy: the stiff contacts sub-stepped),
  - ours, single rate (``dem.substeps = 1``),
  - LIGGGHTS (``apt-get install -y liggghts``) at its stable dt = 1e-5 s
    (``--peer-dt``) and our skin, from a deck of the same packing
    (dem_reference.liggghts.write_packing_deck), timed by its own "Loop time" lines,
on 1 and 2 cores (numba threads; MPI ranks), one after the other in each repeat. The
machines here are shared and noisy: each code is measured ``--repeat`` times (default
3) and cut into ``--segments`` parts (default 5) timed apart; the rates are medians of
the segment medians, the ratios (``speedup_1core`` = ours multirate / LIGGGHTS,
``singlerate_1core`` = ours single rate / LIGGGHTS, ``multirate_gain_1core`` = ours
multirate / single rate, and the same at 2 cores) medians over the repeats with their
ranges (``*_range``). Without LIGGGHTS the peer figures are null and say why.

    python bench/bench_dem.py --relax 2,0.4 [--no-peer] ...     # the default hydrogel law

adds ours multirate with the hydrogel's contacts relaxing (relax_time TAU [s], relaxed
fraction PHI; 2 s and 0.4 are the DEM's default law) to each repeat, on the same packing: ``relax_cost_1core`` (and 2core) =
the relaxing step's wall time / the elastic one's, median and range over the repeats;
``--no-peer`` leaves LIGGGHTS and single rate out (a shorter run for that ratio).
``--fixed-lists`` adds ours multirate with the fixed neighbour lists (DEMSettings
.neighbor_lists, the DEM before 2026-12-25): ``lists_gain_1core`` (and 2core) = the
default adaptive lists' rate / the fixed ones'.

    python bench/bench_dem.py --profile [--threads 1] [--substeps K]

times each kernel of our step separately on the packing (best of 5, microseconds),
each as the step calls it, from the same state each time (restored before each call,
outside the timing): the slow pass (walls, body forces and each pair force once, the
springs and memories advanced, kernels._pair_forces), the gather with the kicks and
the drift (kernels._gather), a neighbour rebuild, the sub-steps of the stiff contacts
(kernels._substeps, multirate only) and a whole step, with the rest (scans, the
hard grains' mean velocities, launches) as the difference.

    python bench/bench_dem.py --scaling

cost per step against N = 500 .. 40,000 (loose lattices falling under gravity), the
fitted exponent and bytes per grain.
"""
from __future__ import annotations

import argparse
import json
import os
import re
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


def paper_packing(seed: int = 1):
    """The paper's scene poured by our DEM (fill seed ``seed``), kept in bench/.cache/
    (made once: a few minutes on 2 cores)."""
    from clogmodel import Scene
    from dem_reference.silo import Packing, fill
    path = Path(__file__).parent / ".cache" / f"paper-pour-seed{seed}.npz"
    if path.exists():
        return Packing.load(path)
    pk = fill(Scene(), seed, progress=True)
    path.parent.mkdir(exist_ok=True)
    pk.save(path)
    return pk


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=None,
                    help="a fill of N grains (10 cm per 600, D = 12 mm) instead of the "
                    "paper's packing")
    ap.add_argument("--sim-time", type=float, default=0.02,
                    help="simulated seconds each code runs per measurement (default 0.02)")
    ap.add_argument("--peer-dt", type=float, default=1e-5,
                    help="LIGGGHTS time step [s] (default 1e-5, its stable step)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--packing", help="a saved packing (npz) to start from")
    ap.add_argument("--max-overlap", type=float, default=None,
                    help="DEM guard: largest overlap / d before the run stops (default: "
                    "the guard from the physics, dem_reference.system.overlap_limits)")
    ap.add_argument("--profile", action="store_true",
                    help="instead: time each kernel of our step on the packing")
    ap.add_argument("--threads", type=int, default=1, help="numba threads of --profile")
    ap.add_argument("--substeps", type=int, default=None,
                    help="sub-steps of --profile (default: the DEM's policy; 1: single rate)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="measurements of each code, in turn; rates and ratios are "
                    "medians, with the range of the ratios (default 3)")
    ap.add_argument("--closed", action="store_true",
                    help="the packed silo with the orifice plugged instead of the "
                    "discharge phase")
    ap.add_argument("--segments", type=int, default=5,
                    help="each measurement in this many equal parts, timed apart "
                    "(default 5)")
    ap.add_argument("--relax", default=None, metavar="TAU,PHI",
                    help="also time the relaxing hydrogel law (relax_time [s], relaxed "
                         "fraction) against the elastic one")
    ap.add_argument("--no-peer", action="store_true",
                    help="leave LIGGGHTS and single rate out")
    ap.add_argument("--fixed-lists", action="store_true",
                    help="also time ours multirate with the fixed neighbour lists (the DEM "
                    "before 2026-12-25) against the default adaptive ones")
    ap.add_argument("--scaling", action="store_true",
                    help="instead: cost per step against N = 500 .. 40,000 (loose lattices "
                    "falling under gravity), the fitted exponent and bytes per grain")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat {a.repeat}: must be at least 1")
    if a.segments < 1:
        ap.error(f"--segments {a.segments}: must be at least 1")
    if not 0 < a.sim_time <= 10:
        ap.error(f"--sim-time {a.sim_time}: must be in (0, 10] s")
    if a.scaling:
        return scaling()
    import numba
    import numpy as np

    from clogmodel import Scene, Silo
    from clogmodel.scene import scene_from_stored
    from dem_reference.liggghts import DeckSettings, write_packing_deck
    from dem_reference.silo import Packing, fill

    t0 = time.perf_counter()
    if a.packing:  # the packing's own scene
        pk = Packing.load(a.packing)
        sc = scene_from_stored(pk.scene).elastic()   # LIGGGHTS's law
    elif a.grains:
        width = max(0.1, 0.1 * a.grains / 600)
        sc = Scene(silo=Silo(width=width, orifice=0.012, height=0.8), grains=a.grains).elastic()
        pk = fill(sc, a.seed)
    else:
        pk = paper_packing(a.seed)
        sc = scene_from_stored(pk.scene).elastic()   # LIGGGHTS's law
    if a.profile:
        return profile(sc, pk, a.threads, a.max_overlap, a.substeps)
    out = {"bench": "dem", "grains": sc.grains, "width_m": sc.silo.width,
           "orifice_m": sc.silo.orifice, "x_hf": sc.x_hf, "sim_time_s": a.sim_time,
           "phase": "packed, orifice closed" if a.closed else "discharge",
           "repeat": a.repeat, "threading_layer": os.environ["NUMBA_THREADING_LAYER"],
           "packing_s": time.perf_counter() - t0, "peer_dt": a.peer_dt,
           "unit": "simulated s per wall s"}
    codes = [("ours_mr", None, sc, "adaptive")] + ([] if a.no_peer else
                                                    [("ours_sr", 1, sc, "adaptive")])
    if a.fixed_lists:
        codes.append(("ours_fixed", None, sc, "fixed"))
    if a.relax:
        import dataclasses
        tau, phi = (float(v) for v in a.relax.split(","))
        soft = dataclasses.replace(sc.soft, relax_time=tau, relaxed_fraction=phi)
        codes.append(("ours_relax", None, sc.replace(species=(soft, sc.hard)), "adaptive"))
        out["relax"] = {"relax_time": tau, "relaxed_fraction": phi}
    keys = [f"{c}_{th}" for th in ("1core", "2core")
            for c in ("ours_mr", "ours_sr", "liggghts", "ours_relax", "ours_fixed")]
    runs = {k: [] for k in keys}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(a.repeat):   # the codes in turn: a slow spell hits all of them
            for th in (1, 2):
                if th > numba.config.NUMBA_NUM_THREADS:
                    continue
                tag = f"{th}core"
                for code, substeps, scene, lists in codes:
                    rate, s = _ours(scene, pk, th, a.sim_time, a.max_overlap, a.segments,
                                    a.closed, substeps, lists)
                    runs[f"{code}_{tag}"].append(rate)
                    out[f"{code}_dt"] = s.dt
                    out[f"{code}_substeps"] = s.substeps
                    out["skin"] = s.config.skin
                numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
                if a.no_peer:
                    continue
                steps = max(a.segments, int(round(a.sim_time / a.peer_dt)))
                write_packing_deck(sc, pk.pos, pk.species, d, steps,
                                   DeckSettings(dt=a.peer_dt, skin=out["skin"],
                                                thermo_every=steps), vel=pk.vel,
                                   closed=a.closed)
                _segmented(d, a.segments)
                rates, why = _liggghts(d, th)
                if why:
                    out[f"liggghts_{tag}_note"] = why
                elif rates:   # grain-steps/s of each segment -> simulated s per wall s
                    runs[f"liggghts_{tag}"].append(
                        float(np.median(rates)) * a.peer_dt / len(pk.pos))
    for k, v in runs.items():
        out[k] = float(np.median(v)) if v else None
    for tag in ("1core", "2core"):
        for key, num, den in ((f"speedup_{tag}", "ours_mr", "liggghts"),
                              (f"singlerate_{tag}", "ours_sr", "liggghts"),
                              (f"multirate_gain_{tag}", "ours_mr", "ours_sr"),
                              (f"relax_cost_{tag}", "ours_mr", "ours_relax"),
                              (f"lists_gain_{tag}", "ours_mr", "ours_fixed")):
            r = [x / y for x, y in zip(runs[f"{num}_{tag}"], runs[f"{den}_{tag}"]) if x and y]
            out[key] = float(np.median(r)) if r else None
            if len(r) > 1:
                out[key + "_range"] = [float(f"{min(r):.4g}"), float(f"{max(r):.4g}")]
    if out.get("ours_mr_2core"):
        # a whole discharge (the silo empties: the cost falls as it does) at the 2-core
        # rate of the full silo: an upper bound [s] per simulated second
        out["wall_s_per_sim_s_2core"] = 1.0 / out["ours_mr_2core"]
    print(json.dumps({k: (float(f"{v:.4g}") if isinstance(v, float) else v)
                      for k, v in out.items()}))


def _ours(sc, pk, threads, sim_time, max_overlap, segments=1, closed=False, substeps=None,
          lists="adaptive"):
    """Simulated seconds per wall second of our DEM on the packing's discharge phase
    (``closed``: orifice plugged) after 20 untimed steps: the median over ``segments``
    equal parts of ``sim_time`` [s]; and the System."""
    import numpy as np

    from dem_reference.system import DEMSettings, System
    s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=closed, top=0.8,
               settings=DEMSettings(threads=threads, max_overlap=max_overlap,
                                    substeps=substeps, neighbor_lists=lists))
    s.step(20)
    k = max(1, int(round(sim_time / s.dt / segments)))
    rates = []
    for _ in range(segments):
        t0 = time.perf_counter()
        s.step(k)
        rates.append(k * s.dt / (time.perf_counter() - t0))
    return float(np.median(rates)), s


def profile(sc, pk, threads, max_overlap, substeps=None, reps=5):
    """Per-kernel times [us] of the discharge phase from a packing."""
    from dem_reference import kernels as K
    from dem_reference.system import DEMSettings, System
    s = System(sc, pk.pos, pk.species, vel=pk.vel, closed=False, top=0.8,
               settings=DEMSettings(threads=threads, max_overlap=max_overlap,
                                    substeps=substeps))
    s.step(20)

    def best(f, inner):
        b = float("inf")
        for _ in range(reps):
            t = time.perf_counter()
            for _ in range(inner):
                f()
            b = min(b, (time.perf_counter() - t) / inner)
        return 1e6 * b

    def best_from(st, f, inner=8):
        """f from the state st each time (restored before, not timed) [us]."""
        b = float("inf")
        for _ in range(reps * inner):
            s.restore(st)
            t = time.perf_counter()
            f()
            b = min(b, time.perf_counter() - t)
        s.restore(st)
        return 1e6 * b
    r0, s0 = int(s.counters[K.C_REBUILDS]), int(s.counters[K.C_STEPS])
    step = best(lambda: s.step(200), 1) / 200
    per = (int(s.counters[K.C_REBUILDS]) - r0) / (int(s.counters[K.C_STEPS]) - s0)
    st = s.state()
    out = {"bench": "dem_profile", "grains": int(s.alive.sum()), "threads": threads,
           "step_us": step,
           "pair_us": best_from(st, lambda: K._pair_forces(s.P, s.NB, s.M, s.config, s.dt)),
           "gather_us": best_from(st, lambda: K._gather(s.P, s.NB, s.config, 2, s.t)),
           "rebuild_us": best_from(st, lambda: K.build_neighbors(s.P, s.NB, s.config), 3),
           "rebuilds_per_step": per, "substeps": s.substeps, "dt": s.dt}
    ids = K.stiff_grains(s.P, s.config)
    out["substeps_us"] = 0.0
    if ids.size:   # one step's sub-steps
        out["substeps_us"] = best_from(
            st, lambda: K._substeps(s.P, s.NB, s.M, s.config, ids, s.counters, s.acc), 3)
    out["rest_us"] = (step - out["pair_us"] - out["gather_us"] - out["substeps_us"]
                      - out["rebuild_us"] * per)
    out["sim_s_per_wall_s"] = s.dt / step * 1e6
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
        sc = Scene(silo=Silo(width=0.1 * n / 600, orifice=0.012, height=0.8), grains=n).elastic()   # as the earlier figures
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
