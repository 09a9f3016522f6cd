"""The relax campaign's trade (``calibration/data/relax_campaign/PLAN.md``, addendum 4):
one ladder from the constant-p model to the DEM's levels, against the finest DEM (the
relaxing law, single rate), judged by the rule the addendum fixed before any of its runs.

    python calibration/data/relax_campaign/trade_verdict.py [--runs 64]

The rule: the tolerances are flow_rate 0.05 (relative), clogs 0.25 (relative) and X_hf
0.05 (absolute). An entry of one of these is *resolved* when its se is below a third of
its error, *bounded* when err + 1.96 se is within the tolerance, else *neither*. While an
entry of a DEM level is neither, two fills are added to that level and to the
reference (the next seeds, 35, 36, ...), up to 8 fills each; an entry still neither at
the cap is reported as unresolved with its bound. A model level's entry that is neither
is reported so (its runs are not the limit: the reference's fills are).

Reads the records there are (finished runs only) and writes ``trade.md``, ``trade.csv``
and ``trade.png`` (errors against wall time, the tolerances drawn) beside the plan, with
the command that runs the fills the rule asks for.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

from .relax_holdout import RELAX

TOLERANCE = {"flow_rate": 0.05, "clogs": 0.25, "X_hf": 0.05}
UCB_Z = 1.96
MAX_FILLS = 8
FIRST_FILLS = (31, 32, 33, 34)
REFERENCE = "reference_relaxing_single"
# the DEM levels: their run directories under out/trade/LEVEL/fillSEED, and for the
# relaxing multirate level the fit part's two records of this scene besides
DEM_LEVELS = ("relaxing_multirate", "elastic_multirate")
FIT_RECORDS = {"relaxing_multirate": ("out/fit/records/00005-000", "out/fit/records/00005-001")}
# the first batch (run_trade.sh's default FILLS): the rule asks for more only after it
FIRST_BATCH = {REFERENCE: FIRST_FILLS, "elastic_multirate": FIRST_FILLS,
               "relaxing_multirate": FIRST_FILLS[:2]}


def batch_missing(fills: dict) -> dict:
    """{level: [seeds]} of the first batch not yet run (``fills``: {level: seeds run})."""
    out = {lv: [s for s in seeds if s not in fills.get(lv, ())]
           for lv, seeds in FIRST_BATCH.items()}
    return {lv: m for lv, m in out.items() if m}


def status(err: float, se: float, tol: float) -> str:
    """"resolved" (se < err / 3), "bounded" (err + 1.96 se <= tol) or "neither"; an
    error or se that is not finite is "neither"."""
    if not (math.isfinite(err) and math.isfinite(se)):
        return "neither"
    if se < abs(err) / 3:
        return "resolved"
    if err + UCB_Z * se <= tol:
        return "bounded"
    return "neither"


def judge(table: pd.DataFrame, dem_levels=DEM_LEVELS) -> pd.DataFrame:
    """One row per (level, observable) of the rule's three: error, se, its bound
    err + 1.96 se, the tolerance, the status and whether the level is a DEM level."""
    rows = []
    for r in table.itertuples():
        for k, tol in TOLERANCE.items():
            e, se = float(getattr(r, f"err_{k}")), float(getattr(r, f"se_{k}"))
            rows.append({"level": r.level, "observable": k, "err": e, "se": se,
                         "bound": e + UCB_Z * se if math.isfinite(e + se) else math.nan,
                         "tolerance": tol, "status": status(e, se, tol),
                         "dem": r.level in dem_levels})
    return pd.DataFrame(rows)


def fills_asked(verdicts: pd.DataFrame, fills: dict) -> dict:
    """The fills the rule asks for next, {level: [seeds]}: two more for every DEM level
    with an entry that is neither, and as many for the reference, the next seeds after
    the highest one any level ran (``fills``: {level: seeds run}: the same new fills for
    every level, 35, 36, ... after the first batch), none past MAX_FILLS a level.
    The relaxing multirate level counts the fit part's two records among its fills."""
    need = sorted(set(verdicts[verdicts["dem"] & (verdicts["status"] == "neither")]["level"]))
    nxt = max([*FIRST_FILLS, *(s for v in fills.values() for s in v)]) + 1   # one for all
    asked = {}
    for level in need + ([REFERENCE] if need else []):
        room = MAX_FILLS - len(fills.get(level, ())) - len(FIT_RECORDS.get(level, ()))
        seeds = [nxt + i for i in range(min(2, max(room, 0)))]
        if seeds:
            asked[level] = seeds
    return asked


def _run_dirs(level: str) -> dict:
    """{seed: directory} of a level's finished runs under out/trade/LEVEL/."""
    out = {}
    for d in sorted((RELAX / "out" / "trade" / level).glob("fill*")):
        if (d / "record.json").is_file() and d.name[4:].isdigit():
            out[int(d.name[4:])] = d
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=64, help="model runs per level (default 64)")
    ap.add_argument("--params", default="dem", help="the model's set (default: %(default)s)")
    ap.add_argument("--out", default=str(RELAX / "trade.md"),
                    help="the report, replaced (and its .csv and .png; default: %(default)s)")
    a = ap.parse_args(argv)
    from calibration.data import load_records
    from calibration.tradeoff import tradeoff
    from clogmodel.scenefile import load_scene_file
    ref_dirs = _run_dirs(REFERENCE)
    if len(ref_dirs) < 2:
        print(f"trade_verdict: {len(ref_dirs)} finished reference run(s) in out/trade/"
              f"{REFERENCE}/; at least 2 are needed (run_trade.sh)", file=sys.stderr)
        return 2
    from calibration.data import DataError
    levels, fills = {}, {REFERENCE: sorted(ref_dirs)}
    for level in DEM_LEVELS:
        dirs = _run_dirs(level)
        fills[level] = sorted(dirs)
        paths = [RELAX / p for p in FIT_RECORDS.get(level, ())] + list(dirs.values())
        if len(paths) >= 2:
            try:
                levels[level] = load_records(paths)
            except DataError as e:
                print(f"trade_verdict: {level}: {e}", file=sys.stderr)
                return 2
    try:
        reference = load_records(list(ref_dirs.values()))
        _, params = load_scene_file(None, (), a.params)
        table = tradeoff(reference[0].scene, reference, runs=a.runs, full=params,
                         engine_levels=levels)
    except DataError as e:
        print(f"trade_verdict: {e}", file=sys.stderr)
        return 2
    verdicts = judge(table)
    missing = batch_missing(fills)
    asked = {} if missing else fills_asked(verdicts, fills)
    out = Path(a.out)
    table.to_csv(out.with_suffix(".csv"), index=False)
    from calibration.tradeoff_plot import plot_tradeoff
    plot_tradeoff(table, out.with_suffix(".png"), TOLERANCE,
                  title="the trade of PLAN.md addendum 4 (bars: up to err + 1.96 se)")
    out.write_text(_report(table, verdicts, fills, asked, a, missing))
    print(out.read_text())
    return 0


def _report(table, verdicts, fills, asked, a, missing=None) -> str:
    lines = ["# The trade, by PLAN.md addendum 4's rule", "",
             f"`python calibration/data/relax_campaign/trade_verdict.py --runs {a.runs} "
             f"--params {a.params}`. Reference: {REFERENCE}, fills {fills[REFERENCE]}. "
             + "; ".join(f"{lv}: fills {fills.get(lv, [])}"
                         + (f" and the fit part's {len(FIT_RECORDS[lv])} records"
                            if lv in FIT_RECORDS else "") for lv in DEM_LEVELS) + ".", "",
             "| level | wall per discharge [s] | "
             + " | ".join(f"{k} (tol {t:g})" for k, t in TOLERANCE.items()) + " |",
             "|---|---|" + "---|" * len(TOLERANCE)]
    for r in table.itertuples():
        v = verdicts[verdicts["level"] == r.level].set_index("observable")
        cells = [f"{v.at[k, 'err']:.3g} ± {v.at[k, 'se']:.2g} ({v.at[k, 'status']})"
                 for k in TOLERANCE]
        lines.append(f"| {r.level} | {r.wall_per_discharge_s:.4g} | " + " | ".join(cells) + " |")
    dem_open = verdicts[verdicts["dem"] & (verdicts["status"] == "neither")]
    model_open = verdicts[~verdicts["dem"] & (verdicts["status"] == "neither")]
    lines += ["", "Rule: resolved when se < err / 3, bounded when err + 1.96 se <= the "
              "tolerance; a DEM level's entry that is neither asks for two more fills of "
              "it and of the reference, up to 8 each.", ""]
    if missing:
        lines.append("**The first batch is not complete** (the rule applies after it): "
                     + "; ".join(f"{lv} fills {m}" for lv, m in missing.items())
                     + ". Run `bash calibration/data/relax_campaign/run_trade.sh` (it resumes).")
    elif asked:
        lines.append("**Not yet decided**: " + "; ".join(
            f"{r.level} {r.observable} ({r.err:.3g} ± {r.se:.2g})" for r in dem_open.itertuples())
            + ". The rule asks for: `FILLS=\"" + " ".join(
                str(s) for s in sorted({s for v in asked.values() for s in v})) + "\" LEVELS=\""
            + " ".join(asked) + "\" bash calibration/data/relax_campaign/run_trade.sh`.")
    elif len(dem_open):
        lines.append("**At the cap**: " + "; ".join(
            f"{r.level} {r.observable} unresolved, bound {r.bound:.3g}"
            for r in dem_open.itertuples()) + ".")
    else:
        lines.append("**Every DEM entry is resolved or bounded.**")
    if len(model_open):
        lines.append("Model levels with an entry neither resolved nor bounded (the "
                     "reference's fills are the limit): " + "; ".join(
                         f"{r.level} {r.observable}" for r in model_open.itertuples()) + ".")
    return "\n".join(lines) + "\n"
