"""The paper's silo experiment in the DEM: the discharge with the clog-clearing
protocol, resumable from checkpoints, and the :class:`clogmodel.record.Record` of it
(the fill and the settled :class:`Packing`: :mod:`dem_reference.fill`; the
:class:`Protocol`: :mod:`dem_reference.protocol`; both re-exported here).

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
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel.clogs import BLOCKED, FLUSHED, RELEASED
from clogmodel.record import CLOG_COLUMNS, Record, make_clogs_frame
from clogmodel.scene import Scene, SceneError, check_value, scene_from_stored
from clogmodel.seeds import check_seed

from . import kernels as K
from .arch import MAX_SITES, ArchInfo, find_arch, hard_near
from .fill import (FILL_METHODS, PACKING_FORMAT, Packing, Pour,  # noqa: F401  (re-exported)
                   _compile_notice, _progress, estimate_cost, fill, fill_height,
                   insertion_positions, lowered_bottom_force)
from .protocol import Protocol
from .system import DEMSettings, System, guard_text

__all__ = ["Protocol", "Pour", "Packing", "fill", "FILL_METHODS", "discharge", "simulate", "fill_height",
           "Discharge", "DischargeState", "DischargeInterrupted", "ClogRow", "Probe",
           "clogs_frame", "lowered_bottom_force", "insertion_positions", "time_text",
           "PACKING_FORMAT", "estimate_cost",
           "CHECKPOINT_FORMAT"]

ENGINE = "dem_reference"

CHECKPOINT_FORMAT = "dem_reference-checkpoint/3"   # 3: an explicit DischargeState, no pickle

# make_clogs_frame's integer columns, in its order (its docstring): ClogRow fields
CLOG_INTS = ("n_out", "ended", "arch_size", "completing", "arch_hard", "arch_hard_lateral",
             "shell_hard", "shell_size", "hard_near", "grains_left")
assert set(CLOG_INTS) - {"grains_left"} <= set(CLOG_COLUMNS)


class DischargeInterrupted(Exception):
    """A discharge stopped on request (:meth:`Discharge.request_stop`, e.g. Ctrl-C) at the
    end of a chunk: ``t`` the time reached [s]; ``checkpoint_t`` the time of the last
    checkpoint written [s] (nan: none), ``checkpoint`` its path (None: no checkpoints)."""

    def __init__(self, t, checkpoint_t, checkpoint):
        super().__init__(f"interrupted at t = {t:.4g} s")
        self.t = t
        self.checkpoint_t = checkpoint_t
        self.checkpoint = checkpoint


@dataclass
class ClogRow:
    """One stop of the flow, by the record's column names
    (:data:`clogmodel.record.CLOG_COLUMNS`): times [s], fill height [m], pressure
    [Pa]; ``arch`` the species code by site (int8[6], -1 empty), ``ended`` a code of
    :mod:`clogmodel.clogs`, ``completing`` a species code (-1 none)."""
    start: float
    duration: float
    ended: int
    n_out: int
    completing: int
    arch_size: int
    arch_hard: int
    arch_hard_lateral: int
    shell_hard: int
    shell_size: int
    hard_near: int
    grains_left: int
    arch: np.ndarray
    fill_height: float
    pressure: float


@dataclass
class Probe:
    """The arch seen ``Protocol.arch_probe`` after the last exit of a stop in progress:
    the stop's start [s], the arch, the fill height [m] and bar pressure [Pa] then, and
    the exits so far."""
    start: float
    arch: ArchInfo
    fill_height: float
    pressure: float
    n_out: int


def time_text(t: float) -> str:
    """A simulated time [s] for messages: 4 decimals, trailing zeros dropped (a
    checkpoint due at 0.05 s taken at 0.049986 s reads "0.05")."""
    return f"{t:.4f}".rstrip("0").rstrip(".") or "0"


def _event_step(k, every: float, dt: float) -> int:
    """The step nearest to the k-th event of a series every ``every`` [s] (k every)."""
    return int(round(k * every / dt)) if every > 0 else 2 ** 62


@dataclass
class DischargeState:
    """Everything of a :class:`Discharge` besides its System that decides the rest of the
    run: the protocol's clock and counters, the stops and the series recorded so far
    (SI units). Saved beside the System's state in one checkpoint (:meth:`save`), read
    back by :meth:`load`; the format is :data:`CHECKPOINT_FORMAT`.

    steps_done: steps since the orifice opened; in_chunk: a chunk of
    ``Protocol.sample_interval`` is half done (a checkpoint or snapshot fell inside it);
    next_snap, next_ckpt: index k of the next snapshot / checkpoint, due at the step
    nearest to k times its interval; next_check [s]: time of the next clog check;
    window_start_exits: exits when the check window began; last_exit [s]: the last exit
    (or the end of the last clearing); flush_end [s]: end of the air flush in progress
    (-1: none); p_last [Pa]: bar pressure of the last chunk; ovl: (largest overlap / d,
    its height [m], its time [s]); wall_time [s]: wall time of the segments of the run
    before this one (all of them, in a saved state)."""
    next_check: float
    steps_done: int = 0
    in_chunk: bool = False
    removed: int = 0
    last_exit: float = 0.0
    n_seen: int = 0
    window_start_exits: int = 0
    flush_end: float = -1.0
    p_last: float = 0.0
    end_reason: str = "time_limit"
    next_snap: int = 0
    next_ckpt: int = 1
    ovl: tuple = (0.0, math.nan, 0.0)
    wall_time: float = 0.0
    probe: Probe | None = None
    clogs: list = field(default_factory=list)      # ClogRow
    series: list = field(default_factory=list)     # (t [s], grains left, fill height [m], p [Pa])

    _SCALARS = ("next_check", "steps_done", "in_chunk", "removed", "last_exit", "n_seen",
                "window_start_exits", "flush_end", "p_last", "end_reason", "next_snap",
                "next_ckpt", "wall_time")

    def to_arrays(self) -> dict:
        """The state as named numpy arrays (prefix ``ds_``), exactly."""
        out = {f"ds_{k}": np.asarray(getattr(self, k)) for k in self._SCALARS}
        out["ds_ovl"] = np.asarray(self.ovl, np.float64)
        out["ds_series"] = np.asarray(self.series, np.float64).reshape(-1, 4)
        c = self.clogs
        out["ds_clog_start"] = np.array([r.start for r in c], np.float64)
        out["ds_clog_duration"] = np.array([r.duration for r in c], np.float64)
        out["ds_clog_ints"] = np.array([[getattr(r, k) for k in CLOG_INTS] for r in c],
                                       np.int64).reshape(-1, len(CLOG_INTS))
        out["ds_clog_int_names"] = np.array(CLOG_INTS)
        out["ds_clog_arch"] = np.array([r.arch for r in c], np.int8).reshape(-1, MAX_SITES)
        out["ds_clog_fill_height"] = np.array([r.fill_height for r in c], np.float64)
        out["ds_clog_pressure"] = np.array([r.pressure for r in c], np.float64)
        p = self.probe
        out["ds_has_probe"] = np.asarray(p is not None)
        if p is not None:
            a = p.arch
            out.update(ds_probe_start=np.float64(p.start),
                       ds_probe_fill_height=np.float64(p.fill_height),
                       ds_probe_pressure=np.float64(p.pressure),
                       ds_probe_n_out=np.int64(p.n_out),
                       ds_probe_sites=np.array(a.sites, np.int64),
                       ds_probe_codes=np.array(a.codes, np.int64),
                       ds_probe_shell=np.array(a.shell, np.int64),
                       ds_probe_shell_codes=np.array(a.shell_codes, np.int64),
                       ds_probe_completing=np.int64(a.completing),
                       ds_probe_hard_code=np.int64(a.hard_code))
        return out

    @classmethod
    def from_arrays(cls, z) -> "DischargeState":
        """The inverse of :meth:`to_arrays` (KeyError if an array is missing)."""
        types = {f.name: f.type for f in dataclasses.fields(cls)}
        kw = {}
        for k in cls._SCALARS:
            v = z[f"ds_{k}"][()]
            t = types[k]
            kw[k] = (bool(v) if t == "bool" else int(v) if t == "int" else
                     str(v) if t == "str" else float(v))
        kw["ovl"] = tuple(float(x) for x in z["ds_ovl"])
        kw["series"] = [tuple(float(x) for x in row) for row in z["ds_series"]]
        if list(z["ds_clog_int_names"]) != list(CLOG_INTS):
            raise KeyError("ds_clog_int_names")
        ints = z["ds_clog_ints"]
        kw["clogs"] = [ClogRow(start=float(z["ds_clog_start"][r]),
                               duration=float(z["ds_clog_duration"][r]),
                               arch=z["ds_clog_arch"][r].copy(),
                               fill_height=float(z["ds_clog_fill_height"][r]),
                               pressure=float(z["ds_clog_pressure"][r]),
                               **{k: int(ints[r, c]) for c, k in enumerate(CLOG_INTS)})
                       for r in range(len(ints))]
        if bool(z["ds_has_probe"]):
            arch = ArchInfo([int(x) for x in z["ds_probe_sites"]],
                            [int(x) for x in z["ds_probe_codes"]],
                            [int(x) for x in z["ds_probe_shell"]],
                            [int(x) for x in z["ds_probe_shell_codes"]],
                            int(z["ds_probe_completing"]), int(z["ds_probe_hard_code"]))
            kw["probe"] = Probe(float(z["ds_probe_start"]), arch,
                                float(z["ds_probe_fill_height"]),
                                float(z["ds_probe_pressure"]), int(z["ds_probe_n_out"]))
        return cls(**kw)

    def save(self, path, system_state: dict, fingerprint: str) -> None:
        """Write this state, the System's (:meth:`System.state`) and the run's
        ``fingerprint`` (the scene and seed, JSON) to ``path`` as one npz: to a temporary
        file beside it, flushed, synced and renamed, so that a kill at any moment leaves
        the previous checkpoint or the new one. The temporary file is removed if the
        write fails (OSError, e.g. a full disk: raised, the previous checkpoint kept)."""
        path = Path(path)
        arrays = dict(system_state, **self.to_arrays())
        arrays["format"] = np.array(CHECKPOINT_FORMAT)
        arrays["fingerprint"] = np.array(fingerprint)
        tmp = path.with_name(f".{path.name}.tmp")
        try:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()

    @classmethod
    def load(cls, path, fingerprint: str) -> tuple["DischargeState", dict]:
        """(the state, the System's state) of the checkpoint at ``path``. A file that is
        not a readable checkpoint of this format, or of another run (fingerprint), is
        refused with a one-line SceneError naming it."""
        where = f"checkpoint {str(path)!r}"
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as e:   # truncated, not a zip, not npz: zipfile/OSError/ValueError
            raise SceneError(f"{where}: unreadable, truncated or not a checkpoint "
                             f"({type(e).__name__}: {e})") from None
        fmt = str(arrays.get("format", ""))
        if fmt != CHECKPOINT_FORMAT:
            what = (f"format {fmt!r} of another version" if fmt.startswith("dem_reference-")
                    else "not a DEM checkpoint")
            raise SceneError(f"{where}: {what}; this version reads {CHECKPOINT_FORMAT!r} "
                             "only (start the run over)")
        if not _same_run(str(arrays.get("fingerprint", "")), fingerprint):
            raise SceneError(f"{where}: written by a run of another scene or seed")
        try:
            state = cls.from_arrays(arrays)
        except (KeyError, ValueError, IndexError) as e:
            raise SceneError(f"{where}: incomplete or damaged ({e})") from None
        return state, arrays


def _same_run(stored: str, fingerprint: str) -> bool:
    """Whether a checkpoint's fingerprint (JSON of the scene and seed) is this run's: the
    same seed and the same scene, also when the scene was written in an older layout
    (one without the relaxing law's fields: scene_from_stored)."""
    if stored == fingerprint:
        return True
    try:
        a, b = json.loads(stored), json.loads(fingerprint)
        return (a.get("seed") == b.get("seed")
                and scene_from_stored(a["scene"]) == scene_from_stored(b["scene"]))
    except (ValueError, KeyError, TypeError, SceneError):
        return False


class Discharge:
    """The paper's discharge protocol on a settled packing: open the orifice, advance in
    chunks of ``protocol.sample_interval`` [s], record exits, stops and the fill series,
    clear clogs every ``check_interval``, and return the Record (:meth:`run`).

    The loop state is a :class:`DischargeState` (``self.state``); with ``checkpoint`` (a
    path) it is saved with the System every ``checkpoint_every`` [s] on the step nearest
    to each multiple (0: only when stopped by :meth:`request_stop`), and if the file
    exists the run continues from it, bit-identical to an uninterrupted run. A failed
    checkpoint write (a full disk) is reported once through ``warn`` and the run goes
    on, the last good checkpoint kept. Snapshots every ``snapshot_every`` [s] (0: none)
    land on the step nearest to each multiple too, the first at the opening.
    ``wall_offset`` [s]: wall time spent before (the fill), counted in the record's
    wall_time unless a checkpoint is loaded (its state counts every segment)."""

    def __init__(self, scene: Scene, packing: Packing, duration: float, *,
                 settings: DEMSettings = DEMSettings(), protocol: Protocol = Protocol(),
                 progress: bool = False, snapshot_every: float = 0.0, snapshot_dir=None,
                 snapshot_formats=("npz",), checkpoint=None, checkpoint_every: float = 0.0,
                 warn=None, wall_offset: float = 0.0):
        self._t_start = time.perf_counter()
        self.duration = check_value("duration", duration, 0, 1e6, lo_open=True, unit="s")
        snapshot_every = check_value("snapshot_every", snapshot_every, 0, 1e6, unit="s")
        checkpoint_every = check_value("checkpoint_every", checkpoint_every, 0, 1e6, unit="s")
        packing.check(scene)
        self.scene, self.packing, self.protocol, self.settings = scene, packing, protocol, settings
        self._progress = progress
        _compile_notice()      # the first System compiles the kernels: say so first
        top = max(scene.silo.height, packing.pos[:, 1].max() + scene.diameter)
        s = System(scene, packing.pos, packing.species, vel=packing.vel, omega=packing.omega,
                   settings=settings, closed=False, top=top, bar_length=protocol.bar_length)
        self.flush_radius = (protocol.flush_radius if protocol.flush_radius is not None
                             else 5 * s.d)
        s.set_config(flush_radius=self.flush_radius)
        s.refresh()
        self.system = s
        self.box = ((0.0, scene.silo.width), (-0.1, top), (0.0, scene.silo.gap))
        self.snapshot_every = snapshot_every if snapshot_dir is not None else 0.0
        self.snapshot_dir, self.snapshot_formats = snapshot_dir, snapshot_formats
        self.checkpoint = Path(checkpoint) if checkpoint is not None else None
        self.checkpoint_every = checkpoint_every if checkpoint is not None else 0.0
        for name, every in (("snapshot_every", self.snapshot_every),
                            ("checkpoint_every", self.checkpoint_every)):
            if 0 < every < s.dt:
                raise SceneError(f"{name} = {every!r}: shorter than the time step "
                                 f"{s.dt:.4g} s")
        self.total_steps = max(1, int(round(self.duration / s.dt)))
        self.chunk_steps = max(1, int(round(protocol.sample_interval / s.dt)))
        self.warn = warn if warn is not None else (
            lambda msg: print(f"dem_reference: warning: {msg}", file=sys.stderr))
        self._warned = False
        self._stop = False
        self.fingerprint = json.dumps({"scene": scene.to_dict(), "seed": packing.seed},
                                      sort_keys=True)
        self.resumed = self.checkpoint is not None and self.checkpoint.exists()
        self.checkpoint_t = math.nan      # time of the last checkpoint written or read [s]
        if self.resumed:
            self.state, arrays = DischargeState.load(self.checkpoint, self.fingerprint)
            try:
                s.restore(arrays)
            except SceneError as e:
                raise SceneError(f"checkpoint {str(self.checkpoint)!r}: {e}") from None
            self.checkpoint_t = s.t
            if self.state.steps_done > self.total_steps:
                raise SceneError(f"duration = {self.duration!r}: the checkpoint is at "
                                 f"t = {s.t:.6g} s already")
            self._wall_base = self.state.wall_time
        else:
            self.state = DischargeState(next_check=protocol.check_interval,
                                        series=[(0.0, self.left(), fill_height(s), 0.0)],
                                        ovl=(*s.max_overlap(), 0.0))
            self._wall_base = float(wall_offset)

    # -- small pieces ------------------------------------------------------------------
    def left(self) -> int:
        """Grains in the silo."""
        return int(self.system.P.alive.sum())

    def request_stop(self) -> None:
        """Stop at the end of the current chunk (after a checkpoint, if checkpointing):
        :meth:`run` raises :class:`DischargeInterrupted`. Safe from a signal handler."""
        self._stop = True

    def wall_time(self) -> float:
        """Wall time of the run so far, every segment counted [s]."""
        return self._wall_base + time.perf_counter() - self._t_start

    def _clog_row(self, start, duration, ended, arch: ArchInfo, fill_h, pressure, n_out):
        s = self.system
        return ClogRow(start=start, duration=duration, ended=ended, n_out=n_out,
                       completing=int(s.P.spc[arch.completing]) if arch.completing >= 0 else -1,
                       arch_size=arch.size, arch_hard=arch.hard,
                       arch_hard_lateral=arch.hard_lateral, shell_hard=arch.shell_hard,
                       shell_size=len(arch.shell), hard_near=hard_near(s),
                       grains_left=self.left(), arch=arch.site_codes(), fill_height=fill_h,
                       pressure=pressure)

    def snapshot(self) -> None:
        """Write the grains in the silo now into ``snapshot_dir``."""
        from .snapshots import write_snapshot
        s = self.system
        P = s.P
        a = np.flatnonzero(P.alive == 1)
        write_snapshot(self.snapshot_dir, int(round(s.t / s.dt)), {
            "t": s.t, "id": a, "species": P.spc[a].astype(np.int8), "x": P.pos[a].copy(),
            "v": P.vel[a].copy(), "radius": P.rad[a].copy(), "f": (P.frc + P.sfrc)[a]},
            self.box, formats=self.snapshot_formats)

    def save_checkpoint(self) -> bool:
        """Write the checkpoint now; on an OSError (a full disk, ...) warn once, keep the
        last good checkpoint and go on. Returns whether it was written."""
        st = self.state
        st.wall_time = self.wall_time()
        try:
            st.save(self.checkpoint, self.system.state(), self.fingerprint)
        except OSError as e:
            if not self._warned:
                self._warned = True
                last = (f"the one of t = {time_text(self.checkpoint_t)} s kept" if
                        math.isfinite(self.checkpoint_t) else "none written yet")
                self.warn(f"checkpoint {str(self.checkpoint)!r} not written at "
                          f"t = {time_text(self.system.t)} s ({e.strerror or e}); {last}; "
                          "the run goes on (warned once)")
            return False
        self.checkpoint_t = self.system.t
        return True

    def _events_at(self, step: int) -> None:
        """Snapshot and checkpoint due at ``step`` (the current one), in that order."""
        st = self.state
        due = False
        while _event_step(st.next_snap, self.snapshot_every, self.system.dt) <= step:
            st.next_snap += 1
            due = True
        if due:
            self.snapshot()
        due = False
        while _event_step(st.next_ckpt, self.checkpoint_every, self.system.dt) <= step:
            st.next_ckpt += 1
            due = True
        if due:
            self.save_checkpoint()

    def _next_event(self) -> int:
        st, dt = self.state, self.system.dt
        return min(_event_step(st.next_snap, self.snapshot_every, dt),
                   _event_step(st.next_ckpt, self.checkpoint_every, dt))

    # -- the loop ------------------------------------------------------------------------
    def run(self) -> Record:
        """Discharge until ``duration``, an empty silo or a stall; the Record."""
        st = self.state
        if not self.resumed and self.snapshot_every > 0:
            self._events_at(0)   # the packing as the orifice opens
        self._bar = _progress(self._progress, self.duration, "discharge")
        if self._bar is not None and self.resumed:
            self._bar.update(self.system.t)
        self._t_chunk = time.perf_counter()
        try:
            while st.steps_done < self.total_steps:
                if self._chunk():
                    break
                if self._stop:
                    if self.checkpoint is not None and self.checkpoint_t != self.system.t:
                        self.save_checkpoint()
                    raise DischargeInterrupted(self.system.t, self.checkpoint_t,
                                               self.checkpoint)
        finally:
            if self._bar is not None:
                self._bar.close()
        return self._record()

    def _chunk(self) -> bool:
        """One chunk of steps and the protocol after it; True when the run is over."""
        s, st = self.system, self.state
        end = min((st.steps_done // self.chunk_steps + 1) * self.chunk_steps,
                  self.total_steps)
        k = end - st.steps_done
        if not st.in_chunk:
            s.acc[:] = 0.0
            st.in_chunk = True
        # snapshots and checkpoints inside the chunk: read-only stops on their own steps
        # (the clock keeps its mark, so the steps are those of one call)
        while (e := self._next_event()) < end:
            s.step(e - st.steps_done, mark=False)
            st.steps_done = e
            self._events_at(e)
        t0 = s.t_mark
        s.step(end - st.steps_done)
        st.steps_done = end
        st.in_chunk = False
        el = s.t - t0
        st.p_last = (s.acc[K.A_BAR] / el / (self.protocol.bar_length * self.scene.silo.gap)
                     if el > 0 else 0.0)
        over = self._after_chunk()
        if not over:
            self._progress_update(el, k)
            self._events_at(st.steps_done)   # a checkpoint due now (a snapshot came earlier)
        return over

    def _after_chunk(self) -> bool:
        """The protocol at the end of a chunk: exits, the flush's end, the series, the
        largest overlap, a snapshot due, the arch probe and the clog check. True when
        the run is over (empty or stalled)."""
        s, st, pr = self.system, self.state, self.protocol
        ne = s.n_exits
        if ne > st.n_seen:
            if st.probe is not None:      # a stop ended by itself
                p = st.probe
                st.clogs.append(self._clog_row(p.start, s.ex_t[st.n_seen] - p.start, RELEASED,
                                               p.arch, p.fill_height, p.pressure, p.n_out))
                st.probe = None
            st.last_exit = s.ex_t[ne - 1]
            st.n_seen = ne
        if st.flush_end >= 0 and s.t >= st.flush_end - 1e-12:
            s.set_config(flush_rate=0.0)
            st.flush_end = -1.0
        st.series.append((s.t, self.left(), fill_height(s), st.p_last))
        mo, my = s.max_overlap()
        if mo > st.ovl[0]:
            st.ovl = (mo, my, s.t)
        if _event_step(st.next_snap, self.snapshot_every, s.dt) <= st.steps_done:
            st.next_snap += 1
            self.snapshot()
        if self.left() == 0:
            st.end_reason = "empty"
            return True
        if st.probe is None and st.flush_end < 0 and s.t - st.last_exit >= pr.arch_probe:
            st.probe = Probe(st.last_exit, find_arch(s), fill_height(s), st.p_last, st.n_seen)
        if s.t >= st.next_check - 0.5 * s.dt:
            waited = pr.flush_wait is None or s.t - st.last_exit >= pr.flush_wait - 0.5 * s.dt
            if ne == st.window_start_exits and st.flush_end < 0 and waited and self._clear():
                st.end_reason = "stalled"
                return True
            st.window_start_exits = ne
            st.next_check += pr.check_interval
        return False

    def _clear(self) -> bool:
        """A check window without exits: record the clog and clear it (remove the grains
        at the orifice, start the air flush). True if nothing is left within the flush
        radius (the dead zones of a flat bottom: the run has stalled)."""
        s, st, pr = self.system, self.state, self.protocol
        P = s.P
        r2 = (P.pos[:, 0] - 0.5 * self.scene.silo.width) ** 2 + P.pos[:, 1] ** 2
        if not np.any((P.alive == 1) & (r2 < self.flush_radius ** 2)):
            return True
        st.clogs.append(self._clog_row(st.last_exit, s.t - st.last_exit, FLUSHED, find_arch(s),
                                       fill_height(s), st.p_last, st.n_seen))
        st.probe = None
        gone = np.flatnonzero((P.alive == 1) & (r2 < pr.flush_remove_radius ** 2))
        st.removed += len(gone)
        if len(gone):
            s.remove(gone)
        if pr.flush_duration > 0 and pr.flush_rate > 0:
            s.set_config(flush_rate=pr.flush_rate, flush_speed=pr.flush_speed)
            st.flush_end = s.t + pr.flush_duration
        st.last_exit = s.t      # the stop is over for the record; the next starts now
        return False

    def _progress_update(self, el, k):
        if self._bar is None:
            return
        now = time.perf_counter()
        rate = self.left() * k / max(now - self._t_chunk, 1e-9)
        self._t_chunk = now
        self._bar.update(el)
        self._bar.set_postfix_str(f"out {self.system.n_exits}, clogs {len(self.state.clogs)}, "
                                  f"{rate:.2g} grain-steps/s")

    def _record(self) -> Record:
        """The Record of the run (a stop in progress at the time limit: "blocked")."""
        s, st, pr = self.system, self.state, self.protocol
        if (st.end_reason not in ("empty", "stalled")
                and s.t - st.last_exit >= pr.stop_threshold):
            arch = st.probe.arch if st.probe is not None else find_arch(s)
            st.clogs.append(self._clog_row(st.last_exit, s.t - st.last_exit, BLOCKED, arch,
                                           fill_height(s), st.p_last, st.n_seen))
        ne = s.n_exits
        n = self.scene.grains
        assert self.left() + ne + st.removed == n, "grain count not conserved"
        names = [x.name for x in self.scene.species]
        codes = s.P.spc[s.ex_id[:ne]]
        exits = pd.DataFrame({
            "t": s.ex_t[:ne].copy(), "grain": s.ex_id[:ne].astype(np.int64),
            "species": pd.Categorical.from_codes(codes.astype(np.int8), names),
            "hard_near": s.ex_near[:ne].astype(np.int16), "v_exit": s.ex_vy[:ne].copy()})
        ser = np.array(st.series)
        series = pd.DataFrame({"t": ser[:, 0], "grains_left": ser[:, 1].astype(np.int64),
                               "fill_height": ser[:, 2], "pressure": ser[:, 3]})
        return Record(exits, clogs_frame(st.clogs, names), series, self._meta())

    def _meta(self) -> dict:
        s, st, sc = self.system, self.state, self.scene
        ovl = st.ovl
        out = {
            "engine": ENGINE, "version": _version(), "seed": self.packing.seed,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "scene": sc.to_dict(),
            "params": {"analysis": {"stop_threshold": self.protocol.stop_threshold},
                       "dem": dict(self.settings.to_dict(), dt=s.dt, skin=s.config.skin,
                                   substeps=s.substeps, neighbor_lists=s.neighbor_lists),
                       "protocol": dict(self.protocol.to_dict(), flush_radius=self.flush_radius)},
            "n_grains": sc.grains, "n_out": s.n_exits, "n_clogs": len(st.clogs), "t_end": s.t,
            "end_reason": st.end_reason, "wall_time": self.wall_time(),
            "removed": st.removed, "grains_left": self.left(),
            "settle_time": self.packing.settle_time, "settled": self.packing.settled,
            "completing": "species of the arch grain that last moved faster than "
                          "dem.v_moving; -1 (none) when no arch was found",
            "rebuilds": int(s.counters[K.C_REBUILDS]),
            "y_exit": float(s.config.y_exit),
            "max_overlap": float(ovl[0]), "max_overlap_y": float(ovl[1]),
            "max_overlap_t": float(ovl[2]),
            "max_overlap_note": "largest grain-grain or grain-wall overlap / contact "
                                "diameter, sampled at the opening and every "
                                "protocol.sample_interval",
        }
        # keys that came with the pour and the derived guard: absent from the records
        # made before them (a lattice-drop fill, a guard given as a number in
        # params.dem.max_overlap), so those stay what their scripts make
        if self.packing.fill is not None:
            out["fill"] = self.packing.fill
        if self.settings.max_overlap is None:
            out["overlap_guard"] = guard_text(s.guard)
        return out


def clogs_frame(rows, species_names) -> pd.DataFrame:
    """The record's clogs table of :class:`ClogRow` s (clogmodel.record.make_clogs_frame)."""
    if rows:
        start = np.array([r.start for r in rows])
        dur = np.array([r.duration for r in rows])
        ints = np.array([[getattr(r, k) for k in CLOG_INTS] for r in rows], np.int64)
        arch = np.array([r.arch for r in rows], np.int8)
        fh = np.array([r.fill_height for r in rows])
        pr = np.array([r.pressure for r in rows])
    else:
        start = dur = fh = pr = np.zeros(0)
        ints = np.zeros((0, len(CLOG_INTS)), np.int64)
        arch = np.zeros((0, MAX_SITES), np.int8)
    return make_clogs_frame(start, dur, ints, arch, fh, pr, species_names)


def discharge(scene: Scene, seed: int = 0, duration: float = 10.0, *,
              packing: Packing | None = None, settings: DEMSettings = DEMSettings(),
              protocol: Protocol = Protocol(), progress: bool = False,
              snapshot_every: float = 0.0, snapshot_dir=None,
              snapshot_formats=("npz",), checkpoint=None,
              checkpoint_every: float = 0.0, fill_method: str = "pour",
              pour: Pour = Pour()) -> Record:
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
    Snapshots and checkpoints land on the step nearest to each multiple of their
    interval. See :class:`Discharge` for the protocol as an object.

    seed: seeds the fill (ignored with a packing: the packing's seed is recorded);
    fill_method, pour: the fill (:func:`fill`: "pour" by default, or "lattice").
    Raises :class:`~dem_reference.system.DEMError` if the run goes unphysical."""
    t_wall = time.perf_counter()
    seed = check_seed(seed)
    check_value("duration", duration, 0, 1e6, lo_open=True, unit="s")
    if packing is None:
        packing = fill(scene, seed, settings, protocol, progress, method=fill_method,
                       pour=pour)
    d = Discharge(scene, packing, duration, settings=settings, protocol=protocol,
                  progress=progress, snapshot_every=snapshot_every, snapshot_dir=snapshot_dir,
                  snapshot_formats=snapshot_formats, checkpoint=checkpoint,
                  checkpoint_every=checkpoint_every,
                  wall_offset=time.perf_counter() - t_wall)
    return d.run()


def simulate(scene: Scene | None = None, seed: int = 0, duration: float = 10.0, **kw) -> Record:
    """Fill and discharge ``scene`` (default: the paper's) for ``duration`` [s]."""
    return discharge(scene or Scene(), seed, duration, **kw)


def _version() -> str:
    try:
        from clogmodel import __version__
        return __version__
    except Exception:   # pragma: no cover
        return "unknown"
