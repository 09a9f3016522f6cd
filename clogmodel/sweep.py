"""What-if sweeps: many discharges over a grid or a random design of scene and model
parameters, on all local cores or on a dask.distributed cluster.

A sweep file (TOML)::

    [sweep]
    seed = 42               # the sweep's seed; each run's seed derives from it and the point
    repetitions = 10        # seeds per point
    scene = "scene.toml"    # optional base scene file, relative to the sweep file
    params = "paper-magnitudes"   # optional: the model's parameters, a built-in set or a
                            # parameter file (relative to the sweep file); clog sweep
                            # --params overrides it
    engine = "clogmodel"    # the reduced model; "dem_reference" runs the DEM (slow)
    duration = 10.0         # DEM only: simulated discharge time per run [s]
    checkpoint_every = 1.0  # DEM only: checkpoint interval of each run [s simulated]

    [base]                  # optional: any scene/model values, as in a scene file
    fill.grains = 10000

    [grid]                  # full factorial over dotted keys ...
    "silo.orifice" = [0.011, 0.012, 0.013]
    "mixture.x_hf" = [0.0, 0.05, 0.10]

    [random]                # ... or n points drawn uniformly in [lo, hi] per key
    n = 200
    "silo.orifice" = [0.0105, 0.014]

    [[points]]              # ... or the points of a design, one table each (same keys)
    "silo.orifice" = 0.011
    "mixture.x_hf" = 0.05

Results stream into ``OUT/results/part-*.parquet`` (one row per run: point, repetition,
seed, the parameters, summary statistics) as chunks finish; running the same command
again skips the runs already there, so a killed sweep continues where it stopped.
A run's seed depends only on the sweep seed, the point's parameter values and the
repetition, so results do not depend on where or in which order they ran.

With ``engine = "dem_reference"`` each run is one DEM fill + discharge (a task of its
own) and its full record is kept in ``OUT/records/<point>-<repetition>/``. A DEM run
checkpoints every simulated second beside its record, so after a lost worker the
same command continues it from its last checkpoint (on a cluster OUT must be on a
filesystem every worker sees).
"""
from __future__ import annotations

import itertools
import json
import os
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .scene import SceneError

__all__ = ["Sweep", "load_sweep", "run_sweep", "read_results", "run_seed", "SUMMARY_COLUMNS"]

SUMMARY_COLUMNS = ("grains_out", "t_end", "clogs", "clogs_all", "released_share", "flushed",
                   "avalanches", "mean_avalanche", "X_hf", "p_ratio_eq2", "flow_rate",
                   "wall_time")


@dataclass(frozen=True)
class Sweep:
    """A sweep: base settings (nested dict in the scene-file layout), the points (each
    a dict of dotted key -> value), repetitions, the sweep seed and the engine."""
    base: dict
    points: tuple
    repetitions: int = 1
    seed: int = 0
    engine: str = "clogmodel"
    keys: tuple = field(default=())
    duration: float = 10.0
    checkpoint_every: float = 1.0

    def point_key(self, i: int) -> str:
        return json.dumps(self.points[i], sort_keys=True)

    @property
    def n_runs(self) -> int:
        return len(self.points) * self.repetitions


def run_seed(sweep_seed: int, point_key: str, repetition: int) -> int:
    """The seed of one run: a function of the sweep seed, the point and the repetition."""
    ss = np.random.SeedSequence([sweep_seed, zlib.crc32(point_key.encode()), repetition])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def _dotted_to_nested(d: dict) -> dict:
    """{"silo.orifice": 0.012} -> {"silo": {"orifice": 0.012}}"""
    out: dict = {}
    for key, v in d.items():
        parts = key.split(".")
        if len(parts) < 2:
            raise SceneError(f"{key}: a sweep key must be section.key (e.g. silo.orifice)")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = v
    return out


def _merge(a: dict, b: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in a.items()}
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def load_sweep(path, params=None) -> Sweep:
    """Read and validate a sweep file (every point is checked to build a valid scene).
    ``params``: the model's parameter set (a built-in name or a file), in place of the
    file's ``sweep.params``. Precedence: built-in defaults < params < sweep.scene <
    [base] < each point."""
    from .scene import did_you_mean
    from .scenefile import read_toml
    path = Path(path)
    d = read_toml(path, "sweep file")
    if not d:
        raise SceneError(f"{path}: an empty sweep file (see examples/sweep.toml)")
    for k in d:
        if k not in ("sweep", "base", "grid", "random", "points"):
            raise SceneError(f"{k}: unknown section of a sweep file"
                             f"{did_you_mean(k, ('sweep', 'base', 'grid', 'random', 'points'))}"
                             " (sweep, base, grid, random, points)")
    s = d.get("sweep", {})
    keys_ = ("seed", "repetitions", "scene", "params", "engine", "duration",
             "checkpoint_every")
    for k in s:
        if k not in keys_:
            raise SceneError(f"sweep.{k}: unknown key{did_you_mean(k, keys_)} (seed, "
                             "repetitions, scene, params, engine, duration, checkpoint_every)")
    seed, reps = s.get("seed", 0), s.get("repetitions", 1)
    if not isinstance(seed, int) or seed < 0:
        raise SceneError(f"sweep.seed = {seed!r}: must be a non-negative integer")
    if not isinstance(reps, int) or reps < 1:
        raise SceneError(f"sweep.repetitions = {reps!r}: must be a positive integer")
    engine = s.get("engine", "clogmodel")
    from .engines import engine_names
    if engine not in engine_names():
        raise SceneError(f"sweep.engine = {engine!r}: one of {', '.join(engine_names())}")
    duration = s.get("duration", 10.0)
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or duration <= 0:
        raise SceneError(f"sweep.duration = {duration!r}: must be > 0 [s]")
    ckpt = s.get("checkpoint_every", 1.0)
    if isinstance(ckpt, bool) or not isinstance(ckpt, (int, float)) or not ckpt > 0:
        raise SceneError(f"sweep.checkpoint_every = {ckpt!r}: must be > 0 [s]")
    base = {}
    if "scene" in s:
        scene_path = (path.parent / s["scene"])
        if not scene_path.exists():
            raise SceneError(f"sweep.scene = {s['scene']!r}: no such file")
        base = read_toml(scene_path)
    pset = params if params is not None else s.get("params")
    if pset is not None:
        from .params import param_set_names
        from .scenefile import read_params_file
        if not isinstance(pset, str) or not pset:
            raise SceneError(f"sweep.params = {pset!r}: a built-in set's name or a file")
        if pset not in param_set_names() and params is None:
            pset = str(path.parent / pset)      # a file named in the sweep file
        base = _merge(read_params_file(pset), base)
    base = _merge(base, d.get("base", {}))
    if sum(k in d for k in ("grid", "random", "points")) > 1:
        raise SceneError("give one of [grid], [random] or [[points]]")
    if "points" in d:
        pts = d["points"]
        if not isinstance(pts, list) or not pts or not all(isinstance(p, dict) and p
                                                           for p in pts):
            raise SceneError("points: must be one or more [[points]] tables of dotted keys")
        keys = tuple(pts[0])
        for i, p in enumerate(pts):
            if set(p) != set(keys):
                raise SceneError(f"points[{i}]: keys {sorted(p)}; every point must give "
                                 f"the same keys as the first ({', '.join(keys)})")
        seen = set()
        for i, p in enumerate(pts):
            k = json.dumps(p, sort_keys=True)
            if k in seen:
                raise SceneError(f"points[{i}]: the same point twice (a replicate is a "
                                 "repetition: sweep.repetitions, or a sweep of its own)")
            seen.add(k)
        points = tuple({k: p[k] for k in keys} for p in pts)
    elif "grid" in d:
        g = d["grid"]
        keys = tuple(g)
        for k, v in g.items():
            if not isinstance(v, list) or not v:
                raise SceneError(f"grid.{k} = {v!r}: must be a non-empty list of values")
        points = tuple(dict(zip(keys, combo)) for combo in itertools.product(*g.values()))
    elif "random" in d:
        r = dict(d["random"])
        n = r.pop("n", None)
        if not isinstance(n, int) or n < 1:
            raise SceneError(f"random.n = {n!r}: must be a positive integer")
        keys = tuple(r)
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EED]))
        cols = {}
        for k, v in r.items():
            if not (isinstance(v, list) and len(v) == 2 and all(
                    isinstance(x, (int, float)) for x in v) and v[0] <= v[1]):
                raise SceneError(f"random.{k} = {v!r}: must be [low, high]")
            cols[k] = rng.uniform(v[0], v[1], n)
        points = tuple({k: float(cols[k][i]) for k in keys} for i in range(n))
    else:
        keys, points = (), ({},)
    sweep = Sweep(base=base, points=points, repetitions=reps, seed=seed, engine=engine,
                  keys=keys, duration=float(duration), checkpoint_every=float(ckpt))
    for i, p in enumerate(sweep.points):  # fail now, not on a worker in an hour
        try:
            _build(sweep.base, p)
        except SceneError as e:
            raise SceneError(f"sweep point {i} {sweep.point_key(i)}: {e}") from None
    return sweep


def point_scenes(sweep: Sweep) -> list:
    """The Scene of each point of the sweep, in order."""
    return [_build(sweep.base, p)[0] for p in sweep.points]


def sweep_params_spec(path):
    """The parameter set a sweep file names in ``sweep.params`` (a built-in set's name,
    or its file relative to the sweep file), or None."""
    from .params import param_set_names
    from .scenefile import read_toml
    spec = read_toml(path, "sweep file").get("sweep", {}).get("params")
    if not isinstance(spec, str) or not spec:
        return None
    return spec if spec in param_set_names() else str(Path(path).parent / spec)


def _build(base: dict, point: dict):
    from .scenefile import build
    return build(_merge(base, _dotted_to_nested(point)))


def _run_chunk(base: dict, tasks: list, engine: str = "clogmodel", duration: float = 10.0,
               records_dir: str | None = None, checkpoint_every: float = 1.0) -> list[dict]:
    """Run a chunk of (point index, point, repetition, seed) tasks; one row each. The
    reduced model runs each point's repetitions in one batch call
    (:func:`clogmodel.model.summaries_prepared`: one preparation, one nogil kernel call);
    another engine (from the :mod:`clogmodel.engines` registry) one run per task."""
    from .model import Prepared, summaries_prepared
    rows = []
    j = 0
    while j < len(tasks):
        i, point = tasks[j][0], tasks[j][1]
        if engine != "clogmodel":
            group = tasks[j:j + 1]
            sums = [_engine_point(engine, base, point, i, group[0][2], group[0][3], duration,
                                  records_dir, checkpoint_every)]
        else:
            e = j
            while e < len(tasks) and tasks[e][0] == i:
                e += 1
            group = tasks[j:e]
            sums = summaries_prepared(Prepared(*_build(base, point), True),
                                      [t[3] for t in group])
        key = json.dumps(point, sort_keys=True)
        for (_, _, rep, seed), s in zip(group, sums):
            row = {"point": i, "repetition": rep, "seed": seed, "point_key": key}
            row.update(point)
            row.update({k: s[k] for k in SUMMARY_COLUMNS})
            rows.append(row)
        j += len(group)
    return rows


def _protocol(base: dict, point: dict) -> dict:
    """The experiment's protocol for a slow engine, when the sweep gives it:
    ``{"flush_wait": s}`` if the base or the point sets ``release.flush_wait`` [s] (a
    stop is flushed once it has lasted that long; a clog may end by itself before),
    else ``{}`` (the engine's own protocol: the DEM's is the paper's, a clog cleared at
    the first check without exits)."""
    d = _merge(base, _dotted_to_nested(point))
    rel = d.get("release")
    if isinstance(rel, dict) and "flush_wait" in rel:
        return {"flush_wait": float(rel["flush_wait"])}
    return {}


def _engine_point(engine, base, point, i, rep, seed, duration, records_dir,
                  checkpoint_every=1.0):
    """One run of a slow engine (the DEM) in a sweep. With a records directory it runs
    resumably (its state beside its record, a checkpoint every ``checkpoint_every``
    simulated seconds), so a run whose worker was lost continues from its last
    checkpoint when the sweep is run again; its record is kept in
    ``records_dir/<point>-<repetition>``."""
    from .analysis import summary
    from .engines import engine as get_engine
    from .record import load_record
    eng = get_engine(engine)
    scene = _build(base, point)[0]
    proto = _protocol(base, point)
    if not records_dir:
        return summary(eng.simulate(scene, seed=seed, duration=duration, **proto))
    name = f"{i:05d}-{rep:03d}"
    done = Path(records_dir) / name
    if (done / "record.json").exists():  # finished, but killed before its row was written
        return summary(load_record(done))
    stage = Path(records_dir) / f".{name}.run"
    rec = eng.simulate_resumable(scene, seed, duration, stage, checkpoint_every, **proto)
    rec.save(done)
    eng.discard(stage)
    return summary(rec)


SWEEP_ENTRIES = ("sweep.json", "results", "records", "plots", ".lock")


def _warn(msg: str) -> None:
    print(f"clog sweep: warning: {msg}", file=sys.stderr)


def _read_part(p: Path) -> pd.DataFrame:
    df = pd.read_parquet(p)
    missing = [c for c in ("point_key", "repetition") if c not in df.columns]
    if missing:
        raise ValueError(f"no column(s) {missing}")
    return df


def read_results(out_dir, *, set_aside: bool = False) -> pd.DataFrame:
    """All rows written so far by a sweep into ``out_dir``, one per (point,
    repetition) (a run written twice, e.g. by two sweeps that raced, counts once).
    A corrupt or truncated part is named in a warning and skipped; with
    ``set_aside`` (the running sweep, under its lock) it is renamed to
    ``*.corrupt`` (never deleted) so that its runs are computed again."""
    parts = sorted((Path(out_dir) / "results").glob("part-*.parquet"))
    frames = []
    for p in parts:
        try:
            frames.append(_read_part(p))
        except (OSError, ValueError) as e:
            why = (str(e).splitlines() or [type(e).__name__])[0]
            if set_aside:
                bad = p.with_name(p.name + ".corrupt")
                os.replace(p, bad)
                _warn(f"{p} is corrupt or truncated ({why}): set aside as {bad.name}; its "
                      "runs are computed again")
            else:
                _warn(f"{p} is corrupt or truncated ({why}): skipped")
    if not frames:
        return pd.DataFrame()
    df = pd.concat(frames, ignore_index=True)
    return df.drop_duplicates(["point_key", "repetition"], keep="first", ignore_index=True)


class SweepLock:
    """An exclusive, non-blocking lock on a sweep directory (``fcntl.flock`` on
    ``OUT/.lock``, holding the owner's pid): a second sweep on the same directory is
    refused instead of running every run twice. Released when the process ends,
    however it ends."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / ".lock"
        self.fd = None

    def __enter__(self):
        import fcntl
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                pid = os.read(fd, 32).decode(errors="replace").strip() or "?"
            finally:
                os.close(fd)
            raise SceneError(f"another sweep is running in {self.path.parent} (pid {pid}); "
                             "wait for it to finish (then run this again to continue)") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)   # closing releases the flock
            self.fd = None
        return False


class _Writer:
    """Buffers rows and writes them as atomic Parquet parts (a failed write leaves no
    partial file)."""

    def __init__(self, out_dir: Path, every_s: float = 2.0, every_rows: int = 5000):
        self.dir = out_dir / "results"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.rows: list = []
        self.last = time.monotonic()
        self.every_s, self.every_rows = every_s, every_rows
        self.n = len(list(self.dir.glob("part-*.parquet*")))

    def add(self, rows):
        self.rows.extend(rows)
        if len(self.rows) >= self.every_rows or time.monotonic() - self.last > self.every_s:
            self.flush()

    def flush(self):
        if not self.rows:
            return
        while True:
            name = f"part-{self.n:06d}-{os.getpid()}.parquet"
            if not (self.dir / name).exists():
                break
            self.n += 1
        tmp = self.dir / f".{name}.tmp"
        try:
            pd.DataFrame(self.rows).to_parquet(tmp, index=False)
            os.replace(tmp, self.dir / name)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self.n += 1
        self.rows = []
        self.last = time.monotonic()


def _prepare_dir(out_dir: Path, spec: dict, force: bool) -> None:
    """Under the lock: continue the same sweep, start a new one in an empty (or, with
    force, a sweep's) directory; refuse anything else. Partial writes are cleaned."""
    from .outdir import check_out_dir, foreign_entries
    spec_path = out_dir / "sweep.json"
    want = json.loads(json.dumps(spec))
    if spec_path.exists():
        try:
            old = json.loads(spec_path.read_text())
        except (ValueError, UnicodeDecodeError) as e:
            if not force:
                raise SceneError(f"{spec_path}: truncated or not valid JSON ({e}); the sweep "
                                 "there cannot be continued: choose another --out, or pass "
                                 "--force to start it over") from None
            old = None
        if old == want:
            for tmp in (out_dir / "results").glob(".part-*.tmp"):
                tmp.unlink()
                _warn(f"removed a partial write {tmp}")
            return
        if not force:
            raise SceneError(f"{out_dir}: holds a different sweep; use another --out, or pass "
                             "--force to replace it")
    if foreign_entries(out_dir, SWEEP_ENTRIES):   # refused even with --force
        check_out_dir(out_dir, force=True, allowed=SWEEP_ENTRIES, what="a sweep")
    if not force and not spec_path.exists() and any(
            n != ".lock" for n in os.listdir(out_dir)):
        raise SceneError(f"{out_dir}: holds sweep results without their sweep.json; choose "
                         "another --out, or pass --force to replace them")
    if force:   # replace the old sweep (only sweep entries are here)
        import shutil
        import tempfile
        from .outdir import temp_prefix
        old = Path(tempfile.mkdtemp(prefix=temp_prefix(out_dir.name, "old"),
                                    dir=out_dir.parent))
        for name in os.listdir(out_dir):
            if name != ".lock":
                os.replace(out_dir / name, old / name)
        shutil.rmtree(old, ignore_errors=True)
    tmp = out_dir / ".sweep.json.tmp"
    try:
        tmp.write_text(json.dumps(spec, indent=1))
        os.replace(tmp, spec_path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def run_sweep(sweep: Sweep, out_dir, *, scheduler: str | None = None, workers: int | None = None,
              chunk: int = 64, progress: bool = True, force: bool = False) -> pd.DataFrame:
    """Run every (point, repetition) of ``sweep`` not yet in ``out_dir``; returns all
    results (``attrs["nothing_to_do"]`` is True when every run was there already).
    ``scheduler``: address of a dask.distributed scheduler (else local threads,
    ``workers`` of them, default all cores). ``out_dir`` holding the same sweep is
    continued; another sweep there is refused unless ``force`` (which replaces it);
    a directory holding anything else is refused. One sweep at a time per directory
    (:class:`SweepLock`)."""
    from .outdir import OutError, check_out_dir, foreign_entries
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutError(f"--out {out_dir}: is a file, not a directory")
    if not out_dir.exists():
        check_out_dir(out_dir)   # the working directory, a parent that is a file ...
    elif foreign_entries(out_dir, SWEEP_ENTRIES):   # before the lock file is made there
        check_out_dir(out_dir, force=True, allowed=SWEEP_ENTRIES, what="a sweep")
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = {"seed": sweep.seed, "repetitions": sweep.repetitions, "engine": sweep.engine,
            "base": sweep.base, "points": list(sweep.points)}
    if sweep.engine != "clogmodel":
        spec["duration"] = sweep.duration
        chunk = 1  # a DEM run is a task of its own
    with SweepLock(out_dir):
        _prepare_dir(out_dir, spec, force)
        return _run_locked(sweep, out_dir, scheduler, workers, chunk, progress)


def _ignore_further_interrupts() -> None:
    """After the first Ctrl-C, a second one must not break the saving of the results."""
    import signal
    import threading
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_locked(sweep, out_dir, scheduler, workers, chunk, progress) -> pd.DataFrame:
    from tqdm.auto import tqdm
    done = read_results(out_dir, set_aside=True)
    done_keys = set(zip(done["point_key"], done["repetition"])) if len(done) else set()
    tasks = []
    for i in range(len(sweep.points)):
        key = sweep.point_key(i)
        for rep in range(sweep.repetitions):
            if (key, rep) not in done_keys:
                tasks.append((i, sweep.points[i], rep, run_seed(sweep.seed, key, rep)))
    if not tasks:
        done.attrs["nothing_to_do"] = True
        return done
    chunks = [tasks[j:j + chunk] for j in range(0, len(tasks), chunk)]
    extra = (sweep.engine, sweep.duration, str(out_dir / "records"), sweep.checkpoint_every)
    writer = _Writer(out_dir)
    bar = tqdm(total=sweep.n_runs, initial=sweep.n_runs - len(tasks), disable=not progress,
               desc="sweep", unit="run")
    try:
        if scheduler:
            from distributed import Client, as_completed
            with Client(scheduler) as client:
                futures = [client.submit(_run_chunk, sweep.base, c, *extra, pure=False)
                           for c in chunks]
                for fut in as_completed(futures):
                    rows = fut.result()
                    writer.add(rows)
                    bar.update(len(rows))
        else:
            from concurrent.futures import ThreadPoolExecutor, as_completed as done_iter
            pool = ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1)
            wait = True
            try:
                futures = [pool.submit(_run_chunk, sweep.base, c, *extra) for c in chunks]
                for fut in done_iter(futures):
                    rows = fut.result()
                    writer.add(rows)
                    bar.update(len(rows))
            except KeyboardInterrupt:
                # the first Ctrl-C stops: keep what finished, start nothing more and do
                # not wait for the runs in flight (a DEM run keeps its last checkpoint)
                _ignore_further_interrupts()
                wait = False
                raise
            finally:   # on an error, do not run the chunks not yet started
                pool.shutdown(wait=wait, cancel_futures=True)
    finally:
        try:
            writer.flush()  # what finished is kept, whatever stopped us
        finally:
            bar.close()
    return read_results(out_dir)
