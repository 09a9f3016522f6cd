"""The paper's quantitative statements beside our values: uncertainty, unit,
provenance and verdict for each.

Each row has the paper's wording, a band that turns it into numbers ("about", "of
the order of"; a statement of direction, "hard grains reduce W", has a band that
starts at the no-effect value), our value in the unit of the row with its standard
error over runs, where it was measured, its provenance (:mod:`paper.provenance`:
``input``, ``calibrated`` or ``prediction``, with the specific reason) and a verdict
by the one rule of :data:`paper.provenance.VERDICT_RULE`. Nothing is tuned here.

The reduced-model rows (:func:`model_claims`) are computed from the tables of one
parameter set; the DEM rows (:func:`dem_claims`) do not depend on it. Each row's
value comes from a small function of the tables, tested on its own in
``tests/test_paper_claims.py``.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from clogmodel import Scene

from .claim_values import (PAPER_D, _binom, _boot_mode, _mean_se, _ratio,  # noqa: F401
                           arch_share, bar_screening, bottom_share, cluster_ratio,
                           column_pressure, crowding_ratio, duration_ratio_hard_near,
                           enrichment, eq2_ratio, flow_ratio, hard_count_share,
                           hertz_indentation, hm_sagitta, lateral_share, layer_slope_ratio,
                           motion_delay, rel_slope, run_quantile, shell_enrichment,
                           stops_per_grain, two_grain_excess)   # (re-exported: tested as claims.*)
from .claims_dem import dem_claims
from .figures import beverloo_fit, paper_range, w_band
from .provenance import DEM_PROV, KINDS, ParamSet, Prov, verdict  # noqa: F401  (DEM_PROV)

__all__ = ["claims_table", "model_claims", "dem_claims", "Table", "headline",
           "headline_counts", "WAITING"]

# What rows wait for (report.py adds a note per key)
WAITING = {
    14: "more paper-scale DEM records (10,000 grains, 40 cm wide, ~80 cm fill, 4 packings "
        "per condition: one is shipped)",
}


class Table:
    """Collects claim rows for one parameter set (``pset``)."""

    def __init__(self, pset: ParamSet | None = None):
        self.pset = pset or ParamSet()
        self.rows: list[dict] = []

    def add(self, key, claim, paper, band, unit, value, se, where, prov: Prov,
            figure="", source=None):
        p = self.pset.provenance(prov)
        value = float(value) if value is not None else math.nan
        se = float(se) if se is not None else math.nan
        self.rows.append({
            "key": key, "figure": figure, "claim": claim, "paper": paper,
            "band": band_text(band, unit), "band_lo": float(band[0]),
            "band_hi": float(band[1]), "unit": unit, "ours": value, "se": se,
            "where": where, "source": source or p.engine, "kind": p.kind,
            "basis": p.basis, "verdict": verdict(value, se, band)})

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)


def band_text(band, unit="") -> str:
    lo, hi = band
    u = f" {unit}" if unit else ""
    if math.isinf(hi) and not math.isinf(lo):
        return f"> {lo:g}{u}"
    if math.isinf(lo) and not math.isinf(hi):
        return f"< {hi:g}{u}"
    return f"{lo:g} to {hi:g}{u}"


# -- the reduced model's rows ----------------------------------------------------------

def _tuned(basis, *deps, test=True):
    """An input: ``deps`` were set to this statement (checked in
    tests/test_paper_magnitudes.py unless ``test`` is False: set by hand)."""
    return Prov("input", basis + (" (tests/test_paper_magnitudes.py)" if test else
                                  " (set by hand)"), tuple(deps))


def model_claims(t: dict, tab: Table, params=None) -> None:
    """Rows of the experiment-side statements from the reduced model's tables ``t``."""
    from clogmodel import default_params
    params = params or default_params()
    for part in (_model_arches, _model_avalanches, _model_flow, _model_pressure_passing):
        part(t, tab, params)


def _model_arches(t: dict, tab: Table, params) -> None:
    """Reduced-model claims: arch sizes and composition (Fig. 10, 11)."""
    c = t["clogs"]
    sig = c[c["significant"] & (c["arch_size"] > 0)]
    D3 = (0.011, 0.012, 0.013)
    mix = sig[sig["D"].isin(D3) & sig["x_hf"].isin([0.05, 0.10])]
    where_all = "11-13 mm, 5 and 10 %, clogs >= 1 s"
    # Fig. 10: arch sizes
    tab.add("arch_four", "four-grain arches", "> 80 % of all blocking structures", (80, 100),
            "%", *[v * 100 for v in arch_share(mix, [4])], where_all,
            _tuned("arch.size_weights gives 83/84/82 % at D/d = 1.83/2.0/2.17",
                   "arch.size_weights"), "Fig. 10")
    for D in (0.011, 0.012):
        q = mix[np.isclose(mix["D"], D)]
        tab.add(f"arch_two_D{D * 1e3:.0f}", f"two-grain more frequent than 3- and 5-grain "
                f"arches, D = {D * 1e3:g} mm (D/d = {D / PAPER_D:.2f})",
                "more often than the other structures (but 4) at D <= 2d", (0, 100), "pp",
                *[v * 100 for v in two_grain_excess(q)],
                f"{D * 1e3:g} mm, 5 and 10 %; share(2) - max(share(3), share(5))",
                _tuned("arch.size_weights: 10 vs 3 % at D/d = 1.83, 5 vs 5 % at 2.0",
                       "arch.size_weights"), "Fig. 10")
    tab.add("arch_gt5", "arches of more than 5 grains", "practically never", (0, 2), "%",
            *[v * 100 for v in arch_share(mix, [6])], where_all,
            _tuned("arch.size_weights: 1-2 % six-grain arches at D/d 1.83-2.17",
                   "arch.size_weights"), "Fig. 10")

    # Fig. 11: composition
    for x in (0.05, 0.10):
        q = mix[np.isclose(mix["x_hf"], x)]
        tab.add(f"xhf_{x:g}", f"X_hf / x_hf, x_hf = {x:g}", "~ 2 (nearly twice)", (1.7, 2.3), "",
                *enrichment(q), "11-13 mm pooled",
                _tuned("p_hf_ref / p_hyd(P) set so that X_hf ~ 2 x_hf",
                       "blocking.p_hf_ref", "blocking.p_hyd_ref"), "Fig. 11a")
    q = mix[np.isclose(mix["x_hf"], 0.10)]
    tab.add("eq2", "p_hf / p_hyd by Eq. 2", "~ 2.2", (1.8, 2.6), "", *eq2_ratio(q, 0.10),
            "11-13 mm, 10 %",
            _tuned("Eq. 2 inverts the Eq. 1 that draws the arch sites "
                   "(clogmodel/kernel.py _draw_arch) at p_hf_ref / p_hyd(P), set for it",
                   "blocking.p_hf_ref", "blocking.p_hyd_ref"), "Fig. 11")
    indep = ("arch sites drawn independently with Eq. 1's weight (kernel _draw_arch): the "
             "binomial shares follow from the tuned X_hf")
    for x, k, paper, band in ((0.10, 1, "~ 41 % expected; measured somewhat smaller", (33, 45)),
                              (0.10, 2, "~ 18 % expected; measured somewhat smaller", (12, 22)),
                              (0.05, 1, "~ 29 %, good agreement", (24, 34))):
        q = mix[np.isclose(mix["x_hf"], x)]
        tab.add(f"four_{k}hard_{x:g}", f"four-grain arches with {k} hard grain"
                f"{'s' if k > 1 else ''}, x_hf = {x:g}", paper, band, "%",
                *[v * 100 for v in hard_count_share(q, k)], "11-13 mm",
                _tuned(indep, "blocking.p_hf_ref", "blocking.p_hyd_ref"), "Fig. 11")
    tab.add("lateral", "hard grains at the two lateral sites of four-grain arches",
            "more than 60 %", (60, 100), "%", *[v * 100 for v in lateral_share(mix)],
            where_all, _tuned("arch.lateral_weight = 1.8 puts 2*1.8/(2*1.8+2) = 64 % there",
                              "arch.lateral_weight", test=False), "Fig. 11")
    tab.add("shell", "hard share of the next shell / x_hf", "not significantly enhanced",
            (0.8, 1.25), "", *shell_enrichment(mix), where_all,
            Prov("input", "by construction: the shell's sites are hard at the local x_hf "
                 "(kernel _draw_arch)"), "Fig. 11b")


def _model_avalanches(t: dict, tab: Table, params) -> None:
    """Reduced-model claims: avalanches and clog durations (Fig. 4a, 8; the paper's 5 % mixture)."""
    c = t["clogs"]
    D3 = (0.011, 0.012, 0.013)
    # Fig. 4a / Appendix: avalanches (the paper's 5 % mixture)
    av = t["avalanches"]
    for D, paper, band in ((0.012, "~ 1000 grains (about 100 g)", (500, 2000)),
                           (0.011, "one order of magnitude smaller (~ 100)", (50, 200))):
        a = av[np.isclose(av["D"], D) & np.isclose(av["x_hf"], 0.05)]
        tab.add(f"avalanche_{D * 1e3:.0f}", f"mean avalanche at {D * 1e3:g} mm", paper, band,
                "grains", *_mean_se([g["size"].mean() for _, g in a.groupby("run")]),
                "5 % (Fig. 4a)",
                _tuned("p_hyd_ref, p_hf_ref, orifice_length set to this sentence (on the "
                       "10 % mixture); at 5 % the same p_hyd dominates",
                       "blocking.p_hyd_ref", "blocking.orifice_length"), "Fig. 4a")
    # Fig. 2: self-release
    sm = t["summary"]
    s = sm[np.isclose(sm["D"], 0.011) & np.isclose(sm["x_hf"], 0.10)]
    tab.add("released", "clogs released by themselves", "roughly every second", (40, 60), "%",
            *[v * 100 for v in _mean_se(s["released_share"])], "11 mm, 10 %",
            _tuned("permanent_soft, permanent_per_hard set for it", "release.permanent_soft",
                   "release.permanent_per_hard"), "Fig. 2")
    # Fig. 4a: 13 mm
    c13 = c[c["significant"] & np.isclose(c["D"], 0.013) & np.isclose(c["x_hf"], 0.05)]
    n13 = sm[np.isclose(sm["D"], 0.013) & np.isclose(sm["x_hf"], 0.05)]["run"].nunique()
    k = int((c13["fill_height"] > 0.25).sum())
    tab.add("clogs13", "clogs above 25 cm at 13 mm", "practically uninterrupted until "
            "20-25 cm", (0, 0.5), "per discharge", k / max(n13, 1),
            math.sqrt(max(k, 1)) / max(n13, 1), "5 %",
            _tuned("pressure_scale, pressure_exponent set for it", "blocking.pressure_scale",
                   "blocking.pressure_exponent"), "Fig. 4a")
    # Fig. 7 (the delays), from the release law
    rel = c[(c["ended"] == "released") & np.isclose(c["D"], 0.012) & (c["x_hf"] > 0)]
    tab.add("delay", "release delays of non-permanent clogs (95th percentile)",
            "up to several seconds", (1.5, 10), "s", *run_quantile(rel), "12 mm, 5 and 10 %",
            _tuned("release.scale = 0.8 s and tail_exponent 1.5 give it", "release.scale",
                   test=False),
            "Fig. 7")
    # Fig. 8
    rel5 = c[(c["ended"] == "released") & np.isclose(c["D"], 0.012) & np.isclose(c["x_hf"], 0.05)]
    tab.add("dur_hard", "clog duration, hard grain near / none", "increases with hard grains",
            (1, math.inf), "", *duration_ratio_hard_near(rel5), "12 mm, 5 %, released clogs",
            _tuned("release.hard_factor = 1.6 per hard grain in arch and shell",
                   "release.hard_factor"), "Fig. 8")
    relm = c[(c["ended"] == "released") & c["D"].isin(D3) & (c["x_hf"] > 0)]
    tab.add("dur_layer", "d log(duration)/dn: first layer / first two layers",
            "slightly larger influence of the first layer", (1.0, 1.5), "",
            *layer_slope_ratio(relm), "11-13 mm, 5 and 10 %, released clogs",
            Prov("prediction", "nothing set for it: the release law weighs arch and shell "
                 "hard grains alike (hard_factor^(arch+shell))"), "Fig. 8a")


def _model_flow(t: dict, tab: Table, params) -> None:
    """Reduced-model claims: flow rates (Fig. 5, 6)."""
    # Fig. 5: flow rates
    f = t["flow_h"]

    def fsel(D, x):
        return f[np.isclose(f["D"], D) & np.isclose(f["x_hf"], x)]
    r, e = flow_ratio(fsel(0.012, 0.0), fsel(0.012, 0.10), 0.40, 0.45)
    tab.add("ratio40", "flow rate pure / 10 % at 40 cm", "~ 2.5", (2.2, 2.8), "", r, e,
            "12 mm, 40-45 cm",
            _tuned("softness_gain, hard_suppression set for it", "flow.softness_gain",
                   "flow.hard_suppression"), "Fig. 5")
    band = w_band(t, 0.40, 0.45)
    for x, paper, bnd in ((0.10, "C ~ 3.5", (3.0, 4.0)), (0.0, "C ~ 6", (5.0, 7.0))):
        sub = paper_range(band)
        sub = sub[np.isclose(sub["x_hf"], x)]
        C, k_, cov = beverloo_fit(sub["D"], sub["mean"])
        if x == 0.10:
            tab.add("bev_c10", "Beverloo C, x_hf = 0.1", paper, bnd, "", C,
                    math.sqrt(cov[0, 0]), "40-45 cm, 10.5-13 mm fit",
                    _tuned("flow.beverloo_c = 3.5 is this number", "flow.beverloo_c"), "Fig. 5b")
            tab.add("bev_k", "Beverloo k", "~ 1.6", (1.5, 1.7), "", k_, math.sqrt(cov[1, 1]),
                    "40-45 cm, 10 % fit", _tuned("flow.beverloo_k = 1.6 is this number",
                                                 "flow.beverloo_k"), "Fig. 5b")
        else:
            tab.add("bev_c0", "Beverloo C, pure hydrogel", paper, bnd, "", C,
                    math.sqrt(cov[0, 0]), "40-45 cm, 10.5-13 mm fit",
                    _tuned("fixed by two tuned numbers: C(10 %) = 3.5 and the ratio ~2.5 "
                           "give C(pure) ~ 2.5 x 3.5 (the paper's own 6 / 3.5 = 1.7 is not "
                           "its 2.5)", "flow.beverloo_c", "flow.softness_gain"), "Fig. 5b")
    D5 = 0.0115
    sp = rel_slope(fsel(D5, 0.0))
    tab.add("wh_pure", "pure hydrogel: W falls as the silo empties", "decreases with h",
            (0, math.inf), "per 10 cm", *sp, f"{D5 * 1e3:g} mm, (1/W) dW/dh, 5-70 cm",
            _tuned("softness_gain: C grows with the orifice pressure", "flow.softness_gain"),
            "Fig. 5a")
    for x, key, paper, bnd, prov in (
            (0.05, "wh_5", "much weaker at 5 %", (0, 0.5),
             Prov("prediction", "only the 10 % end was set (hard_suppression); how weak at "
                  "5 % follows from exp(-x_hf / hard_suppression), not set for it")),
            (0.10, "wh_10", "essentially vanished at 10 %", (-0.15, 0.15),
             _tuned("hard_suppression set for it", "flow.hard_suppression"))):
        tab.add(key, f"height dependence, {x * 100:g} % / pure", paper, bnd, "",
                *_ratio(*rel_slope(fsel(D5, x)), *sp), f"{D5 * 1e3:g} mm, slope ratio",
                prov, "Fig. 5a")
    hi_r = flow_ratio(fsel(D5, 0.0), fsel(D5, 0.10), 0.40, 0.45)
    lo_r = flow_ratio(fsel(D5, 0.0), fsel(D5, 0.10), 0.05, 0.15)
    v, e = _ratio(lo_r[0] - 1, lo_r[1], hi_r[0] - 1, hi_r[1])
    tab.add("approach", "rates approach each other at low fill: (W0/W10 - 1) at 5-15 cm "
            "over that at 40-45 cm", "approach each other", (-1, 1), "", v, e,
            f"{D5 * 1e3:g} mm",
            Prov("input", "by construction: C(P) -> beverloo_c as P -> 0 for every "
                 "mixture"), "Fig. 5a")
    eff = {}
    for D in (0.0105, 0.013):
        r, e = flow_ratio(fsel(D, 0.10), fsel(D, 0.0), 0.40, 0.45)
        eff[D] = (1 - r, e)
    tab.add("small_D", "hard grains' reduction of W, 10.5 mm over 13 mm",
            "particularly at small orifice sizes", (1, math.inf), "",
            *_ratio(*eff[0.0105], *eff[0.013]), "40-45 cm, 1 - W10/W0",
            Prov("prediction", "nothing set for it (C(P) does not depend on D)"), "Fig. 5b")
    r, e = flow_ratio(fsel(0.020, 0.10), fsel(0.020, 0.0), 0.40, 0.45)
    tab.add("rho3", f"W(10 %) / W(pure) at D/d = {0.020 / PAPER_D:.1f}",
            "practically identical for rho > 3", (0.9, 1.1), "", r, e, "20 mm, 40-45 cm",
            Prov("prediction", "nothing set for it"), "Sec. 2")
    # Fig. 6
    fn = t["flow_near"]
    for b, key, paper, bnd in (("h > 37.5 cm", "crowd_hi", "decreases with > 3 hard grains",
                                (0, 1)),
                               ("h < 37.5 cm", "crowd_lo", "no such decrease", (0.95, 1.05))):
        q = fn[np.isclose(fn["D"], 0.0115) & np.isclose(fn["x_hf"], 0.10) & (fn["band"] == b)]
        tab.add(key, f"W with > 3 / <= 3 hard grains within 5 d, {b}", paper, bnd, "",
                *crowding_ratio(q), "11.5 mm, 10 %",
                _tuned("crowding_threshold = 3, crowding_min_height = 0.375 m are this "
                       "statement", "flow.crowding_threshold", "flow.crowding_min_height"),
                "Fig. 6")


def _model_pressure_passing(t: dict, tab: Table, params) -> None:
    """Reduced-model claims: the 40 cm pressure and passing times."""
    # the 40 cm pressure: only a fitted law is evidence (the built-in one is an input)
    fitted = "pressure.screening_length_soft" in tab.pset.fitted
    if fitted:
        from clogmodel.physics import orifice_pressure
        P = float(orifice_pressure(Scene(x_hf=0.0), params.pressure, 0.40)) / 1e3
        tab.add("p40_fit", "orifice pressure at 40 cm, fitted law", "~ 3 kPa", (2.5, 3.5),
                "kPa", P, math.nan, "pure hydrogel, Janssen law as fitted",
                Prov("input", "screening_length_soft as fitted",
                     ("pressure.screening_length_soft",)), "Sec. 4.1")
    else:
        tab.add("p40_fit", "orifice pressure at 40 cm, fitted law", "~ 3 kPa", (2.5, 3.5),
                "kPa", math.nan, math.nan,
                "waits for a fitted pressure law (a set fitted to DEM records, e.g. --params "
                "dem); the built-in law is an input "
                "(screening_length_soft = 2 m set by hand) and is not shown as evidence",
                Prov("input", "no fitted law in this parameter set"), "Sec. 4.1",
                source="waiting on a fitted parameter set")
    # passing times of the reduced model against the DEM's peak
    pt = t["passing"]
    pt = pt[np.isclose(pt["D"], 0.012) & np.isclose(pt["x_hf"], 0.05)]["dt"].to_numpy()
    v, e = _boot_mode(pt, np.random.default_rng(5))
    tab.add("passing_model", "passing-time peak (reduced model)", "~ 6 ms (the paper's DEM)",
            (4, 8), "ms", v * 1e3, e * 1e3, "12 mm, 5 %, 1 ms bins",
            Prov("prediction", "passing_sigma = 0.8 was not set for it; the mode follows "
                 "from W (tuned) and the log-normal shape"), "Fig. 17")


def claims_table(t: dict, pset: ParamSet | None = None, params=None) -> pd.DataFrame:
    """Every row: the reduced model's from the tables ``t`` of one parameter set
    ``pset`` (default: the built-in set), then the DEM's."""
    from .claims_relax import relax_claims
    tab = Table(pset)
    model_claims(t, tab, params)
    dem_claims(t, tab)
    relax_claims(tab)
    return tab.frame()


def headline_counts(claims: pd.DataFrame) -> pd.DataFrame:
    """Counts per provenance (rows, predictions first) and verdict (columns)."""
    cols = ["agrees", "disagrees", "inconclusive", "no data"]
    out = pd.crosstab(claims["kind"], claims["verdict"]).reindex(
        index=list(KINDS), columns=cols, fill_value=0)
    out["rows"] = out.sum(axis=1)
    return out


def headline(claims: pd.DataFrame, label: str = "") -> str:
    """One line per provenance, predictions first: 'predictions: 5 agree, ...'."""
    h = headline_counts(claims)
    names = {"prediction": "predictions", "calibrated": "calibrated", "input": "inputs"}
    lines = []
    for k in KINDS:
        r = h.loc[k]
        lines.append(f"{names[k]}: {r['agrees']} agree, {r['disagrees']} disagree, "
                     f"{r['inconclusive']} inconclusive, {r['no data']} no data "
                     f"(of {r['rows']})")
    return (label + ": " if label else "") + "; ".join(lines)
