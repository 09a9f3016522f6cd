"""Reduced-scene DEM data behind the paper's simulation figures (Fig. 12-18).

    NUMBA_THREADING_LAYER=omp NUMBA_NUM_THREADS=1 python paper/dem_data/make_dem_data.py

Writes, into paper/dem_data/ (next to this script), each run atomically (a crash or
kill loses at most the run in progress; a rerun skips what exists):

- ``<run>/``: the DEM :class:`clogmodel.Record` of one discharge (exits/clogs/series
  parquet + record.json, as :func:`dem_reference.discharge` writes it). Two keys are
  added to the record's meta by this script: ``fill_max_overlap`` (largest grain-grain or
  grain-wall overlap in the settled fill before the orifice opens, / d) and
  ``fill_max_overlap_y`` (height of that contact [m]), and ``fill_wall_time`` [s].
  (The DEM's own ``max_overlap`` keys, the largest overlap sampled during the whole run,
  came later than these records.)
- ``columns.parquet``: bottom force of settled, closed columns of several heights
  (the approach of tests/test_dem_janssen.py: settle, lower the bottom by 0.1 d in 50
  steps, settle 0.1 s, average the bottom force over 0.05 s), with the column's
  weight, height, the largest overlap in it and the mean overlap of the lowest 2 cm.

These are REDUCED scenes, not the paper's 10,000-grain, 40 cm runs: a 10 cm wide silo
(gap 6.12 mm, the paper's materials and stiffness, dt at the stable limit) with 600
grains (fill height about 18 cm), discharges of 3 s or 8 s of simulated time (195 s in
all), fill seed 1 (2-7 for the *_sK runs); columns 10 cm wide with 160..2400 grains
(fill seed 1; seeds 2 and 3 again at 640 and 960 grains for the spread). The
inter-species friction mu_hyd-hf is set on the hyd-hf pair and on the hydrogel's bottom
friction (the paper: mu_hyd-bottom = mu_hyd-hf). The overlap guard is raised to 30 % of d (as for
dem_reference/data/ref3000; it is a guard only and changes no force).

Runs (name: x_hf, mu_hyd-hf, D, simulated seconds):

    pure_D11/12/13           0     -     11/12/13 mm   8 / 8 / 3 s
    x05_mu0.05_D12           0.05  0.05  12 mm         8 s   (Fig. 13-14)
    x05_mu0.2_D11            0.05  0.2   11 mm         8 s   (Fig. 12)
    x10_mu{0.05,0.2,0.3}_D{11,12,13}  0.10 ... 3 s each, except x10_mu0.2_D11: 8 s
    *_s2: the pure and x10 runs again from fill seed 2 (8 s at 12 mm, 3 s otherwise)
    x05_mu0.2_D11_s2.._s5, x10_mu0.2_D11_s3.._s7: 8 s more at 11 mm (clogs for Fig. 18)

Wall time (2-core box shared with another job, 1 numba thread): about 1540 s for the
discharges (fills included), 200 s for the columns; per run in README.md and in each
record's meta (wall_time, fill_wall_time).
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel import Scene, Silo
from clogmodel.scene import pair_key

HERE = Path(__file__).resolve().parent
GRAINS = 600
WIDTH = 0.10
SEED = 1
COLUMN_GRAINS = (160, 320, 640, 960)
TALL_GRAINS = 2400


def scene(x_hf, mu, D, grains=GRAINS, width=WIDTH, height=0.8):
    sc = Scene(silo=Silo(width=width, orifice=D, height=height), grains=grains,
               x_hf=x_hf).elastic()          # the records' law (before the relaxing one)
    pairs = dict(sc.pairs)
    pairs[pair_key("hyd", "hf")] = replace(pairs[pair_key("hyd", "hf")], friction=mu)
    walls = dict(sc.walls)
    walls["hyd"] = replace(walls["hyd"], bottom_friction=mu)
    return sc.replace(pairs=pairs, walls=walls)


def runs():
    """(name, x_hf, mu_hyd-hf, D [m], simulated seconds, fill seed)."""
    out = [("pure_D11", 0.0, 0.2, 0.011, 8.0, 1), ("pure_D12", 0.0, 0.2, 0.012, 8.0, 1),
           ("pure_D13", 0.0, 0.2, 0.013, 3.0, 1),
           ("x05_mu0.05_D12", 0.05, 0.05, 0.012, 8.0, 1),
           ("x05_mu0.2_D11", 0.05, 0.2, 0.011, 8.0, 1)]
    for mu in (0.05, 0.2, 0.3):
        for D in (0.011, 0.012, 0.013):
            dur = 8.0 if (mu == 0.2 and D == 0.011) else 3.0
            out.append((f"x10_mu{mu:g}_D{D * 1e3:.0f}", 0.10, mu, D, dur, 1))
    # second fill seed: Fig. 15 spread; 8 s at 12 mm for Fig. 14
    for D in (0.011, 0.012, 0.013):
        out.append((f"pure_D{D * 1e3:.0f}_s2", 0.0, 0.2, D, 8.0 if D == 0.012 else 3.0, 2))
    for mu in (0.05, 0.2, 0.3):
        for D in (0.011, 0.012, 0.013):
            out.append((f"x10_mu{mu:g}_D{D * 1e3:.0f}_s2", 0.10, mu, D,
                        8.0 if D == 0.012 else 3.0, 2))
    # more clogs for Fig. 18 (and the 11 mm statistics): 8 s at 11 mm, mu 0.2
    out += [("x05_mu0.2_D11_s2", 0.05, 0.2, 0.011, 8.0, 2),
            ("x05_mu0.2_D11_s3", 0.05, 0.2, 0.011, 8.0, 3),
            ("x10_mu0.2_D11_s3", 0.10, 0.2, 0.011, 8.0, 3)]
    out += [(f"x10_mu0.2_D11_s{k}", 0.10, 0.2, 0.011, 8.0, k) for k in (4, 5, 6, 7)]
    out += [(f"x05_mu0.2_D11_s{k}", 0.05, 0.2, 0.011, 8.0, k) for k in (4, 5)]
    return out


def bottom_overlap(system, band=0.02):
    """(mean, 95th percentile) overlap / d of the contacts in the lowest ``band`` [m]."""
    ov, y = system.overlaps()
    sel = ov[y < band]
    if sel.size == 0:
        return float("nan"), float("nan")
    return float(sel.mean()), float(np.percentile(sel, 95))


def settings():
    from dem_reference.system import DEMSettings
    return DEMSettings(max_overlap=0.3, substeps=1,   # single rate, fixed lists: as made
                       neighbor_lists="fixed")


def do_discharge(name, x, mu, D, dur, seed, out_dir=HERE):
    """Fill and discharge one run and save its record as ``out_dir/name``."""
    from dem_reference.silo import discharge, fill
    from dem_reference.system import System
    sc = scene(x, mu, D)
    t0 = time.perf_counter()
    pk = fill(sc, seed, settings(), method="lattice")   # the fill these data were made with
    t_fill = time.perf_counter() - t0
    s = System(sc, pk.pos, pk.species, vel=pk.vel, settings=settings(), closed=True, top=0.8)
    ov, oy = s.max_overlap()
    rec = discharge(sc, seed, dur, packing=pk, settings=settings())
    rec.meta.update(fill_max_overlap=ov, fill_max_overlap_y=oy, fill_wall_time=t_fill,
                    made_by="paper/dem_data/make_dem_data.py")
    rec.save(Path(out_dir) / name)
    return time.perf_counter() - t0, rec


def column(x, mu, n, seed=SEED):
    """Bottom force of a settled closed column (dem_reference.silo.lowered_bottom_force,
    the protocol of tests/test_dem_janssen.py)."""
    from dem_reference.silo import fill, lowered_bottom_force
    from dem_reference.system import System
    height = max(0.8, 1.2 * n / (WIDTH / 0.006) * 0.0055)
    sc = scene(x, mu, 0.012, grains=n, height=round(height, 2))
    t0 = time.perf_counter()
    pk = fill(sc, seed, settings(), method="lattice")   # the fill these data were made with
    s = System(sc, pk.pos, pk.species, vel=pk.vel, settings=settings(), closed=True,
               top=sc.silo.height)
    ov, oy = s.max_overlap()
    mb, pb = bottom_overlap(s)
    F = lowered_bottom_force(s)
    W = float(np.sum(s.P.mass[s.alive]) * sc.silo.gravity)
    a = s.alive
    from dem_reference.silo import fill_height
    return {"x_hf": x, "mu": mu, "grains": n, "width": WIDTH, "F": F, "W": W,
            "h": fill_height(s), "h_top": float(np.max(s.P.pos[a, 1] + s.P.rad[a])),
            "max_overlap_fill": ov, "max_overlap_fill_y": oy,
            "mean_overlap_bottom": mb, "p95_overlap_bottom": pb,
            "settled": pk.settled, "settle_time": pk.settle_time, "seed": seed,
            "wall_time": time.perf_counter() - t0}


def _write_table(rows, path):
    tmp = path.with_name(f".{path.name}.tmp")
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    os.replace(tmp, path)


def discharges(seeds, only):
    for name, x, mu, D, dur, seed in runs():
        if seed not in seeds or (HERE / name / "record.json").exists() or (
                only and name not in only):
            continue
        try:
            wall, rec = do_discharge(name, x, mu, D, dur, seed)
            print(f"{name}: {wall:.0f} s wall, out {rec.n_out}, arches {rec.meta['n_arches']}, "
                  f"max overlap {rec.meta['fill_max_overlap']:.3f}", flush=True)
        except Exception as e:   # keep going: one failed run must not lose the others
            print(f"{name}: FAILED {type(e).__name__}: {e}", flush=True)


def columns():
    path = HERE / "columns.parquet"
    rows = pd.read_parquet(path).to_dict("records") if path.exists() else []
    done = {(r["x_hf"], r["mu"], r["grains"], r["seed"]) for r in rows}
    comps = ((0.0, 0.2), (0.10, 0.2), (0.10, 0.6))
    plan = [(x, mu, n, 1) for x, mu in comps for n in COLUMN_GRAINS]
    plan += [(0.10, 0.2, TALL_GRAINS, 1), (0.0, 0.2, TALL_GRAINS, 1)]
    plan += [(x, mu, n, seed) for seed in (2, 3) for x, mu in comps for n in (640, 960)]
    for x, mu, n, seed in plan:
        if (x, mu, n, seed) in done:
            continue
        try:
            r = column(x, mu, n, seed)
            rows.append(r)
            _write_table(rows, path)
            print(f"column x={x} mu={mu} n={n} seed={seed}: F/W {r['F'] / r['W']:.3f}, "
                  f"h {r['h']:.3f} m, max overlap {r['max_overlap_fill']:.3f}, bottom mean "
                  f"{r['mean_overlap_bottom']:.3f}, {r['wall_time']:.0f} s", flush=True)
        except Exception as e:
            print(f"column x={x} mu={mu} n={n} seed={seed}: FAILED {type(e).__name__}: {e}",
                  flush=True)


def readme_table() -> str:
    """The discharge table of README.md, from the records as they are on disk."""
    from clogmodel import load_record
    lines = ["| run | x_hf | mu_hyd-hf | D [mm] | seed | simulated [s] | grains out | arches | "
             "max overlap / d (fill) | wall [s]: fill + discharge |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, x, mu, D, dur, seed in sorted(runs()):
        if not (HERE / name / "record.json").exists():
            continue
        m = load_record(HERE / name).meta
        mu_s = "-" if x == 0 else f"{mu:g}"
        lines.append(f"| {name} | {x:g} | {mu_s} | {D * 1e3:.0f} | {seed} | {dur:g} | "
                     f"{m['n_out']} | {m['n_arches']} | {m['fill_max_overlap']:.3f} | "
                     f"{m['fill_wall_time']:.0f} + {m['wall_time']:.0f} |")
    return "\n".join(lines)


def main(argv):
    """No arguments: everything missing (seed-1 discharges, columns, seed-2
    discharges). Arguments: only the named runs ("columns" for the columns);
    "table" prints README.md's discharge table from the records on disk."""
    if argv == ["table"]:
        print(readme_table())
        return 0
    t_all = time.perf_counter()
    only = set(argv)
    discharges({1}, only)
    if not only or "columns" in only:
        columns()
    discharges({2, 3, 4, 5, 6, 7}, only)
    print(f"all done in {time.perf_counter() - t_all:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
