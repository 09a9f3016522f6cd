"""The record of one discharge: written by every engine, read by everything downstream.

A :class:`Record` has three tables and a provenance dict:

exits   one row per grain that left: ``t`` [s], ``grain`` (id), ``species`` (name),
        ``hard_near`` (hard grains near the orifice, -1 if the engine does not model
        it: the reduced model's reservoir as the grain arrived, itself included; the
        DEM's above the orifice within its near radius as the grain left); the DEM
        adds ``v_exit``, the vertical velocity [m/s] (< 0 downwards) as the centre fell
        below y = -d.
clogs   one row per blocking event: ``start``, ``end``, ``duration`` [s], ``ended``
        ("released" by itself, "flushed" by air, "blocked" still at the end),
        ``n_out`` (grains out before it), ``completing`` (species of the grain that
        completed the arch; missing (NaN) when the engine cannot tell), ``arch_size``, ``arch`` (species by site
        from one orifice edge to the other, joined by "|"; the first and last sites
        are lateral, the others central), ``arch_hard``, ``arch_hard_lateral``,
        ``shell_size``, ``shell_hard`` (hard grains in the next shell), ``hard_near``,
        ``fill_height`` [m] and ``pressure`` [Pa] at the clog.
series  the fill as a function of time: ``t`` [s], ``grains_left``,
        ``fill_height`` [m], ``pressure`` [Pa] (orifice pressure).

In the reduced model the first grain to leave after a clog (or at the start) passes
without a blocking trial (Thomas & Durian: the grain that completed the arch passes
first once the arch breaks); every later exit is a trial that did not block, and
every clog is one that did. The orifice pressure of an exit is that of the series at
its time (interpolated; the series is sampled every N/2000 exits).

``meta`` holds the provenance (scene, model parameters and the name of their set,
``param_set``, seed, engine, version, how the run ended, its simulated and wall time),
``n_arches`` (arches of any length: every row of the clogs table; records written
before it say ``n_clogs``, read as ``n_arches``) and, on disk, ``counts``: the summary's
counts with their definitions (:func:`clogmodel.analysis.counts`: stops >= the
threshold and how they ended, avalanches, the arches of the stops, arches of any
length), computed from the tables when the record is written.

On disk a record is a directory with ``exits.parquet``, ``clogs.parquet``,
``series.parquet`` and ``record.json``. :meth:`Record.save` writes it atomically: a
crash leaves either the previous complete record or none.
"""
from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Record", "load_record", "RecordError", "EXIT_COLUMNS", "CLOG_COLUMNS",
           "SERIES_COLUMNS"]

from .clogs import ENDED  # noqa: E402  (re-exported: records name how clogs end)

FORMAT = "clogmodel-record/1"
EXIT_COLUMNS = ("t", "grain", "species", "hard_near")
CLOG_COLUMNS = ("start", "end", "duration", "ended", "n_out", "completing", "arch_size",
                "arch", "arch_hard", "arch_hard_lateral", "shell_size", "shell_hard",
                "hard_near", "fill_height", "pressure")
SERIES_COLUMNS = ("t", "grains_left", "fill_height", "pressure")


class RecordError(ValueError):
    """A record directory that is missing, incomplete or malformed."""


def _json_safe(x):
    """inf/nan are not JSON: store them as strings and read them back."""
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else ("-inf" if x < 0 else "nan")
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return _json_safe(x.item())
    return x


def _json_restore(x):
    if x in ("inf", "-inf", "nan"):
        return float(x)
    if isinstance(x, dict):
        return {k: _json_restore(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_restore(v) for v in x]
    return x


@dataclass
class Record:
    """One discharge: ``exits``, ``clogs``, ``series`` (DataFrames) and ``meta`` (dict).

    See the module docstring for the columns and their units.
    """
    exits: pd.DataFrame
    clogs: pd.DataFrame
    series: pd.DataFrame
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.meta = normalized_meta(self.meta)

    # -- convenience -----------------------------------------------------------
    @property
    def scene(self):
        """The Scene this record was made from."""
        from .scene import scene_from_stored
        return scene_from_stored(self.meta["scene"])

    @property
    def engine(self) -> str:
        return self.meta.get("engine", "")

    @property
    def seed(self):
        return self.meta.get("seed")

    @property
    def n_grains(self) -> int:
        """Grains in the fill."""
        return int(self.meta["n_grains"])

    @property
    def n_out(self) -> int:
        """Grains that left through the orifice."""
        return int(self.meta.get("n_out", len(self.exits)))

    @property
    def t_end(self) -> float:
        """Simulated time at the end of the record [s]."""
        return float(self.meta["t_end"])

    # -- persistence -------------------------------------------------------------
    def save(self, directory, *, overwrite: bool = True, extra=None) -> Path:
        """Write the record to ``directory`` atomically and return its path.

        The files are written to a sibling temporary directory, flushed to disk and
        then renamed into place (see :mod:`clogmodel.outdir`): a failed write leaves
        nothing behind and an existing record is replaced only by a complete new one.
        Only a record is ever replaced (``overwrite=False``: not even that): a file, or
        a directory holding anything but record files, is refused with
        :class:`~clogmodel.outdir.OutError` and left as it is. ``extra(tmp)`` may add
        files (e.g. discharge.png) to the staged directory before the rename."""
        from .outdir import OutExists, check_out_dir, commit_dir, stage_dir
        directory = Path(directory)
        if not overwrite and directory.exists() and (
                not directory.is_dir() or os.listdir(directory)):
            raise OutExists(f"{directory} exists (pass overwrite=True to replace a record)")
        check_out_dir(directory, force=True, flag="record directory")
        tmp = stage_dir(directory)
        try:
            self.exits.to_parquet(tmp / "exits.parquet", index=False)
            self.clogs.to_parquet(tmp / "clogs.parquet", index=False)
            self.series.to_parquet(tmp / "series.parquet", index=False)
            from .analysis import counts
            # what the summary says, from these tables (kept in memory too: a record
            # read back has the meta it was saved with)
            self.meta["counts"] = counts(self)
            meta = dict(self.meta)
            meta["format"] = FORMAT
            with open(tmp / "record.json", "w") as f:
                json.dump(_json_safe(meta), f, indent=1, sort_keys=True)
            if extra is not None:
                extra(tmp)
            for name in os.listdir(tmp):
                if not (tmp / name).is_file():
                    continue
                fd = os.open(tmp / name, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            commit_dir(tmp, directory, force=overwrite)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return directory

    @classmethod
    def load(cls, directory) -> "Record":
        """Read a record directory written by :meth:`save`."""
        return load_record(directory)


def normalized_meta(meta) -> dict:
    """``meta`` with the names of today: ``n_clogs`` (the name before ``n_arches``:
    every arch, of any length) is read as ``n_arches``; a copy when anything changed."""
    if not isinstance(meta, dict) or "n_clogs" not in meta:
        return meta
    meta = dict(meta)
    meta["n_arches"] = meta.pop("n_clogs")
    return meta


def hydrogel_law(meta) -> tuple[float, float] | None:
    """The relaxing contact law a DEM record's soft species ran, from its metadata
    (``meta["scene"]["species"]``, as written in record.json): (relax_time [s],
    relaxed_fraction [-]), or None for the elastic law (a relaxed fraction of 1, no
    relaxation time, a record written before the relax fields, or no soft species)."""
    species = ((meta or {}).get("scene") or {}).get("species") or {}
    soft = [t for t in species.values() if isinstance(t, dict) and t.get("soft")]
    if not soft:
        return None
    tau = float(soft[0].get("relax_time", 0.0) or 0.0)
    phi = float(soft[0].get("relaxed_fraction", 1.0))
    return (tau, phi) if tau > 0.0 and phi < 1.0 else None


def record_meta(directory) -> dict:
    """A record's record.json alone (no tables), {} when it cannot be read."""
    try:
        meta = json.loads((Path(directory) / "record.json").read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def load_record(directory) -> Record:
    """Read a record directory (exits/clogs/series parquet + record.json)."""
    import pandas as pd
    d = Path(directory)
    if not d.is_dir():
        raise RecordError(f"{d}: no such record directory")
    try:
        with open(d / "record.json") as f:
            meta = _json_restore(json.load(f))
    except FileNotFoundError:
        raise RecordError(f"{d}: no record.json (not a record, or an incomplete one)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RecordError(f"{d}/record.json: not valid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise RecordError(f"{d}/record.json: not a record's metadata (a JSON object)")
    if meta.get("format") != FORMAT:
        raise RecordError(f"{d}: format {meta.get('format')!r}, expected {FORMAT!r}")
    tables = {}
    for name, cols in (("exits", EXIT_COLUMNS), ("clogs", CLOG_COLUMNS),
                       ("series", SERIES_COLUMNS)):
        try:
            df = pd.read_parquet(d / f"{name}.parquet")
        except FileNotFoundError:
            raise RecordError(f"{d}: {name}.parquet missing") from None
        except (OSError, ValueError) as e:   # truncated or not Parquet (pyarrow errors)
            why = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise RecordError(f"{d}/{name}.parquet: unreadable, truncated or not Parquet "
                              f"({why})") from None
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise RecordError(f"{d}/{name}.parquet: missing columns {missing}")
        tables[name] = df
    meta.pop("format", None)
    return Record(tables["exits"], tables["clogs"], tables["series"], meta)


def empty_tables(species_names) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Empty exits, clogs and series tables with the right dtypes."""
    import pandas as pd
    exits = pd.DataFrame({
        "t": np.zeros(0), "grain": np.zeros(0, np.int64),
        "species": pd.Categorical.from_codes(np.zeros(0, np.int8), list(species_names)),
        "hard_near": np.zeros(0, np.int16)})
    clogs = make_clogs_frame(np.zeros(0), np.zeros(0), np.zeros((0, 10), np.int64),
                             np.zeros((0, 6), np.int8), np.zeros(0), np.zeros(0),
                             species_names)
    series = pd.DataFrame({"t": np.zeros(0), "grains_left": np.zeros(0, np.int64),
                           "fill_height": np.zeros(0), "pressure": np.zeros(0)})
    return exits, clogs, series


def arch_strings(arch: np.ndarray, species_names) -> list[str]:
    """int8[n, 6] species codes by site (-1 empty) -> 'a|b|c' strings."""
    names = list(species_names)
    out = []
    for row in arch.tolist():
        out.append("|".join(names[c] for c in row if c >= 0))
    return out


def make_clogs_frame(start, duration, ints, arch, fill_height, pressure, species_names,
                     ended_codes=None) -> pd.DataFrame:
    """Build the clogs table from columns (used by every engine).

    ints columns: n_out, ended, arch_size, completing, arch_hard, arch_hard_lateral,
    shell_hard, shell_size, hard_near, grains_left (the kernel's layout)."""
    import pandas as pd
    names = list(species_names)
    ended = ints[:, 1] if ended_codes is None else ended_codes
    completing = ints[:, 3]
    return pd.DataFrame({
        "start": np.asarray(start, float),
        "end": np.asarray(start, float) + np.asarray(duration, float),
        "duration": np.asarray(duration, float),
        "ended": pd.Categorical.from_codes(np.asarray(ended, np.int8), list(ENDED)),
        "n_out": ints[:, 0].astype(np.int64),
        "completing": pd.Categorical.from_codes(np.asarray(completing, np.int8), names),
        "arch_size": ints[:, 2].astype(np.int16),
        "arch": arch_strings(arch, names),
        "arch_hard": ints[:, 4].astype(np.int16),
        "arch_hard_lateral": ints[:, 5].astype(np.int16),
        "shell_size": ints[:, 7].astype(np.int16),
        "shell_hard": ints[:, 6].astype(np.int16),
        "hard_near": ints[:, 8].astype(np.int16),
        "fill_height": np.asarray(fill_height, float),
        "pressure": np.asarray(pressure, float),
    })
