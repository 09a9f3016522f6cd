"""The paper's silo experiment in the DEM: fill, settle, discharge with the
clog-clearing protocol, and the :class:`clogmodel.record.Record` of it.

SI units throughout: [m], [s], [kg], [Pa].

Protocol (Numerical Model section of the paper): the orifice opens at t = 0;
exits (centre below y = -d) are recorded with time, id and species and taken
out. Every ``check_interval`` (1 s) the exits of the last interval are counted;
if there were none, the clog is recorded with its arch (see
:mod:`dem_reference.arch`) and cleared: grains within ``flush_remove_radius``
(5 mm) of the orifice centre are removed, and grains within ``flush_radius``
of it are dragged upwards by an air stream (``flush_speed``, ``flush_rate``) for
``flush_duration`` (0.1 s), an air flush. Stops that end by themselves are recorded as "released" with the
arch seen ``arch_probe`` after the last exit. The grain count is conserved:
in silo + exited + removed by flushes = N (``meta["removed"]``).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel.clogs import BLOCKED, FLUSHED, RELEASED, STOP_THRESHOLD
from clogmodel.record import Record, make_clogs_frame
from clogmodel.scene import Scene, SceneError, check_value, scene_from_dict

from . import kernels as K
from .arch import find_arch, hard_near
from .system import DEMSettings, DEMSettingsError, System

__all__ = ["Protocol", "Packing", "fill", "discharge", "simulate", "fill_height",
           "PACKING_FORMAT"]

ENGINE = "dem_reference"
PACKING_FORMAT = "dem_reference-packing/1"


@dataclass(frozen=True)
class Protocol:
    """Discharge protocol and sampling (SI units).

    check_interval: exits are counted every this long; none means a clog [s].
    flush_remove_radius: grains this close to the orifice centre are removed [m].
    flush_radius: grains this close to the orifice centre are flushed upwards [m];
        None: 5 d (the half circle of ``hard_near``).
    flush_speed: upward speed of the air stream of the flush [m/s].
    flush_rate: drag rate of the air on a grain [1/s]: a grain within flush_radius
        gets the force m flush_rate (flush_speed - v_y), at most m flush_rate
        flush_speed when held (default 1000/s x 0.2 m/s = 20 g) and never
        faster than the air, so a flush lifts a blocked arch against the column
        above without throwing a small fill around. The paper gives no magnitude:
        "moved upwards within 0.1 s"; 0.2 m/s x 0.1 s = 2 cm.
    flush_duration: length of the flush [s].
    arch_probe: a stop this long gets its arch recorded (for stops that end by
        themselves before a check) [s].
    sample_interval: the fill series is sampled this often [s].
    stop_threshold: the analysis threshold stored in the record [s].
    bar_length: length of the pressure bar centred on the orifice [m].
    settle_speed: the fill is settled when the rms grain speed is below this [m/s].
    settle_time_max: give up settling after this long [s] (meta says so).
    fill_drag: linear drag on the grains while they are poured [1/s]: terminal speed
        g / fill_drag, so that the soft grains are not crushed by the falling column
        (the settled packing is static, so it does not depend on the drag).
    """
    check_interval: float = 1.0
    flush_remove_radius: float = 5e-3
    flush_radius: float | None = None
    flush_speed: float = 0.2
    flush_rate: float = 1000.0
    flush_duration: float = 0.1
    arch_probe: float = 0.5
    sample_interval: float = 0.05
    stop_threshold: float = STOP_THRESHOLD
    bar_length: float = 0.04
    settle_speed: float = 5e-3
    settle_time_max: float = 5.0
    fill_drag: float = 40.0

    def __post_init__(self):
        p = "protocol"
        check_value(f"{p}.check_interval", self.check_interval, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.flush_remove_radius", self.flush_remove_radius, 0, 1, unit="m")
        if self.flush_radius is not None:
            check_value(f"{p}.flush_radius", self.flush_radius, 0, 1, unit="m")
        check_value(f"{p}.flush_speed", self.flush_speed, 0, 100, unit="m/s")
        check_value(f"{p}.flush_rate", self.flush_rate, 0, 1e5, unit="1/s")
        check_value(f"{p}.flush_duration", self.flush_duration, 0, 1e3, unit="s")
        check_value(f"{p}.arch_probe", self.arch_probe, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.sample_interval", self.sample_interval, 0, 10, lo_open=True, unit="s")
        check_value(f"{p}.stop_threshold", self.stop_threshold, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.bar_length", self.bar_length, 0, 100, lo_open=True, unit="m")
        check_value(f"{p}.settle_speed", self.settle_speed, 0, 10, lo_open=True, unit="m/s")
        check_value(f"{p}.settle_time_max", self.settle_time_max, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.fill_drag", self.fill_drag, 0, 1e4, unit="1/s")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class Packing:
    """A settled fill: centres ``pos`` (N, 3) [m], ``vel`` [m/s], ``omega`` [rad/s],
    ``species`` codes (N,), the ``seed`` and ``scene`` (dict) it was made from, and
    how settling went (``settle_time`` [s], ``settled``). The tangential springs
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

    def save(self, path) -> Path:
        """Write an .npz file (reusable with :meth:`load`)."""
        import json
        path = Path(path)
        np.savez_compressed(path, pos=self.pos, vel=self.vel, omega=self.omega,
                            species=self.species, seed=self.seed,
                            scene=json.dumps(self.scene), settle_time=self.settle_time,
                            settled=self.settled, format=PACKING_FORMAT)
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path) -> "Packing":
        import json
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise SceneError(f"packing = {str(path)!r}: cannot read ({e})") from None
        if str(z.get("format", "")) != PACKING_FORMAT:
            raise SceneError(f"packing = {str(path)!r}: not a {PACKING_FORMAT} file")
        return cls(z["pos"], z["vel"], z["omega"], z["species"].astype(np.int64),
                   int(z["seed"]), json.loads(str(z["scene"])), float(z["settle_time"]),
                   bool(z["settled"]))

    def check(self, scene: Scene) -> None:
        """Refuse a packing made for another grain count or geometry."""
        other = scene_from_dict(self.scene)
        if len(self.pos) != scene.grains:
            raise SceneError(f"packing: {len(self.pos)} grains, the scene has fill.grains = "
                             f"{scene.grains}")
        for f in ("width", "gap"):
            if getattr(other.silo, f) != getattr(scene.silo, f):
                raise SceneError(f"packing: silo.{f} = {getattr(other.silo, f)!r}, the scene "
                                 f"has {getattr(scene.silo, f)!r}")
        if [s.diameter for s in other.species] != [s.diameter for s in scene.species]:
            raise SceneError("packing: made for other grain diameters")


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SceneError(f"seed = {seed!r}: must be a non-negative integer")
    return int(seed)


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
         protocol: Protocol = Protocol(), progress: bool = False) -> Packing:
    """Pour scene.grains grains (species by x_hf, from ``seed``) into the silo with
    the orifice closed and let them settle until the rms speed is below
    protocol.settle_speed [m/s] (at most settle_time_max [s])."""
    seed = _check_seed(seed)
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


def _progress(enabled, total, desc):
    if not enabled:
        return None
    from tqdm import tqdm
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


def discharge(scene: Scene, seed: int = 0, duration: float = 10.0, *,
              packing: Packing | None = None, settings: DEMSettings = DEMSettings(),
              protocol: Protocol = Protocol(), progress: bool = False,
              snapshot_every: float = 0.0, snapshot_dir=None,
              snapshot_formats=("npz",), checkpoint=None,
              checkpoint_every: float = 0.0) -> Record:
    """Fill (or take ``packing``), open the orifice and discharge for ``duration``
    [s] of simulated time or until the silo is empty; returns the Record. Its
    ``end_reason`` is "empty", "time_limit", or "stalled": a check window without exits
    while no grain is left within the flush radius of the orifice (what is left lies in
    the dead zones of the flat bottom, out of reach of flow and flush).

    snapshot_every: write a particle snapshot every this many simulated seconds [s]
    (0: none) into ``snapshot_dir`` in ``snapshot_formats`` ("npz", "vtk", "dump"; see
    :mod:`dem_reference.snapshots`), the first at the opening of the orifice.
    checkpoint: a file path; every ``checkpoint_every`` simulated seconds [s] the whole
    state of the run (grains, contact history, exits, clogs so far, counters, clock)
    is written there atomically, and if the file exists when the call starts the run
    continues from it. The record is then bit-identical to an uninterrupted run.

    seed: seeds the fill (ignored with a packing: the packing's seed is recorded).
    Raises :class:`~dem_reference.system.DEMError` if the run goes unphysical."""
    t_wall = time.perf_counter()
    seed = _check_seed(seed)
    duration = check_value("duration", duration, 0, 1e6, lo_open=True, unit="s")
    if packing is None:
        packing = fill(scene, seed, settings, protocol, progress)
    else:
        packing.check(scene)
        seed = packing.seed
    sp = scene.species
    names = [x.name for x in sp]
    n = scene.grains
    top = max(scene.silo.height, packing.pos[:, 1].max() + scene.diameter)
    s = System(scene, packing.pos, packing.species, vel=packing.vel, omega=packing.omega,
               settings=settings, closed=False, top=top, bar_length=protocol.bar_length)
    flush_radius = protocol.flush_radius if protocol.flush_radius is not None else 5 * s.d
    s.set_config(flush_radius=flush_radius)
    s.refresh()
    xc = 0.5 * scene.silo.width
    gap = scene.silo.gap
    removed = 0
    clog_rows = []          # (start, duration, ints[10], arch[6], fill_h, pressure)
    series = []
    last_exit = 0.0
    n_seen = 0
    probe = None            # arch recorded during the current stop
    next_check = protocol.check_interval
    window_start_exits = 0
    flush_end = -1.0
    chunk = protocol.sample_interval
    p_last = 0.0
    end_reason = "time_limit"
    bar = _progress(progress, duration, "discharge")

    def left():
        return int(s.P.alive.sum())

    def clog_row(start, dur, ended, arch, t_h, press, n_out):
        ints = np.array([n_out, ended, arch.size,
                         int(s.P.spc[arch.completing]) if arch.completing >= 0 else -1,
                         arch.hard, arch.hard_lateral, arch.shell_hard, len(arch.shell),
                         hard_near(s), left()], np.int64)
        return (start, dur, ints, arch.site_codes(), t_h, press)

    series.append((0.0, left(), fill_height(s), 0.0))
    next_snap = 0.0 if snapshot_every > 0 and snapshot_dir is not None else math.inf
    box = ((0.0, scene.silo.width), (-0.1, top), (0.0, gap))

    def snapshot():
        from .snapshots import write_snapshot
        P = s.P
        a = np.flatnonzero(P.alive == 1)
        step = int(round(s.t / s.dt))
        write_snapshot(snapshot_dir, step, {
            "t": s.t, "id": a, "species": P.spc[a].astype(np.int8), "x": P.pos[a].copy(),
            "v": P.vel[a].copy(), "radius": P.rad[a].copy(), "f": P.frc[a].copy()},
            box, formats=snapshot_formats)
    total_steps = max(1, int(round(duration / s.dt)))
    chunk_steps = max(1, int(round(chunk / s.dt)))
    steps_done = 0
    next_ckpt = checkpoint_every if checkpoint is not None and checkpoint_every > 0 else math.inf
    ovl = [*s.max_overlap(), 0.0]  # largest overlap / d so far, its height [m], time [s]
    loop_keys = ("removed", "clog_rows", "series", "last_exit", "n_seen", "probe",
                 "next_check", "window_start_exits", "flush_end", "p_last", "end_reason",
                 "steps_done", "next_snap", "next_ckpt", "ovl")
    if checkpoint is not None and Path(checkpoint).exists():
        loop = _load_checkpoint(checkpoint, s)
        loop.setdefault("ovl", [*s.max_overlap(), s.t])  # checkpoints from before it
        (removed, clog_rows, series, last_exit, n_seen, probe, next_check,
         window_start_exits, flush_end, p_last, end_reason, steps_done, next_snap,
         next_ckpt, ovl) = (loop[k] for k in loop_keys)
        if bar is not None:
            bar.update(s.t)
    elif next_snap == 0.0:
        snapshot()  # the packing as the orifice opens
        next_snap = snapshot_every
    t_chunk = time.perf_counter()
    while steps_done < total_steps:
        k = min(chunk_steps, total_steps - steps_done)
        s.acc[:] = 0.0
        t0 = s.t
        s.step(k)
        steps_done += k
        el = s.t - t0
        p_last = s.acc[K.A_BAR] / el / (protocol.bar_length * gap) if el > 0 else 0.0
        ne = s.n_exits
        if ne > n_seen:
            t_first_new = s.ex_t[n_seen]
            if probe is not None:      # a stop ended by itself
                st, arch, h, pr, nout = probe
                clog_rows.append(clog_row(st, t_first_new - st, RELEASED, arch, h, pr, nout))
                probe = None
            last_exit = s.ex_t[ne - 1]
            n_seen = ne
        if flush_end >= 0 and s.t >= flush_end - 1e-12:
            s.set_config(flush_rate=0.0)
            flush_end = -1.0
        series.append((s.t, left(), fill_height(s), p_last))
        mo, my = s.max_overlap()
        if mo > ovl[0]:
            ovl = [mo, my, s.t]
        if s.t >= next_snap - 0.5 * s.dt:
            snapshot()
            next_snap += snapshot_every
        if left() == 0:
            end_reason = "empty"
            break
        if probe is None and flush_end < 0 and s.t - last_exit >= protocol.arch_probe:
            probe = (last_exit, find_arch(s), fill_height(s), p_last, n_seen)
        if s.t >= next_check - 0.5 * s.dt:
            if ne == window_start_exits and flush_end < 0:
                P = s.P
                r2 = (P.pos[:, 0] - xc) ** 2 + P.pos[:, 1] ** 2
                if not np.any((P.alive == 1) & (r2 < flush_radius ** 2)):
                    # what is left lies beside the orifice, out of reach of the flush
                    # (the dead zones of a flat bottom): nothing can leave any more
                    end_reason = "stalled"
                    break
                arch = find_arch(s)
                clog_rows.append(clog_row(last_exit, s.t - last_exit, FLUSHED, arch,
                                          fill_height(s), p_last, n_seen))
                probe = None
                # clear: remove grains near the orifice centre, flush the rest upwards
                gone = np.flatnonzero((P.alive == 1)
                                      & (r2 < protocol.flush_remove_radius ** 2))
                removed += len(gone)
                if len(gone):
                    s.remove(gone)
                if protocol.flush_duration > 0 and protocol.flush_rate > 0:
                    s.set_config(flush_rate=protocol.flush_rate,
                                 flush_speed=protocol.flush_speed)
                    flush_end = s.t + protocol.flush_duration
                # the stop is over for the record; the next stop starts now
                last_exit = s.t
            window_start_exits = ne
            next_check += protocol.check_interval
        if bar is not None:
            bar.update(el)
            now = time.perf_counter()
            rate = left() * k / max(now - t_chunk, 1e-9)
            t_chunk = now
            bar.set_postfix_str(f"out {ne}, clogs {len(clog_rows)}, {rate:.2g} grain-steps/s")
        if s.t >= next_ckpt - 0.5 * s.dt:
            next_ckpt += checkpoint_every
            _save_checkpoint(checkpoint, s, {k: v for k, v in locals().items() if k in loop_keys})
    if bar is not None:
        bar.close()
    # a stop in progress at the end
    if end_reason not in ("empty", "stalled") and s.t - last_exit >= protocol.stop_threshold:
        arch = probe[1] if probe is not None else find_arch(s)
        clog_rows.append(clog_row(last_exit, s.t - last_exit, BLOCKED, arch, fill_height(s),
                                  p_last, n_seen))
    ne = s.n_exits
    assert left() + ne + removed == n, "grain count not conserved"
    codes = s.P.spc[s.ex_id[:ne]]
    exits = pd.DataFrame({
        "t": s.ex_t[:ne].copy(), "grain": s.ex_id[:ne].astype(np.int64),
        "species": pd.Categorical.from_codes(codes.astype(np.int8), names),
        "hard_near": s.ex_near[:ne].astype(np.int16), "v_exit": s.ex_vy[:ne].copy()})
    if clog_rows:
        start = np.array([r[0] for r in clog_rows])
        dur = np.array([r[1] for r in clog_rows])
        ints = np.array([r[2] for r in clog_rows], np.int64)
        arch = np.array([r[3] for r in clog_rows], np.int8)
        fh = np.array([r[4] for r in clog_rows])
        pr = np.array([r[5] for r in clog_rows])
    else:
        start = dur = fh = pr = np.zeros(0)
        ints = np.zeros((0, 10), np.int64)
        arch = np.zeros((0, 6), np.int8)
    clogs = make_clogs_frame(start, dur, ints, arch, fh, pr, names)
    ser = np.array(series)
    series_df = pd.DataFrame({"t": ser[:, 0], "grains_left": ser[:, 1].astype(np.int64),
                              "fill_height": ser[:, 2], "pressure": ser[:, 3]})
    meta = {
        "engine": ENGINE, "version": _version(), "seed": seed,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "scene": scene.to_dict(),
        "params": {"analysis": {"stop_threshold": protocol.stop_threshold},
                   "dem": dict(settings.to_dict(), dt=s.dt, skin=s.config.skin),
                   "protocol": dict(protocol.to_dict(), flush_radius=flush_radius)},
        "n_grains": n, "n_out": ne, "n_clogs": len(clog_rows), "t_end": s.t,
        "end_reason": end_reason, "wall_time": time.perf_counter() - t_wall,
        "removed": removed, "grains_left": left(),
        "settle_time": packing.settle_time, "settled": packing.settled,
        "completing": "species of the arch grain that last moved faster than "
                      "dem.v_moving; -1 (none) when no arch was found",
        "rebuilds": int(s.counters[K.C_REBUILDS]),
        "y_exit": float(s.config.y_exit),
        "max_overlap": float(ovl[0]), "max_overlap_y": float(ovl[1]),
        "max_overlap_t": float(ovl[2]),
        "max_overlap_note": "largest grain-grain or grain-wall overlap / contact diameter, "
                            "sampled at the opening and every protocol.sample_interval",
    }
    return Record(exits, clogs, series_df, meta)


def _save_checkpoint(path, system, loop: dict) -> None:
    """The System's state and the protocol's loop state in one npz, written to a
    temporary file, flushed and renamed: a kill at any moment leaves the previous
    checkpoint or the new one, never half of one."""
    import os
    import pickle
    path = Path(path)
    st = system.state()
    st["loop"] = np.frombuffer(pickle.dumps(loop), np.uint8)
    st["format"] = np.array(CHECKPOINT_FORMAT)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **st)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _load_checkpoint(path, system) -> dict:
    import pickle
    with np.load(path, allow_pickle=False) as z:
        st = {k: z[k] for k in z.files}
    if str(st.get("format", "")) != CHECKPOINT_FORMAT:
        raise SceneError(f"checkpoint {str(path)!r}: not a {CHECKPOINT_FORMAT} file")
    system.restore(st)
    return pickle.loads(st["loop"].tobytes())


CHECKPOINT_FORMAT = "dem_reference-checkpoint/2"   # 2: half neighbour list


def simulate(scene: Scene | None = None, seed: int = 0, duration: float = 10.0, **kw) -> Record:
    """Fill and discharge ``scene`` (default: the paper's) for ``duration`` [s]."""
    return discharge(scene or Scene(), seed, duration, **kw)


def _version() -> str:
    try:
        from clogmodel import __version__
        return __version__
    except Exception:   # pragma: no cover
        return "unknown"
