"""Filling the DEM's silo: the pour (batches from a band above the bed, as the
experiment and the paper's LIGGGHTS runs) or the lattice, the settling, the settled
:class:`Packing` (saved and loaded as npz), and the measurements of a filled silo (its
fill height, the bottom force). SI units: [m], [s], [kg], [N].
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from clogmodel.scene import Scene, SceneError, check_value, scene_from_stored
from clogmodel.seeds import check_seed

from . import kernels as K
from .protocol import Protocol
from .system import DEMSettings, System, guard_text

__all__ = ["FILL_METHODS", "PACKING_FORMAT", "Pour", "Packing", "insertion_positions", "fill",
           "estimate_cost", "fill_height", "lowered_bottom_force"]


PACKING_FORMAT = "dem_reference-packing/1"
FILL_METHODS = ("pour", "lattice")


@dataclass(frozen=True)
class Pour:
    """The pour fill (SI units): the default of :func:`fill`, as the experiment is filled
    and as the paper's LIGGGHTS runs insert their grains.

    Every ``interval`` [s] a batch of grains is inserted at rest relative to each other,
    moving down at ``speed`` [m/s], at random free sites of a jittered lattice (spacing
    1.08 d: no two inserted grains touch) in the band y in [y0, y0 + depth] over the
    whole width; a site closer than a contact to any grain already in the cell is skipped
    (overlap-free insertion; the grain waits for the next batch). Batches follow the
    ``rate`` [grains / (s m)] per metre of cell width. The band starts at
    y0 = max(height, h(n) + follow) [m], h(n) the height the n grains inserted by then
    fill (Scene.height_per_grain): it stays at ``height`` while the bed is low (the
    LIGGGHTS reference pours: 100 grains every 0.06 s in 10 cm at 1.5 m/s from 30-40 cm)
    and rises with the bed of a tall fill, so that no grain falls more than about
    ``height`` + ``depth``. After the last grain the bed settles as the lattice drop does
    (Protocol.settle_speed, settle_time_max counted from the last insertion), under the
    linear ``drag`` [1/s] (0: none, as in LIGGGHTS). A pour that inserts nothing for
    ``stall_batches`` batches in a row stops with a SceneError naming how many grains are in.
    """
    rate: float = 100 / 0.06 / 0.1
    interval: float = 0.06
    speed: float = 1.5
    height: float = 0.30
    depth: float = 0.10
    follow: float = 0.12
    drag: float = 0.0
    stall_batches: int = 50

    def __post_init__(self):
        p = "pour"
        check_value(f"{p}.rate", self.rate, 0, 1e9, lo_open=True, unit="1/(s m)")
        check_value(f"{p}.interval", self.interval, 0, 100, lo_open=True, unit="s")
        check_value(f"{p}.speed", self.speed, 0, 100, unit="m/s")
        check_value(f"{p}.height", self.height, 0, 100, unit="m")
        check_value(f"{p}.depth", self.depth, 0, 100, lo_open=True, unit="m")
        check_value(f"{p}.follow", self.follow, 0, 100, unit="m")
        check_value(f"{p}.drag", self.drag, 0, 1e4, unit="1/s")
        if not isinstance(self.stall_batches, int) or self.stall_batches < 1:
            raise SceneError(f"pour.stall_batches = {self.stall_batches!r}: must be a "
                             "positive integer")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def band_top(self, scene: Scene) -> float:
        """The highest centre a grain is inserted at [m]."""
        return max(self.height, scene.initial_fill_height + self.follow) + self.depth


@dataclass
class Packing:
    """A settled fill: centres ``pos`` (N, 3) [m], ``vel`` [m/s], ``omega`` [rad/s],
    ``species`` codes (N,), the ``seed`` and ``scene`` (dict) it was made from, and
    how settling went (``settle_time`` [s], ``settled``) and how it was made
    (``fill``: {"method": "pour", the :class:`Pour` and its cost}; None: the lattice
    drop, as every packing before the pour). The tangential springs
    are not stored: a discharge from a packing starts with them at zero (the
    grains re-seat within a few contact times)."""
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    species: np.ndarray
    seed: int
    scene: dict
    settle_time: float
    settled: bool
    fill: dict | None = None

    def save(self, path) -> Path:
        """Write an .npz file (reusable with :meth:`load`)."""
        path = Path(path)
        np.savez_compressed(path, pos=self.pos, vel=self.vel, omega=self.omega,
                            species=self.species, seed=self.seed,
                            scene=json.dumps(self.scene), settle_time=self.settle_time,
                            settled=self.settled, format=PACKING_FORMAT,
                            **({} if self.fill is None else {"fill": json.dumps(self.fill)}))
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path) -> "Packing":
        """Read a packing written by :meth:`save`; a file that is not one is refused
        with a one-line SceneError naming it."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                z = {k: npz[k] for k in npz.files}
        except Exception as e:   # missing, truncated, not a zip: OSError, zipfile, EOFError
            raise SceneError(f"packing = {str(path)!r}: cannot read, truncated or not a "
                             f"packing ({type(e).__name__}: {' '.join(str(e).split())})"
                             ) from None
        if str(z.get("format", "")) != PACKING_FORMAT:
            raise SceneError(f"packing = {str(path)!r}: not a {PACKING_FORMAT} file")
        try:
            return cls(z["pos"], z["vel"], z["omega"], z["species"].astype(np.int64),
                       int(z["seed"]), json.loads(str(z["scene"])), float(z["settle_time"]),
                       bool(z["settled"]),
                       json.loads(str(z["fill"])) if "fill" in z else None)
        except (KeyError, ValueError) as e:
            raise SceneError(f"packing = {str(path)!r}: incomplete or damaged ({e})") from None

    def check(self, scene: Scene) -> None:
        """Refuse a packing made for another grain count or geometry."""
        other = scene_from_stored(self.scene)
        if len(self.pos) != scene.grains:
            raise SceneError(f"packing: {len(self.pos)} grains, the scene has fill.grains = "
                             f"{scene.grains}")
        for f in ("width", "gap"):
            if getattr(other.silo, f) != getattr(scene.silo, f):
                raise SceneError(f"packing: silo.{f} = {getattr(other.silo, f)!r}, the scene "
                                 f"has {getattr(scene.silo, f)!r}")
        if [s.diameter for s in other.species] != [s.diameter for s in scene.species]:
            raise SceneError("packing: made for other grain diameters")


def insertion_positions(scene: Scene, seed: int):
    """Reproducible loose lattice of N grains above the bottom: (pos (N, 3) [m],
    vel (N, 3) [m/s], species codes (N,)). Exactly round(x_hf N) hard grains at
    random sites; each row is shifted and jittered at random."""
    rng = np.random.default_rng(seed)
    n = scene.grains
    codes = np.zeros(n, np.int64)
    codes[rng.permutation(n)[:scene.n_hard]] = 1
    dmax = max(s.diameter for s in scene.species)
    W, gap = scene.silo.width, scene.silo.gap
    s = 1.08 * dmax
    cols = int((W - dmax) // s) + 1
    if cols < 1:
        raise SceneError(f"silo.width = {W!r}: narrower than a grain ({dmax:g} m)")
    rows = -(-n // cols)
    k = np.arange(n)
    row, col = k // cols, k % cols
    x0 = 0.5 * (W - (cols - 1) * s)
    shift = rng.uniform(-0.5, 0.5, rows) * min(x0 - 0.5 * dmax, 0.5 * s) * 0.9
    jit = 0.45 * (s - dmax)
    x = x0 + col * s + shift[row] + rng.uniform(-jit, jit, n)
    y = 0.5 * dmax + 0.5 * s + row * s + rng.uniform(-jit, jit, n)
    zfree = max(0.0, 0.5 * (gap - dmax))
    z = 0.5 * gap + rng.uniform(-0.9, 0.9, n) * zfree
    pos = np.c_[x, y, z]
    vel = np.c_[rng.normal(0, 0.05, (n, 2)), np.zeros(n)]
    return pos, vel, codes


def fill(scene: Scene, seed: int = 0, settings: DEMSettings = DEMSettings(),
         protocol: Protocol = Protocol(), progress: bool = False, *,
         method: str = "pour", pour: Pour = Pour()) -> Packing:
    """Fill the silo with scene.grains grains (species by x_hf, from ``seed``), the
    orifice closed, and let them settle until the rms speed is below
    protocol.settle_speed [m/s] (at most settle_time_max [s]).

    method "pour" (default): :class:`Pour` ``pour``, batches inserted from a band above
    the bed, as the experiment and LIGGGHTS fill. method "lattice": the fill of the
    records made before the pour (paper/dem_data, dem_reference/data/ref3000): all grains
    at once on a loose lattice (:func:`insertion_positions`, about 1.5 times the bed's
    height) falling under the linear drag protocol.fill_drag (terminal speed
    g / 40 = 0.25 m/s). It costs a little less than the pour (600 grains, 10 cm, 1
    thread: 0.65 s pure / 4.7 s at 10 % hard against 0.85 / 5.9 s) and settles a looser
    bed: 5 seeds each, bed 0.1826 +- 0.0009 m pure and 0.1843 +- 0.0012 m at 10 % hard
    (the pour: 0.1780 +- 0.0008 and 0.1801 +- 0.0019; LIGGGHTS' pours 0.1780 and
    0.1800), F_bottom / W at 10 % hard 0.956 +- 0.014 (pour 1.012 +- 0.014, LIGGGHTS
    0.999 +- 0.010), 5.14 +- 0.11 grain contacts per grain (pour 5.28 +- 0.17)
    (dem_reference/data/pour_vs_liggghts.py).

    The fill uses the elastic contact law whatever the hydrogel's (``scene.elastic()``,
    also the packing's stored scene): one packing serves both laws, and a relaxing
    discharge's contact memory starts at zero when the orifice opens."""
    seed = check_seed(seed)
    scene = scene.elastic()
    if method not in FILL_METHODS:
        raise SceneError(f"fill method {method!r}: must be one of {', '.join(FILL_METHODS)}")
    _compile_notice()      # the first System compiles the kernels: say so first
    if method == "pour":
        return _pour(scene, seed, settings, protocol, progress, pour)
    pos, vel, codes = insertion_positions(scene, seed)
    top = max(scene.silo.height, pos[:, 1].max() + scene.diameter)
    s = System(scene, pos, codes, vel=vel, settings=settings, closed=True, top=top)
    s.set_config(drag=protocol.fill_drag)
    chunk = 0.02
    settled = False
    bar = _progress(progress, protocol.settle_time_max, "settling")
    while s.t < protocol.settle_time_max:
        s.run_for(chunk)
        v2 = np.mean(np.sum(s.P.vel ** 2, 1))
        if bar is not None:
            bar.update(chunk)
            bar.set_postfix_str(f"v_rms {math.sqrt(v2):.2g} m/s")
        if s.t > 0.1 and v2 < protocol.settle_speed ** 2:
            settled = True
            break
    if bar is not None:
        bar.close()
    return Packing(s.P.pos.copy(), s.P.vel.copy(), s.P.omg.copy(), codes.copy(), seed,
                   scene.to_dict(), s.t, settled)


PACKED_SLOWDOWN = 1.5   # a packed silo's cost per grain-step / a loose lattice's [-]


def estimate_cost(scene: Scene, duration: float, settings: DEMSettings = DEMSettings(),
                  protocol: Protocol = Protocol(), *, fill_method: str | None = "pour",
                  pour: Pour = Pour(), steps: int = 20) -> dict:
    """What a DEM run will cost, from a short timed start: the scene's grains on the
    loose lattice of :func:`insertion_positions` advanced ``steps`` steps (after one
    untimed step that compiles the kernels), scaled by ``PACKED_SLOWDOWN`` (a packed
    silo has ~2x the contacts). fill_method None: no fill (a given packing).

    Returns {"grains", "dt" [s] (the step), "substeps", "fill_steps", "discharge_steps", "rate" (grain-steps/s
    of a packed silo, estimated), "fill_wall", "discharge_wall", "wall" [s], "threads",
    "fill_note"}. The fill's steps count the pour (its batches) or the lattice's fall,
    the fall and a typical 1 s of settling (at most protocol.settle_time_max), with half
    the grains in the silo on average while the batches come in (measured, the paper's
    10,000 grains on one thread: 74 s estimated, 58 s poured; before the ramp was
    counted 101 s); the discharge's all N grains for ``duration`` (an upper bound: the
    silo empties)."""
    seed = 0
    pos, vel, codes = insertion_positions(scene, seed)
    top = max(scene.silo.height, pos[:, 1].max() + scene.diameter)
    s = System(scene, pos, codes, settings=settings, closed=True, top=top)
    s.set_config(gravity=0.0)
    s.step(1)
    t0 = time.perf_counter()
    s.step(steps)
    rate = scene.grains * steps / max(time.perf_counter() - t0, 1e-9) / PACKED_SLOWDOWN
    g = scene.silo.gravity
    settle = min(1.0, protocol.settle_time_max)
    t_ramp = 0.0     # of the fill, the time over which the grains enter (half on average)
    if fill_method == "pour":
        batches = math.ceil(scene.grains / (pour.rate * scene.silo.width * pour.interval))
        t_ramp = batches * pour.interval
        t_fill = t_ramp + math.sqrt(2 * (pour.height + pour.depth) / g) + settle
        note = (f"pour: {batches} batches of {pour.interval:g} s, the fall and about "
                f"{settle:g} s of settling (at most {protocol.settle_time_max:g} s)")
    elif fill_method == "lattice":
        t_fill = (pos[:, 1].max() - scene.initial_fill_height) * protocol.fill_drag / g + settle
        note = (f"lattice drop: the fall at {g / protocol.fill_drag:.2g} m/s and about "
                f"{settle:g} s of settling")
    else:
        t_fill, note = 0.0, "a given packing: no fill"
    fill_steps = int(round(t_fill / s.dt))
    dis_steps = int(round(duration / s.dt))
    # while the pour inserts its batches, half the grains are in the silo on average
    fill_wall = scene.grains * (fill_steps - 0.5 * round(t_ramp / s.dt)) / rate
    dis_wall = scene.grains * dis_steps / rate
    return {"grains": scene.grains, "dt": s.dt, "substeps": s.substeps,
            "fill_steps": fill_steps,
            "discharge_steps": dis_steps, "rate": rate, "fill_wall": fill_wall,
            "discharge_wall": dis_wall, "wall": fill_wall + dis_wall,
            "threads": settings.threads, "fill_note": note}


def _species_codes(scene: Scene, seed: int, rng) -> np.ndarray:
    codes = np.zeros(scene.grains, np.int64)
    codes[rng.permutation(scene.grains)[:scene.n_hard]] = 1
    return codes


def _band_sites(scene: Scene, y0: float, depth: float, rng) -> np.ndarray:
    """(k, 3) centres of a jittered lattice (spacing 1.08 d) filling the band
    [y0, y0 + depth] over the width, in random order [m]: no two closer than d."""
    dmax = max(sp.diameter for sp in scene.species)
    W, gap = scene.silo.width, scene.silo.gap
    s = 1.08 * dmax
    cols = int((W - dmax) // s) + 1
    rows = max(1, int(depth // s) + 1)
    x0 = 0.5 * (W - (cols - 1) * s)
    jit = 0.45 * (s - dmax)
    row, col = np.divmod(np.arange(rows * cols), cols)
    x = x0 + col * s + rng.uniform(-jit, jit, row.size)
    y = y0 + row * s + rng.uniform(-jit, jit, row.size)
    zfree = max(0.0, 0.5 * (gap - dmax))
    z = 0.5 * gap + rng.uniform(-0.9, 0.9, row.size) * zfree
    return np.c_[x, y, z][rng.permutation(row.size)]


def _pour(scene, seed, settings, protocol, progress, pour: Pour) -> Packing:
    """The pour of :func:`fill` (see :class:`Pour`)."""
    t_wall = time.perf_counter()
    rng = np.random.default_rng(seed)
    n = scene.grains
    codes = _species_codes(scene, seed, rng)
    dmax = max(sp.diameter for sp in scene.species)
    top = pour.band_top(scene) + dmax
    park = np.c_[np.full(n, 0.5 * scene.silo.width), np.full(n, top),
                 np.full(n, 0.5 * scene.silo.gap)]
    s = System(scene, park, codes, settings=settings, closed=True, top=top,
               alive=np.zeros(n, bool), insert_speed=pour.speed)
    s.set_config(drag=pour.drag)
    per_batch = pour.rate * scene.silo.width * pour.interval   # grains per batch [-]
    batch_steps = max(1, int(round(pour.interval / s.dt)))
    inserted, k, idle = 0, 0, 0
    bar = _progress(progress, n, "pour", unit="grains")
    while inserted < n:
        due = min(n, int(round(per_batch * (k + 1)))) - inserted
        if due > 0:
            y0 = max(pour.height, (inserted + due) * scene.height_per_grain + pour.follow)
            sites = _band_sites(scene, y0, pour.depth, rng)
            a = s.alive
            if a.any():   # skip sites that touch a grain in the cell (or within 5 % of it)
                near = s.P.pos[a][s.P.pos[a, 1] > y0 - 2 * dmax]
                if len(near):
                    d2 = ((sites[:, None, :] - near[None, :, :]) ** 2).sum(-1)
                    sites = sites[d2.min(1) > (1.05 * dmax) ** 2]
            m = min(due, len(sites))
            if m > 0:
                ids = np.arange(inserted, inserted + m)
                s.P.pos[ids] = sites[:m]
                s.P.vel[ids] = (0.0, -pour.speed, 0.0)
                s.P.omg[ids] = 0.0
                s.P.alive[ids] = 1
                s.refresh()
                inserted += m
                idle = 0
                if bar is not None:
                    bar.update(m)
            else:
                idle += 1
                if idle >= pour.stall_batches:
                    if bar is not None:
                        bar.close()
                    raise SceneError(
                        f"pour: {inserted} of {n} grains inserted, then no free site in the "
                        f"band y = {y0:.3g}..{y0 + pour.depth:.3g} m for {idle} batches "
                        "(raise pour.height or pour.depth, or lower pour.rate)")
        k += 1
        if inserted < n:
            s.step(batch_steps)
    if bar is not None:
        bar.close()
    t_poured = s.t
    s.set_config(drag=pour.drag)
    settled = _settle(s, protocol, progress, t_poured)
    meta = {"method": "pour", **pour.to_dict(), "batches": k,
            "pour_time": t_poured, "wall_time": time.perf_counter() - t_wall}
    if settings.max_overlap is None:
        meta["overlap_guard"] = guard_text(s.guard)
    return Packing(s.P.pos.copy(), s.P.vel.copy(), s.P.omg.copy(), codes.copy(), seed,
                   scene.to_dict(), s.t, settled, meta)


def _settle(s: System, protocol: Protocol, progress: bool, t0: float) -> bool:
    """Run until the rms speed of the grains in the cell is below protocol.settle_speed
    (checked every 0.02 s from t0 + 0.1 s on; at most settle_time_max after t0)."""
    chunk = 0.02
    bar = _progress(progress, protocol.settle_time_max, "settling")
    settled = False
    a = s.alive
    while s.t - t0 < protocol.settle_time_max:
        s.run_for(chunk)
        v2 = np.mean(np.sum(s.P.vel[a] ** 2, 1))
        if bar is not None:
            bar.update(chunk)
            bar.set_postfix_str(f"v_rms {math.sqrt(v2):.2g} m/s (settled below "
                                f"{protocol.settle_speed:.2g})")
        if s.t - t0 > 0.1 and v2 < protocol.settle_speed ** 2:
            settled = True
            break
    if bar is not None:
        bar.close()
    return settled


def _compile_notice() -> None:
    from .engine import compile_notice
    compile_notice()


def _progress(enabled, total, desc, unit="s"):
    if not enabled:
        return None
    from tqdm import tqdm
    if unit != "s":
        return tqdm(total=total, desc=desc, unit=unit, leave=False,
                    bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} " + unit
                               + " [{elapsed}<{remaining}] {postfix}")
    return tqdm(total=total, desc=desc, unit="s", unit_scale=True, leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s "
                           "[{elapsed}<{remaining}] {postfix}")


def fill_height(system, slices: int = 10) -> float:
    """The paper's bed height [m]: the width is cut into ``slices`` vertical slices,
    the top (y + R) of the highest grain in each is taken (0 for an empty slice)
    and the slices are averaged. Only grains above the bottom (y > 0) count."""
    P, C = system.P, system.config
    a = (P.alive == 1) & (P.pos[:, 1] > 0)
    if not a.any():
        return 0.0
    k = np.clip((P.pos[a, 0] / C.width * slices).astype(int), 0, slices - 1)
    top = np.zeros(slices)
    np.maximum.at(top, k, P.pos[a, 1] + P.rad[a])
    return float(top.mean())


def lowered_bottom_force(system, lower: float = 0.1, steps: int = 50,
                         step_time: float = 0.004, settle: float = 0.1,
                         average: float = 0.05) -> float:
    """Bottom force [N] of a settled, closed column once its wall friction is mobilised.

    The bottom plate is lowered by ``lower`` grain diameters in ``steps`` steps of
    ``step_time`` [s] each (done by lifting every grain: the walls do not depend on y);
    the column settles for ``settle`` [s], then the force on the bottom is averaged
    over ``average`` [s]. The Janssen protocol of tests/test_dem_janssen.py and of the
    paper's Fig. 16 data (paper/dem_data/make_dem_data.py)."""
    s = system
    for _ in range(steps):
        s.P.pos[s.alive, 1] += lower * s.scene.diameter / steps
        s.refresh()
        s.run_for(step_time)
    s.run_for(settle)
    s.acc[:] = 0.0
    k = int(round(average / s.dt))
    s.step(k)
    return float(s.acc[K.A_BOTTOM] / (k * s.dt))
