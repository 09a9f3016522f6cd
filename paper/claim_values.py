"""The numbers of the paper's claims table, each a small function of a record's tables
(arch shares, enrichments, slopes, pressures, ...) with its standard error, and the
small statistics they share; each tested on its own in ``tests/test_paper_claims.py``.
Units as each row's (SI where dimensional: [m], [s], [Pa]).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from clogmodel import Scene

PAPER_D = Scene().diameter          # d [m] of both species (6 mm, the paper's DEM)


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
