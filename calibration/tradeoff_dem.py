"""The speed/accuracy trade of the DEM's usual speed tricks.

Levels (all on the same scene, same fill seeds):

============  ===================================================================
reference     the paper's stiffness, single rate, time step at 50 % of the stable limit
paper         the paper's stiffness, single rate, time step at the limit
multirate     the paper's stiffness, the stiff contacts sub-stepped (the DEM's
              default: steps of the slow contacts' limit, sub-steps at the limit)
elastic       the elastic Hertz-Mindlin law for the hydrogel (the paper's DEM and
              LIGGGHTS) instead of the scene's relaxing contacts
hard_Y/10     hard grains' Young's modulus / 10 (the time step grows with it)
hard_Y/100    hard grains' Young's modulus / 100
width x2      the silo twice as wide (twice the grains), paper's stiffness
width x4      four times as wide (10 -> 40 cm: the paper's width)
============  ===================================================================

All levels but ``multirate`` run single rate (``dem.substeps = 1``), so that each
changes one thing against the reference.

For each level: wall time per simulated second, and the error of each observable
against the reference, with its standard error from the spread over the seeds:
flow rate during avalanches (relative), clogs per 1000 grains out (relative),
mean bar pressure (relative). DEM runs are short here, so the errors are statistical
as much as systematic: read them with their standard errors.
"""
from __future__ import annotations

import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
import pandas as pd

from clogmodel import Scene, Silo, analysis as A

__all__ = ["DEM_LEVELS", "dem_level_scene", "dem_tradeoff", "tabulate", "write_dem_table"]

DEM_LEVELS = ("reference", "paper", "multirate", "elastic", "hard_Y/10", "hard_Y/100",
              "width x2", "width x4")
DEM_OBSERVABLES = {"flow_rate": "relative error of the flow rate during avalanches",
                   "clog_rate": "relative error of clogs per 1000 grains out",
                   "pressure": "relative error of the mean pressure on the 4 cm bar"}


def dem_level_scene(level: str, scene: Scene) -> tuple[Scene, float, int | None]:
    """(scene, dt_safety, substeps) of a level (substeps None: the DEM's multirate
    default, 1: single rate)."""
    soft, hard = scene.species
    if level in ("reference", "paper"):
        return scene, 0.5 if level == "reference" else 1.0, 1
    if level == "multirate":
        return scene, 1.0, None
    if level == "elastic":
        return scene.elastic(), 1.0, 1
    if level.startswith("hard_Y/"):
        f = float(level.split("/")[1])
        return scene.replace(species=(soft, replace(hard, youngs_modulus=hard.youngs_modulus
                                                    / f))), 1.0, 1
    if level.startswith("width x"):
        f = int(level.split("x")[1])
        return scene.replace(silo=replace(scene.silo, width=f * scene.silo.width),
                             grains=f * scene.grains), 1.0, 1
    raise ValueError(f"level {level!r}: one of {', '.join(DEM_LEVELS)}")


def _one(args):
    import time

    from clogmodel.engines import engine
    from clogmodel.scene import scene_from_stored
    level, scene_d, seed, duration = args
    scene, safety, substeps = dem_level_scene(level, scene_from_stored(scene_d))
    t = time.perf_counter()
    rec = engine("dem_reference").simulate(scene, seed=seed, duration=duration,
                                           dt_safety=safety, substeps=substeps)
    wall = time.perf_counter() - t
    s = A.summary(rec)
    out = max(s["grains_out"], 1)
    p = rec.series["pressure"].to_numpy()
    return {"level": level, "seed": seed, "wall_per_sim_s": wall / rec.t_end,
            "flow_rate": s["flow_rate"], "clog_rate": 1000.0 * s["clogs_all"] / out,
            "pressure": float(np.mean(p[1:])) if p.size > 1 else math.nan,
            "dt": rec.meta["params"]["dem"]["dt"]}


def _pool_context():
    """The platform's default start method, or spawn once numba runs its GNU OpenMP
    threads in this process (a DEM run on more than one thread makes it the layer,
    and numba terminates a process forked after it)."""
    import numba
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = None
    return multiprocessing.get_context("spawn" if layer == "omp" else None)


def dem_tradeoff(scene: Scene | None = None, *, seeds=(1, 2), duration: float = 3.0,
                 levels=DEM_LEVELS, workers: int | None = None) -> pd.DataFrame:
    """Run every level for every seed (in parallel processes) and tabulate
    (:func:`tabulate`)."""
    scene = scene or Scene(silo=Silo(width=0.1, orifice=0.012), grains=600)
    jobs = [(lv, scene.to_dict(), s, duration) for lv in levels for s in seeds]
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                             mp_context=_pool_context()) as pool:
        runs = pd.DataFrame(list(pool.map(_one, jobs)))
    df = tabulate(runs, levels)
    df.attrs.update(seeds=list(seeds), duration=duration, grains=scene.grains,
                    width=scene.silo.width)
    return df


def tabulate(runs: pd.DataFrame, levels=DEM_LEVELS) -> pd.DataFrame:
    """One row per level from one row per run (columns level, seed, dt [s],
    wall_per_sim_s [s/s] and the DEM_OBSERVABLES): the median wall time per simulated
    second, and per observable the signed relative error of the level's mean against
    the reference level's mean over the same fill seeds, err = m/m_ref - 1, with the
    standard error of that ratio from the seeds paired (the levels share fill seeds:
    se = sd(x_s - (1 + err) r_s) / (sqrt(n) m_ref), the delta method for a ratio of
    paired means), and ``resolved_*``: se below a third of |err|."""
    ref = runs[runs.level == "reference"].set_index("seed")
    rows = []
    for lv in levels:
        r = runs[runs.level == lv]
        row = {"level": lv, "runs": len(r), "dt": float(r["dt"].iloc[0]),
               "wall_per_sim_s": float(r["wall_per_sim_s"].median())}
        for k in DEM_OBSERVABLES:
            e, se = _paired_ratio(r.set_index("seed")[k], ref[k])
            row[f"err_{k}"] = e
            row[f"se_{k}"] = se
            row[f"resolved_{k}"] = bool(np.isfinite(se) and se < abs(e) / 3)
        rows.append(row)
    return pd.DataFrame(rows)


def _paired_ratio(x: pd.Series, r: pd.Series) -> tuple[float, float]:
    """(mean(x)/mean(r) - 1, its standard error) over the seeds both have, finite."""
    j = x.index.intersection(r.index)
    x, r = x.loc[j].to_numpy(float), r.loc[j].to_numpy(float)
    ok = np.isfinite(x) & np.isfinite(r)
    x, r = x[ok], r[ok]
    if x.size == 0 or r.mean() == 0:
        return math.nan, math.nan
    e = x.mean() / r.mean() - 1
    if x.size < 2:
        return float(e), math.nan
    z = x - (1 + e) * r
    return float(e), float(z.std(ddof=1) / (math.sqrt(x.size) * abs(r.mean())))


def _se(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan


def write_dem_table(df: pd.DataFrame, path, command: str):
    a = df.attrs
    lines = ["# Speed/accuracy trade of the DEM", "", f"Made by `{command}`.", "",
             f"{a['grains']} grains, {a['width'] * 100:g} cm silo, D = 12 mm, 10 % hard; "
             f"{a['duration']:g} s of discharge per run; fill seeds {a['seeds']}. Errors: "
             "the level's mean over the seeds relative to the reference level's (paper's "
             "stiffness, dt at 50 % of the limit) over the same seeds, signed; ± is one "
             "standard error, the seeds paired. An error whose standard error exceeds a "
             "third of it is marked *unresolved*: these runs cannot tell it from zero "
             "(or from twice its value).", "",
             "| level | dt [s] | wall s per simulated s | " + " | ".join(DEM_OBSERVABLES) + " |",
             "|---|---|---|" + "---|" * len(DEM_OBSERVABLES)]
    for r in df.itertuples():
        cells = ["0 (the reference)" if r.level == "reference" else
                 f"{getattr(r, f'err_{k}'):+.3g} ± {getattr(r, f'se_{k}'):.2g}"
                 + ("" if getattr(r, f"resolved_{k}") else " *unresolved*")
                 for k in DEM_OBSERVABLES]
        lines.append(f"| {r.level} | {r.dt:.3g} | {r.wall_per_sim_s:.3g} | " + " | ".join(cells)
                     + " |")
    lines += ["", "Observables:", ""] + [f"- `{k}`: {v}" for k, v in DEM_OBSERVABLES.items()]
    from pathlib import Path
    Path(path).write_text("\n".join(lines) + "\n")
    return path
