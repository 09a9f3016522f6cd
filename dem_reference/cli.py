"""``clog dem ...``: the DEM reference on the command line (registered by clogmodel.cli)."""
from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import shutil
import signal
import sys
import time
from pathlib import Path

from clogmodel.scene import SceneError

DEM_EPILOG = """\
examples:
  clog dem run --set silo.width=0.1 --set fill.grains=600 --set silo.orifice=0.012 \\
      --duration 5 --out runs/dem600
  clog dem run examples/scene.toml --seed 2 --save-packing fill.npz --duration 20
  clog dem run --packing fill.npz --duration 20 --out runs/again

--set takes section.key=value of the scene (silo, fill, mixture, species.NAME,
pairs.A-B, walls.NAME), analysis.stop_threshold and release.flush_wait (given: the
experiment's protocol, a stop is flushed only once it has lasted that long, so a clog
may end by itself; not given: the paper's DEM protocol, flushed at the first 1 s
check without exits); the reduced model's other sections are accepted and ignored.
The hydrogel's contacts relax by default (species.hyd.relax_time = 2 s,
species.hyd.relaxed_fraction = 0.4); --set species.hyd.relaxed_fraction=1 gives the
elastic Hertz-Mindlin law of the paper's DEM and LIGGGHTS. Units are SI: [m], [s], [kg], [Pa].
The DEM is expensive: about 1e6-1e7 grain-steps per second per core. The paper's
hard grains need sub-steps of ~1e-5 s; by default they take 8 of them inside each step
of ~9e-5 s of the soft contacts (multirate; --substeps 1: every contact at ~1e-5 s).

output: DIR/exits.parquet, clogs.parquet, series.parquet, record.json.
exit codes: 0 ok, 1 the run went unphysical (message names the grain),
2 bad input (nothing written).
"""


IMPORT_EPILOG = """\
example:
  clog dem export-liggghts examples/scene.toml --out deck
  (cd deck && liggghts -in in.silo -log log.liggghts)
  clog dem import-liggghts deck --out runs/liggghts
  clog validate paper-magnitudes runs/liggghts runs/dem600
  clog paper --dem runs/liggghts runs/dem600 --out report

A deck exported before it carried scene.toml: give the scene it was made from,
  clog dem import-liggghts olddeck examples/scene.toml --set silo.orifice=0.012 --out rec
(checked against the deck's header: width, height, gap, orifice, grains, x_hf).

output: RECORD_DIR/exits.parquet, clogs.parquet, series.parquet, record.json
(meta: engine "liggghts", deck = RUNDIR).
exit codes: 0 ok, 2 bad input: no exits.dump, a truncated dump or series, a run
that did not finish, no scene (one line; nothing written).
"""


def register(sub) -> None:
    """Add ``clog dem run`` to the ``clog`` subparsers."""
    dem = sub.add_parser("dem", help="the Hertz-Mindlin DEM reference (slow, physical)",
                         description="Hertz-Mindlin DEM of the quasi-2D silo.")
    dsub = dem.add_subparsers(dest="dem_command", metavar="DEM_COMMAND")
    run = dsub.add_parser("run", help="fill and discharge a silo with the DEM",
                          description="Fill the silo (or load a packing), discharge it with "
                          "the paper's clog-clearing protocol and write the record.",
                          epilog=DEM_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    from clogmodel.cli import add_scene_args
    add_scene_args(run, params=False)
    run.add_argument("--out", metavar="DIR", help="record directory (default runs/dem-<timestamp>)")
    run.add_argument("--seed", type=int, default=None, help="seed of the fill (default 0)")
    run.add_argument("--duration", type=float, default=None,
                     help="simulated discharge time [s] (default 10; with --resume: a longer "
                     "one continues the run further)")
    run.add_argument("--dt", type=float, default=None,
                     help="time step of the stiffest contacts [s] (default: the stable "
                     "limit); with multirate, the sub-step")
    run.add_argument("--substeps", type=int, default=None,
                     help="sub-steps of the hard grains' stiff contacts (hard-hard, "
                     "hard-wall) per step of the soft ones (default: as many as the soft "
                     "contacts' stable step allows, 8 for the paper's materials, when both "
                     "species are present; 1: single rate, every contact at --dt)")
    run.add_argument("--neighbor-lists", dest="neighbor_lists", default=None,
                     choices=("adaptive", "index", "fixed"),
                     help="neighbour lists: adaptive (default: a wider margin for the grains "
                     "that are fast at a rebuild, partners in index order), index (one "
                     "skin, index order: the same bits, more rebuilds) or fixed (one skin, "
                     "the cells' order: the DEM before 2026-12-25, which makes its records "
                     "again bit for bit)")
    run.add_argument("--threads", type=int, default=None,
                     help="numba threads (default 1; may change on --resume: results do not "
                     "depend on it)")
    run.add_argument("--packing", metavar="FILE.npz", help="start from a saved packing")
    run.add_argument("--fill", choices=("pour", "lattice"), default=None,
                     help="how the silo is filled: pour (default; batches poured from a band "
                     "above the bed, as the experiment and LIGGGHTS) or lattice (all grains "
                     "dropped at once under a drag: the fill of the records made before the "
                     "pour, a looser bed)")
    run.add_argument("--save-packing", metavar="FILE.npz", help="save the settled fill")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--snapshot-every", type=float, default=None, metavar="S",
                     help="particle snapshot every S simulated seconds [s], S > 0 (default: "
                     "none)")
    run.add_argument("--snapshot-formats", default=None, metavar="LIST",
                     help="of npz (for `clog dem show`), vtk (ParaView), dump (OVITO); "
                     "default all three")
    run.add_argument("--force", action="store_true",
                     help="replace a finished or interrupted run in --out (refused otherwise)")
    run.add_argument("--checkpoint-every", type=float, default=None, metavar="S",
                     help="write a checkpoint every S simulated seconds [s], S > 0 (default: "
                     "none; Ctrl-C writes one anyway)")
    run.add_argument("--resume", metavar="DIR",
                     help="continue the interrupted run of --out DIR from its checkpoint "
                     "(the record is bit-identical to an uninterrupted run); only "
                     "--threads, a longer --duration and --no-progress may be added")
    run.set_defaults(func=cmd_dem_run)
    show = dsub.add_parser("show", help="PNG of a DEM run's silo at a chosen time",
                           description="Render the silo of a DEM run (from its snapshots, "
                           "written with --snapshot-every) at the snapshot nearest to --time, "
                           "grains coloured by species, like the paper's Fig. 1.")
    show.add_argument("rundir", metavar="RUNDIR", help="DEM run directory")
    show.add_argument("--time", type=float, default=None, help="simulated time [s] "
                      "(default: the last snapshot)")
    show.add_argument("--out", metavar="PNG", help="image path (default RUNDIR/silo_<t>.png)")
    show.set_defaults(func=cmd_dem_show)
    ex = dsub.add_parser("export-liggghts", help="write the scene as a LIGGGHTS 3.8 deck",
                         description="Write in.silo and bottom.stl so that `liggghts -in "
                         "in.silo` (the paper's own DEM code) runs the same scene: materials "
                         "by type, walls, a slit bottom mesh, our pour (batches until every "
                         "grain is in, else an ERROR), settling with the orifice plugged, "
                         "discharge with the paper's clog check and flush. The run writes "
                         "exits.dump and series.txt; dem_reference.liggghts."
                         "read_liggghts_run(DIR, scene) reads them as a Record.")
    add_scene_args(ex, params=False)
    ex.add_argument("--out", required=True, metavar="DIR",
                    help="deck directory (an existing non-empty one is refused)")
    ex.add_argument("--force", action="store_true", help="replace a deck in --out")
    ex.add_argument("--seed", type=int, default=0, help="insertion seed (default 0)")
    ex.add_argument("--dt", type=float, default=None,
                    help="time step [s] (default: our DEM's stable limit for the scene)")
    ex.add_argument("--settle-time", type=float, default=1.0, help="[s] (default 1)")
    ex.add_argument("--discharge-time", type=float, default=10.0, help="[s] (default 10)")
    ex.set_defaults(func=cmd_dem_export)
    im = dsub.add_parser("import-liggghts", help="read a finished LIGGGHTS run of an "
                         "exported deck as a record",
                         description="Read the finished LIGGGHTS run of a deck from "
                         "`clog dem export-liggghts`\n(RUNDIR: in.silo, scene.toml, "
                         "exits.dump, series.txt, log.liggghts) and save it as a\nrecord "
                         "(engine liggghts) that `clog validate` and `clog paper --dem` "
                         "take like\nany other. It has no arches (completing species and "
                         "arch NaN/empty), and its\npressure is the mean vertical stress on "
                         "the bottom plate [Pa], not our DEM's\norifice bar.",
                         epilog=IMPORT_EPILOG,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    im.add_argument("rundir", metavar="RUNDIR", help="the deck directory LIGGGHTS ran in")
    im.add_argument("scene", nargs="?", metavar="SCENE.toml",
                    help="only for a deck without scene.toml (exported before the deck "
                    "carried its scene): the scene it was made from")
    im.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="SECTION.KEY=VALUE", help="with SCENE.toml (or the built-in "
                    "scene), for a deck without scene.toml: override one value (repeatable)")
    im.add_argument("--out", required=True, metavar="RECORD_DIR",
                    help="record directory (an existing non-empty one is refused)")
    im.add_argument("--force", action="store_true",
                    help="replace a record in --out (never a directory holding other files)")
    im.set_defaults(func=cmd_dem_import)
    dem.set_defaults(func=lambda args: (dem.print_help(), 2)[1])


FORMATS = ("npz", "vtk", "dump")
# flags fixed by the first run: with --resume they must be left out (or repeat its value)
FIXED_ON_RESUME = (("seed", "--seed"), ("dt", "--dt"), ("substeps", "--substeps"),
                   ("neighbor_lists", "--neighbor-lists"),
                   ("packing", "--packing"),
                   ("save_packing", "--save-packing"), ("snapshot_every", "--snapshot-every"),
                   ("snapshot_formats", "--snapshot-formats"),
                   ("checkpoint_every", "--checkpoint-every"), ("fill", "--fill"))


def _interval(flag: str, v) -> float:
    """A snapshot or checkpoint interval [s]: None (not given) is 0, none; else finite > 0."""
    if v is None:
        return 0.0
    if not (math.isfinite(v) and v > 0):
        raise SceneError(f"{flag} {v!r}: must be a finite number of seconds > 0 (leave it "
                         "out for none)")
    return float(v)


def _duration(v) -> float:
    if not (math.isfinite(v) and 0 < v <= 1e6):
        raise SceneError(f"--duration {v!r}: must be a finite number of seconds in (0, 1e6]")
    return float(v)


def _formats(text) -> tuple:
    formats = tuple(f.strip() for f in (text or ",".join(FORMATS)).split(",") if f.strip())
    for f in formats:
        if f not in FORMATS:
            raise SceneError(f"--snapshot-formats {text!r}: {f!r} is not one of npz, vtk, dump")
    return formats


def _flush_wait(args, params):
    """release.flush_wait [s] if the scene file or --set gives it (the experiment's
    protocol: a stop is flushed once it has lasted that long), else None (the paper's
    DEM protocol: flushed at the first check without exits)."""
    from clogmodel.scenefile import apply_overrides, read_toml
    d = apply_overrides(read_toml(args.scene) if args.scene else {}, args.overrides)
    given = isinstance(d.get("release"), dict) and "flush_wait" in d["release"]
    return float(params.release.flush_wait) if given else None


def _fresh_plan(args) -> dict:
    """Everything a new run needs, checked before anything is written or filled."""
    from clogmodel.outdir import check_out_dir, unique_dir
    from clogmodel.scenefile import load_scene_file

    from .silo import Packing, Protocol
    from .system import DEMSettings, resolve_steps
    scene, params = load_scene_file(args.scene, args.overrides)
    seed = 0 if args.seed is None else args.seed
    if seed < 0:
        raise SceneError(f"--seed {seed}: must be a non-negative integer")
    duration = _duration(10.0 if args.duration is None else args.duration)
    settings = DEMSettings(dt=args.dt, threads=1 if args.threads is None else args.threads,
                           substeps=args.substeps,
                           neighbor_lists=args.neighbor_lists or "adaptive")
    present = [c for c, k in ((0, scene.grains - scene.n_hard), (1, scene.n_hard)) if k > 0]
    dt, _ = resolve_steps(scene, settings, present)   # a dt or substeps too large: refused now
    plan = dict(scene=scene, seed=seed, duration=duration, settings=settings,
                protocol=Protocol(stop_threshold=params.analysis.stop_threshold,
                                  flush_wait=_flush_wait(args, params)),
                formats=_formats(args.snapshot_formats),
                snapshot_every=_interval("--snapshot-every", args.snapshot_every),
                checkpoint_every=_interval("--checkpoint-every", args.checkpoint_every),
                packing=None, fill_wall_time=0.0,
                fill_method="pour" if args.fill is None else args.fill)
    for flag in ("--snapshot-every", "--checkpoint-every"):
        v = plan[flag[2:].replace("-", "_")]
        if 0 < v < dt:
            raise SceneError(f"{flag} {v!r}: shorter than the time step {dt:.4g} s")
    if args.packing:
        plan["packing"] = Packing.load(args.packing)
        plan["packing"].check(scene)
    # the shared --out policy: a record is replaced only with --force, a directory
    # holding anything else never; the default directory is new (unique)
    out = check_out_dir(args.out, force=args.force) if args.out else unique_dir("runs", "dem-")
    stage = out.with_name(f".{out.name}.run")
    _check_not_running(stage)
    if (stage / "args.json").exists() and not args.force:
        raise SceneError(f"--out {out}: an interrupted run is there; continue it with "
                         f"--resume {out}, or pass --force to start over")
    plan.update(out=out, stage=stage)
    return plan


OWNER = "owner.txt"   # in a stage: "HOST PID" of the clog dem run working in it


def _claim(stage: Path) -> None:
    """Mark ``stage`` as this process's (HOST PID in owner.txt)."""
    from clogmodel.outdir import _host_tag
    _write_text(stage / OWNER, f"{_host_tag()} {os.getpid()}\n")


def _owner(stage: Path):
    """(host tag, pid) of the process that last worked in ``stage``, or None."""
    try:
        host, pid = (stage / OWNER).read_text().split()
        return host, int(pid)
    except (OSError, ValueError):
        return None


def _check_not_running(stage: Path) -> None:
    """Refuse a stage another live `clog dem run` works in (never touched, not even
    with --force); say in one line when a stale one, left by a run killed during its
    fill (no args.json: nothing to resume), is removed."""
    from clogmodel.outdir import _host_tag, pid_alive
    if not stage.is_dir() or stage.is_symlink():
        return
    own = _owner(stage)
    if own is not None and own[1] != os.getpid() and (
            own[0] != _host_tag() or pid_alive(own[1])):
        where = "on this machine" if own[0] == _host_tag() else "on another machine"
        raise SceneError(f"{stage}: another clog dem run (process {own[1]} {where}) is "
                         "working in it; wait for it, or choose another --out")
    if not (stage / "args.json").exists():
        shutil.rmtree(stage, ignore_errors=True)
        print(f"clog dem run: removed {stage}, left by a run killed during its fill "
              "(nothing in it to resume)", file=sys.stderr)


def _read_args_json(path: Path) -> dict:
    try:
        a = json.loads(path.read_text())
        a["scene"], a["seed"], a["duration"], a["settings"], a["protocol"]
        a["snapshot_every"], a["snapshot_formats"], a["checkpoint_every"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        why = f"missing key {e}" if isinstance(e, KeyError) else " ".join(str(e).split())
        raise SceneError(f"{path}: unreadable, truncated or not a run's arguments "
                         f"({type(e).__name__}: {why})") from None
    return a


def _resume_plan(args) -> dict:
    """The interrupted run of --resume DIR, with what may change (threads, a longer
    duration) taken from the command line and what may not refused."""
    from clogmodel.scenefile import load_scene_file
    from clogmodel.scene import scene_from_stored

    from .silo import Packing, Protocol
    from .system import DEMSettings
    out = Path(args.resume)
    stage = out.with_name(f".{out.name}.run")
    if not (stage / "args.json").exists():
        raise SceneError(f"--resume {out}: no interrupted run there (nothing in {stage})")
    _check_not_running(stage)
    if args.out is not None and Path(args.out) != out:
        raise SceneError(f"--out {args.out}: cannot change on resume (the record goes to {out})")
    a = _read_args_json(stage / "args.json")
    try:
        scene = scene_from_stored(a["scene"])
        # a run staged before multirate (no "substeps") goes on single-rate, and one
        # staged before the adaptive neighbour lists on the fixed ones, as they began
        a["settings"] = dict({"substeps": 1, "neighbor_lists": "fixed"}, **a["settings"])
        settings = DEMSettings(**a["settings"])
        protocol = Protocol(**a["protocol"])
    except (SceneError, TypeError) as e:
        raise SceneError(f"{stage / 'args.json'}: not a run's arguments ({e})") from None
    if args.scene or args.overrides:
        given, params = load_scene_file(args.scene, args.overrides)
        if (given.to_dict() != scene.to_dict()
                or params.analysis.stop_threshold != protocol.stop_threshold):
            raise SceneError("the scene (SCENE.toml, --set) cannot change on resume; leave "
                             f"them out to continue the run of {out}")
    saved = {"seed": a["seed"], "dt": a["settings"].get("dt"),
             "substeps": a["settings"].get("substeps"),
             "neighbor_lists": a["settings"]["neighbor_lists"], "packing": None,
             "save_packing": None, "snapshot_every": a["snapshot_every"] or None,
             "snapshot_formats": ",".join(a["snapshot_formats"]),
             "checkpoint_every": a["checkpoint_every"] or None,
             "fill": a.get("fill", "lattice")}   # a run staged before the pour: lattice
    for key, flag in FIXED_ON_RESUME:
        v = getattr(args, key)
        if v is not None and v != saved[key]:
            raise SceneError(f"{flag} {v}: cannot change on resume (the run has "
                             f"{saved[key] if saved[key] is not None else 'none'}); only "
                             "--threads and a longer --duration can")
    duration = a["duration"]
    if args.duration is not None:
        if _duration(args.duration) < duration:
            raise SceneError(f"--duration {args.duration!r}: shorter than the run's "
                             f"{duration!r} s; a resumed run can only go longer")
        duration = float(args.duration)
    if args.threads is not None:
        settings = DEMSettings(**dict(a["settings"], threads=args.threads))
    return dict(scene=scene, seed=a["seed"], duration=duration, settings=settings,
                protocol=protocol, formats=tuple(a["snapshot_formats"]),
                snapshot_every=a["snapshot_every"], checkpoint_every=a["checkpoint_every"],
                packing=Packing.load(stage / "packing.npz"), out=out, stage=stage,
                fill_wall_time=float(a.get("fill_wall_time", 0.0)), args_json=a)


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


def _prepare_stage(plan, args, progress) -> None:
    """A new run: the stage directory with the settled packing and args.json. Anything
    going wrong (Ctrl-C in the fill included) removes the stage again."""
    from .silo import fill
    stage = plan["stage"]
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    try:
        _claim(stage)
        t0 = time.perf_counter()
        packing = plan["packing"]
        if packing is None:
            packing = fill(plan["scene"], plan["seed"], plan["settings"], plan["protocol"],
                           progress, method=plan["fill_method"])
        plan["fill_wall_time"] = time.perf_counter() - t0
        if args.save_packing:
            packing.save(args.save_packing)
        packing.save(stage / "packing.npz")
        plan["packing"] = packing
        _write_json(stage / "args.json", {
            "scene": plan["scene"].to_dict(), "seed": plan["seed"],
            "duration": plan["duration"], "settings": plan["settings"].to_dict(),
            "protocol": plan["protocol"].to_dict(), "snapshot_every": plan["snapshot_every"],
            "snapshot_formats": list(plan["formats"]),
            "checkpoint_every": plan["checkpoint_every"],
            "fill_wall_time": plan["fill_wall_time"], "fill": plan["fill_method"]})
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _discharge(plan, progress):
    """Run the discharge of a plan; the first Ctrl-C stops it at the next chunk end
    with a checkpoint, a second one at once. Returns the Record."""
    from .silo import Discharge
    stage = plan["stage"]
    d = Discharge(plan["scene"], plan["packing"], plan["duration"], settings=plan["settings"],
                  protocol=plan["protocol"], progress=progress,
                  snapshot_every=plan["snapshot_every"], snapshot_dir=stage / "snapshots",
                  snapshot_formats=plan["formats"], checkpoint=stage / "checkpoint.npz",
                  checkpoint_every=plan["checkpoint_every"],
                  warn=lambda msg: print(f"clog dem run: warning: {msg}", file=sys.stderr),
                  wall_offset=plan["fill_wall_time"])
    plan["discharge"] = d

    from clogmodel.cli import _raise_terminated

    def first(signum, frame):
        # Ctrl-C or SIGTERM: a checkpoint at the chunk's end; a second one stops at once
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _raise_terminated)
        plan["signal"] = signum
        d.request_stop()
    try:
        old = signal.signal(signal.SIGINT, first)
        old_term = signal.signal(signal.SIGTERM, first)
    except ValueError:      # not the main thread: Ctrl-C raises as usual
        old = old_term = None
    try:
        if (plan["stage"] / "args.json").exists():
            _claim(plan["stage"])
        return d.run()
    finally:
        # this process works in the stage no more (a stopped run is resumed by another)
        (stage / OWNER).unlink(missing_ok=True)
        if old is not None:
            signal.signal(signal.SIGINT, old)
            signal.signal(signal.SIGTERM, old_term)


def _interrupted(plan, term: bool = False) -> int:
    """The one line of a run stopped by Ctrl-C (exit 130) or SIGTERM (143): what was
    saved, how to go on."""
    from .silo import time_text
    term = term or plan.get("signal") == signal.SIGTERM
    by, code = (" by SIGTERM", 143) if term else ("", 130)
    d = plan.get("discharge")
    stage = plan["stage"]
    if d is not None and math.isfinite(d.checkpoint_t):
        saved = f"the checkpoint of t = {time_text(d.checkpoint_t)} s"
    elif (stage / "checkpoint.npz").exists():
        saved = "its last checkpoint"
    elif (stage / "args.json").exists():
        saved = "the settled packing only (the discharge starts again at t = 0 s)"
    else:
        print(f"clog dem run: interrupted{by} during the fill; nothing saved (run the "
              "command again)", file=sys.stderr)
        return code
    t = f" at t = {time_text(d.system.t)} s" if d is not None else ""
    print(f"clog dem run: interrupted{by}{t}; saved {saved} in {stage}; continue with: "
          f"clog dem run --resume {shlex.quote(str(plan['out']))}", file=sys.stderr)
    return code


LONG_RUN = 120.0   # a run expected to take longer than this [s] says so first


def wall_text(seconds: float) -> str:
    """A wall time for people: 45 s, 12 min, 3.4 h."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _say_cost(plan) -> None:
    """Before a run expected to take more than LONG_RUN: grains, steps and the wall time
    expected from a short timed start (silo.estimate_cost), on stderr."""
    from .silo import estimate_cost
    sc = plan["scene"]
    if plan["packing"] is None and sc.grains < 1000 and plan["duration"] <= 10:
        return      # a small scene: seconds to a few minutes, not worth the timed start
    est = estimate_cost(sc, plan["duration"], plan["settings"], plan["protocol"],
                        fill_method=None if plan["packing"] is not None else plan["fill_method"])
    plan["estimate"] = est
    if est["wall"] < LONG_RUN:
        return
    fill = (f"fill {est['fill_steps']:,} steps ({est['fill_note']}) ~"
            f"{wall_text(est['fill_wall'])}, " if est["fill_steps"] else "")
    sub = (f" ({est['substeps']} sub-steps for the hard contacts)"
           if est.get("substeps", 1) > 1 else "")
    print(f"clog dem run: {est['grains']:,} grains, dt = {est['dt']:.3g} s{sub}: {fill}"
          f"discharge {plan['duration']:g} s = {est['discharge_steps']:,} steps ~"
          f"{wall_text(est['discharge_wall'])}; expected wall time ~{wall_text(est['wall'])} "
          f"on {est['threads']} thread(s) (from a timed start: {est['rate']:.2g} "
          "grain-steps/s for a packed silo; the discharge costs less as the silo "
          "empties; Ctrl-C in the discharge stops it with a checkpoint)", file=sys.stderr,
          flush=True)


def law_text(scene, protocol) -> str:
    """One line on the contact law and the clog protocol of a run."""
    s = scene.soft
    shear = ("" if s.shear_relaxed_fraction is None
             else f", tangential phi {s.shear_relaxed_fraction:g}")
    law = (f"hydrogel contacts relaxing (tau {s.relax_time:g} s, phi {s.relaxed_fraction:g}"
           f"{shear})" if s.relaxes else "elastic Hertz-Mindlin contacts")
    if protocol.flush_wait is None:
        return (law + ", the paper's protocol (a clog flushed at the first 1 s check "
                "without exits" + ("; --set release.flush_wait=8 lets clogs end by "
                                   "themselves)" if s.relaxes else ")"))
    return law + f", a clog flushed once it has lasted {protocol.flush_wait:g} s"


def cmd_dem_run(args) -> int:
    """Fill + discharge, staged in a hidden directory beside --out (packing, checkpoint,
    snapshots) so that a stopped or killed run continues with --resume; the record
    lands in --out only when complete. Every flag is checked before the fill."""
    from clogmodel.analysis import summary
    from clogmodel.cli import print_summary

    from .silo import DischargeInterrupted
    from .system import DEMError
    plan = _resume_plan(args) if args.resume else _fresh_plan(args)
    progress = not args.no_progress
    t0 = time.perf_counter()
    from clogmodel.outdir import clean_stale, stale_line
    note = stale_line("clog dem run", clean_stale(plan["out"].parent))
    if note:
        print(note, file=sys.stderr)
    from .engine import compile_notice
    compile_notice("clog dem run")     # before the timed start and the fill compile them
    if not args.resume:
        _say_cost(plan)
    try:
        if not args.resume:
            _prepare_stage(plan, args, progress)
        rec = _discharge(plan, progress)
    except (DischargeInterrupted, KeyboardInterrupt) as e:
        from clogmodel.cli import Terminated
        return _interrupted(plan, isinstance(e, Terminated))
    except DEMError as e:
        print(f"clog dem run: the run went unphysical: {e}", file=sys.stderr)
        return 1
    out, stage = plan["out"], plan["stage"]
    rec.save(out, overwrite=True)
    if (stage / "snapshots").exists():
        os.replace(stage / "snapshots", out / "snapshots")
    shutil.rmtree(stage, ignore_errors=True)
    scene = plan["scene"]
    print(f"clog dem run: {scene.grains} grains, x_hf = {scene.x_hf:g}, "
          f"D = {scene.silo.orifice * 1e3:g} mm, seed {rec.seed}, dt = "
          f"{rec.meta['params']['dem']['dt']:.3g} s; {law_text(scene, plan['protocol'])}")
    print_summary(summary(rec), time.perf_counter() - t0, out, counts=rec.meta.get("counts"))
    return 0


def cmd_dem_show(args) -> int:
    import numpy as np

    from clogmodel import load_record

    from .snapshots import list_snapshots, read_snapshot, render_png
    if args.time is not None and not math.isfinite(args.time):
        raise SceneError(f"--time {args.time!r}: must be a finite time [s]")
    rec = load_record(args.rundir)
    snaps = list_snapshots(args.rundir)
    if not snaps:
        raise SceneError(f"{args.rundir}: no snapshots (run `clog dem run` with "
                         "--snapshot-every S)")
    data = [read_snapshot(p) for p in snaps] if args.time is not None else [read_snapshot(
        snaps[-1])]
    if args.time is not None:
        times = np.array([float(d["t"]) for d in data])
        data = [data[int(np.abs(times - args.time).argmin())]]
    snap = data[0]
    scene = rec.scene
    out = Path(args.out) if args.out else Path(args.rundir) / f"silo_{float(snap['t']):.3f}s.png"
    render_png(snap, out, width=scene.silo.width, orifice=scene.silo.orifice)
    print(out)
    return 0


def cmd_dem_export(args) -> int:
    from clogmodel.scenefile import load_scene_file

    from .liggghts import DECK_SCENE, DeckSettings, write_deck, write_deck_scene
    from .system import DEMSettings, resolve_dt
    import shutil

    from clogmodel.outdir import check_out_dir, commit_dir, stage_dir
    scene, params = load_scene_file(args.scene, args.overrides)
    relaxing = any(sp.relaxes for sp in scene.species)
    scene = scene.elastic()           # LIGGGHTS 3.8 has no relaxing contact
    dt = args.dt if args.dt is not None else resolve_dt(scene, DEMSettings())
    deck = ("in.silo", "bottom.stl", "log.liggghts", "*.dump", "dump.*",
            "series.txt", DECK_SCENE)   # --out policy
    out = check_out_dir(args.out, force=args.force, allowed=deck, what="a LIGGGHTS deck")
    tmp = stage_dir(out)
    try:
        write_deck(scene, tmp, seed=args.seed, settings=DeckSettings(
            dt=dt, settle_time=args.settle_time, discharge_time=args.discharge_time))
        # self-describing: `clog dem import-liggghts` reads the scene back from the deck
        write_deck_scene(scene, tmp, stop_threshold=params.analysis.stop_threshold)
        commit_dir(tmp, out, allowed=deck, what="a LIGGGHTS deck", force=args.force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    path = out / "in.silo"
    print(f"{path}  (run: cd {args.out} && liggghts -in in.silo; dt = {dt:.3g} s)")
    if relaxing:
        print("note: LIGGGHTS 3.8 has no relaxing contact: the deck has the elastic "
              "Hertz-Mindlin law (as --set species.hyd.relaxed_fraction=1)")
    return 0


def _import_scene(args, rundir: Path, deck_text: str):
    """(Scene, stop_threshold, where it came from) of ``import-liggghts``: the deck's
    scene.toml, else SCENE.toml/--set (an older deck); a given scene must be the deck's."""
    from clogmodel.scenefile import load_scene_file

    from .liggghts import DECK_SCENE, check_deck_scene, read_deck_scene
    given = None
    if args.scene or args.overrides:
        given = load_scene_file(args.scene, args.overrides)
    own = read_deck_scene(rundir)
    if own is not None:
        scene, thr = own
        if given is not None and (given[0].elastic().to_dict() != scene.to_dict()
                                  or given[1].analysis.stop_threshold != thr):
            raise SceneError(f"{rundir}: the deck has its own {DECK_SCENE} and the given "
                             "scene (SCENE.toml, --set) is not it; leave them out")
        where = f"{rundir / DECK_SCENE}"
    elif given is not None:
        scene, thr = given[0].elastic(), float(given[1].analysis.stop_threshold)
        where = (args.scene or "the built-in scene") + "".join(
            f" --set {o}" for o in args.overrides)
    else:
        raise SceneError(f"{rundir}: no {DECK_SCENE} (a deck exported before it carried "
                         "its scene): give the scene it was made from, SCENE.toml and/or "
                         "--set, e.g. clog dem import-liggghts "
                         f"{shlex.quote(str(rundir))} examples/scene.toml --out RECORD_DIR")
    check_deck_scene(scene, deck_text, where=str(rundir / "in.silo"))
    return scene, thr, where


def cmd_dem_import(args) -> int:
    """``clog dem import-liggghts``: a finished LIGGGHTS run of an exported deck as a
    record. Every fault of the run directory is one line (exit 2); nothing is written
    unless the whole record is."""
    from clogmodel.analysis import summary
    from clogmodel.cli import print_summary
    from clogmodel.outdir import check_out_dir

    from .liggghts import read_liggghts_run
    t0 = time.perf_counter()
    rundir = Path(args.rundir)
    if not rundir.is_dir():
        raise SceneError(f"{rundir}: no such directory (the deck LIGGGHTS ran in)")
    try:
        deck_text = (rundir / "in.silo").read_text()
    except FileNotFoundError:
        raise SceneError(f"{rundir}: no in.silo: not a deck of clog dem export-liggghts") \
            from None
    out = check_out_dir(args.out, force=args.force)   # refused before anything is read
    scene, thr, where = _import_scene(args, rundir, deck_text)
    for name in ("exits.dump", "series.txt"):
        if not (rundir / name).is_file():
            raise SceneError(f"{rundir}: no {name}: LIGGGHTS has not run this deck (run: "
                             f"cd {shlex.quote(str(rundir))} && liggghts -in in.silo -log "
                             "log.liggghts)")
    log = rundir / "log.liggghts"
    if log.is_file():
        text = log.read_text(errors="replace")
        if "DISCHARGED:" not in text:
            last = next((ln for ln in reversed(text.splitlines()) if "ERROR" in ln), "")
            raise SceneError(f"{log}: the run did not finish (no DISCHARGED line"
                             + (f"; {' '.join(last.split())}" if last else "") + ")")
    else:
        print(f"clog dem import-liggghts: warning: {rundir}: no log.liggghts: whether the "
              "run finished and the grains it deleted are unknown", file=sys.stderr)
    try:
        rec = read_liggghts_run(rundir, scene, stop_threshold=thr)
    except (ValueError, IndexError, KeyError) as e:
        raise SceneError(f"{rundir}: not a finished run of the deck: "
                         f"{' '.join(str(e).split())}") from None
    rec.meta["deck"] = str(rundir.resolve())
    rec.meta["scene_from"] = where
    rec.save(out, overwrite=args.force)
    print(f"clog dem import-liggghts: {scene.grains} grains, x_hf = {scene.x_hf:g}, "
          f"D = {scene.silo.orifice * 1e3:g} mm, seed {rec.seed}, dt = "
          f"{rec.meta['params']['dem']['dt']:.3g} s (LIGGGHTS run in {rundir})")
    print_summary(summary(rec), time.perf_counter() - t0, out, counts=rec.meta.get("counts"))
    return 0
