"""``clog paper --out DIR``: figures, claims table and report.md."""
from __future__ import annotations

import math
import time
from pathlib import Path

from dataclasses import replace

import pandas as pd

from .claims import claims_table, headline, headline_counts
from .data import Settings, dem_sources, produce
from .figures import FIGURES
from .figures_dem import DEM_FIGURES, scene_label

__all__ = ["make_report", "register"]


def _fmt(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.3g}"


def _value(v, se, unit):
    if v is None or not math.isfinite(v):
        return "-"
    u = f" {unit}" if unit else ""
    return f"{_fmt(v)} ± {_fmt(se)}{u}" if se is not None and math.isfinite(se) else \
        f"{_fmt(v)}{u} (no se)"


def claim_sets(out, settings: Settings, tables: dict, progress: bool = False):
    """[(label, claims)] : the built-in parameter set's claims, and with ``--params``
    that set's first (its tables are ``tables``) and the built-in set's beside it
    (made once into DIR/data/builtin/)."""
    from .data import model_params
    from .provenance import ParamSet
    if not settings.params_file:
        return [("built-in parameters", claims_table(tables, ParamSet()))]
    pset = ParamSet.from_file(settings.params_file)
    main = claims_table(tables, pset, model_params(settings))
    base_settings = replace(settings, params_file=None)
    base = produce(Path(out) / "data" / "builtin", base_settings, progress=progress)
    return [(f"--params {pset.name}", main),
            ("built-in parameters", claims_table(base, ParamSet()))]


def combined(sets) -> pd.DataFrame:
    """claims.csv: the first set's rows; a second set's value, se, kind, basis and
    verdict beside them as builtin_* columns."""
    df = sets[0][1].copy()
    if len(sets) > 1:
        b = sets[1][1].set_index("key")[["ours", "se", "kind", "basis", "verdict"]]
        b.columns = [f"builtin_{c}" for c in b.columns]
        df = df.join(b, on="key")
    return df


def headline_lines(claims: pd.DataFrame, settings: Settings) -> list[str]:
    """The console's headline from claims.csv: per provenance, predictions first; with
    --params, the built-in set's line too."""
    first = "--params " + Path(settings.params_file).name if settings.params_file \
        else "built-in parameters"
    out = [headline(claims, first)]
    if "builtin_kind" in claims:
        b = claims.assign(kind=claims["builtin_kind"], verdict=claims["builtin_verdict"])
        out.append(headline(b, "built-in parameters"))
    return out


def make_report(out_dir, settings: Settings = Settings(), progress: bool = True) -> Path:
    """Produce (or load) the data, draw every figure, write claims.csv and report.md."""
    from .provenance import VERDICT_RULE, TUNED
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tables = produce(out, settings, progress=progress)
    figs = {}
    for name, (fn, caption) in FIGURES.items():
        figs[name] = (fn(tables, out / f"{name}.png"), caption)
    sets = claim_sets(out, settings, tables, progress)
    claims = combined(sets)
    claims.to_csv(out / "claims.csv", index=False)
    lines = ["# Silo discharge of mixtures of soft and rigid grains: our counterpart", "",
             f"Reduced model (`clogmodel`), {settings.seeds} seeds per condition, sweep seed "
             f"{settings.seed}, parameters: "
             f"{settings.params_file or 'built-in (clogmodel/data/paper-magnitudes.toml)'}"
             + (" beside the built-in ones" if settings.params_file else "") +
             f". DEM records: {_dem_origin(settings)}.", ""] + _range_lines(settings) + [
             "## Headline", ""]
    for label, c in sets:
        h = headline_counts(c)
        lines += [f"**{label}**", "",
                  "| provenance | agrees | disagrees | inconclusive | no data | rows |",
                  "|---|---|---|---|---|---|"]
        for k in h.index:
            r = h.loc[k]
            lines.append(f"| {k} | {r['agrees']} | {r['disagrees']} | {r['inconclusive']} | "
                         f"{r['no data']} | {r['rows']} |")
        lines.append("")
        bad = c[(c.kind == "prediction") & (c.verdict == "disagrees")]
        if len(bad):
            lines += ["Predictions that disagree: " + "; ".join(bad.claim) + ".", ""]
    lines += ["Only the predictions test the physics: an `input` agrees because a parameter "
              "was set to that number (or the model's form gives it by construction), a "
              "`calibrated` row because it was fitted to the records named.", "",
              "## How to read the claims", "",
              "**Verdict.** " + VERDICT_RULE, "",
              "**Provenance.** `input`: the value is a model parameter, was set to the "
              "paper's number, or follows from the model's form by construction. "
              "`calibrated`: its parameters were fitted to the records named. `prediction`: "
              "nothing was tuned to it (the DEM with the paper's materials; reduced-model "
              "values no parameter was set for). Each row says why.", "",
              "The built-in parameters and what each was set to (checked in "
              "`tests/test_paper_magnitudes.py`):", ""]
    lines += [f"- `{k}`: {v}" for k, v in TUNED.items()]
    lines += ["", "## Claims", ""]
    two = len(sets) > 1
    head = "| fig. | claim | paper | band | ours ± se | where | source | provenance | verdict |"
    if two:
        head += " built-in: ours ± se | provenance | verdict |"
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for r in claims.itertuples():
        row = (f"| {r.figure} | {r.claim} | {r.paper} | {r.band} | "
               f"{_value(r.ours, r.se, r.unit)} | {r.where} | {r.source} | "
               f"**{r.kind}**: {r.basis} | **{r.verdict}** |")
        if two:
            row += (f" {_value(r.builtin_ours, r.builtin_se, r.unit)} | **{r.builtin_kind}** | "
                    f"**{r.builtin_verdict}** |")
        lines.append(row)
    lines += ["", "## What is waiting", ""]
    from .claims import WAITING
    lines += [f"- Waiting for {v}. " + {
        14: "The DEM-side rows and Fig. 12-18 come from the shipped DEM campaign "
            "(15 and 20 cm cells, 45 cm beds, 1-10 fill seeds per condition), not from the "
            "paper's 40 cm, 80 cm fills with 4 packings; `clog paper --params dem` adds the "
            "column of the set fitted to that campaign, whose rows on the experiment's "
            "statements are then predictions."}[k] for k, v in WAITING.items()]
    lines += ["", "## Figures: experiment side (reduced model)", ""]
    for name, (path, caption) in figs.items():
        if name not in DEM_FIGURES:
            lines += [f"### {caption}", "", f"![{caption}]({path.name})", ""]
    lines += _dem_section(tables, settings, figs)
    lines += ["", f"Made in {time.perf_counter() - t0:.1f} s."]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return out / "report.md"


def _range_lines(settings) -> list[str]:
    """A paragraph when the paper's scene lies outside the range the ``--params`` set
    was fitted on ([meta.range], :mod:`clogmodel.validity`): its rows extrapolate."""
    if not settings.params_file:
        return []
    from clogmodel.scene import Scene
    from clogmodel.scenefile import fitted_range
    from clogmodel.validity import outside_range
    out = outside_range(Scene(), fitted_range(settings.params_file))
    if not out:
        return []
    return [f"The set `{settings.params_file}` was fitted on scenes the paper's lies outside "
            f"of ({'; '.join(out)}): its rows extrapolate there.", ""]


def _dem_origin(settings) -> str:
    n = len(dem_sources(settings))
    if settings.dem_runs:
        return f"{n} given with --dem"
    from .data import campaign_sources
    if campaign_sources():
        return (f"{n} shipped (the DEM campaign, calibration/data/dem_campaign, and "
                "dem_reference/data/ref3000)")
    return (f"{n} shipped (paper/dem_data/, reduced scenes, and "
            "dem_reference/data/ref3000)" if n else "none found")


def _table(df) -> list[str]:
    if df is None or len(df) == 0:
        return ["(none)"]
    cols = list(df.columns)
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.itertuples(index=False):
        out.append("| " + " | ".join(_fmt(v) if isinstance(v, float) else str(v)
                                     for v in row) + " |")
    return out


def _dem_section(tables, settings, figs) -> list[str]:
    s = tables.get("dem_summary")
    lines = ["## Figures: simulation side (DEM, Fig. 12-18)", ""]
    if s is None or len(s) == 0:
        lines += ["No DEM records found (shipped data missing and no `--dem RUNDIR`): the "
                  "DEM figures are empty and the DEM claims say \"no data\".", ""]
    else:
        from .data import campaign_sources, dem_kind
        kind = dem_kind(s)
        where = (", given with --dem" if settings.dem_runs else
                 "; the DEM campaign shipped in `calibration/data/dem_campaign/` (its sweep "
                 "files and README say how it was made), plus `dem_reference/data/ref3000`"
                 if campaign_sources() else
                 "; shipped in `paper/dem_data/`, made by `paper/dem_data/make_dem_data.py`, "
                 "plus `dem_reference/data/ref3000`")
        lines += [(f"**These are the {kind}'s runs, not the paper's.** " if kind ==
                   "DEM campaign" else "**These are reduced scenes, not the paper's runs.** ")
                  + "The paper's DEM has 10,000 grains in a 40 cm silo filled to about 80 "
                  f"cm, four packings per condition. Ours: {scene_label(s)} "
                  f"({len(s)} records{where}), the paper's materials and stiffness. "
                  + ("Beds of 45 cm discharged to empty in 15 cm cells (in the first 20 s "
                     "15 cm agrees with 40 cm within noise; over whole discharges 20 cm "
                     "flows 5 % slower), 1-10 fill seeds per "
                     "condition: compare trends, and magnitudes with their standard errors. "
                     if kind == "DEM campaign" else
                     "Bed heights, avalanche statistics and clog counts are therefore far "
                     "from the paper's: compare trends, not magnitudes. ")
                  + "Each figure's title states its grain numbers and durations.", ""]
        ps = tables.get("dem_paper_summary")
        if ps is not None and len(ps):
            r = ps.iloc[0]
            lines += [f"**One run of the paper's own scene** (Fig. 12b): {int(r['grains']):,} "
                      f"grains, {r['width'] * 100:g} cm, x_hf = {r['x_hf']:g}, D = "
                      f"{r['D'] * 1e3:g} mm, mu_hyd-hf = {r['mu']:g}, poured and discharged "
                      f"to {r['end_reason']} at {r['t_end']:.0f} s ({int(r['grains_out']):,} "
                      f"grains out, {int(r['clogs_all'])} arches; "
                      f"{r['wall_time'] / 60:.0f} min of computing on {r['threads']} "
                      f"thread(s), {int(r['substeps'] or 1)} sub-steps), shipped in "
                      "`dem_reference/data/paper_D12` by `dem_reference/data/"
                      "make_paper_D12.py`. It is one packing, not the paper's four.", ""]
        lines += ["DEM records read:", ""]
        cols = ["run", "engine", "grains", "width", "D", "x_hf", "mu", "seed", "t_end",
                "grains_out", "clogs_all", "flow_rate", "h0", "h1", "fill_max_overlap",
                "max_overlap", "wall_time"]
        lines += _table(s[[c for c in cols if c in s.columns]]) + [""]
        col = tables.get("dem_columns")
        if col is not None and len(col):
            lines += ["Settled columns (Fig. 16; bottom force F, weight W):", ""]
            c = col.assign(F_over_W=col["F"] / col["W"])
            keep = ["x_hf", "mu", "grains", "width", "h", "F", "W", "F_over_W",
                    "max_overlap_fill", "mean_overlap_bottom", "p95_overlap_bottom",
                    "wall_time"]
            lines += _table(c[[k for k in keep if k in c.columns]]) + [""]
    for name, (path, caption) in figs.items():
        if name in DEM_FIGURES:
            lines += [f"### {caption}", "", f"![{caption}]({path.name})", ""]
    return lines


PAPER_ENTRIES = ("report.md", "claims.csv", "*.png", "data")


def check_paper_out(out: Path, settings: Settings, force: bool) -> bool:
    """--out DIR of `clog paper`: new or empty; or a paper's own directory (only
    report.md, claims.csv, *.png, data/), which is brought up to date from its cached
    data when made with the same settings, and replaced only with --force when made
    with others. Anything else is refused, even with --force. Returns True when the
    directory is new (made by this command)."""
    from clogmodel.outdir import OutExists, check_out_dir
    if not out.exists() or (out.is_dir() and not any(out.iterdir())):
        check_out_dir(out)
        return not out.exists()
    check_out_dir(out, force=True, allowed=PAPER_ENTRIES, what="the output of clog paper")
    from .data import cache_key, cached_key
    have = cached_key(out)
    if have is not None and have != cache_key(settings) and not force:
        raise OutExists(f"--out {out}: holds the paper made with other settings (seeds, "
                        "seed, --params or DEM records); pass --force to replace it, or "
                        "choose another directory")
    return False


def cmd_paper(args) -> int:
    import shutil
    settings = Settings(seeds=4 if args.quick else args.seeds, seed=args.seed,
                        params_file=args.params, dem_runs=tuple(args.dem or ()))
    if args.params:   # a bad parameter file fails now, not after the data
        from .data import model_params
        model_params(settings)
    out = Path(args.out)
    fresh = check_paper_out(out, settings, args.force)
    try:
        path = make_report(out, settings, progress=not args.quiet)
    except BaseException:
        if fresh:   # nothing half-made is left where nothing was
            shutil.rmtree(out, ignore_errors=True)
        raise
    for line in headline_lines(pd.read_csv(path.parent / "claims.csv"), settings):
        print(line)
    print(f"report: {path}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's figures and claims",
                       description="Regenerate the counterpart of each figure of the seed paper "
                       "from our engines, a claims table with verdicts, and report.md.")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory: new, or one of an earlier `clog paper` (brought "
                   "up to date from its cached data)")
    p.add_argument("--force", action="store_true",
                   help="replace a paper made with other settings in --out")
    p.add_argument("--quick", action="store_true", help="4 seeds per condition (CI)")
    p.add_argument("--seeds", type=int, default=16, help="seeds per condition (default 16)")
    p.add_argument("--seed", type=int, default=2021, help="sweep seed")
    p.add_argument("--params", metavar="NAME|PARAMS.toml",
                   help="model parameters beside the built-in set's: a built-in set (dem: "
                   "fitted to the relaxing DEM; dem-hertz: to the elastic one) or a file, e.g. "
                   "from `clog calibrate`")
    p.add_argument("--dem", nargs="*", metavar="RUNDIR", help="DEM record directories")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)
