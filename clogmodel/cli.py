"""The ``clog`` command line.

``clog run`` simulates one discharge with the reduced model and ``clog sweep`` runs
many. Other packages add their commands through the ``clogsim.commands`` entry points
(pyproject.toml; :mod:`clogmodel.engines`): each names a ``register(subparsers)``.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

from .scene import SceneError

RUN_EPILOG = """\
examples:
  clog run                                   the paper's 10 % mixture, D = 11 mm
  clog run examples/scene.toml --seed 3
  clog run --set silo.orifice=0.012 --set mixture.x_hf=0.05
  clog run --set reservoir.enabled=false --set flow.crowding=false
  clog run --params fitted.toml --out runs/fitted

--set takes section.key=value; sections are the scene's (silo, fill, mixture,
species.NAME, pairs.A-B, walls.NAME) and the model's (pressure, flow, blocking,
reservoir, arch, release, run, analysis). Values are TOML: 0.012, true, inf, "text".
Units are SI: [m], [s], [kg], [Pa]. See examples/scene.toml for every field.

output: DIR/exits.parquet, clogs.parquet, series.parquet, record.json and
discharge.png (m(t) raw and with stops >= 1 s trimmed, clogs marked), written
atomically. An existing non-empty DIR is refused; --force replaces a record there,
never a directory holding anything else. Default DIR: a new runs/<timestamp>.
exit codes: 0 ok, 2 bad input or an unusable --out (one line; nothing written),
130 Ctrl-C, 143 SIGTERM (one line; nothing written, no temporary directory left).
"""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that every clean-up on the
    way out runs (staged records removed, a DEM run checkpointed)."""


def _raise_terminated(signum, frame):
    _SIGNALLED.append(signum)
    if not _defer(signum, frame):
        raise Terminated()


_SIGNALLED: list = []    # the signals main() caught while it ran


def _raise_interrupt(signum, frame):
    _SIGNALLED.append(signum)
    if not _defer(signum, frame):
        raise KeyboardInterrupt()


def _defer(signum, frame) -> bool:
    """A signal handled while the interrupt hook below runs: raised there, it would be
    swallowed again (printed as "Exception ignored in sys.unraisablehook", with a
    traceback) and the command would go on to write its record. It is raised at the
    main thread's next step out of the hook instead (:func:`_raise_soon`). True if so."""
    if _in_hook(frame):
        _raise_soon(signum)
        return True
    return False


def _in_hook(frame) -> bool:
    while frame is not None:
        if frame.f_code is _quiet_unraisable_code:
            return True
        frame = frame.f_back
    return False


def _raise_soon(signum) -> None:
    """Raise the signal's exception at the next call or return of this thread that is
    not the interrupt hook's (a profile function: Python calls it at every call and
    return, and an exception it raises propagates into the code it watches). Not
    ``_thread.interrupt_main``: its handler runs as soon as that call returns, which is
    still in the hook."""
    old = sys.getprofile()

    def watch(frame, event, arg):
        if _in_hook(frame):
            return
        sys.setprofile(old)
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
    sys.setprofile(watch)


def _quiet_unraisable(hook):
    """sys.unraisablehook for a KeyboardInterrupt raised where Python cannot pass it on
    (in a finalizer, ``__del__``, which numba's compiler runs by the thousand): no
    traceback, and the interrupt raised again at the main thread's next step out of the
    hook (:func:`_raise_soon`), so that the command stops there. Dropped, the command
    would go on, finish its work and write it, and only then say it was interrupted (a
    `clog run` record was left so)."""
    def unraisable(u):
        if isinstance(u.exc_value, KeyboardInterrupt):
            _raise_soon(signal.SIGTERM if isinstance(u.exc_value, Terminated)
                        else signal.SIGINT)
            return
        hook(u)
    return unraisable


_quiet_unraisable_code = _quiet_unraisable(None).__code__


class Parser(argparse.ArgumentParser):
    """argparse with its errors on one line: ``clog run: error: ... (clog run --help)``."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message.splitlines()[0] if message else ''} "
                     f"(see {self.prog} --help)\n")


def _fmt(v, spec=".3g"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return format(v, spec)


def _wall_text(seconds: float) -> str:
    """A wall time for people: 12.3 ms, 4.5 s, 39 min, 2.1 h."""
    if seconds < 1:
        return f"{seconds * 1e3:.1f} ms"
    if seconds < 90:
        return f"{seconds:.1f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def print_summary(s: dict, wall: float, out_dir: Path | None, file=None,
                  counts: dict | None = None) -> None:
    """The summary table of one discharge. ``counts``: the record's
    :func:`clogmodel.analysis.counts` (its threshold and the arches of the stops);
    every count follows the one definition of a stop there, and says it."""
    file = file or sys.stdout
    c = counts or {}
    thr = float(c.get("stop_threshold", 1.0))
    lo, hi = s["X_hf_ci"]
    rlo, rhi = s["p_ratio_ci"]
    n = int(s["clogs"])
    rel = int(round(s["released_share"] * n)) if n else 0
    fl = int(s["flushed"])
    blocked = n - rel - fl
    ended = f"ended by themselves {rel}, flushed {fl}" + (
        f", still blocked at the end {blocked}" if blocked else "")
    stop = f"stops >= {thr:g} s"
    arches = f"{s['clogs_all']} of any length"
    if "arches_in_stops" in c:
        arches += f"; {c['arches_in_stops']} in the {stop}, whose grains X_hf counts"
    rows = [
        ("grains out", f"{s['grains_out']} of {s['grains']}"),
        ("simulated time", f"{_fmt(s['t_end'], '.1f')} s  (ended: {s['end_reason']})"),
        (stop, f"{n}  ({ended}; a stop: the outflow paused >= {thr:g} s)"),
        ("avalanches", f"{s['avalanches']}, mean {_fmt(s['mean_avalanche'], '.1f')} grains  "
                       f"(the exits a stop >= {thr:g} s ended)"),
        ("arches", arches),
        ("X_hf in arches", f"{_fmt(s['X_hf'])}  (95 % CI {_fmt(lo)} .. {_fmt(hi)})"),
        ("p_hf/p_hyd (Eq. 2)", f"{_fmt(s['p_ratio_eq2'])}  (95 % CI {_fmt(rlo)} .. {_fmt(rhi)})"),
        ("flow rate", f"{_fmt(s['flow_rate'] * 1e3)} g/s  (while flowing: pauses < {thr:g} s)"
         if not math.isnan(s["flow_rate"]) else "-"),
        ("wall time", _wall_text(wall)),
    ]
    if out_dir is not None:
        rows.append(("record", str(out_dir)))
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=file)


def param_set_text(spec, overrides=()) -> str:
    """The parameter set a command ran with, for its header, record and figure:
    ``--params``' name or file (default: the built-in default set), with the --set
    overrides of model sections that changed it."""
    from .params import DEFAULT_SET, PARAM_SECTIONS
    text = str(spec) if spec is not None else DEFAULT_SET
    own = [o for o in overrides if o.split("=", 1)[0].split(".", 1)[0].strip()
           in PARAM_SECTIONS]
    return text + "".join(f" --set {o}" for o in own)


def add_scene_args(p: argparse.ArgumentParser, params: bool = True) -> None:
    """The scene arguments every command shares: SCENE.toml, --set and (for the
    reduced model) --params."""
    p.add_argument("scene", nargs="?", metavar="SCENE.toml",
                   help="scene file (default: the paper's scene built in)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override one value (repeatable)")
    if params:
        from .params import DEFAULT_SET, param_set_meta, param_set_names
        p.add_argument("--params", metavar="NAME|PARAMS.toml",
                       help="model parameters: a built-in set (" + "; ".join(
                           n + " (" + str(param_set_meta(n).get("provenance", "?"))
                           + (", the default" if n == DEFAULT_SET else "") + ")"
                           for n in param_set_names()) + ") or a parameter file, e.g. from "
                       "`clog calibrate`")


def range_warning(prog: str, scenes: list, params_spec) -> str | None:
    """One line when scenes lie outside the range the parameter set ``params_spec`` was
    fitted on (its [meta.range], :mod:`clogmodel.validity`), else None."""
    from .scenefile import fitted_range
    from .validity import outside_range
    span = fitted_range(params_spec)
    bad = [(i, outside_range(sc, span, settable=True)) for i, sc in enumerate(scenes)]
    bad = [(i, o) for i, o in bad if o]
    if not bad:
        return None
    what = f"--params {params_spec}"
    if len(scenes) == 1:
        return (f"{prog}: warning: the scene lies outside the range {what} was fitted on: "
                f"{'; '.join(bad[0][1])}; the model extrapolates there")
    i, o = bad[0]
    return (f"{prog}: warning: {len(bad)} of {len(scenes)} points lie outside the range "
            f"{what} was fitted on (point {i}: {'; '.join(o)}); the model extrapolates "
            "there")


def _toml_sections(path) -> list:
    from .scenefile import read_toml
    return list(read_toml(path))


def cmd_run(args) -> int:
    from .analysis import counts, summary
    from .params import PARAM_SECTIONS
    from .scenefile import load_scene_file
    from .model import simulate
    from .outdir import check_out_dir, clean_stale, stale_line, unique_dir
    from .model import compile_notice
    scene, params = load_scene_file(args.scene, args.overrides, args.params)
    kd = params.flow.beverloo_k * scene.diameter
    if scene.silo.orifice <= kd:
        raise SceneError(f"silo.orifice = {scene.silo.orifice:g} m: no flow is possible: "
                         f"Beverloo's law gives none through an orifice not wider than k d = "
                         f"{params.flow.beverloo_k:g} x {scene.diameter * 1e3:g} mm = "
                         f"{kd * 1e3:.3g} mm (flow.beverloo_k x the grain diameter); give "
                         f"silo.orifice > {kd:.4g} m")
    note = range_warning("clog run", [scene], args.params)
    if note:
        print(note, file=sys.stderr)
    if args.out:
        out = check_out_dir(args.out, force=args.force)   # refuse now, not after the run
    note = stale_line("clog run", clean_stale(Path(args.out).parent if args.out
                                              else Path("runs")))
    if note:
        print(note, file=sys.stderr)
    compile_notice("clog run")
    t0 = time.perf_counter()
    rec = simulate(scene, params, seed=args.seed)
    wall = time.perf_counter() - t0
    pset = param_set_text(args.params, args.overrides)
    if args.scene and any(k in PARAM_SECTIONS for k in _toml_sections(args.scene)):
        pset += f" + the model sections of {args.scene}"
    rec.meta["param_set"] = pset
    s = summary(rec)
    extra = None
    if not args.no_plot:
        from .plot import plot_discharge

        def extra(tmp):
            plot_discharge(rec, tmp / "discharge.png")
    if not args.out:
        out = unique_dir("runs")   # fresh and empty: two runs in one second get two
        try:
            rec.save(out, extra=extra)
        except BaseException:
            if out.is_dir() and not any(out.iterdir()):
                out.rmdir()
            raise
    else:
        rec.save(out, overwrite=args.force, extra=extra)
    print(f"clog run: {scene.grains} grains, x_hf = {scene.x_hf:g}, D = {scene.silo.orifice * 1e3:g}"
          f" mm, seed {args.seed}, parameter set {pset}")
    print_summary(s, wall, out, counts=counts(rec, s=s))
    return 0


SWEEP_EPILOG = """\
A sweep file names a base scene and a [grid] or [random] design over any dotted
scene/model key, with repetitions (see clogmodel/sweep.py or examples/sweep.toml).
Results stream into DIR/results/*.parquet as runs finish; run the same command again
to continue a sweep that was stopped: finished runs are not recomputed.

On a cluster: start `dask scheduler` on one machine, `dask worker tcp://HOST:8786` on
each worker machine (pip install distributed, and this package, on all of them), then
`clog sweep SWEEP.toml --out DIR --scheduler tcp://HOST:8786`.

`clog sweep plot DIR` draws the standard views into DIR/plots/.
"""


def cmd_sweep(args) -> int:
    from .sweep import load_sweep, run_sweep
    if args.sweep == "plot":
        from .sweep_plot import plot_sweep
        if args.out is None:
            raise SceneError("clog sweep plot DIR: give the sweep directory as --out DIR or "
                             "as the second argument")
        for p in plot_sweep(args.out):
            print(p)
        return 0
    sweep = load_sweep(args.sweep, params=args.params)
    if args.out is None:
        raise SceneError("--out DIR is required (the results directory)")
    if sweep.engine == "clogmodel":
        from .sweep import point_scenes, sweep_params_spec
        spec = args.params if args.params is not None else sweep_params_spec(args.sweep)
        note = range_warning("clog sweep", point_scenes(sweep), spec) if spec else None
        if note:
            print(note, file=sys.stderr)
    t0 = time.perf_counter()
    try:
        res = run_sweep(sweep, args.out, scheduler=args.scheduler, workers=args.workers,
                        progress=not args.quiet, force=args.force)
    except KeyboardInterrupt:
        _sweep_interrupted(sweep, args)
    if res.attrs.get("nothing_to_do"):
        print(f"clog sweep: nothing to do: all {sweep.n_runs} runs are in {args.out}/results")
        return 0
    print(f"clog sweep: {len(res)} runs of {sweep.n_runs} in {args.out}/results "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


def _sweep_interrupted(sweep, args) -> None:
    """Ctrl-C in `clog sweep`: one line saying what is kept and how to go on, then
    exit 130 at once (runs still in flight are abandoned; a DEM run continues from its
    last checkpoint when the same command runs again)."""
    import os
    import shlex

    from .sweep import read_results
    kept = len(read_results(args.out))
    again = f"clog sweep {shlex.quote(str(args.sweep))} --out {shlex.quote(str(args.out))}"
    if args.scheduler:
        again += f" --scheduler {shlex.quote(args.scheduler)}"
    if getattr(args, "params", None):
        again += f" --params {shlex.quote(str(args.params))}"
    print(f"clog sweep: interrupted: {kept} of {sweep.n_runs} runs are saved in "
          f"{args.out}/results; to continue: {again}", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    parser = Parser(
        prog="clog", description="Silo discharge and clogging of soft/hard grain mixtures: "
        "a fast reduced-order model, a DEM reference, calibration.")
    parser.add_argument("--version", action="version", version=f"clog {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser("run", help="simulate one discharge with the reduced model",
                         description="Simulate one discharge with the reduced-order model, "
                         "print a summary, write the record and discharge.png.",
                         epilog=RUN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_args(run)
    run.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    run.add_argument("--out", metavar="DIR", help="record directory (default: a new "
                     "runs/<timestamp>); an existing non-empty one is refused")
    run.add_argument("--force", action="store_true",
                     help="replace a record in --out (never a directory holding other files)")
    run.add_argument("--no-plot", action="store_true", help="skip discharge.png")
    run.set_defaults(func=cmd_run)
    sw = sub.add_parser("sweep", help="many discharges over a grid of parameters",
                        description="Run a what-if sweep of the reduced model on all cores "
                        "or a dask cluster; or `clog sweep plot DIR`.",
                        epilog=SWEEP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sw.add_argument("sweep", metavar="SWEEP.toml|plot", help="sweep file, or 'plot'")
    sw.add_argument("dir", nargs="?", metavar="DIR", help="with 'plot': the sweep directory")
    sw.add_argument("--out", metavar="DIR", help="results directory (the same sweep there is "
                    "continued; anything else is refused)")
    sw.add_argument("--force", action="store_true",
                    help="replace a different sweep in --out (never other files)")
    from .params import DEFAULT_SET, param_set_names
    sw.add_argument("--params", metavar="NAME|PARAMS.toml",
                    help="the model's parameters for every run: a built-in set (" + ", ".join(
                        n + (" = the default" if n == DEFAULT_SET else "")
                        for n in param_set_names()) + ") or a parameter file (overrides "
                    "the sweep file's sweep.params; part of the sweep: a sweep in --out "
                    "with other parameters is refused)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="dask.distributed scheduler")
    sw.add_argument("--workers", type=int, metavar="N", help="local threads (default: cores)")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.set_defaults(func=cmd_sweep)
    from .engines import command_registrars
    for register in command_registrars():
        register(sub)
    return parser


def command_name(args) -> str:
    """'clog run', 'clog dem run', 'clog sweep plot': the prefix of every error line."""
    words = ["clog"]
    if getattr(args, "command", None):
        words.append(args.command)
    sub = getattr(args, "dem_command", None)
    if sub:
        words.append(sub)
    if getattr(args, "command", None) == "sweep" and getattr(args, "sweep", None) == "plot":
        words.append("plot")
    return " ".join(words)


def expected_errors() -> tuple:
    """The errors that are the user's input or environment, not bugs: printed as one
    line with exit 2. Anything else keeps its traceback (a bug to report)."""
    from .record import RecordError
    return (SceneError, RecordError, OSError, UnicodeDecodeError)


def error_line(e: BaseException) -> str:
    from .outdir import os_error_line
    text = os_error_line(e) if isinstance(e, OSError) else str(e)
    return " ".join(text.split()) or type(e).__name__


def main(argv=None) -> int:
    """The ``clog`` command. Ctrl-C anywhere (imports, the numba compile, the run, the
    write) is one line, ``clog CMD: interrupted``, and exit 130; SIGTERM is the same
    with exit 143. Either way the temporary directories of the write are removed (a
    DEM run's discharge keeps its checkpoint, and says how to resume)."""
    console = argv is None        # the `clog` command itself, not a call from Python
    argv = sys.argv[1:] if argv is None else list(argv)
    where = ["clog"]
    del _SIGNALLED[:]
    old = {}
    for sig, handler, default in ((signal.SIGINT, _raise_interrupt, signal.default_int_handler),
                                  (signal.SIGTERM, _raise_terminated, signal.SIG_DFL)):
        try:
            if signal.getsignal(sig) is default:    # an ignored signal stays ignored
                old[sig] = signal.signal(sig, handler)
        except ValueError:       # not the main thread: the signals stay as they are
            pass
    hook = sys.unraisablehook
    sys.unraisablehook = _quiet_unraisable(hook)
    try:
        rc = _main(argv, where)
        if not _SIGNALLED or rc in (130, 143):
            return _leave(rc, console and bool(_SIGNALLED))
        term = _SIGNALLED[0] == signal.SIGTERM      # a signal that something swallowed
    except BaseException as e:
        if isinstance(e, SystemExit) or not (isinstance(e, KeyboardInterrupt) or _SIGNALLED):
            raise
        # Ctrl-C, SIGTERM, or what a signal broke on its way (numba's compiler turns
        # one inside its C callbacks into a RuntimeError)
        term = isinstance(e, Terminated) or signal.SIGTERM in _SIGNALLED[:1]
    finally:
        sys.unraisablehook = hook
        for sig, h in old.items():
            signal.signal(sig, h)
    print(f"{where[0]}: interrupted" + (" (SIGTERM)" if term else ""), file=sys.stderr,
          flush=True)
    return _leave(143 if term else 130, console)


def _leave(rc: int, now: bool) -> int:
    """rc; with ``now`` (the command, after a signal) the process ends here, without the
    interpreter's finalization: an interrupt can leave numba's compiler half torn down,
    and its finalizers crashed the process once at exit (exit 139 instead of 130, under
    load). Everything of the command's was cleaned up in its own ``finally`` blocks."""
    if now:
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


def _guess_name(argv) -> str:
    """'clog run' from the raw arguments (before they are parsed)."""
    words = []
    for a in argv:
        if a.startswith("-") or len(words) == (2 if words[:1] == ["dem"] else 1):
            break
        words.append(a)
    return " ".join(["clog"] + words)


def _main(argv, where) -> int:
    where[0] = _guess_name(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    name = command_name(args)
    where[0] = name
    if getattr(args, "seed", 0) is not None and getattr(args, "seed", 0) < 0:
        print(f"{name}: error: --seed {args.seed}: must be a non-negative integer",
              file=sys.stderr)
        return 2
    if getattr(args, "command", None) == "sweep" and args.dir and args.out is None:
        args.out = args.dir
    try:
        return int(args.func(args) or 0)
    except expected_errors() as e:
        print(f"{name}: error: {error_line(e)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
