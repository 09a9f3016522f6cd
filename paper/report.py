"""``clog paper --out DIR``: figures, claims table and report.md."""
from __future__ import annotations

import math
import time
from pathlib import Path

from .claims import claims_table
from .data import Settings, dem_sources, produce
from .figures import FIGURES
from .figures_dem import DEM_FIGURES, scene_label

__all__ = ["make_report", "register"]


def _fmt(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.3g}"


def make_report(out_dir, settings: Settings = Settings(), progress: bool = True) -> Path:
    """Produce (or load) the data, draw every figure, write claims.csv and report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tables = produce(out, settings, progress=progress)
    figs = {}
    for name, (fn, caption) in FIGURES.items():
        figs[name] = (fn(tables, out / f"{name}.png"), caption)
    claims = claims_table(tables)
    claims.to_csv(out / "claims.csv", index=False)
    lines = ["# Silo discharge of mixtures of soft and rigid grains: our counterpart", "",
             f"Reduced model (`clogmodel`), {settings.seeds} seeds per condition, sweep seed "
             f"{settings.seed}, parameters: "
             f"{settings.params_file or 'built-in defaults (clogmodel/data/default_params.toml)'}."
             f" DEM records: {_dem_origin(settings)}.", "",
             "## Claims", "",
             "| claim | paper | band | ours | ± se | where | source | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for r in claims.itertuples():
        lines.append(f"| {r.claim} | {r.paper} | {r.band} | {_fmt(r.ours)} | {_fmt(r.se)} | "
                     f"{r.where} | {r.source} | **{r.verdict}** |")
    bad = claims[claims.verdict == "disagrees"]
    lines += ["", f"{(claims.verdict == 'agrees').sum()} of {len(claims)} claims agree; "
              f"{len(bad)} disagree" + (": " + "; ".join(bad.claim) if len(bad) else "") +
              f"; {(claims.verdict == 'inconclusive').sum()} are inconclusive (our "
              "± 2 se straddles no effect)"
              f"; {(claims.verdict == 'no data').sum()} lack data.", ""]
    lines += ["## Figures: experiment side (reduced model)", ""]
    for name, (path, caption) in figs.items():
        if name not in DEM_FIGURES:
            lines += [f"### {caption}", "", f"![{caption}]({path.name})", ""]
    lines += _dem_section(tables, settings, figs)
    lines += ["", f"Made in {time.perf_counter() - t0:.1f} s."]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return out / "report.md"


def _dem_origin(settings) -> str:
    n = len(dem_sources(settings))
    if settings.dem_runs:
        return f"{n} given with --dem"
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
        lines += ["**These are reduced scenes, not the paper's runs.** The paper's DEM has "
                  "10,000 grains in a 40 cm silo filled to about 80 cm, four packings per "
                  f"condition. Ours: {scene_label(s)} "
                  f"({len(s)} records"
                  + ("; shipped in `paper/dem_data/`, made by "
                     "`paper/dem_data/make_dem_data.py`, plus `dem_reference/data/ref3000`"
                     if not settings.dem_runs else ", given with --dem")
                  + "), the paper's materials and stiffness. Bed heights, avalanche "
                  "statistics and clog counts are therefore far from the paper's: compare "
                  "trends, not magnitudes. Each figure's title states its grain numbers and "
                  "durations.",
                  "", "DEM records read:", ""]
        cols = ["run", "grains", "width", "D", "x_hf", "mu", "seed", "t_end", "grains_out",
                "clogs_all", "flow_rate", "h0", "h1", "fill_max_overlap",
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
    print(path)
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
    p.add_argument("--params", metavar="PARAMS.toml", help="model parameters, e.g. calibrated")
    p.add_argument("--dem", nargs="*", metavar="RUNDIR", help="DEM record directories")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)
