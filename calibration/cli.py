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
  clog calibrate --experiment examples/mass.csv --clogs examples/clogs.csv \
      --scene examples/experiment.toml --out fitted-exp/params.toml
  clog run --params fitted/params.toml

inputs: RUNDIR is a record directory (clog run, or the DEM). mass.csv has columns
t [s], m [kg]; clogs.csv has start [s], end [s] (empty: still blocked), arch_size,
arch_hard, shell_hard (-1 unknown), flushed (0/1). --scene gives the experiment's
silo, fill and mixture (default: the paper's, 10,000 grains; a curve that does not
empty that fill, or records of another scene, are warned about, naming the fields
that differ). Each record is read up to the end of its
discharge (stops below 2 grain diameters of fill, a DEM silo's empty-bed stalls, are
cut); a DEM record's bar pressure is read on the bar's solid part. The set fitted to
the shipped DEM campaign is `--params dem` (calibration/data/dem_campaign/make_dem_set.py).

output: the parameter TOML (the layout of the built-in set, clogmodel/data/
paper-magnitudes.toml, with the provenance (records, commit, date) and the 95 %
intervals under [meta]; keys not estimated are left out, with the reason), report.md and fit_*.png next to it,
all written at once when complete. An existing FITTED.toml (or a report.md or
fit_*.png beside it) is refused; --force replaces the files of an earlier
`clog calibrate`, never other files. Probabilities and their bounds are in [0, 1].
exit codes: 0 ok, 2 bad input or an unusable --out (one line; nothing written).
"""

CALIB_SIBLINGS = ("report.md", "fit_*.png")


def _is_calibrate_toml(p: Path) -> bool:
    head = p.read_text(encoding="utf-8", errors="replace")[:200]
    return head.startswith("# Written by `clog calibrate`")


def _is_calibrate_report(p: Path) -> bool:
    return p.read_text(encoding="utf-8", errors="replace").startswith("# Calibration report")


def check_calibrate_out(out: Path, force: bool) -> None:
    """FITTED.toml and the report.md / fit_*.png it brings beside it: refuse to
    overwrite what is there unless --force, and never what `clog calibrate` did not
    write."""
    from clogmodel.outdir import OutError, OutExists, check_out_file
    check_out_file(out, force=force, ours=_is_calibrate_toml,
                   what="a parameter file from clog calibrate")
    rep = out.with_name("report.md")
    if rep.exists():
        if not rep.is_file() or not _is_calibrate_report(rep):
            raise OutError(f"--out {out}: {rep} is in the way (it is not a calibration "
                           "report and would be overwritten); choose another directory")
        if not force:
            raise OutExists(f"--out {out}: {rep} of an earlier calibration is there; pass "
                            "--force to replace it, or choose another directory")
    pngs = sorted(out.parent.glob("fit_*.png")) if out.parent.is_dir() else []
    if pngs and not force:
        raise OutExists(f"--out {out}: {pngs[0].name} of an earlier calibration is there; "
                        "pass --force to replace it, or choose another directory")


def _commit_files(stage: Path, dest: Path) -> None:
    """Move every file of the staged directory into dest (each a rename)."""
    import os
    for f in sorted(stage.iterdir()):
        os.replace(f, dest / f.name)


def _estimate_line(key: str, e) -> str:
    from .report import present_estimate
    value, ci, remark = present_estimate(key, e)
    return f"  {key:<16} {value}" + (f"  (95 % CI {ci})" if ci else "") + (
        f"  {remark}" if remark else "")



def _leaves(d, prefix=""):
    """{dotted key: value} of a nested dict (a scene's to_dict())."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def scene_differences(a, b) -> list[str]:
    """'key A vs B' for each scene value where Scene ``a`` and Scene ``b`` differ
    (dotted keys of the scene file: fill.grains, silo.width, silo.orifice, ...)."""
    la, lb = _leaves(a.to_dict()), _leaves(b.to_dict())
    out = []
    for k in sorted(set(la) | set(lb), key=lambda k: (k != "fill.grains", k)):
        va, vb = la.get(k, "-"), lb.get(k, "-")
        if va != vb and not (isinstance(va, float) and isinstance(vb, float)
                             and abs(va - vb) <= 1e-12 * max(abs(va), abs(vb))):
            out.append(f"{k} {va:g} vs {vb:g}" if all(isinstance(v, (int, float))
                                                      for v in (va, vb))
                       else f"{k} {va} vs {vb}")
    return out


def _scene_name(path) -> str:
    return f"--scene {path}" if path else "the built-in scene (no --scene)"


def scene_mismatches(records, sources, scene, scene_path) -> list[str]:
    """One line per record whose scene (its meta) is not the scene given (--scene) or
    defaulted for the experiment, naming the fields that differ (at most 4)."""
    out = []
    for rec, src in zip(records, sources):
        diff = scene_differences(rec.scene, scene)
        if diff:
            more = f" and {len(diff) - 4} more" if len(diff) > 4 else ""
            out.append(f"{src}: its scene is not {_scene_name(scene_path)}: "
                       f"{', '.join(diff[:4])}{more} (the record's vs the given); each record "
                       "is fitted on its own scene, the experiment on the given one")
    return out


def experiment_fill_mismatch(mass, scene, source, scene_path) -> str | None:
    """A line when the mass curve's grains out (its last mass / the grain mass) is not
    the scene's fill: a curve of another fill fitted against this scene's heights and
    pressures. None when it empties the fill (to the grain) exactly."""
    m = mass["m"].to_numpy(float)
    if not m.size:
        return None
    n = int(m[-1] / scene.grain_mass + 1e-9)
    if n == scene.grains:
        return None
    how = ("fewer: the curve stops before the silo is empty, or the fill was another"
           if n < scene.grains else "more: the fill is taken as the grains out")
    return (f"{source}: {n} grains out ({m[-1]:.4g} kg at {scene.grain_mass * 1e3:.3g} g "
            f"per grain), but {_scene_name(scene_path)} fills fill.grains = {scene.grains} "
            f"({how}); give the experiment's scene with --scene (e.g. a file with "
            f"[fill] grains = {n})")


def cmd_calibrate(args) -> int:
    from clogmodel.scenefile import load_scene_file
    from clogmodel.params import default_params

    from .data import DataError, experiment_record, load_records, read_clogs_csv, \
        read_mass_csv
    from .fits import calibrate
    from .report import fitted_params, write_report, write_toml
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
        if args.experiment or args.scene:
            scene, p = load_scene_file(args.scene, (), args.base)
            for note in scene_mismatches(records, args.rundirs, scene, args.scene):
                print(f"clog calibrate: warning: {note}", file=sys.stderr)
        if args.experiment:
            mass = read_mass_csv(args.experiment)
            clogs = read_clogs_csv(args.clogs) if args.clogs else None
            note = experiment_fill_mismatch(mass, scene, args.experiment, args.scene)
            if note:
                print(f"clog calibrate: warning: {note}", file=sys.stderr)
            records.append(experiment_record(mass, clogs, scene, p,
                                             stop_threshold=p.analysis.stop_threshold,
                                             source=str(args.experiment)))
            sources.append(str(args.experiment) + (f" + {args.clogs}" if args.clogs else ""))
    except DataError as e:
        print(f"clog calibrate: error: {e}", file=sys.stderr)
        return 2
    import shutil

    from clogmodel.outdir import stage_dir
    out = Path(args.out)
    check_calibrate_out(out, args.force)          # before the fits, not after them
    fits = calibrate(records, base, seed=args.seed, selection=args.blocking_forms,
                     progress=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = stage_dir(out)
    try:
        scenes = [r.scene for r in records]
        closure = None
        if args.close_sites:
            closure = _close_sites(records, fitted_params(fits, base)[0], args.seed)
            if closure is None:
                return 2
        write_toml(stage / out.name, fits, base, sources, scenes, closure)
        write_report(stage / "report.md", fits, out, sources, plots=not args.no_plot,
                     closure=closure[1] if closure else None)
        check_calibrate_out(out, args.force)      # nothing appeared meanwhile
        _commit_files(stage, out.parent)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    rep = out.with_name("report.md")
    b = fits["blocking"]
    print(f"clog calibrate: {len(records)} record(s) -> {out}")
    for key in ("p_hyd_ref", "p_hf_ref", "pressure_scale"):
        if key in b.estimates:
            print(_estimate_line(key, b[key]))
    print(f"  report           {rep}")
    return 0


def _close_sites(records, params, seed: int):
    """--close-sites: (closed params, meta) of :func:`calibration.closure.close_params`
    with the model's runs on the records' scenes and spans; None (the error said) where
    the records cannot close the law."""
    from .closure import close_params
    from .validate import model_runs
    print("clog calibrate: closing the sites' law on the model's runs (40 per record)",
          file=sys.stderr)
    try:
        return close_params(records, params, model_runs, n_seeds=40, seed=seed)
    except ValueError as e:
        print(f"clog calibrate: error: --close-sites: {e}", file=sys.stderr)
        return None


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
    p.add_argument("--base", metavar="NAME|PARAMS.toml",
                   help="base parameters (reference values, and what the data leave open): a "
                   "built-in set or a file (default: the set paper-magnitudes)")
    p.add_argument("--out", required=True, metavar="FITTED.toml",
                   help="parameter file to write (report.md and fit_*.png go beside it)")
    p.add_argument("--force", action="store_true",
                   help="replace the files of an earlier `clog calibrate` there")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs")
    p.add_argument("--close-sites", action="store_true",
                   help="close the arch sites' law on the model's own arches (40 model "
                        "runs per record; as the set `dem` is: calibration/closure.py)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the model runs that correct a mass curve for the stops it "
                   "hides below the threshold (default 0)")
    p.add_argument("--blocking-forms", choices=("aic", "lr"), default="aic",
                   help="how the blocking law's form is chosen: aic, every combination of "
                   "its parts fitted and the lowest AIC taken (the fewest parameters "
                   "within 2; the default); lr, the sequential likelihood-ratio tests "
                   "the elastic set dem-hertz was made with")
    p.set_defaults(func=cmd_calibrate)
    v = sub.add_parser("validate", help="compare records with the model at fitted parameters",
                       description="Run the model on each record's scene and span (its "
                       "duration and grains out) with PARAMS and compare, per scene (records of "
                       "different scenes are never pooled): flow rate, clogs per 1000 grains "
                       "by completing species and X_hf (prediction t tests against the model's "
                       "replicate spread), W(h) per 5 cm bin, clog durations (log-rank) and "
                       "avalanche sizes (KS), all Holm-corrected at 5 %; P(h) within 10 % "
                       "on average where the records have it. Records are read up to the end "
                       "of their discharge (a DEM silo's empty-bed stalls are cut); against "
                       "DEM records the model runs their clog protocol over their heights (the "
                       "paper's: no self-release, a flush 1.5 check intervals after the last "
                       "exit; a flush wait w: the release law on, a flush at w + half an "
                       "interval). "
                       "Measured on model-made records (16 per "
                       "trial, 20 runs each): see calibration/validate_power.py. Exit 0: all "
                       "pass, 1: a failure, 2: bad input.")
    v.add_argument("params", metavar="PARAMS", help="parameter file or set name")
    v.add_argument("rundirs", nargs="+", metavar="RUNDIR", help="record directories")
    v.add_argument("--seeds", type=int, default=20,
                   help="model runs per record, over its own span (default 20; at least 3)")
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
        check_tradeoff_out(args)
        df = dem_tradeoff(scene, seeds=tuple(args.dem_seeds), duration=args.duration)
        out = _write_tradeoff(args, lambda p: write_dem_table(
            df, p, "clog tradeoff " + " ".join(shlex.quote(a) for a in sys.argv[2:])), df)
        print(out.read_text())
        print(f"written: {out} and {out.with_suffix('.csv')}")
        return 0
    from clogmodel.params import param_set_names
    dirs = args.reference
    if dirs is None and not args.scene and not args.overrides:
        dirs = shipped_reference()        # the DEM, by default: the shipped campaign's
    if dirs and args.params is None and "dem" in param_set_names():
        args.params = fitted_set_for(dirs)   # against the DEM, the set fitted to its law
    scene, params = load_scene_file(args.scene, args.overrides, args.params)
    try:
        reference = load_records(dirs) if dirs else None
        from .tradeoff import check_one_scene
        check_one_scene(reference)
        levels = {}
        for group in args.level or ():
            if len(group) < 2:
                raise DataError(f"--level {' '.join(group)}: expected NAME RUNDIR [RUNDIR ...]")
            if not reference:
                raise DataError("--level needs --reference records (the finest engine's) "
                                "to compare it with")
            if group[0] in levels:
                raise DataError(f"--level {group[0]}: given twice")
            levels[group[0]] = load_records(group[1:])
    except DataError as e:
        print(f"clog tradeoff: error: {e}", file=sys.stderr)
        return 2
    if reference:
        scene = reference[0].scene
    check_tradeoff_out(args)
    try:
        df = tradeoff(scene, reference, runs=args.runs, seed=args.seed, full=params,
                      progress=not args.quiet, engine_levels=levels)
    except DataError as e:
        print(f"clog tradeoff: error: {e}", file=sys.stderr)
        return 2
    df.attrs["params"] = str(args.params or "paper-magnitudes")
    command = "clog tradeoff " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    from .tradeoff_plot import drawable, plot_tradeoff
    draw = drawable(df)
    out = _write_tradeoff(args, lambda p: write_table(df, p, command), df,
                          plot=(lambda p: plot_tradeoff(df, p, tol)) if draw else None)
    print(out.read_text())
    print(f"written: {out} and {out.with_suffix('.csv')}"
          + (f", and {out.with_suffix('.png')} (errors against wall time)" if draw else ""))
    if tol:
        level, why = pick_level(df, tol)
        print(f"picked: {level or 'none'} — {why}")
        return 0 if level else 1
    return 0


def _is_tradeoff_table(p: Path) -> bool:
    return p.read_text(encoding="utf-8", errors="replace").startswith(
        "# Speed/accuracy trade of ")


def check_tradeoff_out(args) -> None:
    """--out FILE.md (and FILE.csv beside it): new, or with --force a table of an
    earlier `clog tradeoff`; without --out a fresh runs/tradeoff-<timestamp>/ is used."""
    if args.out is None:
        return
    from clogmodel.outdir import OutError, check_out_file
    out = Path(args.out)
    if out.suffix != ".md":
        raise OutError(f"--out {out}: must end in .md (the table; the .csv goes beside it)")
    check_out_file(out, force=args.force, ours=_is_tradeoff_table,
                   what="a table of clog tradeoff")
    for side in (out.with_suffix(".csv"), out.with_suffix(".png")):
        if side.exists() and not (out.exists() and args.force):
            raise OutError(f"--out {out}: {side} is in the way (it would be overwritten); "
                           "choose another name")


def _write_tradeoff(args, write_md, df, plot=None) -> Path:
    """Write FILE.md, FILE.csv and with ``plot`` (a function of the path) FILE.png
    (staged, then renamed into place); returns FILE.md."""
    import shutil

    from clogmodel.outdir import stage_dir, unique_dir
    out = Path(args.out) if args.out else unique_dir("runs", "tradeoff-") / "tradeoff.md"
    stage = stage_dir(out)
    try:
        write_md(stage / out.name)
        df.to_csv(stage / out.with_suffix(".csv").name, index=False)
        sides = [".csv"]
        if plot is not None:
            plot(stage / out.with_suffix(".png").name)
            sides.append(".png")
        check_tradeoff_out(args)
        import os
        for side in sides:
            os.replace(stage / out.with_suffix(side).name, out.with_suffix(side))
        os.replace(stage / out.name, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out


# D = 12 mm, 10 % hard, mu 0.2, 15 cm: 3 fills in centre/ and 3 in width_discharge/
SHIPPED_REFERENCE = ("centre/records/00001-*", "width_discharge/records/00000-*")


def fitted_set_for(dirs) -> str:
    """The built-in set fitted to the DEM law of the records ``dirs`` (the first one's
    hydrogel): ``dem`` (the relax campaign's) for the relaxing contact, ``dem-hertz``
    (the elastic campaign's) for the elastic law; ``dem`` when unreadable."""
    from clogmodel.params import param_set_names
    from clogmodel.record import hydrogel_law, record_meta
    meta = record_meta(dirs[0]) if dirs else {}
    if not meta or hydrogel_law(meta) or "dem-hertz" not in param_set_names():
        return "dem"
    return "dem-hertz"


def shipped_reference() -> list[str]:
    """The default reference of ``clog tradeoff``: the DEM campaign's centre scene at
    10 % hard (calibration/data/dem_campaign: 3 fills in centre/, 3 in width_discharge/);
    [] when absent."""
    base = Path(__file__).resolve().parent / "data" / "dem_campaign"
    return [str(p) for pat in SHIPPED_REFERENCE for p in sorted(base.glob(pat))
            if (p / "record.json").exists()]


def register_tradeoff(sub) -> None:
    t = sub.add_parser("tradeoff", help="speed/accuracy table across model fidelities",
                       description="Run each fidelity level of the reduced model (constant p, "
                       "+pressure, +reservoir, +arch, full) on a scene and tabulate wall time "
                       "per discharge and the error of each observable against a reference, "
                       "with standard errors; wall time the median of >= 20 timed runs. The "
                       "reference: DEM records (--reference; by default the shipped DEM "
                       "campaign's centre scene, D = 12 mm, 10 % hard, 6 fills, with --params "
                       "dem), or the full model on SCENE when a scene is given without "
                       "--reference. Against DEM records every level runs under the records' clog "
                       "protocol over each record's span (the paper's protocol has no "
                       "self-release and no full level; a flush wait w keeps the full level, "
                       "flushed at w + half a check interval). --tolerance "
                       "OBS=MAX picks the cheapest level whose upper 95 % bound (err + 1.96 se) "
                       "is within it. Reference records must share one scene "
                       "(observables: mean_avalanche, flow_rate, W_profile, X_hf, "
                       "released_share, clogs; relative errors except X_hf and "
                       "released_share, absolute).")
    from clogmodel.cli import add_scene_args
    add_scene_args(t)
    t.add_argument("--reference", nargs="+", metavar="RUNDIR",
                   help="reference records of one scene (default: the shipped DEM centre scene)")
    t.add_argument("--level", nargs="+", action="append", metavar="NAME_AND_RUNDIRS",
                   help="an engine's own level as its records, NAME RUNDIR [RUNDIR ...] "
                   "(repeatable): e.g. the DEM multirate or elastic against a --reference "
                   "of the finest DEM, on the reference's scene (only the hydrogel's "
                   "contact law may differ) and protocol; its wall time per discharge is "
                   "its records' own")
    t.add_argument("--runs", type=int, default=16, help="runs per level (default 16)")
    t.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    t.add_argument("--tolerance", action="append", metavar="OBS=MAX",
                   help="pick the cheapest level within this error (repeatable)")
    t.add_argument("--out", metavar="FILE.md", help="table (and FILE.csv beside it); default "
                   "a new runs/tradeoff-<timestamp>/tradeoff.md. An existing one is refused")
    t.add_argument("--force", action="store_true",
                   help="replace a table of an earlier `clog tradeoff` in --out")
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
