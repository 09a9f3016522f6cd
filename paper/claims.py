"""The paper's quantitative claims beside our values, with uncertainties and a verdict.

Each claim has the paper's value, a band that turns its wording into numbers
("about", "of the order of"), our value from the cached tables with its standard
error over the runs, and a verdict: "agrees" when our value +- 2 standard errors
meets the band, "disagrees" when it does not, "no data" when we lack the records
(e.g. DEM-only claims without DEM runs). Nothing is tuned here.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .figures import _w_band, beverloo_fit

__all__ = ["claims_table"]


def _mean_se(values):
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


def _per_run(df, fn):
    return [fn(g) for _, g in df.groupby("run")]


def claims_table(t: dict) -> pd.DataFrame:
    rows = []

    def add(claim, paper, band, value, se, where, source="reduced model"):
        if not np.isfinite(value):
            verdict = "no data"
        else:
            s = se if np.isfinite(se) else 0.0
            verdict = "agrees" if value + 2 * s >= band[0] and value - 2 * s <= band[1] \
                else "disagrees"
        rows.append({"claim": claim, "paper": paper, "band": f"{band[0]:g} .. {band[1]:g}",
                     "ours": value, "se": se, "where": where, "source": source,
                     "verdict": verdict})

    c = t["clogs"]
    sig = c[c["significant"] & (c["arch_size"] > 0)]
    s11 = sig.query("D == 0.011 and x_hf == 0.1")
    v, se = _mean_se(_per_run(s11, lambda g: (g.arch_size == 4).mean()))
    add("four-grain arches", "> 80 %", (0.8, 1.0), v, se, "11 mm, 10 %")
    for x in (0.05, 0.10):
        s = sig.query("D == 0.011 and x_hf == @x")
        v, se = _mean_se(_per_run(s, lambda g: g.arch_hard.sum() / g.arch_size.sum() / x))
        add(f"X_hf / x_hf (x_hf = {x:g})", "~ 2", (1.7, 2.3), v, se, "11 mm")
    s = sig.query("D == 0.011 and x_hf == 0.1")

    def ratio(g):
        X = g.arch_hard.sum() / g.arch_size.sum()
        return X * 0.9 / (0.1 * (1 - X))
    v, se = _mean_se(_per_run(s, ratio))
    add("p_hf/p_hyd by Eq. 2", "~ 2.2", (1.8, 2.6), v, se, "11 mm, 10 %")
    av = t["avalanches"]
    for D, paper, band in ((0.012, "~ 1000 grains", (500, 2000)),
                           (0.011, "~ 100 grains", (50, 200))):
        a = av.query("D == @D and x_hf == 0.1")
        v, se = _mean_se(_per_run(a, lambda g: g["size"].mean()))
        add(f"mean avalanche at {D * 1e3:g} mm", paper, band, v, se, "10 %")
    sm = t["summary"].query("D == 0.011 and x_hf == 0.1")
    v, se = _mean_se(sm["released_share"])
    add("clogs released by themselves", "about half", (0.4, 0.6), v, se, "11 mm, 10 %")
    w = t["flow_h"]
    w40 = w[np.isclose(w["h"], 0.425)]
    pure = w40.query("D == 0.012 and x_hf == 0.0").set_index("run")["W"]
    mix = w40.query("D == 0.012 and x_hf == 0.1").set_index("run")["W"]
    v, se = _mean_se((pure / mix.mean()).to_numpy())
    add("flow rate pure / 10 % at 40 cm", "~ 2.5", (2.2, 2.8), v, se, "12 mm, 40-45 cm")
    band = _w_band(t, 0.40, 0.45)
    for x, paper, bnd in ((0.10, "C ~ 3.5", (3.0, 4.0)), (0.0, "C ~ 6", (5.0, 7.0))):
        sub = band.query("x_hf == @x")
        C, k, cov = beverloo_fit(sub["D"], sub["mean"])
        add(f"Beverloo C (x_hf = {x:g})", paper, bnd, C, math.sqrt(cov[0, 0]), "40-45 cm, fit")
        if x == 0.10:
            add("Beverloo k", "~ 1.6", (1.5, 1.7), k, math.sqrt(cov[1, 1]), "40-45 cm, 10 %")
    p = t["pressure"]
    p40 = float(np.interp(0.40, p.query("x_hf == 0")["h"], p.query("x_hf == 0")["P"]))
    add("orifice pressure at 40 cm", "~ 3 kPa", (2500, 3500), p40, math.nan,
        "pure hydrogel, model law")
    c13 = c[c["significant"]].query("D == 0.013 and x_hf == 0.05")
    n13 = t["summary"].query("D == 0.013 and x_hf == 0.05")["run"].nunique()
    above = float((c13["fill_height"] > 0.25).sum()) / max(n13, 1)
    add("clogs above 25 cm at 13 mm (per discharge)", "practically none", (0, 0.5), above,
        math.sqrt(max((c13["fill_height"] > 0.25).sum(), 1)) / max(n13, 1), "5 %")
    pt = t["passing"].query("D == 0.012 and x_hf == 0.05")["dt"].to_numpy()
    if pt.size:
        h, e = np.histogram(np.log(pt[pt > 0]), bins=60)
        peak = float(np.exp(0.5 * (e[h.argmax()] + e[h.argmax() + 1])))
    else:
        peak = math.nan
    add("passing-time peak", "~ 6 ms (DEM)", (0.004, 0.008), peak, math.nan,
        "12 mm, 5 %, reduced model")
    dem = t.get("dem_summary", pd.DataFrame())
    mo = float(dem["max_overlap"].max()) if len(dem) and "max_overlap" in dem else math.nan
    add("maximum overlap / d", "~ 10 % (DEM)", (0.05, 0.15), mo, math.nan, "full silo",
        source="DEM records" if len(dem) else "needs DEM records (--dem)")
    return pd.DataFrame(rows)
