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
from typing import NamedTuple

import numpy as np
import pandas as pd

from clogmodel import Scene

from .figures import beverloo_fit, paper_range, w_band
from .provenance import DEM_PROV, PEER_PROV, KINDS, ParamSet, Prov, verdict

__all__ = ["claims_table", "model_claims", "dem_claims", "Table", "headline",
           "headline_counts", "WAITING"]

PAPER_D = Scene().diameter          # d [m] of both species (6 mm, the paper's DEM)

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


# -- small statistics ------------------------------------------------------------------

def _mean_se(values):
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


def cluster_ratio(num, den, cluster) -> tuple[float, float]:
    """Ratio of sums sum(num)/sum(den) and its standard error with the runs
    (``cluster``) as independent units (the linearised cluster estimator)."""
    df = pd.DataFrame({"n": np.asarray(num, float), "d": np.asarray(den, float),
                       "c": np.asarray(cluster)})
    g = df.groupby("c")[["n", "d"]].sum()
    D = g["d"].sum()
    if D <= 0:
        return math.nan, math.nan
    r = g["n"].sum() / D
    m = len(g)
    if m < 2:
        return float(r), math.nan
    se = math.sqrt(m / (m - 1) * float(((g["n"] - r * g["d"]) ** 2).sum())) / D
    return float(r), float(se)


def _binom(k, n) -> tuple[float, float]:
    """Share k/n and a standard error from the 95 % Wilson interval (small counts)."""
    from clogmodel.analysis import binomial_ci
    if n <= 0:
        return math.nan, math.nan
    lo, hi = binomial_ci(int(k), int(n))
    return k / n, (hi - lo) / 3.92


def _ratio(a, sa, b, sb):
    if not (np.isfinite(a) and np.isfinite(b)) or b == 0:
        return math.nan, math.nan
    r = a / b
    sa = sa if np.isfinite(sa) else 0.0
    sb = sb if np.isfinite(sb) else 0.0
    return r, abs(r) * math.hypot(sa / a if a else 0.0, sb / b)


def _run_id(df):
    cols = [c for c in ("D", "x_hf", "mu", "run") if c in df]
    return df[cols].astype(str).agg("/".join, axis=1) if len(df) else pd.Series([], dtype=str)


# -- row values from tables (each tested in tests/test_paper_claims.py) -----------------

def arch_share(c: pd.DataFrame, sizes) -> tuple[float, float]:
    """Share of arches whose size is in ``sizes`` among clogs ``c`` (rows with an arch),
    runs as clusters."""
    return cluster_ratio(c["arch_size"].isin(list(sizes)), np.ones(len(c)), _run_id(c))


def two_grain_excess(c: pd.DataFrame) -> tuple[float, float]:
    """Share of two-grain arches minus the larger of the three- and five-grain shares
    (> 0: two-grain arches are the more frequent)."""
    if len(c) == 0:
        return math.nan, math.nan
    other = 3 if (c["arch_size"] == 3).sum() >= (c["arch_size"] == 5).sum() else 5
    num = (c["arch_size"] == 2).astype(float) - (c["arch_size"] == other).astype(float)
    return cluster_ratio(num, np.ones(len(c)), _run_id(c))


def enrichment(c: pd.DataFrame) -> tuple[float, float]:
    """X_hf / x_hf of arch grains: sum(hard) / sum(x_hf * size)."""
    return cluster_ratio(c["arch_hard"], c["x_hf"] * c["arch_size"], _run_id(c))


def eq2_ratio(c: pd.DataFrame, x: float) -> tuple[float, float]:
    """p_hf/p_hyd by Eq. 2 from the arches of one mixture x."""
    X, se = cluster_ratio(c["arch_hard"], c["arch_size"], _run_id(c))
    if not np.isfinite(X) or X >= 1:
        return math.nan, math.nan
    from clogmodel.laws import eq2_ratio as eq2     # the law's one home
    return float(eq2(X, x)), se * (1 - x) / (x * (1 - X) ** 2)   # and its derivative


def hard_count_share(c: pd.DataFrame, k: int, size: int = 4) -> tuple[float, float]:
    """Share of ``size``-grain arches with exactly ``k`` hard grains."""
    q = c[c["arch_size"] == size]
    return cluster_ratio(q["arch_hard"] == k, np.ones(len(q)), _run_id(q))


def lateral_share(c: pd.DataFrame, size: int = 4) -> tuple[float, float]:
    """Share of the hard grains of ``size``-grain arches that sit at the two lateral
    sites."""
    q = c[c["arch_size"] == size]
    return cluster_ratio(q["arch_hard_lateral"], q["arch_hard"], _run_id(q))


def shell_enrichment(c: pd.DataFrame) -> tuple[float, float]:
    """Hard share of the next shell over the bulk x_hf."""
    return cluster_ratio(c["shell_hard"], c["x_hf"] * c["shell_size"], _run_id(c))


def rel_slope(f: pd.DataFrame, hmin=0.05, hmax=0.70) -> tuple[float, float]:
    """(1/W) dW/dh per 10 cm [-] from flow-rate-vs-height bins (h [m], W), the
    straight-line fit over hmin < h < hmax, one value per run; mean and se over runs."""
    vals = []
    f = f[(f["h"] > hmin) & (f["h"] < hmax)]
    for _, g in f.groupby("run") if "run" in f else [(0, f)]:
        if len(g) >= 3:
            p = np.polyfit(g["h"].to_numpy(float), g["W"].to_numpy(float), 1)
            vals.append(p[0] / g["W"].mean() * 0.1)
    return _mean_se(vals)


def band_mean(f: pd.DataFrame, lo, hi) -> tuple[float, float]:
    """Mean flow rate [kg/s] over the runs in the height band lo < h < hi [m] (each
    run's mean over its bins), and its se over the runs."""
    g = f[(f["h"] > lo) & (f["h"] < hi)].groupby("run")["W"].mean()
    return _mean_se(g.to_numpy())


def flow_ratio(fa, fb, lo, hi) -> tuple[float, float]:
    """W(a)/W(b) in the band lo < h < hi [m] (independent runs)."""
    return _ratio(*band_mean(fa, lo, hi), *band_mean(fb, lo, hi))


def crowding_ratio(fn: pd.DataFrame, threshold=3) -> tuple[float, float]:
    """W with more than ``threshold`` hard grains within 5 d over W with at most as
    many (grain-weighted means per run; mean and se over runs of the per-run ratio)."""
    vals = []
    for _, g in fn.groupby("run"):
        many = g["hard_near"] > threshold
        if many.any() and (~many).any() and g.loc[many, "grains"].sum() >= 20:
            a = np.average(g.loc[many, "W"], weights=g.loc[many, "grains"])
            b = np.average(g.loc[~many, "W"], weights=g.loc[~many, "grains"])
            vals.append(a / b)
    return _mean_se(vals)


def duration_ratio_hard_near(c: pd.DataFrame, k: int = 1) -> tuple[float, float]:
    """Mean duration of released clogs with at least ``k`` hard grains in the arch and
    next shell over that of clogs with fewer (k = 1: with a hard grain near, against
    none); nan with fewer than 3 clogs on a side."""
    near = (c["arch_hard"] + c["shell_hard"]) >= k
    a, b = c.loc[near, "duration"], c.loc[~near, "duration"]
    if len(a) < 3 or len(b) < 3:
        return math.nan, math.nan
    return _ratio(a.mean(), a.std(ddof=1) / math.sqrt(len(a)),
                  b.mean(), b.std(ddof=1) / math.sqrt(len(b)))


def layer_slope_ratio(c: pd.DataFrame) -> tuple[float, float]:
    """Fig. 8a: d log(duration)/d(hard grains) counting the first layer only, over the
    same counting the first two layers (> 1: the first layer matters more)."""
    y = np.log(c["duration"].to_numpy(float))
    out = []
    for n in (c["arch_hard"].to_numpy(float), (c["arch_hard"] + c["shell_hard"]).to_numpy(float)):
        if len(y) < 10 or np.ptp(n) == 0:
            return math.nan, math.nan
        X = np.c_[np.ones_like(n), n]
        beta, res, *_ = np.linalg.lstsq(X, y, rcond=None)
        resid = y - X @ beta
        s2 = float(resid @ resid) / (len(y) - 2)
        cov = s2 * np.linalg.inv(X.T @ X)
        out.append((float(beta[1]), math.sqrt(cov[1, 1])))
    return _ratio(*out[0], *out[1])


def run_quantile(c: pd.DataFrame, q=0.95) -> tuple[float, float]:
    """The ``q`` quantile of the durations [s] per run; mean and se over the runs."""
    v = [g["duration"].quantile(q) for _, g in c.groupby(_run_id(c)) if len(g) >= 5]
    return _mean_se(v)


def column_pressure(cm: pd.DataFrame, h: float, gap: float) -> tuple[float, float]:
    """Bottom pressure F / (width gap) [Pa] of settled columns (:func:`column_means`
    rows of one composition) at bed height h [m], interpolated linearly between the
    two columns around h (nan outside their range); the se from the seeds' spread of
    F/W at those columns where there are several."""
    g = cm.sort_values("h")
    if len(g) < 2 or not (g["h"].min() <= h <= g["h"].max()):
        return math.nan, math.nan
    P = (g["F"] / (g["width"] * gap)).to_numpy(float)
    hh = g["h"].to_numpy(float)
    v = float(np.interp(h, hh, P))
    j = int(np.searchsorted(hh, h))
    i0, i1 = max(j - 1, 0), min(j, len(g) - 1)
    rel = [float(g["FW_se"].iloc[i] / g["FW"].iloc[i]) for i in (i0, i1)
           if np.isfinite(g["FW_se"].iloc[i])]
    return v, v * max(rel) if len(rel) == 2 else math.nan


def hertz_indentation(delta_col, P_col, P_full) -> float:
    """A Hertz contact's overlap scaled from pressure P_col to P_full (delta ~ F^(2/3))."""
    return float(delta_col * (P_full / P_col) ** (2.0 / 3.0))


def bottom_share(y, h, frac=0.25) -> tuple[float, float]:
    """Share of fills whose largest overlap lies in the lowest ``frac`` of the bed."""
    y, h = np.asarray(y, float), np.asarray(h, float)
    ok = np.isfinite(y) & np.isfinite(h) & (h > 0)
    k = int((y[ok] / h[ok] < frac).sum())
    return _binom(k, int(ok.sum()))


def bar_screening(ser: pd.DataFrame, rho_g: float, hmin=0.05, block=0.5) -> tuple[float, float]:
    """Mean bar pressure during a discharge over rho0 phi g h (1: hydrostatic), over
    bed heights above hmin [m]; the se from block means of ``block`` [s] (all runs of
    ``ser`` pooled)."""
    q = ser[(ser["fill_height"] > hmin) & (ser["t"] > 0)]
    if len(q) < 5:
        return math.nan, math.nan
    r = q["pressure"] / (rho_g * q["fill_height"])
    b = q["run"].astype(str) + ":" + np.floor(q["t"] / block).astype(int).astype(str)
    return _mean_se(r.groupby(b).mean().to_numpy())


def hm_sagitta(mm: pd.DataFrame, total_mass: float) -> tuple[float, float]:
    """Curvature of h against the mass left (Fig. 13 inset): a quadratic fit's largest
    departure from the straight chord over the range, as a share of the height range
    [-], with its se from the fit."""
    m = (total_mass - mm["m"].to_numpy(float))
    h = mm["h"].to_numpy(float)
    ok = np.isfinite(h)
    m, h = m[ok], h[ok]
    if m.size < 10 or np.ptp(h) <= 0:
        return math.nan, math.nan
    (a, b, c), cov = np.polyfit(m, h, 2, cov=True)
    span = np.ptp(m) ** 2 / 4 / np.ptp(h)
    return float(abs(a) * span), float(math.sqrt(cov[0, 0]) * span)


def motion_delay(strip: pd.DataFrame, start: float, end: float, y_min: float,
                 v_still: float = 1e-3) -> float:
    """How long [s] after a stop began the grains of the strip above the orifice (Fig.
    7's space-time: t, y [m], v [m/s]) higher than ``y_min`` kept moving: the first
    snapshot in the stop whose median speed is below ``v_still`` [m/s], less the start
    (the stop's length when they never came to rest; nan without snapshots in it)."""
    q = strip[(strip["t"] >= start) & (strip["t"] <= end) & (strip["y"] > y_min)]
    if len(q) == 0:
        return math.nan
    med = q.groupby("t")["v"].median()
    still = med.index[med.to_numpy() < v_still]
    return float((still[0] if len(still) else end) - start)


def stops_per_grain(s: pd.DataFrame) -> tuple[float, float]:
    """Stops per 100 grains out over runs ``s`` (dem_summary rows), Poisson se."""
    k, n = int(s["clogs_all"].sum()), int(s["grains_out"].sum())
    if n == 0:
        return math.nan, math.nan
    return 100 * k / n, 100 * math.sqrt(max(k, 1)) / n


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


# -- the DEM's rows -------------------------------------------------------------------

def _mode_ms(dt, width=0.001, hi=0.05):
    """Centre of the fullest linear bin of width ``width`` in (0, hi) (the paper's inset:
    passing times [s] in 1 ms bins)."""
    dt = dt[(dt > 0) & (dt < hi)]
    if dt.size < 100:       # fewer values cannot place a peak in such bins
        return math.nan
    h, e = np.histogram(dt, bins=np.arange(0.0, hi + 1e-12, width))
    k = int(h.argmax())
    return float(0.5 * (e[k] + e[k + 1]))


def _boot_mode(dt, rng, n=200, width=0.001, hi=0.05):
    """(mode, bootstrap standard error) of a peak (see :func:`_mode_ms`)."""
    m = _mode_ms(dt, width, hi)
    if not np.isfinite(m):
        return m, math.nan
    b = [_mode_ms(rng.choice(dt, dt.size), width, hi) for _ in range(n)]
    return m, float(np.nanstd(b, ddof=1))


def _rel_slope(fh):
    """(1/W) dW/dh per 10 cm from flow-rate-vs-height bins, with its fit error."""
    if len(fh) < 3:
        return math.nan, math.nan
    h, W = fh["h"].to_numpy(float), fh["W"].to_numpy(float)
    p, cov = np.polyfit(h, W, 1, cov=True)
    m = W.mean()
    return float(p[0] / m * 0.1), float(math.sqrt(cov[0, 0]) / m * 0.1)


class DemContext(NamedTuple):
    """What every part of :func:`dem_claims` shares: the height band of the flow
    rates, the source and no-data labels, the DEM summary and columns, the paper's
    scene, its gap [m], rho0 phi g [Pa/m] and the DEM rows' provenance."""
    hb: str
    src: str
    nod: str
    s: pd.DataFrame
    col: pd.DataFrame
    scene: Scene
    gap: float
    rho_g: float
    P: object


def dem_claims(t: dict, tab: Table) -> None:
    """The paper's DEM-side statements (and the experimental ones the DEM can test)
    beside our DEM records (the campaign's, or the reduced scenes')."""
    from .data import FLOW_BAND, dem_kind
    hb = f"h {FLOW_BAND[0] * 100:g}-{FLOW_BAND[1] * 100:g} cm"
    src = f"DEM ({dem_kind(t.get('dem_summary'))})"
    nod = "needs DEM records"
    s = t.get("dem_summary", pd.DataFrame())
    col = t.get("dem_columns", pd.DataFrame())
    scene = Scene()
    gap = scene.silo.gap
    rho_g = scene.areal_density / gap * scene.silo.gravity      # [Pa/m]
    P = DEM_PROV

    ctx = DemContext(hb, src, nod, s, col, scene, gap, rho_g, P)
    for part in (_dem_overlaps, _dem_passing_times, _dem_flow, _dem_stops,
                 _dem_release_delays, _dem_bottom_force, _dem_arches):
        part(t, tab, ctx)


def _dem_overlaps(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: overlaps: largest, where they sit, the bottom indentation, the 40 cm pressure."""
    from .figures_dem import column_means
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # overlaps
    if len(col):
        c = col.sort_values(["grains", "x_hf"]).iloc[-1]
        where = (f"settled column, x_hf {c.x_hf:g}, {int(c.grains)} grains, "
                 f"{c.width * 100:g} cm wide, h {c.h * 100:.0f} cm")
        tab.add("overlap_col", "maximum overlap / d, full silo", "~ 10 % (DEM)", (5, 15), "% of d",
                float(c.max_overlap_fill) * 100, math.nan, where, P, "Sec. 5.1", src)
    else:
        mo = float(s["fill_max_overlap"].max()) * 100 if len(s) else math.nan
        tab.add("overlap_col", "maximum overlap / d, full silo", "~ 10 % (DEM)", (5, 15), "% of d",
                mo, math.nan, "settled fills of the DEM records", P, "Sec. 5.1",
                src if len(s) else nod)
    from .data import peer_reference
    peer = peer_reference()
    if peer and peer.get("liggghts"):
        where = (f"LIGGGHTS 3.8 and ours hold one settled {peer['grains']}-grain, "
                 f"{peer['width'] * 100:g} cm packing (bed ~40 cm) for {peer['hold_time']:g} s; "
                 f"ours {peer['ours']['pair_max'] * 100:.2f} %, ratio ours/LIGGGHTS "
                 f"{peer['ratio']['pair_max']:.4f}")
        tab.add("overlap_peer", "maximum overlap / d, the paper's own DEM code on our packing",
                "~ 10 % (DEM)", (5, 15), "% of d", float(peer["liggghts"]["pair_max"]) * 100,
                math.nan, where, PEER_PROV, "Sec. 5.1", "LIGGGHTS 3.8 (peer)")
    for key, k, claim, how in (
            ("overlap_fill", "fill_max_overlap", "maximum overlap / d, discharge fills",
             "settled fill before opening"),
            ("overlap_run", "max_overlap", "maximum overlap / d, during discharges",
             "largest sampled every 0.05 s over the run")):
        if k not in s or not s[k].notna().any():
            continue
        i = s[k].idxmax()
        tab.add(key, claim, "~ 10 % (DEM, when full)", (5, 15), "% of d",
                float(s.loc[i, k]) * 100, math.nan,
                f"{how}; {int(s.loc[i, 'grains'])} grains, h {s.loc[i, 'h0'] * 100:.0f} cm "
                f"({s.loc[i, 'run']})", P, "Sec. 5.1", src)
    # the paper's own scene, full, at the opening (dem_reference/data/paper_D12)
    ps = t.get("dem_paper_summary", pd.DataFrame())
    if len(ps) and "ovl_bottom_mean" in ps:
        r = ps.iloc[0]
        full = (f"the paper's scene ({int(r['grains']):,} grains, {r['width'] * 100:g} cm, "
                f"x_hf {r['x_hf']:g}) poured, at the opening, bed {r['h0'] * 100:.0f} cm")
        src_p = "DEM (paper's scene)"
        tab.add("overlap_paper_bottom", "typical overlap / d at the bottom of the full silo",
                "~ 10 % (DEM, when full, in the bottom)", (5, 15), "% of d",
                float(r["ovl_bottom_mean"]) * 100, math.nan,
                f"mean of the {int(r['ovl_bottom_contacts'])} grain pairs touching within "
                f"{r['ovl_band_m'] * 100:g} cm of the bottom (95th percentile "
                f"{r['ovl_bottom_p95'] * 100:.1f} %); {full}", P, "Sec. 5.1", src_p)
        tab.add("overlap_paper_max", "largest pair overlap / d in the full silo",
                "~ 10 % (DEM, when full)", (5, 15), "% of d", float(r["ovl_max"]) * 100,
                math.nan, f"at h = {r['ovl_max_y'] * 100:.1f} cm; LIGGGHTS 3.8 gives 27 % on "
                f"its own settled packing of these materials; {full}", P, "Sec. 5.1", src_p)
        tab.add("indent_paper", "indentation of hydrogel contacts at the bottom of the full "
                "silo (DEM)", "approximately 1.3 mm (rough estimate)", (0.9, 1.7), "mm",
                float(r["ovl_bottom_hyd_hyd_mean_mm"]), math.nan,
                f"mean overlap of the two grains of a hyd-hyd pair within "
                f"{r['ovl_band_m'] * 100:g} cm of the bottom; the paper's estimate is for an "
                f"80 cm silo of pure hydrogel, this bed is {r['h0'] * 100:.0f} cm at "
                f"{r['x_hf'] * 100:g} % hard; {full}", P, "Sec. 2", src_p)
    # where the largest overlaps sit: a distribution over every settled fill
    ys, hs = [], []
    if len(col):
        ys += list(col["max_overlap_fill_y"]); hs += list(col["h"])
    if "fill_max_overlap_y" in s:
        ys += list(s["fill_max_overlap_y"]); hs += list(s["h0"])
    v, e = bottom_share(ys, hs)
    tab.add("overlap_where", "fills whose largest overlap lies in the lowest quarter of the bed",
            "usually found in the bottom of the system", (50, 100), "%", v * 100, e * 100,
            f"{int(np.isfinite(np.asarray(ys, float)).sum())} settled fills (columns and "
            "discharge fills)", P, "Sec. 5.1", src if len(ys) else nod)
    # indentation at the bottom of the full silo: the tallest pure column's bottom contacts
    # scaled by Hertz (delta ~ F^2/3) to the bottom pressure of the 80 cm silo, which
    # lies between the column's screening (F/W) and hydrostatic
    cm = column_means(col) if len(col) else column_means(pd.DataFrame())
    pc = cm[np.isclose(cm["x_hf"], 0.0)].sort_values("h") if len(cm) else cm
    if len(pc) and "mean_overlap_bottom" in col:
        c = pc.iloc[-1]
        raw = col[np.isclose(col["x_hf"], 0.0) & (col["grains"] == c.grains)]
        d_col = float(raw["mean_overlap_bottom"].mean()) * scene.soft.diameter * 1e3   # [mm]
        P_col = float(c.F / (c.width * gap))
        H = scene.silo.height
        lo = hertz_indentation(d_col, P_col, rho_g * H * float(c.FW))
        hi = hertz_indentation(d_col, P_col, rho_g * H)
        tab.add("indent", "indentation of hydrogel contacts at the bottom of the full silo",
                "approximately 1.3 mm (rough estimate)", (0.9, 1.7), "mm", (lo + hi) / 2,
                (hi - lo) / 4,
                f"the {int(c.grains)}-grain pure column's mean bottom overlap "
                f"({d_col:.2f} mm at {P_col / 1e3:.2f} kPa, h {c.h * 100:.0f} cm) scaled by "
                f"Hertz to the 80 cm silo's bottom pressure (F/W {c.FW:.2f} to 1); the "
                "paper-scale DEM record (dem_reference/data/paper_D12) measures it directly", P,
                "Sec. 2", src)
    else:
        tab.add("indent", "indentation of hydrogel contacts at the bottom of the full silo",
                "approximately 1.3 mm (rough estimate)", (0.9, 1.7), "mm", math.nan, math.nan,
                "-", P, "Sec. 2", "needs paper/dem_data/columns.parquet")
    # the 40 cm pressure from DEM columns (the pure hydrogel, 10 cm wide)
    v, e = column_pressure(pc, 0.40, gap) if len(pc) else (math.nan, math.nan)
    tab.add("p40_dem", "bottom pressure at 40 cm, pure hydrogel (DEM column)", "~ 3 kPa",
            (2.5, 3.5), "kPa", v / 1e3, e / 1e3,
            f"settled pure columns, {cm['width'].iloc[0] * 100:g} cm wide, interpolated "
            f"between the columns around 40 cm (hydrostatic would be {rho_g * 0.4 / 1e3:.2f} kPa)"
            if len(pc) else "-", P, "Sec. 4.1", src if len(pc) else nod)


def _dem_passing_times(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: passing times and exit speeds."""
    from .data import FLOW_BAND  # noqa: F401
    from .figures_dem import in_band, pick
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # passing times
    p = t.get("dem_passing", pd.DataFrame())
    runs = pick(t, D=0.012)
    small = int(runs["grains"].min()) if len(runs) else None
    p = in_band(p, runs)
    rng = np.random.default_rng(6)
    for n, g in (runs.groupby("grains") if len(runs) else [(None, runs)]):
        modes = []
        for r in g.itertuples():
            dt = p.loc[p["run"] == r.run, "dt"].to_numpy()
            m, se = _boot_mode(dt, rng)
            if np.isfinite(m):
                modes.append((m, se))
        if modes:
            v = float(np.mean([m for m, _ in modes]))
            se = float(math.sqrt(sum(e ** 2 for _, e in modes if np.isfinite(e))) / len(modes))
            if len(modes) > 1:
                se = max(se, float(np.std([m for m, _ in modes], ddof=1)
                                   / math.sqrt(len(modes))))
            cut = bool((g["h0"] < FLOW_BAND[1]).all())
            where = (f"12 mm, {n} grains, {len(modes)} records, " + (hb if cut else
                     f"h {g['h1'].min() * 100:.0f}-{g['h0'].max() * 100:.0f} cm")
                     + ", 1 ms bins")
        else:
            v, se, where = math.nan, math.nan, "12 mm"
        tab.add(f"passing_dem_{n}", "passing-time peak (DEM)" + (f", {n} grains" if n else ""),
                "~ 6 ms (DEM)", (4, 8), "ms", v * 1e3, se * 1e3, where, P, "Fig. 17",
                src if modes else nod)
    pp = p[p["run"].isin(runs.loc[runs["grains"] == small, "run"])] if small else p.iloc[0:0]
    for key, what, paper, test, band in (
            ("fast", "fast passings (dt < 2 ms), 10 % / pure", "less likely with hard grains",
             lambda d: d < 0.002, (0.0, 1.0)),
            ("slow", "slow passings (dt > 30 ms), 10 % / pure", "tail slightly fatter with "
             "hard grains", lambda d: d > 0.030, (1.0, math.inf))):
        share = {}
        for x in (0.0, 0.10):
            d = pp.loc[np.isclose(pp["x_hf"], x), "dt"].to_numpy()
            k = int(test(d).sum())
            share[x] = (k / d.size if d.size else math.nan,
                        math.sqrt(max(k, 1)) / d.size if d.size else math.nan)
        r, e = _ratio(*share[0.10], *share[0.0])
        tab.add(key, what, paper + " (DEM)", band, "", r, e,
                f"12 mm, {small} grains, {hb}, all mu pooled", P, "Fig. 17",
                src if np.isfinite(r) else nod)
    ev = t.get("dem_exit_v", pd.DataFrame())
    ev = ev[np.isclose(ev["D"], 0.012)] if len(ev) else ev
    if len(ev) >= 100:
        v = ev["v_plate"].to_numpy(float)
        m, se = _boot_mode(v, np.random.default_rng(7), width=0.02, hi=2.0)
        nr = ev["run"].nunique()
        tab.add("v_exit", "most probable exit speed v_d", "~ 0.55 m/s (DEM)", (0.45, 0.65),
                "m/s", m, se, f"12 mm, {len(v)} exits of {nr} records; speed at the plate "
                "from the speed at y = -d, 0.02 m/s bins", P, "Fig. 17", src)
    else:
        tab.add("v_exit", "most probable exit speed v_d", "~ 0.55 m/s (DEM)", (0.45, 0.65),
                "m/s", math.nan, math.nan, "-", P, "Fig. 17",
                "needs DEM records with exit velocities (v_exit)")


def _dem_flow(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: flow rate against height and orifice, h(m)."""
    from .figures_dem import flow_by_orifice, pick
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # flow rate against height
    fh = t.get("dem_flow_h", pd.DataFrame())
    pure_all = pick(t, D=0.012, x=0.0)
    if len(pure_all):
        pure_all = pure_all[pure_all["grains"] == pure_all["grains"].min()]
    fp = fh[fh["run"].isin(pure_all["run"])] if len(fh) else fh
    sp, sp_se = _rel_slope(fp)
    tab.add("dem_wh_pure", "pure hydrogel: W falls with h", "strong decrease (DEM)",
            (0.0, math.inf), "per 10 cm", sp, sp_se,
            f"12 mm, {len(pure_all)} runs, h {fp['h'].min() * 100:.0f}-"
            f"{fp['h'].max() * 100:.0f} cm, (1/W) dW/dh" if len(fp) else "-", P, "Fig. 14",
            src if len(fp) else nod)
    x5 = pick(t, D=0.012, x=0.05)
    f5 = fh[fh["run"].isin(x5["run"])] if len(fh) else fh
    r, rse = _ratio(*_rel_slope(f5), sp, sp_se)
    tab.add("dem_wh_5", "height dependence, 5 % / pure", "weaker with hard grains (DEM)",
            (-math.inf, 1.0), "", r, rse, "12 mm, mu_hyd-hf 0.05", P, "Fig. 14",
            src if np.isfinite(r) else nod)
    main = s[s["grains"] == s["grains"].mode().iloc[0]] if len(s) else s
    fr = flow_by_orifice(main) if len(main) else pd.DataFrame(
        columns=["x_hf", "mu", "D", "W", "se", "seeds"])
    for x, mu in ((0.0, None), (0.10, 0.2)):
        g = fr[np.isclose(fr["x_hf"], x)]
        if mu is not None:
            g = g[np.isclose(g["mu"], mu)]
        if g["D"].nunique() >= 3:
            w = 1 / np.maximum(g["se"].to_numpy() * 1e3, 1e-9)
            pp_, cov = np.polyfit(g["D"] * 1e3, g["W"] * 1e3, 1, w=w, cov="unscaled")
            v, e = float(pp_[0]), float(math.sqrt(cov[0, 0]))
        else:
            v, e = math.nan, math.nan
        tab.add(f"dem_wD_{x:g}", f"W rises with D, x_hf = {x:g}", "increases, ~ linear (DEM)",
                (0.0, math.inf), "g/s per mm", v, e,
                f"11-13 mm, {hb}" + (f", mu {mu:g}" if mu else ""), P, "Fig. 15",
                src if np.isfinite(v) else nod)

    def sel(x, mu):
        g = fr[np.isclose(fr["x_hf"], x)]
        return g[np.isclose(g["mu"], mu)] if mu is not None else g

    def w_at(g, Ds):
        g = g[np.isin(np.round(g["D"], 5), np.round(Ds, 5))]
        if len(g) == 0:
            return math.nan, math.nan
        return float(g["W"].mean()), float(math.sqrt((g["se"] ** 2).sum()) / len(g))
    r, e = _ratio(*w_at(sel(0.10, 0.2), [0.012]), *w_at(sel(0.0, None), [0.012]))
    tab.add("dem_w10", "W(10 %) / W(pure)", "hard grains reduce W (DEM)", (0.0, 1.0), "", r, e,
            f"12 mm, mu 0.2, {hb}", P, "Fig. 15", src if np.isfinite(r) else nod)
    a, b = sel(0.10, 0.3), sel(0.10, 0.05)
    Ds = sorted(set(np.round(a["D"], 5)) & set(np.round(b["D"], 5)))
    r, e = _ratio(*w_at(a, Ds), *w_at(b, Ds))
    tab.add("dem_wmu", "W(mu 0.3) / W(mu 0.05), 10 %", "higher mu_hyd-hf reduces W (DEM)",
            (0.0, 1.0), "", r, e,
            f"mean over D = {', '.join(f'{D * 1e3:g}' for D in Ds)} mm, {hb}", P, "Fig. 15",
            src if np.isfinite(r) else nod)
    # h(m) slightly curved (Fig. 13 inset): the paper's run, 5 %, mu 0.05, 12 mm
    runs13 = pick(t, D=0.012, x=0.05, mu=0.05)
    runs13 = runs13[runs13["grains"] == runs13["grains"].min()] if len(runs13) else runs13
    dm = t.get("dem_mass", pd.DataFrame())
    if len(runs13) and len(dm):
        r0 = runs13.iloc[0]
        v, e = hm_sagitta(dm[dm["run"] == r0.run], r0.grains * r0.grain_mass)
        where = f"{r0.run}: 12 mm, 5 %, mu 0.05, {r0.grains} grains, sagitta / height range"
    else:
        v, e, where = math.nan, math.nan, "-"
    tab.add("hm_curve", "h against the mass left: departure from a straight line",
            "slightly deviates (compression)", (0.0, 10.0), "% of the height range",
            v * 100, e * 100, where, P, "Fig. 13", src if np.isfinite(v) else nod)


def _dem_stops(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: m(t), stops at 11 mm and the regimes across 11-14 mm."""
    from .figures_dem import pick
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # m(t) and stops at 11 mm, mu 0.2
    m11 = pick(t, D=0.011, mu=0.2)
    m11 = m11[m11["grains"] == m11["grains"].min()] if len(m11) else m11
    g0, g10 = m11[np.isclose(m11["x_hf"], 0)], m11[np.isclose(m11["x_hf"], 0.1)] \
        if len(m11) else (m11, m11)
    if len(g0) and len(g10):
        T = float(m11["t_end"].min())
        dmass = t["dem_mass"]

        def out_by(g):
            v = [float(dmass.loc[(dmass["run"] == r.run) & (dmass["t"] <= T), "m"].max()) if
                 ((dmass["run"] == r.run) & (dmass["t"] <= T)).any() else 0.0
                 for r in g.itertuples()]
            v = np.asarray(v)
            return v.mean(), (v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else math.nan)
        r, e = _ratio(*out_by(g10), *out_by(g0))
        tab.add("dem_mass", "mass out in the same time, 10 % / pure", "hard grains reduce it "
                "(DEM)", (0, 1.0), "", r, e,
                f"11 mm, mu 0.2, first {T:.0f} s, {len(g10)} + {len(g0)} seeds", P, "Fig. 12",
                src)
        ca, cb = int(g10["clogs_all"].sum()), int(g0["clogs_all"].sum())
        ra, ea = stops_per_grain(g10)
        rb, eb = stops_per_grain(g0)
        r, e = _ratio(ra, ea, rb, eb)
        tab.add("dem_stops", "stops per grain out, 10 % / pure", "more frequent with hard "
                "grains (DEM)", (1.0, math.inf), "", r if cb else math.nan, e,
                f"11 mm, mu 0.2, {ca} vs {cb} stops (whole runs)", P, "Fig. 12",
                src if cb else f"{cb} stops in the pure runs")
    else:
        tab.add("dem_mass", "mass out in the same time, 10 % / pure",
                "hard grains reduce it (DEM)", (0, 1.0), "", math.nan, math.nan, "-", P,
                "Fig. 12", nod)
    # regimes: clogging (11 mm), intermittent (12), continuous (13-14)
    mixd = s[(s["x_hf"] > 0) & (s["grains"] == (int(s["grains"].mode().iloc[0]) if len(s)
                                                 else 0))] if len(s) else s
    per = {D: stops_per_grain(mixd[np.isclose(mixd["D"], D)]) if len(mixd) else
           (math.nan, math.nan) for D in (0.011, 0.012, 0.013, 0.014)}
    for (Da, Db) in ((0.011, 0.012), (0.012, 0.013), (0.013, 0.014)):
        r, e = _ratio(*per[Da], *per[Db])
        tab.add(f"regime_{Da * 1e3:.0f}_{Db * 1e3:.0f}",
                f"stops per grain out, {Da * 1e3:g} mm / {Db * 1e3:g} mm",
                "clogging, intermittent and continuous regimes across 11-14 mm (DEM)",
                (1.0, math.inf), "", r, e,
                f"mixtures, all mu; {per[Da][0]:.2f} vs {per[Db][0]:.2f} per 100 grains", P,
                "Sec. 5.1", src if np.isfinite(r) else
                (nod if not np.isfinite(per[Da][0]) else "no stops at the larger orifice"))


def _dem_release_delays(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: Fig. 7: how long the material keeps moving after a stop (snapshots)."""
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # Fig. 7: the material above keeps moving after a stop (from snapshots)
    st = t.get("dem_spacetime", pd.DataFrame())
    dc = t.get("dem_clogs", pd.DataFrame())
    where_from = "of the records"
    if not len(st):      # the campaign ran without snapshots: the paper-scale run has them
        st = t.get("dem_paper_spacetime", pd.DataFrame())
        dc = t.get("dem_paper_clogs", pd.DataFrame())
        where_from = "of the paper-scale run, dem_reference/data/paper_D12"
    delays = []
    if len(st) and len(dc):
        for r in dc[dc["significant"] & dc["run"].isin(set(st["run"]))].itertuples():
            v = motion_delay(st[st["run"] == r.run], r.start, r.end, 3 * PAPER_D)
            if np.isfinite(v):
                delays.append(v)
    tab.add("dem_delay", "motion above the orifice after a stop began (largest over the "
            "stops)", "delay of up to several seconds", (1.0, 10.0), "s",
            max(delays) if delays else math.nan, math.nan,
            f"{len(delays)} stops >= 1 s with snapshots ({where_from}); grains higher than "
            "3 d in the strip above the orifice, at rest when their median speed < 1 mm/s"
            if delays else
            "needs DEM runs with snapshots (clog dem run --snapshot-every 0.05)", P,
            "Fig. 7", src if delays else "needs DEM snapshots")


def _dem_bottom_force(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: bottom force of settled columns and the mu effect during discharge."""
    from .figures_dem import column_means, pick
    cm = column_means(ctx.col) if len(ctx.col) else column_means(pd.DataFrame())
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # bottom force of settled columns
    if len(col):
        for x, mu, key, claim, paper, band in (
                (0.0, None, "fw_pure", "F/W, pure hydrogel column", "close to hydrostatic (DEM)",
                 (0.85, 1.05)),
                (0.10, 0.2, "fw_10", "F/W, 10 % column, mu 0.2", "deviates from hydrostatic "
                 "(DEM)", (0.0, 0.85))):
            g = cm[np.isclose(cm["x_hf"], x)]
            if mu is not None:
                g = g[np.isclose(g["mu"], mu)]
            g = g.sort_values("h")
            if len(g):
                near = g.iloc[int(np.argmin(np.abs(g["h"] / g["width"] - 2.0)))]
                for c, lab in ((g.iloc[-1], "tallest column"), (near, "h / width ~ 2")):
                    tab.add(f"{key}_{'tall' if lab.startswith('t') else 'hw2'}",
                            f"{claim} ({lab})", paper, band, "", float(c.FW), float(c.FW_se),
                            f"h {c.h * 100:.0f} cm, {int(c.grains)} grains, "
                            f"{c.width * 100:g} cm, {int(c.seeds)} seed"
                            f"{'s' if c.seeds > 1 else ''}", P, "Fig. 16", src)
    else:
        tab.add("fw_pure_tall", "F/W, pure hydrogel column (tallest column)",
                "close to hydrostatic (DEM)", (0.85, 1.05), "", math.nan, math.nan, "-", P,
                "Fig. 16", "needs paper/dem_data/columns.parquet")
    # the mu effect on the bottom pressure, the paper's mu values, during discharge
    ser = t.get("dem_series", pd.DataFrame())
    sc = {}
    for mu in (0.05, 0.3):
        rr = pick(t, D=0.012, x=0.10, mu=mu)
        rr = rr[rr["grains"] == rr["grains"].min()] if len(rr) else rr
        q = ser[ser["run"].isin(rr["run"])] if len(ser) else ser
        sc[mu] = bar_screening(q, rho_g) + (len(rr),)
    r, e = _ratio(sc[0.3][0], sc[0.3][1], sc[0.05][0], sc[0.05][1])
    tab.add("mu_force", "bar pressure / hydrostatic, mu 0.3 over mu 0.05, 10 %",
            "deviation from hydrostatic grows with mu_hyd-hf (DEM)", (0.0, 1.0), "", r, e,
            f"12 mm, during discharge, 4 cm bar at the orifice (the paper: whole bottom), "
            f"{sc[0.3][2]} + {sc[0.05][2]} runs, 0.5 s blocks", P, "Fig. 16",
            src if np.isfinite(r) else nod)


def _dem_arches(t: dict, tab: Table, ctx: DemContext) -> None:
    """DEM claims: arches of the DEM clogs (Fig. 10, 11, 18)."""
    hb, src, nod, s, col, scene, gap, rho_g, P = ctx
    # arches of the DEM clogs
    c = t.get("dem_clogs", pd.DataFrame())
    c = c[c["significant"] & (c["arch_size"] > 0)] if len(c) else c
    cm_ = c[c["x_hf"] > 0] if len(c) else c
    nc = f"{len(cm_)} clogs of mixtures"
    if len(cm_):
        hard, size = cm_["arch_hard"].to_numpy(float), cm_["arch_size"].to_numpy(float)
        xs = cm_["x_hf"].to_numpy()
        exp = float((xs * size).sum())
        v = float(hard.sum() / exp)
        k, n = int(hard.sum()), int(size.sum())
        _, se = _binom(k, n)
        se = se / (exp / n)
        tab.add("dem_enriched", "X_hf / x_hf in DEM arches", "> 1: enriched (DEM)",
                (1.0, math.inf), "", v, se, f"{nc}, {n} arch grains", P, "Fig. 18", src)

        _dem_arch_sizes(tab, c, P, src)
        _dem_arch_composition(tab, cm_, nc, P, src)
    else:
        tab.add("dem_enriched", "X_hf / x_hf in DEM arches", "> 1: enriched (DEM)",
                (1.0, math.inf), "", math.nan, math.nan, "no clogs with a found arch", P, "Fig. 18",
                src if len(s) else nod)


def _share(q, test):
    """(share, se) of the rows of q passing test (nan without rows)."""
    return _binom(int(test(q).sum()), len(q)) if len(q) else (math.nan, math.nan)


def _enrichment(q):
    """(X_hf / x_hf, se) of the arches of the clogs q: hard arch grains over those
    expected at each clog's x_hf."""
    if len(q) == 0:
        return math.nan, math.nan
    k, n = int(q["arch_hard"].sum()), int(q["arch_size"].sum())
    ex = float((q["x_hf"] * q["arch_size"]).sum())
    _, e = _binom(k, n)
    return k / ex, e * n / ex


def _dem_arch_sizes(tab: Table, c: pd.DataFrame, P, src: str) -> None:
    """DEM claims on arch sizes (Fig. 10) from the significant clogs c."""
    v, e = _share(c, lambda q: q["arch_size"] == 4)
    tab.add("dem_four", "four-grain arches (DEM)", "> 80 % (experiment)", (80, 100), "%",
            v * 100, e * 100, f"{len(c)} DEM clogs, all compositions", P, "Fig. 10", src)
    q = c[c["D"] <= 2 * PAPER_D + 1e-9]
    if len(q):
        other = 3 if (q["arch_size"] == 3).sum() >= (q["arch_size"] == 5).sum() else 5
        k2, ko = int((q["arch_size"] == 2).sum()), int((q["arch_size"] == other).sum())
        v, e = (k2 - ko) / len(q), math.sqrt(max(k2 + ko, 1)) / len(q)
    else:
        v, e = math.nan, math.nan
    tab.add("dem_two", "two-grain more frequent than 3- and 5-grain arches, D <= 2d (DEM)",
            "more often than the other structures (but 4) at D <= 2d", (0, 100), "pp",
            v * 100, e * 100, f"{len(q)} DEM clogs at 11-12 mm", P, "Fig. 10", src)
    v, e = _share(c, lambda q: q["arch_size"] > 5)
    tab.add("dem_gt5", "arches of more than 5 grains (DEM)", "practically never", (0, 2), "%",
            v * 100, e * 100, f"{len(c)} DEM clogs", P, "Fig. 10", src)


def _dem_arch_composition(tab: Table, cm_: pd.DataFrame, nc: str, P, src: str) -> None:
    """DEM claims on the hard grains in the arches of mixtures cm_ (Fig. 11, 18)."""
    q = cm_[cm_["arch_size"] == 4]
    k, n = int(q["arch_hard_lateral"].sum()), int(q["arch_hard"].sum())
    v, e = _binom(k, n)
    tab.add("dem_lateral", "hard grains at the lateral sites of four-grain arches (DEM)",
            "more than 60 % (experiment)", (60, 100), "%", v * 100, e * 100,
            f"{n} hard grains in {len(q)} four-grain arches", P, "Fig. 11", src)
    k, n = int(cm_["shell_hard"].sum()), int(cm_["shell_size"].sum())
    ex = float((cm_["x_hf"] * cm_["shell_size"]).sum())
    v, e = _binom(k, n)
    tab.add("dem_shell", "hard share of the next shell / x_hf (DEM)",
            "not significantly enhanced (experiment)", (0.8, 1.25), "",
            k / ex if ex else math.nan, e * n / ex if ex else math.nan,
            f"{nc}, {n} shell grains", P, "Fig. 11b", src)

    r, e = _ratio(*_enrichment(cm_[np.isclose(cm_["D"], 0.013)]), *_enrichment(cm_[np.isclose(cm_["D"], 0.011)]))
    tab.add("dem_xD", "X_hf / x_hf, 13 mm over 11 mm (DEM)",
            "more hard grains in arches with larger D", (1.0, math.inf), "", r, e,
            f"{int(np.isclose(cm_['D'], 0.013).sum())} + "
            f"{int(np.isclose(cm_['D'], 0.011).sum())} clogs, all mu", P, "Fig. 18", src)
    r, e = _ratio(*_enrichment(cm_[np.isclose(cm_["mu"], 0.3)]), *_enrichment(cm_[np.isclose(cm_["mu"], 0.05)]))
    tab.add("dem_xmu", "X_hf / x_hf, mu 0.3 over mu 0.05 (DEM)",
            "more hard grains in arches with higher mu_hyd-hf", (1.0, math.inf), "", r, e,
            f"{int(np.isclose(cm_['mu'], 0.3).sum())} + "
            f"{int(np.isclose(cm_['mu'], 0.05).sum())} clogs, 11-13 mm", P, "Fig. 18", src)
    q = cm_[cm_["arch_size"] == 2]
    v, e = _share(q, lambda q: q["arch_hard"] == 2)
    tab.add("dem_two_hh", "two-grain arches made of two hard grains (DEM)",
            "overwhelmingly often", (70, 100), "%", v * 100, e * 100,
            f"{len(q)} two-grain arches of mixtures", P, "Fig. 18", src)
    dist = {}
    for mu in (0.05, 0.2, 0.3):
        v, e = _enrichment(cm_[np.isclose(cm_["mu"], mu)])
        dist[mu] = (abs(v - 2.0), e)
    others = [m for m in (0.2, 0.3) if np.isfinite(dist[m][0])]
    if np.isfinite(dist[0.05][0]) and others:
        best = min(others, key=lambda m: dist[m][0])
        v = dist[0.05][0] - dist[best][0]
        e = math.hypot(dist[0.05][1], dist[best][1])
        where = (f"|X_hf/x_hf - 2| at mu 0.05 minus that at mu {best:g} (the closer "
                 f"other); {', '.join(f'mu {m:g}: {dist[m][0]:.2f}' for m in dist)}")
    else:
        v, e, where = math.nan, math.nan, "-"
    tab.add("dem_mu_best", "mu_hyd-hf = 0.05 the closest match to the experiment's "
            "X_hf ~ 2 x_hf", "closest match at mu 0.05", (-math.inf, 0.0), "", v, e,
            where, P, "Fig. 18", src)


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
