"""``clog dem ...``: the DEM reference on the command line (registered by clogmodel.cli)."""
from __future__ import annotations

import argparse
import datetime as _dt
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
pairs.A-B, walls.NAME) and analysis.stop_threshold; the reduced model's other
sections are accepted and ignored. Units are SI: [m], [s], [kg], [Pa].
The DEM is expensive: about 1e6-1e7 grain-steps per second per core, with
time steps of ~1e-5 s for the paper's hard grains.

output: DIR/exits.parquet, clogs.parquet, series.parquet, record.json.
exit codes: 0 ok, 1 the run went unphysical (message names the grain),
2 bad input (nothing written).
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
    run.add_argument("--seed", type=int, default=0, help="seed of the fill (default 0)")
    run.add_argument("--duration", type=float, default=10.0,
                     help="simulated discharge time [s] (default 10)")
    run.add_argument("--dt", type=float, default=None,
                     help="time step [s] (default: the stable limit)")
    run.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    run.add_argument("--packing", metavar="FILE.npz", help="start from a saved packing")
    run.add_argument("--save-packing", metavar="FILE.npz", help="save the settled fill")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--snapshot-every", type=float, default=0.0, metavar="S",
                     help="particle snapshot every S simulated seconds [s] (default: none)")
    run.add_argument("--snapshot-formats", default="npz,vtk,dump", metavar="LIST",
                     help="of npz (for `clog dem show`), vtk (ParaView), dump (OVITO); "
                     "default all three")
    run.add_argument("--force", action="store_true",
                     help="replace a finished or interrupted run in --out (refused otherwise)")
    run.add_argument("--checkpoint-every", type=float, default=0.0, metavar="S",
                     help="write a checkpoint every S simulated seconds [s] (default: none)")
    run.add_argument("--resume", metavar="DIR",
                     help="continue the interrupted run of --out DIR from its checkpoint "
                     "(the record is bit-identical to an uninterrupted run)")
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
                         "by type, walls, a slit bottom mesh, insertion, settling with the "
                         "orifice plugged, discharge.")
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
    dem.set_defaults(func=lambda args: (dem.print_help(), 2)[1])


def cmd_dem_run(args) -> int:
    """Fill + discharge, staged in a hidden directory beside --out (packing, checkpoint,
    snapshots) so that a killed run continues with --resume; the record lands in --out
    only when complete."""
    import json
    import os
    import shutil

    from clogmodel.analysis import summary
    from clogmodel.cli import print_summary
    from clogmodel.scenefile import load_scene_file
    from clogmodel.scene import scene_from_dict

    from .silo import Packing, Protocol, discharge, fill
    from .system import DEMError, DEMSettings
    if args.resume:
        out = Path(args.resume)
        stage = out.with_name(f".{out.name}.run")
        if not (stage / "args.json").exists():
            raise SceneError(f"--resume {out}: no interrupted run there (nothing in {stage})")
        a = json.loads((stage / "args.json").read_text())
        scene = scene_from_dict(a["scene"])
        seed, duration = a["seed"], a["duration"]
        settings = DEMSettings(**a["settings"])
        protocol = Protocol(**a["protocol"])
        snapshot_every, formats = a["snapshot_every"], tuple(a["snapshot_formats"])
        checkpoint_every = a["checkpoint_every"]
        packing = Packing.load(stage / "packing.npz")
    else:
        scene, params = load_scene_file(args.scene, args.overrides)
        seed, duration = args.seed, args.duration
        if seed is None or seed < 0:
            raise SceneError(f"--seed {seed}: must be a non-negative integer")
        if not duration > 0:
            raise SceneError(f"--duration {duration!r}: must be > 0 [s]")
        settings = DEMSettings(dt=args.dt, threads=args.threads)
        protocol = Protocol(stop_threshold=params.analysis.stop_threshold)
        from clogmodel.outdir import check_out_dir, unique_dir
        # the shared --out policy: a record is replaced only with --force, a directory
        # holding anything else never; the default directory is new (unique)
        out = check_out_dir(args.out, force=args.force) if args.out else unique_dir(
            "runs", "dem-")
        stage = out.with_name(f".{out.name}.run")
        if (stage / "args.json").exists() and not args.force:
            raise SceneError(f"--out {out}: an interrupted run is there; continue it with "
                             f"--resume {out}, or pass --force to start over")
        formats = tuple(f.strip() for f in args.snapshot_formats.split(",") if f.strip())
        for f in formats:
            if f not in ("npz", "vtk", "dump"):
                raise SceneError(f"--snapshot-formats {args.snapshot_formats!r}: {f!r} is not "
                                 "one of npz, vtk, dump")
        snapshot_every, checkpoint_every = args.snapshot_every, args.checkpoint_every
        for name, v in (("--snapshot-every", snapshot_every),
                        ("--checkpoint-every", checkpoint_every)):
            if v < 0:
                raise SceneError(f"{name} {v!r}: must be >= 0 [s]")
        packing = None
        if args.packing:
            packing = Packing.load(args.packing)
            packing.check(scene)
    progress = not args.no_progress
    t0 = time.perf_counter()
    try:
        if not args.resume:
            if stage.exists():
                shutil.rmtree(stage)
            stage.mkdir(parents=True)
            if packing is None:
                packing = fill(scene, seed, settings, protocol, progress)
            if args.save_packing:
                packing.save(args.save_packing)
            packing.save(stage / "packing.npz")
            (stage / "args.json").write_text(json.dumps({
                "scene": scene.to_dict(), "seed": seed, "duration": duration,
                "settings": settings.to_dict(), "protocol": protocol.to_dict(),
                "snapshot_every": snapshot_every, "snapshot_formats": list(formats),
                "checkpoint_every": checkpoint_every}, indent=1))
        rec = discharge(scene, seed, duration, packing=packing, settings=settings,
                        protocol=protocol, progress=progress,
                        snapshot_every=snapshot_every, snapshot_dir=stage / "snapshots",
                        snapshot_formats=formats,
                        checkpoint=stage / "checkpoint.npz" if checkpoint_every > 0 else None,
                        checkpoint_every=checkpoint_every)
    except DEMError as e:
        print(f"clog dem: the run went unphysical: {e}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    rec.save(out, overwrite=True)
    if (stage / "snapshots").exists():
        os.replace(stage / "snapshots", out / "snapshots")
    shutil.rmtree(stage, ignore_errors=True)
    print(f"clog dem run: {scene.grains} grains, x_hf = {scene.x_hf:g}, "
          f"D = {scene.silo.orifice * 1e3:g} mm, seed {rec.seed}, dt = "
          f"{rec.meta['params']['dem']['dt']:.3g} s")
    print_summary(summary(rec), wall, out)
    return 0


def cmd_dem_show(args) -> int:
    import numpy as np

    from clogmodel import load_record

    from .snapshots import list_snapshots, read_snapshot, render_png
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

    from .liggghts import DeckSettings, write_deck
    from .system import DEMSettings, resolve_dt
    import shutil

    from clogmodel.outdir import check_out_dir, commit_dir, stage_dir
    scene, _ = load_scene_file(args.scene, args.overrides)
    dt = args.dt if args.dt is not None else resolve_dt(scene, DEMSettings())
    deck = ("in.silo", "bottom.stl", "log.liggghts", "*.dump", "dump.*")   # --out policy
    out = check_out_dir(args.out, force=args.force, allowed=deck, what="a LIGGGHTS deck")
    tmp = stage_dir(out)
    try:
        write_deck(scene, tmp, seed=args.seed, settings=DeckSettings(
            dt=dt, settle_time=args.settle_time, discharge_time=args.discharge_time))
        commit_dir(tmp, out, allowed=deck, what="a LIGGGHTS deck", force=args.force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    path = out / "in.silo"
    print(f"{path}  (run: cd {args.out} && liggghts -in in.silo; dt = {dt:.3g} s)")
    return 0
