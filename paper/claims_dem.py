"""The DEM's rows of the paper's claims table (:func:`dem_claims`): overlaps, passing
times, flow, stops, release delays, the bottom force and the arches, from the shipped
DEM records and the peer's; they do not depend on the reduced model's parameter set.
See :mod:`paper.claims` for the table and its rule.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pandas as pd

from clogmodel import Scene

from .claim_values import (PAPER_D, _binom, _boot_mode, _ratio, bar_screening, bottom_share,
                           column_pressure, hertz_indentation, hm_sagitta, motion_delay,
                           stops_per_grain)
from .provenance import DEM_PROV, PEER_PROV

if TYPE_CHECKING:
    from .claims import Table

__all__ = ["dem_claims", "DemContext"]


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
