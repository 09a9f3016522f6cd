"""Which cell width gives the 40 cm cell's statistics? (issue 16, the campaign's step 1)

    clog sweep calibration/data/dem_campaign/width.toml --out runs/dem_width
    python calibration/data/dem_campaign/width_study.py runs/dem_width

(the shipped run: ``width/`` beside this script, its records and results as the sweep
wrote them; ``python calibration/data/dem_campaign/width_study.py
calibration/data/dem_campaign/width`` remakes the table from them)

Per width (10, 15, 20, 40 cm; the same 45 cm bed, 10 % hard, D = 12 mm, mu_hyd-hf =
0.2, 20 s of discharge, 3 fill seeds): the avalanche flow rate [g/s], clogs per 1000
grains out and the mean pressure on the 4 cm bar [Pa], mean +- standard error over the
seeds, and each width against 40 cm: the difference in standard errors of the
difference and Welch's t test (size 5 %; with 3 seeds a side it resolves differences of
about three standard errors). Writes width_study.md beside this script.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent


def per_run(out: Path) -> pd.DataFrame:
    from clogmodel import analysis as A
    from clogmodel import load_record
    rows = []
    for d in sorted((out / "records").iterdir()):
        if not (d / "record.json").exists():
            continue
        r = load_record(d)
        s = A.summary(r)
        p = r.series["pressure"].to_numpy()
        rows.append({"width": r.scene.silo.width, "grains": r.n_grains, "seed": r.seed,
                     "flow_g_s": 1e3 * s["flow_rate"],
                     "clogs_per_1000": 1000.0 * s["clogs_all"] / max(s["grains_out"], 1),
                     "pressure_Pa": float(np.mean(p[1:])) if p.size > 1 else math.nan,
                     "wall_s": float(r.meta.get("wall_time", math.nan))})
    return pd.DataFrame(rows)


def table(runs: pd.DataFrame) -> pd.DataFrame:
    from scipy import stats
    ref = runs[np.isclose(runs["width"], runs["width"].max())]
    out = []
    for w, g in runs.groupby("width"):
        row = {"width_cm": 100 * w, "grains": int(g["grains"].iloc[0]), "seeds": len(g),
               "wall_min": g["wall_s"].mean() / 60}
        for k in ("flow_g_s", "clogs_per_1000", "pressure_Pa"):
            m, se = g[k].mean(), g[k].std(ddof=1) / math.sqrt(len(g))
            mr, ser = ref[k].mean(), ref[k].std(ddof=1) / math.sqrt(len(ref))
            row[k] = f"{m:.3g} ± {se:.2g}"
            z = (m - mr) / math.hypot(se, ser) if math.hypot(se, ser) > 0 else 0.0
            p = stats.ttest_ind(g[k], ref[k], equal_var=False).pvalue if len(g) > 1 else math.nan
            row[f"{k} vs 40 cm"] = f"{z:+.1f} se (p {p:.2f})" if w != ref["width"].iloc[0] else "-"
        out.append(row)
    return pd.DataFrame(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "runs/dem_width")
    runs = per_run(out)
    if len(runs) == 0:
        print(f"{out}: no finished records (run the sweep first)", file=sys.stderr)
        return 2
    t = table(runs)
    md = ["# The DEM campaign's width study", "",
          "Made by `clog sweep calibration/data/dem_campaign/width.toml --out runs/dem_width` "
          "and `python calibration/data/dem_campaign/width_study.py runs/dem_width`.", "",
          "45 cm bed, 10 % hard, D = 12 mm, mu_hyd-hf = 0.2, poured, 20 s of discharge with "
          "the paper's clog check and flush; mean ± standard error over the fill seeds; "
          "against 40 cm: the difference in standard errors and Welch's p.", "",
          "| " + " | ".join(t.columns) + " |", "|" + "---|" * len(t.columns)]
    for r in t.itertuples(index=False):
        md.append("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v)
                                    for v in r) + " |")
    (HERE / "width_study.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
