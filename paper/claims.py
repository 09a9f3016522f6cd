"""The paper's quantitative claims beside our values, with uncertainties and a verdict.

Each claim has the paper's value, a band that turns its wording into numbers
("about", "of the order of"), our value from the cached tables with its standard
error over the runs, and a verdict: "agrees" when our value +- 2 standard errors
meets the band, "disagrees" when it does not, "no data" when we lack the records
(e.g. DEM-only claims without DEM runs). Claims of a direction only ("hard grains
reduce W") have a band that starts at the no-effect value: they agree only when our
value +- 2 se lies wholly on the paper's side of it, disagree when wholly on the other
side, and are "inconclusive" otherwise. A value without a standard error (a single
DEM column) is taken at face value. Nothing is tuned here.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from clogmodel import Scene

from .figures import w_band, beverloo_fit

__all__ = ["claims_table", "dem_claims"]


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

    def add(claim, paper, band, value, se, where, source="reduced model", null=None):
        if not np.isfinite(value):
            verdict = "no data"
        elif null is not None:
            # a direction ("reduces", "rises"): the band runs from the no-effect value
            # ``null``; ours must clear it by 2 se either way, else it cannot tell
            # (only the no-effect side of the band is tested: its other edge is a
            # physical limit, such as a ratio of 0)
            s = se if np.isfinite(se) else 0.0
            lo, hi = value - 2 * s, value + 2 * s
            if band[1] == null:      # the paper: below no effect
                inside, outside = hi < null, lo > null
            elif band[0] == null:    # the paper: above no effect
                inside, outside = lo > null, hi < null
            else:
                inside = band[0] <= lo and hi <= band[1]
                outside = hi < band[0] or lo > band[1]
            verdict = "agrees" if inside else "disagrees" if outside else "inconclusive"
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
    band = w_band(t, 0.40, 0.45)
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
    dem_claims(t, add)
    return pd.DataFrame(rows)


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


def _ratio(a, sa, b, sb):
    if not (np.isfinite(a) and np.isfinite(b)) or b == 0:
        return math.nan, math.nan
    r = a / b
    return r, abs(r) * math.hypot(sa / a if a else 0.0, sb / b)


def dem_claims(t: dict, add) -> None:
    """The paper's DEM-side statements beside our DEM records (reduced scenes)."""
    from .data import FLOW_BAND
    from .figures_dem import column_means, first_seed, flow_by_orifice, in_band, pick
    hb = f"h {FLOW_BAND[0] * 100:g}-{FLOW_BAND[1] * 100:g} cm"
    src = "DEM (reduced scenes)"
    s = t.get("dem_summary", pd.DataFrame())
    col = t.get("dem_columns", pd.DataFrame())
    nod = "needs DEM records"
    # maximum overlap: the tallest settled column (nearest the paper's full silo)
    if len(col):
        c = col.sort_values(["grains", "x_hf"]).iloc[-1]
        where = (f"settled column, x_hf {c.x_hf:g}, {int(c.grains)} grains, "
                 f"{c.width * 100:g} cm, h {c.h * 100:.0f} cm")
        add("maximum overlap / d (DEM, full silo)", "~ 10 % (DEM)", (0.05, 0.15),
            float(c.max_overlap_fill), math.nan, where, src)
        add("height of that overlap / bed height", "near the bottom", (0.0, 0.25),
            float(c.max_overlap_fill_y / c.h), math.nan, where, src)
        pc = col[np.isclose(col["x_hf"], 0.0)].sort_values("grains")
        if len(pc) and "mean_overlap_bottom" in pc:
            c = pc.iloc[-1]
            add("contact overlap at the bottom, full silo [mm]",
                "~ 1.3 mm (rough estimate, experiment)", (0.9, 1.7),
                # the columns are of the default hydrogel (paper/dem_data/make_dem_data.py)
                float(c.mean_overlap_bottom * Scene().soft.diameter * 1e3), math.nan,
                f"pure hydrogel column, h {c.h * 100:.0f} cm, mean of contacts in the "
                "lowest 2 cm", src)
    else:
        mo = float(s["fill_max_overlap"].max()) if len(s) else math.nan
        add("maximum overlap / d (DEM, full silo)", "~ 10 % (DEM)", (0.05, 0.15), mo,
            math.nan, "settled fills of the DEM records", src if len(s) else nod)
    # the peer: LIGGGHTS 3.8 holding the same packing, measured by the same analysis
    from .data import peer_reference
    peer = peer_reference()
    if peer and peer.get("liggghts"):
        where = (f"LIGGGHTS 3.8 and ours hold one settled {peer['grains']}-grain, "
                 f"{peer['width'] * 100:g} cm packing (bed ~40 cm) for {peer['hold_time']:g} s; "
                 f"ours {peer['ours']['pair_max']:.4f}, ratio ours/LIGGGHTS "
                 f"{peer['ratio']['pair_max']:.4f} (dem_reference/data/peer3000.json)")
        add("maximum overlap / d, the paper's own DEM code on our packing",
            "~ 10 % (DEM)", (0.05, 0.15), float(peer["liggghts"]["pair_max"]), math.nan,
            where, "LIGGGHTS 3.8 (peer)")
    for key, claim, how in (
            ("fill_max_overlap", "maximum overlap / d, discharge fills",
             "settled fill before opening"),
            ("max_overlap", "maximum overlap / d, during discharges",
             "largest sampled every 0.05 s over the run")):
        if key not in s or not s[key].notna().any():
            continue
        k = s[key].idxmax()
        add(claim, "~ 10 % (DEM, when full)", (0.05, 0.15), float(s.loc[k, key]), math.nan,
            f"{how}; {int(s.loc[k, 'grains'])} grains, h {s.loc[k, 'h0'] * 100:.0f} cm "
            f"({s.loc[k, 'run']})", src)
    # passing-time peak at 12 mm: each record's linear-bin mode, mean over the records
    # of one scene size (the flow, and so the peak, depends on the bed height)
    # passing times of the reduced scene within the bed-height band of the flow rate
    # (the highest beds we have; the flow, and so the passing times, depend on h)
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
        add("passing-time peak (DEM)" + (f", {n} grains" if n else ""), "~ 6 ms (DEM)",
            (0.004, 0.008), v, se, where, src if modes else nod)
    # fast events rarer and the tail fatter with hard grains (12 mm, the reduced scene)
    pp = p[p["run"].isin(runs.loc[runs["grains"] == small, "run"])] if small else p.iloc[0:0]
    for what, paper, test, band in (
            ("fast passings (dt < 2 ms)", "less likely with hard grains (DEM)",
             lambda d: d < 0.002, (0.0, 1.0)),
            ("slow passings (dt > 30 ms)", "tail slightly fatter with hard grains (DEM)",
             lambda d: d > 0.030, (1.0, math.inf))):
        share = {}
        for x in (0.0, 0.10):
            d = pp.loc[np.isclose(pp["x_hf"], x), "dt"].to_numpy()
            k = int(test(d).sum())
            share[x] = (k / d.size if d.size else math.nan,
                        math.sqrt(max(k, 1)) / d.size if d.size else math.nan)
        r, e = _ratio(*share[0.10], *share[0.0])
        add(f"{what}, 10 % / pure", paper, band, r, e,
            f"12 mm, {small} grains, {hb}, all mu pooled", src if np.isfinite(r) else nod,
            null=1.0)
    # most probable downward speed through the orifice: the fullest 0.02 m/s bin of the
    # speeds at the plate (from the exit speed at y = -d, falling freely below the plate)
    ev = t.get("dem_exit_v", pd.DataFrame())
    ev = ev[np.isclose(ev["D"], 0.012)] if len(ev) else ev
    if len(ev) >= 100:
        v = ev["v_plate"].to_numpy(float)
        m, se = _boot_mode(v, np.random.default_rng(7), width=0.02, hi=2.0)
        runs = ev.groupby("run")["grains"].first()
        add("most probable exit speed v_d", "~ 0.55 m/s (DEM)", (0.45, 0.65), m, se,
            f"12 mm, {len(v)} exits of {', '.join(f'{r} ({g} grains)' for r, g in runs.items())}"
            "; speed at the plate from the speed at y = -d", src)
    else:
        add("most probable exit speed v_d", "~ 0.55 m/s (DEM)", (0.45, 0.65), math.nan,
            math.nan, "-", "needs DEM records with exit velocities (v_exit)")
    # flow rate against height: pure hydrogel falls as h falls; 5 % weaker
    fh = t.get("dem_flow_h", pd.DataFrame())
    pure_all = pick(t, D=0.012, x=0.0)
    if len(pure_all):
        pure_all = pure_all[pure_all["grains"] == pure_all["grains"].min()]
    fp = fh[fh["run"].isin(pure_all["run"])] if len(fh) else fh
    sp, sp_se = _rel_slope(fp)
    add("pure hydrogel: W falls with h (dW/dh / W per 10 cm)", "strong decrease (DEM)",
        (0.0, math.inf), sp, sp_se, f"12 mm, {len(pure_all)} runs, h "
        f"{fp['h'].min() * 100:.0f}-{fp['h'].max() * 100:.0f} cm" if len(fp) else "-",
        src if len(fp) else nod, null=0.0)
    x5 = pick(t, D=0.012, x=0.05)
    f5 = fh[fh["run"].isin(x5["run"])] if len(fh) else fh
    s5, s5_se = _rel_slope(f5)
    r, rse = _ratio(s5, s5_se, sp, sp_se)
    add("height dependence, 5 % / pure", "weaker with hard grains (DEM)", (-math.inf, 1.0),
        r, rse, "12 mm, mu_hyd-hf 0.05", src if np.isfinite(r) else nod, null=1.0)
    # flow rate against D, composition and mu
    main = s[s["grains"] == s["grains"].mode().iloc[0]] if len(s) else s
    fr = flow_by_orifice(main) if len(main) else pd.DataFrame(columns=["x_hf", "mu", "D", "W",
                                                                        "se", "seeds"])
    for x, mu in ((0.0, None), (0.10, 0.2)):
        g = fr[np.isclose(fr["x_hf"], x)]
        if mu is not None:
            g = g[np.isclose(g["mu"], mu)]
        if g["D"].nunique() >= 3:
            w = 1 / np.maximum(g["se"].to_numpy() * 1e3, 1e-9)
            pp, cov = np.polyfit(g["D"] * 1e3, g["W"] * 1e3, 1, w=w, cov="unscaled")
            v, e = float(pp[0]), float(math.sqrt(cov[0, 0]))
        else:
            v, e = math.nan, math.nan
        add(f"W rises with D, x_hf = {x:g} [g/s per mm]", "increases, ~ linear (DEM)",
            (0.0, math.inf), v, e, f"11-13 mm, {hb}" + (f", mu {mu:g}" if mu else ""),
            src if np.isfinite(v) else nod, null=0.0)

    def sel(x, mu):
        g = fr[np.isclose(fr["x_hf"], x)]
        return g[np.isclose(g["mu"], mu)] if mu is not None else g

    def w_at(g, Ds):
        g = g[np.isin(np.round(g["D"], 5), np.round(Ds, 5))]
        if len(g) == 0:
            return math.nan, math.nan
        return float(g["W"].mean()), float(math.sqrt((g["se"] ** 2).sum()) / len(g))
    r, e = _ratio(*w_at(sel(0.10, 0.2), [0.012]), *w_at(sel(0.0, None), [0.012]))
    add("W(10 %) / W(pure) (DEM)", "hard grains reduce W", (0.0, 1.0), r, e,
        f"12 mm, mu 0.2, {hb}", src if np.isfinite(r) else nod, null=1.0)
    a, b = sel(0.10, 0.3), sel(0.10, 0.05)
    Ds = sorted(set(np.round(a["D"], 5)) & set(np.round(b["D"], 5)))
    r, e = _ratio(*w_at(a, Ds), *w_at(b, Ds))
    add("W(mu 0.3) / W(mu 0.05), 10 %", "higher mu_hyd-hf reduces W", (0.0, 1.0), r, e,
        f"mean over D = {', '.join(f'{D * 1e3:g}' for D in Ds)} mm (where both flowed), {hb}",
        src if np.isfinite(r) else nod, null=1.0)
    # m(t) and clogs at 11 mm, mu 0.2: every seed of the reduced scene, the first T s
    m11 = pick(t, D=0.011, mu=0.2)
    m11 = m11[m11["grains"] == m11["grains"].min()] if len(m11) else m11
    g0, g10 = m11[np.isclose(m11["x_hf"], 0)], m11[np.isclose(m11["x_hf"], 0.1)]
    if len(g0) and len(g10):
        T = float(m11["t_end"].min())
        dm = t["dem_mass"]

        def out_by(g):
            v = [float(dm.loc[(dm["run"] == r.run) & (dm["t"] <= T), "m"].max()) if
                 ((dm["run"] == r.run) & (dm["t"] <= T)).any() else 0.0 for r in g.itertuples()]
            v = np.asarray(v)
            return v.mean(), (v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else math.nan)
        r, e = _ratio(*out_by(g10), *out_by(g0))
        add("mass out in the same time, 10 % / pure", "hard grains reduce it (DEM)", (0, 1.0),
            r, e, f"11 mm, mu 0.2, first {T:.0f} s, {len(g10)} + {len(g0)} seeds", src,
            null=1.0)
        ca, cb = int(g10["clogs_all"].sum()), int(g0["clogs_all"].sum())
        ra = ca / max(int(g10["grains_out"].sum()), 1) * 100
        rb = cb / max(int(g0["grains_out"].sum()), 1) * 100
        r, e = _ratio(ra, ra / math.sqrt(max(ca, 1)), rb, rb / math.sqrt(max(cb, 1)))
        add("stops per grain out, 10 % / pure", "more frequent with hard grains (DEM)",
            (1.0, math.inf), r if cb else math.nan, e,
            f"11 mm, mu 0.2, {ca} vs {cb} stops (whole runs)",
            src if cb else f"{cb} stops in the pure runs", null=1.0)
    else:
        add("mass out in the same time, 10 % / pure", "hard grains reduce it (DEM)", (0, 1.0),
            math.nan, math.nan, "-", nod)
    # bottom force of settled columns
    if len(col):
        cm = column_means(col)
        for x, mu, claim, paper, band in (
                (0.0, None, "F/W, pure hydrogel column", "close to hydrostatic (DEM)",
                 (0.85, 1.05)),
                (0.10, 0.2, "F/W, 10 % column, mu 0.2", "deviates from hydrostatic (DEM)",
                 (0.0, 0.85))):
            g = cm[np.isclose(cm["x_hf"], x)]
            if mu is not None:
                g = g[np.isclose(g["mu"], mu)]
            g = g.sort_values("h")
            if len(g):
                # the tallest column (the paper's fill height) and the one nearest the
                # paper's height / width of 2 (80 cm in 40 cm): side-wall screening
                # scales with h / width, the front and back plates' with h / gap
                near = g.iloc[int(np.argmin(np.abs(g["h"] / g["width"] - 2.0)))]
                for c, lab in ((g.iloc[-1], "tallest column"), (near, "h / width ~ 2")):
                    add(f"{claim} ({lab})", paper, band, float(c.FW), float(c.FW_se),
                        f"h {c.h * 100:.0f} cm, {int(c.grains)} grains, {c.width * 100:g} cm, "
                        f"{int(c.seeds)} seed(s)", src)
        a = cm[np.isclose(cm["x_hf"], 0.1) & np.isclose(cm["mu"], 0.6)]
        b = cm[np.isclose(cm["x_hf"], 0.1) & np.isclose(cm["mu"], 0.2)]
        common = sorted(set(a["grains"]) & set(b["grains"]))
        if common:
            n = max(common, key=lambda k: int(a[a.grains == k].seeds.iloc[0])
                    + int(b[b.grains == k].seeds.iloc[0]) + k / 1e6)
            fa = a[a.grains == n].iloc[0]
            fb = b[b.grains == n].iloc[0]
            r, e = _ratio(fa.FW, fa.FW_se, fb.FW, fb.FW_se)
            add("F/W(mu 0.6) / F/W(mu 0.2), 10 %", "screening grows with mu_hyd-hf",
                (0.0, 1.0), r, e, f"{n} grains, h {fb.h * 100:.0f} cm, "
                f"{int(fa.seeds)}+{int(fb.seeds)} seeds", src, null=1.0)
    else:
        add("F/W, pure hydrogel column (tallest column)", "close to hydrostatic (DEM)",
            (0.85, 1.05), math.nan,
            math.nan, "-", "needs paper/dem_data/columns.parquet")
    # arches
    c = t.get("dem_clogs", pd.DataFrame())
    c = c[c["significant"] & (c["arch_size"] > 0) & (c["x_hf"] > 0)] if len(c) else c
    if len(c):
        x = c["x_hf"].to_numpy()
        hard, size = c["arch_hard"].to_numpy(float), c["arch_size"].to_numpy(float)
        exp = float((x * size).sum())
        v = float(hard.sum() / exp)
        from clogmodel.analysis import binomial_ci
        lo, hi = binomial_ci(int(hard.sum()), int(size.sum()))
        xm = exp / size.sum()
        se = (hi - lo) / 3.92 / xm
        add("X_hf / x_hf in DEM arches", "> 1: enriched (Fig. 18)", (1.0, math.inf), v, se,
            f"{len(c)} clogs, {int(size.sum())} arch grains", src, null=1.0)
    else:
        add("X_hf / x_hf in DEM arches", "> 1: enriched (Fig. 18)", (1.0, math.inf),
            math.nan, math.nan, "no clogs", src if len(s) else nod)
