"""The DEM as an engine of the ``clogsim.engines`` registry (:mod:`clogmodel.engines`):
what sweeps and the speed/accuracy trade call, without naming this package.

SI units: durations and intervals [s] simulated.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from clogmodel.record import Record
from clogmodel.scene import Scene

__all__ = ["simulate", "simulate_resumable", "discard", "compile_notice"]

# the DEM's entry kernels (the System calls these; they pull in the rest)
_ENTRIES = ("advance", "build_neighbors", "compute_forces", "contact_forces")


def compile_notice(prefix: str = "dem_reference") -> bool:
    """One line to stderr when the DEM's numba kernels are not in the cache yet: the
    first fill after an install or an edit of dem_reference compiles them (~1-3 min,
    once), and the fill would say nothing meanwhile
    (:func:`clogmodel.jitcache.say_if_compiling`). Returns whether it printed."""
    from clogmodel.jitcache import say_if_compiling

    from . import kernels as K
    entries = [getattr(K, n) for n in _ENTRIES if hasattr(K, n)]
    return say_if_compiling("the DEM's kernels", entries, "1-3 min", prefix)


def simulate(scene: Scene, params=None, seed: int = 0, *, duration: float = 10.0,
             dt_safety: float = 1.0, fill: str = "pour", substeps: int | None = None,
             flush_wait: float | None = None, neighbor_lists: str = "adaptive") -> Record:
    """Fill ``scene`` with fill seed ``seed`` and discharge it for ``duration`` [s]
    with the paper's protocol (a clog cleared at the first check without exits), or
    with ``flush_wait`` [s] the experiment's (a stop flushed once it has lasted that
    long; a clog may end by itself before). ``params``: the reduced model's
    parameters, of which the DEM reads only ``analysis.stop_threshold`` [s] (None: the
    paper's 1 s).
    ``dt_safety``: the time step as a fraction of the stable limit (<= 1); ``fill``:
    "pour" (default) or "lattice" (:func:`dem_reference.silo.fill`); ``substeps``:
    the multirate sub-steps (None: as many as pay, 1: single rate; DEMSettings);
    ``neighbor_lists``: DEMSettings.neighbor_lists ("fixed" makes a record of the DEM
    before 2026-12-25 again, bit for bit)."""
    from .silo import Protocol, discharge
    from .system import DEMSettings
    compile_notice()
    protocol = Protocol(flush_wait=flush_wait) if params is None else Protocol(
        stop_threshold=params.analysis.stop_threshold, flush_wait=flush_wait)
    return discharge(scene, seed=seed, duration=duration, protocol=protocol,
                     settings=DEMSettings(dt_safety=dt_safety, substeps=substeps,
                                          neighbor_lists=neighbor_lists),
                     fill_method=fill)


def simulate_resumable(scene: Scene, seed: int, duration: float, work_dir,
                       checkpoint_every: float = 1.0, *,
                       flush_wait: float | None = None) -> Record:
    """:func:`simulate` keeping its state in ``work_dir``: the settled packing and a
    checkpoint every ``checkpoint_every`` simulated seconds [s]. Called again after
    the process was killed at any point, it continues from there and returns the same
    record bit for bit. The caller removes ``work_dir`` (:func:`discard`) once it has
    written the record safely. ``flush_wait`` [s]: as in :func:`simulate`."""
    from .silo import Packing, Protocol, discharge, fill
    compile_notice()
    stage = Path(work_dir)
    stage.mkdir(parents=True, exist_ok=True)
    pk_path = stage / "packing.npz"
    if pk_path.exists():
        packing = Packing.load(pk_path)
    else:
        packing = fill(scene, seed)
        packing.save(stage / ".packing.tmp.npz")
        os.replace(stage / ".packing.tmp.npz", pk_path)
    return discharge(scene, seed=seed, duration=duration, packing=packing,
                     protocol=Protocol(flush_wait=flush_wait),
                     checkpoint=stage / "checkpoint.npz", checkpoint_every=checkpoint_every)


def discard(work_dir) -> None:
    """Remove the state of a finished :func:`simulate_resumable` run."""
    shutil.rmtree(work_dir, ignore_errors=True)
