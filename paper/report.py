"""``clog paper --out DIR``: figures, claims table and report.md."""
from __future__ import annotations

import math
import time
from pathlib import Path

from .claims import claims_table
from .data import Settings, produce
from .figures import FIGURES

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
             f" DEM records: {len(settings.dem_runs) or 'none'}.", "",
             "## Claims", "",
             "| claim | paper | band | ours | ± se | where | source | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for r in claims.itertuples():
        lines.append(f"| {r.claim} | {r.paper} | {r.band} | {_fmt(r.ours)} | {_fmt(r.se)} | "
                     f"{r.where} | {r.source} | **{r.verdict}** |")
    bad = claims[claims.verdict == "disagrees"]
    lines += ["", f"{(claims.verdict == 'agrees').sum()} of {len(claims)} claims agree; "
              f"{len(bad)} disagree" + (": " + "; ".join(bad.claim) if len(bad) else "") +
              f"; {(claims.verdict == 'no data').sum()} lack data.", ""]
    lines += ["## Figures", ""]
    for name, (path, caption) in figs.items():
        lines += [f"### {caption}", "", f"![{caption}]({path.name})", ""]
    lines += ["## Simulation-side figures (Fig. 12-18)", "",
              "These need DEM records (`clog dem run`), passed with `--dem RUNDIR`; their "
              "summaries:" if len(settings.dem_runs) else
              "No DEM records were given (`clog paper --dem RUNDIR ...`), so the DEM-side "
              "figures are not drawn.", ""]
    dem = tables.get("dem_summary")
    if dem is not None and len(dem):
        lines.append(dem.to_markdown(index=False) if hasattr(dem, "to_markdown") else
                     dem.to_string(index=False))
    lines += ["", f"Made in {time.perf_counter() - t0:.1f} s."]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return out / "report.md"


def cmd_paper(args) -> int:
    settings = Settings(seeds=4 if args.quick else args.seeds, seed=args.seed,
                        params_file=args.params, dem_runs=tuple(args.dem or ()))
    path = make_report(args.out, settings, progress=not args.quiet)
    print(path)
    return 0


def register(sub) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's figures and claims",
                       description="Regenerate the counterpart of each figure of the seed paper "
                       "from our engines, a claims table with verdicts, and report.md.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--quick", action="store_true", help="4 seeds per condition (CI)")
    p.add_argument("--seeds", type=int, default=16, help="seeds per condition (default 16)")
    p.add_argument("--seed", type=int, default=2021, help="sweep seed")
    p.add_argument("--params", metavar="PARAMS.toml", help="model parameters, e.g. calibrated")
    p.add_argument("--dem", nargs="*", metavar="RUNDIR", help="DEM record directories")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)
