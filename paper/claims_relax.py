"""The claims rows of the relaxing hydrogel contact: the paper's non-permanent clogs
(Fig. 6-8) in our DEM, elastic Hertz-Mindlin beside the relaxing law, from the records
of the relax study (dem_reference/data/relax_study: its PLAN.md fixed the law, the
scenes and the rules before the runs; 15 cm cell, 2250 grains, the experiment's flush
wait of 8 s, 40 s of discharge).

Which kind each row is: the elastic law's rows are predictions (the paper's materials,
nothing tuned). The relaxing law's tau = 2 s was set at the experiment's time scale of
seconds and its phi = 0.4 chosen on fills 0-2 for the share of clogs that end by
themselves, so the share and the durations are **calibrated** (the share is taken from
fills 3-5, which no choice saw); the rows nothing was tuned to (the duration's rise with
hard grains near, the delay after an opening, the arches) are predictions of the law.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .provenance import DEM_PROV, Prov

__all__ = ["relax_claims", "RELAX_RECORDS", "study_records"]

RELAX_RECORDS = (Path(__file__).resolve().parents[1] / "dem_reference" / "data"
                 / "relax_study" / "records")
SOURCE = "DEM relax study (15 cm, 8 s flush wait)"
NAME = {"elastic": "elastic", "relax": "relaxing"}
LAW_PROV = Prov("prediction", "DEM with the relaxing hydrogel contact (tau 2 s set at the "
                "experiment's time scale, phi 0.4 chosen for the share of clogs that end by "
                "themselves); nothing tuned to this statement", engine="DEM")
SHARE_PROV = Prov("calibrated", "phi = 0.4 chosen on fills 0-2 (11 mm, 10 %) for this "
                  "share (relax_study/PLAN.md); the value is from fills 3-5, which no "
                  "choice saw", engine="DEM")
TIME_PROV = Prov("calibrated", "tau = 2 s set at the experiment's time scale of seconds, "
                 "phi = 0.4 chosen for the share released (relax_study/PLAN.md)",
                 engine="DEM")


def _law(meta: dict) -> str:
    """'elastic' or 'relax' (the default law, tau 2 s, phi 0.4) or 'other', of a record's
    metadata."""
    from clogmodel.record import hydrogel_law
    from clogmodel.scene import HYDROGEL_RELAX_TIME, HYDROGEL_RELAXED_FRACTION
    law = hydrogel_law(meta)
    if law is None:
        return "elastic"
    return "relax" if law == (HYDROGEL_RELAX_TIME, HYDROGEL_RELAXED_FRACTION) else "other"


def study_records(root: Path = RELAX_RECORDS) -> pd.DataFrame:
    """One row per record of the study: D [m], x_hf, fill seed, law, and the stops
    >= 1 s (the summary's definition) as a table with D, x_hf, seed and law added."""
    from clogmodel import analysis, load_record
    rows = []
    for f in sorted(Path(root).glob("*/record.json")):
        rec = load_record(f.parent)
        sc = rec.meta["scene"]
        c = analysis.significant_clogs(rec).copy()
        law = _law(rec.meta)
        c["D"], c["x_hf"], c["seed"], c["law"] = (sc["silo"]["orifice"],
                                                  sc["mixture"]["x_hf"], rec.meta["seed"],
                                                  law)
        rows.append({"D": sc["silo"]["orifice"], "x_hf": sc["mixture"]["x_hf"],
                     "seed": rec.meta["seed"], "law": law, "record": rec, "stops": c})
    return pd.DataFrame(rows)


def _stops(df, law, D=0.011, x=0.10, seeds=None) -> pd.DataFrame:
    """The pooled stops >= 1 s of ``law`` at (D [m], x_hf), from the fills ``seeds``."""
    if not len(df):
        return pd.DataFrame()
    g = df[(df["law"] == law) & np.isclose(df["D"], D) & np.isclose(df["x_hf"], x)]
    if seeds is not None:
        g = g[g["seed"].isin(seeds)]
    return pd.concat(list(g["stops"]), ignore_index=True) if len(g) else pd.DataFrame()


def relax_claims(tab, root: Path = RELAX_RECORDS) -> None:
    """Add the rows of the relaxing contact (and the elastic law beside it) to ``tab``."""
    df = study_records(root)
    nod = "needs the relax study's records (dem_reference/data/relax_study/study.py)"
    src = SOURCE if len(df) else nod
    _released(tab, df, src)
    _durations(tab, df, src)
    _arches(tab, df, src)
    _height_dependence(tab, df, src)


def _released(tab, df, src) -> None:
    """The share of stops >= 1 s that ended by themselves, each law (Fig. 7, 8)."""
    from .claim_values import _binom
    for law, seeds, prov in (("elastic", None, DEM_PROV), ("relax", (3, 4, 5), SHARE_PROV)):
        c = _stops(df, law, seeds=seeds)
        k, n = (int((c["ended"] == "released").sum()), len(c)) if len(c) else (0, 0)
        v, e = (100 * x for x in _binom(k, n))
        name = "elastic Hertz-Mindlin" if law == "elastic" else "relaxing hydrogel"
        tab.add(f"dem_released_{law}", f"stops >= 1 s that end by themselves, {name} DEM",
                "roughly every second", (40, 60), "%", v, e,
                f"11 mm, 10 %, {k} of {n} stops" + ("" if seeds is None else
                                                    ", fills 3-5 (new)"),
                prov, "Fig. 7", src if n else f"no stops ({src})")


def _durations(tab, df, src) -> None:
    """How long a clog lasts before it ends by itself (Fig. 8a, 8b, 6a), relaxing law."""
    from clogmodel import analysis
    c = pd.concat([_stops(df, "relax", D=D) for D in (0.011, 0.012)], ignore_index=True)
    ev = (c["ended"] == "released") if len(c) else pd.Series(dtype=bool)
    med = analysis.km_median(c["duration"], ev) if ev.any() else math.nan
    tab.add("dem_duration_relax", "median time for a clog to end by itself (Kaplan-Meier, "
            "flushed ones censored), relaxing DEM", "a considerable delay of up to several "
            "seconds", (1.0, 10.0), "s", med, math.nan,
            f"10 %, 11-12 mm, {int(ev.sum())} of {len(c)} stops ended by themselves",
            TIME_PROV, "Fig. 8b", src if ev.any() else f"no stop ended by itself ({src})")
    rel = c[ev] if len(c) else c
    from .claim_values import duration_ratio_hard_near
    # at 10 % nearly every arch holds a hard grain: two or more against fewer
    r, e = duration_ratio_hard_near(rel, k=2) if len(rel) else (math.nan, math.nan)
    tab.add("dem_duration_near_relax", "duration with two or more hard grains in the arch "
            "and the next shell / with fewer, clogs that ended by themselves, relaxing DEM",
            "longer with more hard grains near the orifice", (1.0, math.inf), "", r, e,
            f"10 %, 11-12 mm, {len(rel)} clogs", LAW_PROV, "Fig. 8a",
            src if np.isfinite(r) else f"fewer than 3 clogs with or without ({src})")
    g = df[(df["law"] == "relax") & np.isclose(df["x_hf"], 0.10)] if len(df) else df
    d = (np.concatenate([analysis.restart_delays(x) for x in g["record"]])
         if len(g) else np.array([]))
    v, e = ((float(d.mean()), float(d.std(ddof=1) / math.sqrt(d.size))) if d.size > 1
            else (math.nan, math.nan))
    tab.add("dem_restart_delay_relax", "delay from the first grain out after a clog to "
            "the fill height's first 1 mm fall, relaxing DEM", "the upper bed responds "
            "seconds after the orifice opens", (1.0, 10.0), "s", v, e,
            f"10 %, {d.size} clogs that ended by themselves", LAW_PROV, "Fig. 6a",
            src if d.size > 1 else f"fewer than 2 such clogs ({src})")


def _arches(tab, df, src) -> None:
    """The arches of the stops, elastic against relaxing (Fig. 10, 18): which way the
    law moves them."""
    from .claims_dem import _enrichment, _share
    for law, prov in (("elastic", DEM_PROV), ("relax", LAW_PROV)):
        c = pd.concat([_stops(df, law, D=D) for D in (0.011, 0.012)], ignore_index=True)
        c = c[c["arch_size"] > 0] if len(c) else c
        v, e = _enrichment(c)
        tab.add(f"dem_enriched_{law}", f"X_hf / x_hf in the arches, {NAME[law]} DEM (relax study)",
                "> 1: enriched (DEM)", (1.0, math.inf), "", v, e,
                f"10 %, 11-12 mm, {len(c)} clogs", prov, "Fig. 18",
                src if len(c) else f"no arches ({src})")
        v, e = _share(c, lambda q: q["arch_size"] == 4)
        tab.add(f"dem_four_{law}", f"four-grain arches, {NAME[law]} DEM (relax study)",
                "> 80 % (experiment)", (80, 100), "%", v * 100, e * 100,
                f"10 %, 11-12 mm, {len(c)} clogs", prov, "Fig. 10",
                src if len(c) else f"no arches ({src})")


def _height_dependence(tab, df, src) -> None:
    """W(h)'s height dependence at 10 % over the pure hydrogel's, elastic against
    relaxing (Fig. 5a; 11 and 12 mm, each record's (1/W) dW/dh over 5-45 cm)."""
    from clogmodel import analysis
    from .claim_values import _ratio, rel_slope

    def slope(law, x):
        g = df[(df["law"] == law) & np.isclose(df["x_hf"], x)] if len(df) else df
        if not len(g):
            return math.nan, math.nan, 0
        f = pd.concat([analysis.flow_rate_vs_height(r).assign(run=i)
                       for i, r in enumerate(g["record"])], ignore_index=True)
        return (*rel_slope(f, 0.05, 0.45), len(g))
    for law, prov in (("elastic", DEM_PROV), ("relax", LAW_PROV)):
        a, sa, na = slope(law, 0.10)
        b, sb, nb = slope(law, 0.0)
        r, e = _ratio(a, sa, b, sb)
        tab.add(f"dem_wh10_{law}", f"height dependence of W, 10 % / pure, {NAME[law]} DEM "
                "(relax study)", "essentially vanished at 10 %", (-0.15, 0.15), "", r, e,
                f"11-12 mm, {na} + {nb} records, 5-45 cm", prov, "Fig. 5a",
                src if np.isfinite(r) else f"needs pure and 10 % records ({src})")
