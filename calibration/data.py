"""Inputs of the calibration: records of either engine and experimental CSV files.

Everything is brought into the shared :class:`clogmodel.record.Record` form, and the
per-passage events that the likelihood fits need are reconstructed from it.

Record directories (``clog run --out DIR`` or the DEM) are read by :func:`load_records`,
the one path by which records reach every fit, validation and trade (``clog calibrate``,
``clog validate``, ``clog tradeoff`` and the DEM campaign's analyses in
:mod:`calibration.campaign`): each read with :func:`clogmodel.load_record` (a bad one
reported in a single line) and as its discharge. :func:`record_dirs` finds the record
directories of sweep folders (``clog sweep --out DIR``: ``DIR/records/*``).

Experimental files (CSV, comma separated, one header line, ``#`` starts a comment
line):

mass curve  columns ``t`` [s] (time since the start of the discharge, non-decreasing)
            and ``m`` [kg] (discharged mass, non-decreasing). Converted to exits by
            dividing by the mean grain mass of the scene: grain k (k = 1, 2, ...)
            leaves when m first reaches k * grain_mass (linear interpolation between
            samples).
clogs       columns ``start`` [s], ``end`` [s] (empty: still blocked at the end of
            the record), ``arch_size`` (grains in the arch, 2..6, 0 unknown),
            ``arch_hard`` (hard grains in it), ``shell_hard`` (hard grains in the
            next shell, -1 unknown), ``flushed`` (1 if an air flush ended the clog,
            else 0). Optional.

The species of single exits cannot be read off a mass curve: such a record carries
``meta["species_known"] = False`` and labels every exit with the soft species; the
fits that need the species of each passage refuse it (with a note). There is no
pressure measurement either: the series' ``pressure`` [Pa] is computed from the
fill height by the pressure law of the given parameters and ``meta["pressure_measured"]
= False``. Only stops that were recorded as clogs are known: ``meta["min_clog_duration"]``
[s] is the shortest stop that the clogs file can contain (the stop threshold).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from clogmodel import analysis, physics
from clogmodel.params import Params, default_params
from clogmodel.record import ENDED, Record, RecordError, load_record
from clogmodel.scene import Scene

__all__ = ["DataError", "load_records", "record_dirs", "without_tail", "solid_bar_pressure", "series_height", "flowing_series", "clogs_flowing_pressure", "TAIL_HEIGHT", "end_height", "protocol_changes", "read_mass_csv", "read_clogs_csv",
           "experiment_record", "as_experiment", "passage_events", "passing_intervals", "MASS_COLUMNS",
           "CLOG_CSV_COLUMNS"]

MASS_COLUMNS = ("t", "m")
CLOG_CSV_COLUMNS = ("start", "end", "arch_size", "arch_hard", "shell_hard", "flushed")


class DataError(RecordError):
    """Calibration input that cannot be used (one line, naming file, line and column).
    A kind of RecordError, so that the ``clog`` command line reports it as one line
    with exit 2 wherever it is raised."""


# ----------------------------------------------------------------------------- records
def load_records(dirs: Iterable, *, tail: bool = False, raw: bool = False) -> list[Record]:
    """Read record directories (either engine). A missing or malformed one raises
    DataError naming it. A DEM record's pressure is read on the bar's solid part
    (:func:`solid_bar_pressure`), and each is cut to its discharge
    (:func:`without_tail`) unless ``tail``. ``raw``: each as its engine wrote it,
    neither (the width study's 20 s runs compare the bar's own pressure)."""
    out = []
    for d in dirs:
        try:
            r = load_record(d)
        except RecordError as e:
            raise DataError(str(e)) from None
        if raw:
            out.append(r)
            continue
        r = solid_bar_pressure(r)
        out.append(r if tail else without_tail(r))
    if not out:
        raise DataError("no records given")
    return out


def record_dirs(*folders) -> list[Path]:
    """The record directories of sweep folders (``clog sweep --out FOLDER``), in the
    folders' order: each folder's ``records/*`` that hold a record.json, sorted; a
    folder without ``records/`` gives none."""
    out = []
    for f in folders:
        rec = Path(f) / "records"
        out += sorted(d for d in rec.iterdir() if (d / "record.json").exists()) \
            if rec.is_dir() else []
    return out


def series_height(r: Record, s: pd.DataFrame | None = None) -> np.ndarray:
    """The fill height [m] of each sample of a record's series (or of ``s``, rows of
    it) as the reduced model knows it: the grains left times the scene's height per
    grain. A DEM's measured surface is another height (its bed packs otherwise, and
    near the end its surface is a heap), so a law fitted on it, or a comparison made on
    it, would use heights the model never sees. The series' fill_height where it has
    no grain count."""
    s = r.series if s is None else s
    if "grains_left" in s:
        return r.scene.height_per_grain * s["grains_left"].to_numpy(float)
    return s["fill_height"].to_numpy(float)


def solid_bar_pressure(r: Record) -> Record:
    """A DEM record's series pressure as the mean pressure on the bar's solid part [Pa].

    The DEM (``meta.params.protocol.bar_length``, engine dem_reference) divides the
    bar's force by its whole length, the orifice included, so its value is (1 - D/bar)
    of the stress on the floor beside the orifice: 27 % low at D = 11 mm on the 4 cm
    bar, 35 % at 14 mm, a dependence on D that no pressure law has. The reduced
    model's orifice pressure is the floor's stress, so the series is scaled by
    bar/(bar - D) (meta ``pressure_basis`` says so). Other records as they are."""
    proto = r.meta.get("params", {}).get("protocol") or {}
    bar = proto.get("bar_length")
    if r.engine != "dem_reference" or not bar or r.meta.get("pressure_basis"):
        return r
    D = r.scene.silo.orifice
    if not 0 < D < bar:
        return r
    f = bar / (bar - D)
    se = r.series.copy()
    se["pressure"] = se["pressure"] * f
    c = r.clogs.copy()
    c["pressure"] = c["pressure"] * f
    meta = dict(r.meta, pressure_basis=f"the bar's solid part: the DEM's bar pressure x "
                f"{f:.4f} = bar/(bar - D), bar {bar:g} m, D {D:g} m")
    return Record(r.exits, c, se, meta)


TAIL_HEIGHT = 2.0   # [soft-grain diameters]: below this fill a stop ends the discharge


def without_tail(r: Record) -> Record:
    """The record cut at the end of its discharge: at its first stop of at least the
    stop threshold with a fill height below ``TAIL_HEIGHT`` soft-grain diameters.

    A flat-bottomed silo never empties: a DEM run goes on with a few grains heaped in
    the corners, whose stalls (dozens, without an arch, at 2-4 mm of fill) are not
    clogs and would swamp the clog, avalanche and W(h) statistics of the discharge.
    Exits before that stop, clogs before it and the series up to it are kept; meta
    ``t_end`` becomes the stop's start and ``tail_cut`` says what was cut. A record
    without such a stop is returned as it is (the reduced model's are, as a rule)."""
    c = r.clogs
    if not len(c):
        return r
    d = r.scene.soft.diameter
    sig = c.index.isin(analysis.significant_clogs(r).index)
    low = (c["fill_height"].to_numpy(float) < TAIL_HEIGHT * d) & sig
    if not low.any():
        return r
    k = int(np.argmax(low))
    t_cut = float(c["start"].iloc[k])
    ex = r.exits[r.exits["t"] <= t_cut]
    se = r.series[r.series["t"] <= t_cut]
    cut = {"t": t_cut, "grains_left": int(r.n_grains - len(ex)), "stops": int(len(c) - k),
           "rule": f"first stop of at least the stop threshold below {TAIL_HEIGHT:g} soft "
                   "diameters of fill"}
    meta = dict(r.meta, n_out=int(len(ex)), n_clogs=k, t_end=t_cut, tail_cut=cut)
    return Record(ex.reset_index(drop=True), c.iloc[:k].reset_index(drop=True),
                  se.reset_index(drop=True), meta)


def end_height(r: Record) -> float:
    """The fill height [m] at which a DEM discharge ended by itself: the grains left at
    the record's end (the heap a stall leaves, or the bed at the first lasting stop of
    a thin bed where :func:`without_tail` cut it) times the height a grain takes. 0 for
    a record that ran to an empty bed or ended otherwise (a time limit, a model run cut
    at a span or blocked for good), whose emptying is measured from an empty bed. A
    reduced-model record's end is its parameters' (flow.emptying_end, 0 if unset),
    whatever :func:`without_tail` cut from it."""
    if r.engine == "clogmodel":
        return float(r.meta.get("params", {}).get("flow", {}).get("emptying_end", 0.0))
    if "tail_cut" not in r.meta and r.meta.get("end_reason") != "stalled":
        return 0.0
    return max(r.n_grains - len(r.exits), 0) * r.scene.height_per_grain


def protocol_changes(r: Record) -> dict:
    """Parameter changes that give the model the record's clog protocol (empty when the
    record's is the model's own). A DEM record (``meta.params.protocol``) checks the
    flow every ``check_interval``:

    - the paper's protocol (no ``flush_wait``): it flushes at the first empty check,
      1-2 intervals after the last exit, and its clogs are not given time to end by
      themselves; the model runs with its release law off and ``flush_wait`` = 1.5
      intervals (the mean of that wait);
    - the experiment's (``flush_wait`` w [s], as the relax campaign's records): a stop
      is flushed at the first check once it has lasted w, 0-1 interval after w, and may
      end by itself before; the model keeps its release law and flushes at w + half an
      interval (the mean)."""
    proto = r.meta.get("params", {}).get("protocol") or {}
    if "check_interval" not in proto:
        return {}
    ci = float(proto["check_interval"])
    if proto.get("flush_wait") is None:
        return {"release": {"enabled": False, "flush_wait": 1.5 * ci}}
    return {"release": {"flush_wait": float(proto["flush_wait"]) + 0.5 * ci}}


# ----------------------------------------------------------------------------- CSV
def _read_csv(path, columns: Sequence[str], *, optional_empty: Sequence[str] = ()) -> dict:
    """Read a small numeric CSV strictly: the header must hold ``columns`` (any order,
    extra columns ignored); every cell must be a finite number (cells of
    ``optional_empty`` may be empty -> nan). Errors name the line and column."""
    p = Path(path)
    try:
        f = open(p, newline="", encoding="utf-8")
    except FileNotFoundError:
        raise DataError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{p}: is a directory, not a CSV file") from None
    except OSError as e:
        raise DataError(f"{p}: cannot read ({e.strerror})") from None
    try:
        with f:
            rows = [(i + 1, r) for i, r in enumerate(csv.reader(f))]
    except UnicodeDecodeError as e:
        raise DataError(f"{p}: not a UTF-8 text file (byte {e.start}); expected CSV "
                        f"with the columns {', '.join(columns)}") from None
    except csv.Error as e:
        raise DataError(f"{p}: not a CSV file ({e})") from None
    rows = [(n, r) for n, r in rows if r and not r[0].lstrip().startswith("#")
            and any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{p}: empty file (expected a header with {', '.join(columns)})")
    hline, header = rows[0]
    header = [h.strip() for h in header]
    missing = [c for c in columns if c not in header]
    if missing:
        raise DataError(f"{p}:{hline}: header {header} lacks column(s) {missing} "
                        f"(expected {', '.join(columns)})")
    idx = {c: header.index(c) for c in columns}
    data = {c: [] for c in columns}
    lines = []
    for n, r in rows[1:]:
        if len(r) < len(header):
            raise DataError(f"{p}:{n}: {len(r)} fields, the header has {len(header)}")
        for c in columns:
            cell = r[idx[c]].strip()
            if cell == "" and c in optional_empty:
                data[c].append(math.nan)
                continue
            try:
                v = float(cell)
            except ValueError:
                raise DataError(f"{p}:{n}: column {c!r} (column {idx[c] + 1}) = {cell!r}: "
                                "not a number") from None
            if not math.isfinite(v):
                raise DataError(f"{p}:{n}: column {c!r} (column {idx[c] + 1}) = {cell!r}: "
                                "must be finite")
            data[c].append(v)
        lines.append(n)
    if not lines:
        raise DataError(f"{p}: no data lines after the header")
    out = {c: np.asarray(v, float) for c, v in data.items()}
    out["_line"] = np.asarray(lines)
    out["_col"] = {c: idx[c] + 1 for c in columns}
    return out


def read_mass_csv(path) -> pd.DataFrame:
    """Discharged mass curve: columns t [s], m [kg], both non-decreasing, m >= 0."""
    d = _read_csv(path, MASS_COLUMNS)
    t, m, ln = d["t"], d["m"], d["_line"]
    for name, v in (("t", t), ("m", m)):
        bad = np.flatnonzero(np.diff(v) < 0)
        if bad.size:
            j = bad[0] + 1
            raise DataError(f"{path}:{ln[j]}: column {name!r} (column {d['_col'][name]}) = "
                            f"{v[j]:g} decreases (previous {v[j - 1]:g}); must be "
                            "non-decreasing")
    neg = np.flatnonzero((m < 0) | (t < 0))
    if neg.size:
        j = neg[0]
        col = "m" if m[j] < 0 else "t"
        raise DataError(f"{path}:{ln[j]}: column {col!r} (column {d['_col'][col]}) is "
                        "negative")
    return pd.DataFrame({"t": t, "m": m})


def read_clogs_csv(path) -> pd.DataFrame:
    """Clogs of an experiment: start [s], end [s] (empty: still blocked), arch_size,
    arch_hard, shell_hard, flushed (0/1). Checked row by row."""
    d = _read_csv(path, CLOG_CSV_COLUMNS, optional_empty=("end",))
    ln, col = d["_line"], d["_col"]

    def fail(j, c, why):
        raise DataError(f"{path}:{ln[j]}: column {c!r} (column {col[c]}) = {d[c][j]:g}: {why}")

    for j in range(ln.size):
        if d["start"][j] < 0:
            fail(j, "start", "must be >= 0 [s]")
        if not math.isnan(d["end"][j]) and d["end"][j] < d["start"][j]:
            fail(j, "end", f"before start {d['start'][j]:g} [s]")
        for c in ("arch_size", "arch_hard", "shell_hard", "flushed"):
            if d[c][j] != round(d[c][j]):
                fail(j, c, "must be an integer")
        if d["arch_size"][j] != 0 and not 2 <= d["arch_size"][j] <= 6:
            fail(j, "arch_size", "must be 2..6 (0: unknown)")
        if not 0 <= d["arch_hard"][j] <= max(d["arch_size"][j], 1):
            fail(j, "arch_hard", "must be in [0, arch_size]")
        if d["shell_hard"][j] < -1:
            fail(j, "shell_hard", "must be >= 0 (-1: unknown)")
        if d["flushed"][j] not in (0, 1):
            fail(j, "flushed", "must be 0 or 1")
        if j and d["start"][j] < d["start"][j - 1]:
            fail(j, "start", "clogs must be in time order")
    return pd.DataFrame({c: d[c] for c in CLOG_CSV_COLUMNS})


def _exit_times(t: np.ndarray, m: np.ndarray, gm: float, n: int) -> np.ndarray:
    """The times [s] at which the mass m [kg] first reaches k * gm, k = 1..n (linear
    between samples, never decreasing)."""
    targets = gm * np.arange(1, n + 1)
    j = np.searchsorted(m, targets - 1e-12 * gm, side="left")
    j = np.clip(j, 1, m.size - 1) if m.size > 1 else np.zeros(n, int)
    if m.size > 1:
        m0, m1, t0, t1 = m[j - 1], m[j], t[j - 1], t[j]
        frac = np.where(m1 > m0, (targets - m0) / np.where(m1 > m0, m1 - m0, 1.0), 1.0)
        te = t0 + np.clip(frac, 0, 1) * (t1 - t0)
        te = np.maximum.accumulate(te)
    else:
        te = np.full(n, t[0])
    return te


def _raw_clogs(clogs: pd.DataFrame | None, te: np.ndarray, stop_threshold: float):
    """(clogs table, exits before each clog, "stops" or "file"): the given table, or
    without one every stop >= stop_threshold [s] between exit times te [s]."""
    if clogs is None:
        dt = np.diff(te)
        k = np.flatnonzero(dt >= stop_threshold)
        start, end = te[k], te[k + 1]
        n_out = k + 1
        c = pd.DataFrame({"start": start, "end": end, "arch_size": 0, "arch_hard": 0,
                          "shell_hard": -1, "flushed": 0})
        return c, n_out, "stops"
    c = clogs.copy()
    st = c["start"].to_numpy(float)
    # exits at the clog's start (to rounding of the mass curve) came before it
    n_out = np.searchsorted(te, st + 1e-9 * np.maximum(np.abs(st), 1.0), side="right")
    return c, n_out, "file"


def _clog_table(c: pd.DataFrame, n_out: np.ndarray, t_end: float, scene: Scene,
                params: Params, names: list) -> tuple[pd.DataFrame, np.ndarray]:
    """The Record's clogs table (a clog without end is still blocked at t_end [s]; fill
    height [m] and pressure [Pa] from the scene and the pressure law) and the mask of
    clogs still blocked."""
    still = c["end"].isna().to_numpy()
    end = np.where(still, t_end, c["end"].to_numpy(float))
    start = c["start"].to_numpy(float)
    ended = np.where(still, 2, np.where(c["flushed"].to_numpy() == 1, 1, 0))
    left = scene.grains - n_out
    hc = physics.fill_height(scene, left)
    size = c["arch_size"].to_numpy().astype(np.int16)
    cl = pd.DataFrame({
        "start": start, "end": end, "duration": end - start,
        "ended": pd.Categorical.from_codes(ended.astype(np.int8), list(ENDED)),
        "n_out": n_out.astype(np.int64),
        "completing": pd.Categorical.from_codes(np.full(len(c), -1, np.int8), names),
        "arch_size": size, "arch": [""] * len(c),
        "arch_hard": c["arch_hard"].to_numpy().astype(np.int16),
        "arch_hard_lateral": np.full(len(c), -1, np.int16),
        "shell_size": np.where(size > 0, size + 1, 0).astype(np.int16),
        "shell_hard": c["shell_hard"].to_numpy().astype(np.int16),
        "hard_near": np.full(len(c), -1, np.int16),
        "fill_height": hc, "pressure": physics.orifice_pressure(scene, params.pressure, hc)})
    return cl, still


def experiment_record(mass: pd.DataFrame, clogs: pd.DataFrame | None = None,
                      scene: Scene | None = None, params: Params | None = None, *,
                      stop_threshold: float = 1.0, source: str = "") -> Record:
    """A Record from a mass curve (t [s], m [kg]) and optional clogs table.

    Exits: grain k leaves when m first reaches k * scene.grain_mass (linear between
    samples); all are labelled with the soft species (``species_known = False``).
    Series: one row per exit; the pressure [Pa] follows the pressure law of
    ``params`` (not measured). Without a clogs table every stop >= stop_threshold
    [s] becomes a clog of unknown arch (duration = the stop, ended "released").
    """
    scene = Scene() if scene is None else scene
    params = default_params() if params is None else params
    gm = scene.grain_mass
    t, m = mass["t"].to_numpy(float), mass["m"].to_numpy(float)
    n = int(math.floor(m[-1] / gm + 1e-9)) if m.size else 0
    if n < 1:
        raise DataError(f"{source or 'mass curve'}: less than one grain "
                        f"({gm:.3g} kg) discharged")
    if n > scene.grains:
        scene = scene.replace(grains=n)
    te = _exit_times(t, m, gm, n)
    names = [s.name for s in scene.species]
    exits = pd.DataFrame({"t": te, "grain": np.arange(n, dtype=np.int64),
                          "species": pd.Categorical.from_codes(np.zeros(n, np.int8), names),
                          "hard_near": np.full(n, -1, np.int16)})
    N = scene.grains
    left_after = N - np.arange(1, n + 1)
    h = physics.fill_height(scene, left_after)
    series = pd.DataFrame({"t": te, "grains_left": left_after.astype(np.int64),
                           "fill_height": h,
                           "pressure": physics.orifice_pressure(scene, params.pressure, h)})
    t_end = float(t[-1])
    c, n_out, clogs_from = _raw_clogs(clogs, te, stop_threshold)
    cl, still = _clog_table(c, n_out, t_end, scene, params, names)
    meta = {"engine": "experiment", "source": source, "seed": None, "scene": scene.to_dict(),
            "params": params.to_dict(), "n_grains": N, "n_out": n, "n_clogs": len(cl),
            "t_end": t_end, "end_reason": "blocked" if still.any() else "experiment",
            "species_known": False, "pressure_measured": False,
            "min_clog_duration": float(stop_threshold), "clogs_from": clogs_from,
            "note": "converted from a mass curve: exit species unknown (labelled soft), "
                    "pressure from the parameters' law"}
    return Record(exits, cl, series, meta)


def as_experiment(record: Record, sample_dt: float = 0.1,
                  stop_threshold: float = 1.0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """What an experiment would log of a record: (mass curve, clogs table) in the
    formats of :func:`read_mass_csv` and :func:`read_clogs_csv`. The mass curve is the
    discharged mass [kg] sampled every ``sample_dt`` [s] from t = 0 to the record's
    end (a scale); the clogs table lists only the clogs of at least
    ``stop_threshold`` [s] (what a stop criterion sees), a clog still blocked at the
    end without an end. Used to test the experiment path on model-made records."""
    from clogmodel.analysis import exit_masses
    t = record.exits["t"].to_numpy(float)
    m = np.cumsum(exit_masses(record)) if t.size else np.zeros(0)
    ts = np.arange(0.0, max(record.t_end, t[-1] if t.size else 0.0) + sample_dt, sample_dt)
    ms = np.concatenate([[0.0], m])[np.searchsorted(t, ts, side="right")]
    c = record.clogs[record.clogs["duration"] >= stop_threshold]
    clogs = pd.DataFrame({
        "start": c["start"].to_numpy(float),
        "end": np.where((c["ended"] == "blocked").to_numpy(), np.nan, c["end"].to_numpy(float)),
        "arch_size": c["arch_size"].to_numpy(int), "arch_hard": c["arch_hard"].to_numpy(int),
        "shell_hard": c["shell_hard"].to_numpy(int),
        "flushed": (c["ended"] == "flushed").to_numpy().astype(int)})
    return pd.DataFrame({"t": ts, "m": ms}), clogs


# ----------------------------------------------------------------------- per-passage events
FLUSH_SETTLE = 0.25   # [s] after a flushed stop's end: the flush and the bed's fall back


def flowing_series(record: Record) -> pd.DataFrame:
    """The record's series samples taken while its bed flowed: those inside a stop
    (start < t < start + duration of any row of ``record.clogs``), and for a flushed
    stop the FLUSH_SETTLE after it, left out.

    A stopped DEM bed presses harder on the floor than a flowing one at the same fill
    height: over the 63 shipped DEM records the series' orifice pressure within stops
    is 1.28 times that of the flowing bed at the same height (medians over 32390 and
    35125 samples of the ratio to one Janssen law). An arch forms while
    the bed flows, and the reduced model's orifice pressure P(h) is the flowing bed's,
    so every law that reads a pressure (blocking, arch sites, flow, the Janssen fit)
    is fitted on this. A model's own series has no such rise (its pressure is its law
    at every sample), so for it this only drops the samples within stops.

    A DEM flush blows the bed up off the bar: in the 0.05-0.15 s after a flushed
    stop's end the bar pressure is 0.00-0.03 of the flowing law's, in the next two
    0.05 s samples 0.77 and 1.27 (the bed falls back), then 1.0 (medians over the
    shipped records, about 1000 samples each), so FLUSH_SETTLE = 0.25 s. A DEM
    series' first sample (t = 0, pressure 0, not measured) is left out too."""
    s = record.series
    c = record.clogs
    if len(s) == 0:
        return s
    t = s["t"].to_numpy(float)
    unmeasured = (t == 0) & (s["pressure"].to_numpy(float) == 0)   # a DEM's first sample
    if unmeasured.any():
        s, t = s[~unmeasured], t[~unmeasured]
    if len(c) == 0:
        return s
    a = c["start"].to_numpy(float)
    e = a + np.nan_to_num(c["duration"].to_numpy(float), nan=np.inf)
    if "ended" in c:
        e = e + FLUSH_SETTLE * (c["ended"].astype(str).to_numpy() == "flushed")
    order = np.argsort(a, kind="stable")
    a, e = a[order], np.maximum.accumulate(e[order])
    j = np.searchsorted(a, t, side="left") - 1     # the last stop starting before t
    inside = (j >= 0) & (t < e[np.maximum(j, 0)])
    return s[~inside]


def clogs_flowing_pressure(record: Record, clogs: pd.DataFrame) -> np.ndarray:
    """The flowing orifice pressure [Pa] at each clog of ``clogs`` (rows of
    ``record.clogs``): the flowing series at its grains left (:func:`flowing_series`),
    the pressure under which its arch formed. A clog's own ``pressure`` is the stopped
    bed's as the arch has settled (1.18 times this, median over the 1089 stops of the
    shipped DEM records), which no law of the model sees."""
    if "n_out" not in clogs:
        return clogs["pressure"].to_numpy(float)
    left = (record.n_grains - clogs["n_out"].to_numpy(np.int64)).astype(float)
    return _series_pressure(record, left)


PRESSURE_WINDOW = 0.01   # [m] of fill height either side of a trial: see _series_pressure


def _series_pressure(record: Record, left: np.ndarray) -> np.ndarray:
    """The flowing bed's orifice pressure [Pa] at ``left`` grains left: a local linear
    fit in the grains left of the series' flowing samples (:func:`flowing_series`)
    within PRESSURE_WINDOW of fill height either side. A DEM's bar pressure scatters
    from sample to sample and dips as a flow restarts; one sample per trial would put
    that noise into the pressure of every law fitted on it (and draw a clog towards its
    own restart), while the model's P(h) is a smooth law. A line through a smooth law
    returns it (to its curvature over 2 cm). Interpolated where a window holds fewer
    than 2 distinct samples."""
    s = flowing_series(record)
    if len(s) == 0:
        s = record.series       # no sample while it flowed: the stopped bed's, or none
    if len(s) == 0:
        return np.zeros(left.size)
    gl = s["grains_left"].to_numpy(float)
    P = s["pressure"].to_numpy(float)
    o = np.argsort(gl, kind="stable")
    gl, P = gl[o], P[o]
    q = np.asarray(left, float)
    out = np.interp(q, gl, P)
    w = PRESSURE_WINDOW / record.scene.height_per_grain
    lo = np.searchsorted(gl, q - w, side="left")
    hi = np.searchsorted(gl, q + w, side="right")
    n = (hi - lo).astype(float)
    cs = [np.concatenate([[0.0], np.cumsum(v)]) for v in (gl, gl * gl, P, gl * P)]
    sx, sxx, sy, sxy = ((c[hi] - c[lo]) for c in cs)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx, my = sx / n, sy / n
        vxx = sxx / n - mx * mx
        slope = (sxy / n - mx * my) / vxx
        fit = my + slope * (q - mx)
    ok = (n >= 2) & (vxx > 1e-12 * np.maximum(w * w, 1.0))
    out[ok] = fit[ok]
    return out


def _after_clog_index(record: Record) -> np.ndarray:
    """Exit indices that directly follow a clog (the waiting grain passes first)."""
    return record.clogs["n_out"].to_numpy(np.int64)


SINCE_NONE = 1 << 30   # grains since a restart before the record's first stop: none


def grains_since_restart(record: Record, grains_out) -> np.ndarray:
    """For trials whose grain arrived when ``grains_out`` grains had left: the grains
    out since the flow last restarted after a stop of at least the record's stop
    threshold (the stop's completing grain, which leaves first, counts as the first),
    SINCE_NONE before the first such stop. The reduced model's law (blocking.
    restart_gain) counts the same way: a clog at m grains out that lasts the
    threshold or longer restarts the count, the trial at i > m grains out has i - m."""
    g = np.asarray(grains_out, np.int64)
    c = record.clogs
    thr = analysis.stop_threshold(record)
    m = np.sort(c["n_out"].to_numpy(np.int64)[c["duration"].to_numpy(float) >= thr])
    if m.size == 0:
        return np.full(g.shape, SINCE_NONE, np.int64)
    j = np.searchsorted(m, g, side="left") - 1       # the last stop before the trial
    return np.where(j >= 0, g - m[np.maximum(j, 0)], SINCE_NONE).astype(np.int64)


def arrival_near(record: Record) -> tuple[np.ndarray, np.ndarray]:
    """Hard grains near the orifice as each trial's grain arrived: (per exit, per clog),
    -1 where unknown. The reduced model counts its reservoir as the grain arrives (the
    grain itself included), so an exit's and a clog's own ``hard_near`` are that count.
    A DEM counts the hard grains above the orifice when a grain leaves (and a clog's
    after the arch has settled, when the packing has closed up), so the count as a
    grain arrives is the previous exit's: for the first exit -1, for a clog the count
    at the last exit before it (-1 before any)."""
    ex, c = record.exits, record.clogs
    hn = ex["hard_near"].to_numpy(np.int64) if "hard_near" in ex else np.full(len(ex), -1)
    if record.engine == "clogmodel":
        cn = c["hard_near"].to_numpy(np.int64) if "hard_near" in c else np.full(len(c), -1)
        return hn, cn
    prev = np.concatenate([[-1], hn[:-1]])
    n_out = c["n_out"].to_numpy(np.int64)
    ok = (n_out >= 1) & (n_out <= len(hn))
    cn = np.full(len(c), -1, np.int64)
    cn[ok] = hn[n_out[ok] - 1]
    return prev, cn


def clogs_arrival_near(record: Record, clogs: pd.DataFrame) -> np.ndarray:
    """:func:`arrival_near` of the clogs ``clogs`` (rows of ``record.clogs``, e.g. its
    significant ones): the hard grains near the orifice as each completing grain
    arrived, -1 where unknown."""
    _, cn = arrival_near(record)
    return cn[record.clogs.index.get_indexer(clogs.index)]


def other_arch_sites(record: Record, clogs: pd.DataFrame):
    """The arch sites besides the completing grain of the clogs ``clogs`` (rows of
    ``record.clogs``) whose completing grain is known and whose arch holds 2 grains or
    more: (mask of those clogs, hard grains among their other sites, their other
    sites); None when the clogs have no arch compositions (a mass curve)."""
    if not {"completing", "arch_size", "arch_hard"} <= set(clogs.columns):
        return None
    sc = record.scene
    comp = clogs["completing"].astype(str).to_numpy()
    size = clogs["arch_size"].to_numpy(np.int64)
    ok = ((comp == sc.hard.name) | (comp == sc.soft.name)) & (size >= 2)
    hard = clogs["arch_hard"].to_numpy(np.int64)[ok] - (comp[ok] == sc.hard.name)
    return ok, hard, size[ok] - 1


def passage_events(record: Record) -> pd.DataFrame:
    """Per-passage blocking trials of one record (the data of the blocking GLM).

    Every exit except the first of the record and the first after each clog is a
    passed trial; every clog is a blocking trial of its completing grain. Columns:
    ``hard`` (0/1), ``pressure`` [Pa] (the flowing bed's orifice pressure at the
    trial), ``fill_height`` [m] (the model's, from the grains left), ``orifice``
    [m], ``x_hf`` [-], ``xmu`` (x_hf mu_hyd-hf) [-], ``near`` (hard grains near the
    orifice as the grain arrived, :func:`arrival_near`; -1 unknown), ``blocked`` (0/1),
    ``since`` (grains out since the last stop ended, :func:`grains_since_restart`).
    Raises DataError when the species of the exits are unknown (a converted mass
    curve). A clog whose completing grain the engine
    could not tell (no arch found) is no trial of either species: it is left out and
    counted in ``attrs["unknown_completing"]``."""
    if record.meta.get("species_known", True) is False:
        raise DataError(f"{record.meta.get('source') or 'record'}: the species of single "
                        "passages are unknown (mass curve)")
    scene = record.scene
    N = record.n_grains
    ex = record.exits
    n = len(ex)
    hard_name = scene.hard.name
    sp = ex["species"].astype(str).to_numpy()
    trial = np.ones(n, bool)
    if n:
        trial[0] = False
    ac = _after_clog_index(record)
    trial[ac[ac < n]] = False
    idx = np.flatnonzero(trial)
    c = record.clogs
    comp = c["completing"].astype(str).to_numpy()
    known = (comp == hard_name) | (comp == scene.soft.name)
    c, comp = c[known], comp[known]
    near_x, near_c = arrival_near(record)
    near = np.concatenate([near_x[idx], near_c[known]])
    hard = np.concatenate([(sp[idx] == hard_name), comp == hard_name]).astype(np.int8)
    blocked = np.concatenate([np.zeros(idx.size, np.int8), np.ones(len(c), np.int8)])
    out_before = np.concatenate([idx, c["n_out"].to_numpy(np.int64)])
    left = (N - out_before).astype(float)
    # passes and clogs alike at the flowing bed's pressure (a clog's: as its arch formed)
    out = pd.DataFrame({"hard": hard, "pressure": _series_pressure(record, left),
                        "fill_height": physics.fill_height(scene, left),
                        "orifice": scene.silo.orifice,
                        "x_hf": scene.x_hf, "xmu": physics.mixture_friction(scene),
                        "near": near, "blocked": blocked,
                       "since": grains_since_restart(record, out_before)})
    out.attrs["unknown_completing"] = int((~known).sum())
    return out


@dataclass
class Intervals:
    """Clean passing intervals of one record: dt [s] between two exits with no clog
    between them, the grain mass [kg] of the later exit, orifice pressure [Pa] and
    fill height [m] at it."""
    dt: np.ndarray
    mass: np.ndarray
    pressure: np.ndarray
    height: np.ndarray
    near: np.ndarray  # hard grains near the orifice at the later exit (-1: unknown)


def passing_intervals(record: Record, stop_threshold: float | None = None) -> Intervals:
    """The passing intervals that contain no clog: when the record lists its clogs
    with ``n_out`` (every engine), the interval ending at the first exit after a clog
    is dropped (for a record of the paper's DEM protocol only after a stop of at least the
    threshold: :func:`protocol_changes`); a converted mass curve (``clogs_from = "stops"``) drops every
    interval >= stop_threshold [s] (default analysis.stop_threshold or 1 s)."""
    ex = record.exits
    n = len(ex)
    if n < 2:
        z = np.zeros(0)
        return Intervals(z, z, z, z, np.zeros(0, np.int64))
    t = ex["t"].to_numpy(float)
    dt = np.diff(t)
    keep = np.ones(n - 1, bool)   # interval i ends at exit i + 1
    ac = _after_clog_index(record)
    if protocol_changes(record).get("release", {}).get("enabled") is False:
        # a DEM record of the paper's protocol: its stops shorter than the threshold end
        # by themselves (arches that break), which the model under that protocol (no
        # release law) has only as slower flow: they stay in the intervals, as in the
        # records' flow rate. With the experiment's flush wait the model keeps its
        # release law and makes such short clogs itself: they leave the intervals, as
        # the model's own do.
        ac = ac[record.clogs.index.isin(analysis.significant_clogs(record).index)]
    ac = ac[(ac >= 1) & (ac < n)]
    keep[ac - 1] = False
    if record.meta.get("clogs_from") == "stops" or record.meta.get("engine") == "experiment":
        thr = stop_threshold
        if thr is None:
            thr = float(record.meta.get("min_clog_duration", 1.0))
        keep &= dt < thr
    scene = record.scene
    masses = {s.name: s.mass for s in scene.species}
    m = ex["species"].astype(str).map(masses).to_numpy(float)[1:]
    if record.meta.get("species_known", True) is False:
        m = np.full(n - 1, scene.grain_mass)
    N = record.n_grains
    left = (N - np.arange(1, n)).astype(float)
    P = _series_pressure(record, left)
    h = physics.fill_height(scene, left)
    k = keep & (dt > 0)
    near = ex["hard_near"].to_numpy(np.int64)[1:] if "hard_near" in ex else np.full(n - 1, -1)
    return Intervals(dt[k], m[k], P[k], h[k], near[k])
