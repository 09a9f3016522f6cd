"""``clog calibrate``: fit the reduced model to records and experiments.

Registered into the ``clog`` command line by :func:`register` (see clogmodel.cli).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

EPILOG = """\
examples:
  clog calibrate runs/a runs/b --out fitted/params.toml
  clog calibrate --experiment mass.csv --clogs clogs.csv --scene exp.toml --out fit.toml
  clog run --params fitted/params.toml

inputs: RUNDIR is a record directory (clog run, or the DEM). mass.csv has columns
t [s], m [kg]; clogs.csv has start [s], end [s] (empty: still blocked), arch_size,
arch_hard, shell_hard (-1 unknown), flushed (0/1). --scene gives the experiment's
silo and mixture (default: the paper's).

output: the parameter TOML (the layout of clogmodel/data/default_params.toml, with
the 95 % intervals and provenance under [meta]), report.md and fit_*.png next to it.
exit codes: 0 ok, 2 bad input (nothing written).
"""


def cmd_calibrate(args) -> int:
    from clogmodel.scenefile import load_scene_file
    from clogmodel.params import default_params

    from .data import DataError, experiment_record, load_records, read_clogs_csv, \
        read_mass_csv
    from .fits import calibrate
    from .report import write_report, write_toml
    try:
        if not args.rundirs and not args.experiment:
            raise DataError("give at least one RUNDIR or --experiment mass.csv")
        if args.clogs and not args.experiment:
            raise DataError("--clogs needs --experiment mass.csv")
        base = default_params()
        if args.base:
            _, base = load_scene_file(None, (), args.base)
        records = load_records(args.rundirs) if args.rundirs else []
        sources = [str(d) for d in args.rundirs]
        if args.experiment:
            scene, p = load_scene_file(args.scene, (), args.base)
            mass = read_mass_csv(args.experiment)
            clogs = read_clogs_csv(args.clogs) if args.clogs else None
            records.append(experiment_record(mass, clogs, scene, p,
                                             stop_threshold=p.analysis.stop_threshold,
                                             source=str(args.experiment)))
            sources.append(str(args.experiment) + (f" + {args.clogs}" if args.clogs else ""))
    except DataError as e:
        print(f"clog calibrate: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    fits = calibrate(records, base)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_toml(out, fits, base, sources)
    rep = write_report(out.with_name("report.md"), fits, out, sources, plots=not args.no_plot)
    b = fits["blocking"]
    print(f"clog calibrate: {len(records)} record(s) -> {out}")
    for key in ("p_hyd_ref", "p_hf_ref", "pressure_scale"):
        if key in b.estimates:
            e = b[key]
            print(f"  {key:<16} {e.value:.4g}  (95 % CI {e.ci[0]:.4g} .. {e.ci[1]:.4g})"
                  + (f"  {e.note}" if e.upper_bound is not None or not e.identified else ""))
    print(f"  report           {rep}")
    return 0


def cmd_validate(args) -> int:
    """``clog validate`` (imported when used: scipy.stats is slow to import)."""
    from .validate import cmd_validate as run
    return run(args)


def register(sub) -> None:
    """Add ``calibrate`` to the ``clog`` subcommands."""
    p = sub.add_parser("calibrate", help="fit the reduced model to records / experiments",
                       description="Fit the reduced model's laws to discharge records "
                       "(either engine) and experimental mass curves, with 95 % intervals; "
                       "write a parameter TOML, report.md and plots.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("rundirs", nargs="*", metavar="RUNDIR", help="record directories")
    p.add_argument("--experiment", metavar="MASS.csv", help="mass curve: t [s], m [kg]")
    p.add_argument("--clogs", metavar="CLOGS.csv", help="clogs of the experiment")
    p.add_argument("--scene", metavar="SCENE.toml", help="scene of the experiment")
    p.add_argument("--base", metavar="PARAMS.toml",
                   help="base parameters (reference values, and what the data leave open)")
    p.add_argument("--out", required=True, metavar="FITTED.toml", help="parameter file to write")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs")
    p.set_defaults(func=cmd_calibrate)
    v = sub.add_parser("validate", help="compare records with the model at fitted parameters",
                       description="Run the model on each record's scene with PARAMS.toml and "
                       "compare avalanche sizes (KS), X_hf in arches (binomial interval) and "
                       "clog durations (log-rank) at the 5 %% level. Exit 0: all pass, 1: a "
                       "failure, 2: bad input.")
    v.add_argument("params", metavar="PARAMS.toml", help="fitted parameter file")
    v.add_argument("rundirs", nargs="+", metavar="RUNDIR", help="record directories")
    v.add_argument("--seeds", type=int, default=5, help="model runs per record (default 5)")
    v.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    v.add_argument("--plots", metavar="DIR", help="draw the overlays of records and model here")
    v.set_defaults(func=cmd_validate)
    register_tradeoff(sub)


def cmd_tradeoff(args) -> int:
    """Table of wall time and errors per fidelity level; --tolerance picks a level."""
    import shlex
    import sys

    from clogmodel.scenefile import load_scene_file
    from clogmodel.scene import SceneError

    from .data import DataError, load_records
    from .tradeoff import OBSERVABLES, pick_level, tradeoff, write_table
    tol = {}
    for t in args.tolerance or ():
        key, _, val = t.partition("=")
        if key not in OBSERVABLES:
            raise SceneError(f"--tolerance {t!r}: unknown observable (one of "
                             f"{', '.join(OBSERVABLES)})")
        try:
            tol[key] = float(val)
        except ValueError:
            raise SceneError(f"--tolerance {t!r}: expected OBSERVABLE=NUMBER") from None
    if args.dem:
        from .tradeoff_dem import dem_tradeoff, write_dem_table
        if args.scene or args.overrides:
            scene, _ = load_scene_file(args.scene, args.overrides)
        else:
            from clogmodel import Scene, Silo
            scene = Scene(silo=Silo(width=0.1, orifice=0.012), grains=600)
        df = dem_tradeoff(scene, seeds=tuple(args.dem_seeds), duration=args.duration)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        write_dem_table(df, out, "clog tradeoff " + " ".join(shlex.quote(a)
                                                             for a in sys.argv[2:]))
        df.to_csv(out.with_suffix(".csv"), index=False)
        print(out.read_text())
        return 0
    scene, params = load_scene_file(args.scene, args.overrides, args.params)
    try:
        reference = load_records(args.reference) if args.reference else None
    except DataError as e:
        print(f"clog tradeoff: error: {e}", file=sys.stderr)
        return 2
    if reference:
        scene = reference[0].scene
    df = tradeoff(scene, reference, runs=args.runs, seed=args.seed, full=params,
                  progress=not args.quiet)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    command = "clog tradeoff " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    write_table(df, out, command)
    df.to_csv(out.with_suffix(".csv"), index=False)
    print(out.read_text())
    if tol:
        level, why = pick_level(df, tol)
        print(f"picked: {level or 'none'} — {why}")
        return 0 if level else 1
    return 0


def register_tradeoff(sub) -> None:
    t = sub.add_parser("tradeoff", help="speed/accuracy table across model fidelities",
                       description="Run each fidelity level of the reduced model (constant p, "
                       "+pressure, +reservoir, +arch, full) on a scene and tabulate wall time "
                       "per discharge and the error of each observable against a reference "
                       "(DEM records with --reference, else the full model), with standard "
                       "errors. --tolerance OBS=MAX picks the cheapest level within it "
                       "(observables: mean_avalanche, flow_rate, W_profile, X_hf, "
                       "released_share, clogs; relative errors except X_hf and "
                       "released_share, absolute).")
    from clogmodel.cli import add_scene_args
    add_scene_args(t)
    t.add_argument("--reference", nargs="*", metavar="RUNDIR", help="reference records")
    t.add_argument("--runs", type=int, default=16, help="runs per level (default 16)")
    t.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    t.add_argument("--tolerance", action="append", metavar="OBS=MAX",
                   help="pick the cheapest level within this error (repeatable)")
    t.add_argument("--out", default="tradeoff.md", metavar="FILE.md", help="table (and .csv)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument("--dem", action="store_true",
                   help="instead: the DEM levels (the paper stiffness at dt 50 %% and 100 %% of "
                   "the limit, hard Y/10 and /100, silos 2x and 4x as wide) on SCENE (default: "
                   "10 cm, 600 grains)")
    t.add_argument("--duration", type=float, default=3.0,
                   help="with --dem: simulated discharge per run [s] (default 3)")
    t.add_argument("--dem-seeds", type=int, nargs="+", default=[1, 2], metavar="SEED",
                   help="with --dem: fill seeds (default 1 2)")
    t.set_defaults(func=cmd_tradeoff)
