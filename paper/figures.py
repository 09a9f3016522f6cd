"""Figures of the paper's counterpart: data in (tables from :mod:`paper.data`), picture out.

Each ``figNN`` takes the dict of tables and a path, draws, and returns the path. None
of them simulates.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel import Scene
from clogmodel.laws import beverloo_rate

__all__ = ["FIGURES", "beverloo_fit", "beverloo_curve", "w_band", "paper_range",
           "zoom_window"]

from .data import FLOW_ORIFICES  # noqa: E402

PAPER_SCENE = Scene()  # the figures' data are drawn in the paper's scene (paper.data)


from .plotting import (COLUMN, DD, MU, PAGE, XHF, bar_counts, count_label, pyplot,  # noqa: F401
                       save_figure, x_label, x_style)


def zoom_window(c: pd.DataFrame, t_end: float, length: float = 150.0) -> tuple[float, float]:
    """The window of ``length`` [s] holding the most stops of ``c`` (significant clogs,
    columns start, end, ended), with at least one flushed and one released stop where
    possible: the stretch Fig. 2 zooms into."""
    best, score = (0.0, min(length, t_end)), -1
    for t0 in np.r_[0.0, c["start"].to_numpy() - 2.0]:
        t0 = max(0.0, min(t0, max(t_end - length, 0.0)))
        q = c[(c["start"] >= t0) & (c["end"] <= t0 + length)]
        both = (q["ended"] == "flushed").any() and (q["ended"] == "released").any()
        sc = len(q) + 1000 * both
        if sc > score:
            best, score = (t0, t0 + length), sc
    return best


def fig02(t, path):
    """m(t) of the 10 % mixture through 11 mm (cf. Fig. 2): (a) the whole discharge,
    (b) a zoom on its plateaus; air flushes marked by arrows as in the paper, the stops
    that ended by themselves by open circles."""
    plt = pyplot()
    m = t["mass"].query("D == 0.011 and x_hf == 0.1")
    c = t["clogs"].query("D == 0.011 and x_hf == 0.1 and run == 0 and significant")
    fig, axs = plt.subplots(1, 2, figsize=(PAGE, 2.5), gridspec_kw={"width_ratios": [1.2, 1]})
    tt, mg = m["t"].to_numpy(), m["m"].to_numpy() * 1e3
    axs[0].plot(tt, mg, color="k", lw=0.8, drawstyle="steps-post")
    lo, hi = zoom_window(c, float(tt.max()) if tt.size else 0.0)
    axs[0].axvspan(lo, hi, color="0.85", lw=0)
    sel = (tt >= lo) & (tt <= hi)
    axs[1].plot(tt[sel], mg[sel], color="k", lw=1.0, drawstyle="steps-post")
    for ax, (a, b) in zip(axs, ((-np.inf, np.inf), (lo, hi))):
        q = c[(c["start"] >= a) & (c["end"] <= b)]
        fl, rl = q[q["ended"] == "flushed"], q[q["ended"] == "released"]
        yf = np.interp(fl["end"], tt, mg)
        shown = mg[(tt >= a) & (tt <= b)]
        span = float(np.ptp(shown)) if shown.size > 1 else 1.0
        for x, y in zip(fl["end"], yf):
            ax.annotate("", xy=(x, y + 0.01 * span), xytext=(x, y + 0.09 * span),
                        arrowprops={"arrowstyle": "-|>", "color": "#D55E00", "lw": 0.8})
        ax.plot(rl["end"], np.interp(rl["end"], tt, mg), "o", mfc="none", color="#0072B2",
                ms=3.5)
    nf, nr = int((c["ended"] == "flushed").sum()), int((c["ended"] == "released").sum())
    axs[0].plot([], [], color="#D55E00", marker=r"$\downarrow$", ls="none", ms=7,
                label=f"air flush ({count_label(nf, 'stop')})")
    axs[0].plot([], [], "o", mfc="none", color="#0072B2",
                label=f"ended by itself ({count_label(nr, 'stop')})")
    axs[0].legend(loc="lower right")
    axs[0].set(xlabel="time $t$ [s]", ylabel="discharged mass $m$ [g]",
               title=f"(a) {XHF} = 10 %, $D$ = 11 mm, one discharge (stops $\\geq$ 1 s)")
    axs[1].set(xlabel="time $t$ [s]", ylabel="discharged mass $m$ [g]", xlim=(lo, hi),
               title=f"(b) zoom: {lo:.0f}-{hi:.0f} s (shaded in a)")
    if sel.any():
        axs[1].set_ylim(mg[sel].min() - 0.05 * np.ptp(mg[sel]),
                        mg[sel].max() + 0.15 * np.ptp(mg[sel]))
    return save_figure(fig, path)


def fig03(t, path):
    """Orifice pressure against fill height, pure and 10 % (cf. Fig. 3): the model's
    pressure law (an input of the reduced model)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(COLUMN, 2.6))
    for x, sub in t["pressure"].groupby("x_hf"):
        st = x_style(x)
        ax.plot(sub["h"] * 100, sub["P"] / 1e3, color=st["color"], marker=st["marker"],
                markevery=8, label=x_label(x))
    ax.set(xlabel="fill height $h$ [cm]", ylabel="orifice pressure $P$ [kPa]",
           title="reduced model's pressure law (input)")
    ax.legend()
    return save_figure(fig, path)


def fig04(t, path):
    """m(t) for three orifices (5 %) and three mixtures (11.5 mm), raw and trimmed
    (cf. Fig. 4)."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(PAGE, 2.4))
    dcol = {0.011: "#009E73", 0.012: "#CC79A7", 0.013: "#56B4E9"}
    dls = {0.011: "-", 0.012: "--", 0.013: ":"}
    for D in (0.011, 0.012, 0.013):
        m = t["mass"].query("x_hf == 0.05 and D == @D")
        axs[0].plot(m["t"], m["m"] * 1e3, color=dcol[D], ls=dls[D], drawstyle="steps-post",
                    label=f"$D$ = {D * 1e3:g} mm")
    for x in (0.0, 0.05, 0.1):
        m = t["mass"].query("D == 0.0115 and x_hf == @x")
        st = x_style(x)
        for ax, col in ((axs[1], "t"), (axs[2], "t_trimmed")):
            ax.plot(m[col], m["m"] * 1e3, color=st["color"], marker=st["marker"],
                    markevery=max(len(m) // 8, 1), drawstyle="steps-post", label=x_label(x))
    for ax, title, xl in zip(axs, (f"(a) {XHF} = 5 %", "(b) $D$ = 11.5 mm",
                                   "(c) stops $\\geq$ 1 s trimmed"),
                             ("time $t$ [s]", "time $t$ [s]", "trimmed time [s]")):
        ax.set(xlabel=xl, ylabel="discharged mass $m$ [g]", title=title)
        ax.legend()
    return save_figure(fig, path)


def beverloo_curve(D, C, k, scene: Scene = PAPER_SCENE):
    """Beverloo W [kg/s] at orifices D [m] with constant C and k, in ``scene``'s
    areal density, grain diameter and gravity (:func:`clogmodel.laws.beverloo_rate`)."""
    return beverloo_rate(C, scene.areal_density, scene.silo.gravity, D, k * scene.diameter)


def beverloo_fit(D, W, scene: Scene = PAPER_SCENE):
    """Least-squares fit of the Beverloo law to flow rates W [kg/s] at orifices D [m]
    in ``scene``; returns (C, k, cov)."""
    from scipy.optimize import curve_fit
    (C, k), cov = curve_fit(lambda D, C, k: beverloo_curve(D, C, k, scene), np.asarray(D),
                            np.asarray(W), p0=(4.0, 1.5))
    return C, k, cov


def paper_range(band: pd.DataFrame) -> pd.DataFrame:
    """Rows of the paper's orifices (10.5-13 mm), not the D/d > 3 runs."""
    return band[band["D"] <= max(FLOW_ORIFICES) + 1e-9]


def w_band(t, lo, hi):
    f = t["flow_h"]
    f = f[(f["h"] > lo) & (f["h"] < hi)]
    g = f.groupby(["D", "x_hf", "run"])["W"].mean().reset_index()
    return g.groupby(["D", "x_hf"])["W"].agg(["mean", "std", "count"]).reset_index()


def fig05(t, path):
    """Flow rate against fill height (11.5 mm) and against D at 40-45 cm with Beverloo
    fits; pure hydrogel at several heights (cf. Fig. 5). Means over runs with their
    standard errors."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(PAGE, 2.5))
    f = t["flow_h"].query("D == 0.0115")
    for x, sub in f.groupby("x_hf"):
        g = sub.groupby("h")["W"].agg(["mean", "std", "count"])
        st = x_style(x)
        axs[0].errorbar(g.index * 100, g["mean"] * 1e3, yerr=g["std"] / np.sqrt(g["count"]) * 1e3,
                        color=st["color"], marker=st["marker"], ls="-", label=x_label(x))
    n = int(f["run"].nunique()) if len(f) else 0
    axs[0].set(xlabel="fill height $h$ [cm]", ylabel="flow rate $W$ [g/s]",
               title=f"(a) $D$ = 11.5 mm, mean ± se of {count_label(n, 'run')}")
    w = paper_range(w_band(t, 0.40, 0.45))
    Ds = np.linspace(0.0102, 0.0132, 50)
    for x, sub in w.groupby("x_hf"):
        st = x_style(x)
        axs[1].errorbar(sub["D"] * 1e3, sub["mean"] * 1e3, yerr=sub["std"] * 1e3, fmt=st["marker"],
                        color=st["color"], label=x_label(x))
        C, k, _ = beverloo_fit(sub["D"], sub["mean"])
        axs[1].plot(Ds * 1e3, beverloo_curve(Ds, C, k) * 1e3, "k-", lw=0.7,
                    label="Beverloo fits" if x == w["x_hf"].min() else None)
    axs[1].set(xlabel="orifice width $D$ [mm]", ylabel="flow rate $W$ [g/s]",
               title="(b) 40 cm < $h$ < 45 cm (± sd over runs)")
    hcol = ("#56B4E9", "#009E73", "#E69F00", "#D55E00")
    hmk = ("o", "s", "^", "D")
    for j, (lo, hi) in enumerate(((0.1, 0.15), (0.25, 0.3), (0.4, 0.45), (0.6, 0.65))):
        sub = paper_range(w_band(t, lo, hi)).query("x_hf == 0.0")
        axs[2].errorbar(sub["D"] * 1e3, sub["mean"] * 1e3,
                        yerr=sub["std"] / np.sqrt(sub["count"]) * 1e3, color=hcol[j],
                        marker=hmk[j], ls="-", label=f"{lo * 100:g}-{hi * 100:g} cm")
    axs[2].set(xlabel="orifice width $D$ [mm]", ylabel="flow rate $W$ [g/s]",
               title="(c) pure hydrogel, by fill height")
    for ax in axs:
        ax.legend()
    return save_figure(fig, path)


def fig06(t, path):
    """Flow rate against hard grains within 5 d of the orifice (cf. Fig. 6): grain-
    weighted mean over runs, error bars the standard deviation over runs (as the
    paper's)."""
    plt = pyplot()
    f = t["flow_near"].query("D == 0.0115 and x_hf == 0.1")
    fig, ax = plt.subplots(figsize=(COLUMN, 2.6))
    styles = {"h > 37.5 cm": ("#D55E00", "^"), "h < 37.5 cm": ("#0072B2", "o")}
    for band, sub in f.groupby("band"):
        per = sub.groupby(["hard_near", "run"]).apply(
            lambda s: np.average(s["W"], weights=s["grains"]), include_groups=False)
        g = per.groupby("hard_near").agg(["mean", "std"])
        n = sub.groupby("hard_near")["grains"].sum()
        g = g[n.reindex(g.index) > 200]
        col, mk = styles.get(band, ("0.3", "x"))
        ax.errorbar(g.index, g["mean"] * 1e3, yerr=g["std"].fillna(0) * 1e3, color=col,
                    marker=mk, ls="-", label=band.replace("h", "$h$", 1))
    ax.set(xlabel="hard grains within 5 $d$ of the orifice",
           ylabel="flow rate $W$ [g/s]", title=f"{XHF} = 10 %, $D$ = 11.5 mm")
    ax.legend()
    return save_figure(fig, path)


def fig08(t, path):
    """Clog duration against hard grains near the orifice, and P(T > tau) (cf. Fig. 8)."""
    plt = pyplot()
    c = t["clogs"].query("ended == 'released'")
    fig, axs = plt.subplots(1, 2, figsize=(PAGE * 0.75, 2.5))
    sub = c.query("x_hf == 0.05 and D == 0.012")
    for col, label, st in (("arch_hard", "first layer", ("#D55E00", "o")),
                           ("near2", "first two layers", ("#0072B2", "s"))):
        s = sub.assign(near2=sub["arch_hard"] + sub["shell_hard"])
        g = s.groupby(col)["duration"].agg(["mean", "std", "count"])
        g = g[g["count"] >= 5]
        axs[0].errorbar(g.index, g["mean"], yerr=g["std"] / np.sqrt(g["count"]), color=st[0],
                        marker=st[1], ls="-", label=label)
    axs[0].set(xlabel="hard grains near the orifice", ylabel="mean clog duration [s]",
               title=f"(a) {XHF} = 5 %, $D$ = 12 mm (± se)")
    axs[0].legend()
    near = (c["arch_hard"] + c["shell_hard"]) > 0
    for label, sel, st in (("pure hydrogel", (c["x_hf"] == 0.0), ("#0072B2", "-")),
                           ("5 %, no hard grain near", (c["x_hf"] == 0.05) & ~near,
                            ("#E69F00", "--")),
                           ("5 %, hard grains near", (c["x_hf"] == 0.05) & near,
                            ("#D55E00", "-."))):
        d = np.sort(c.loc[sel & (c["D"] == 0.012), "duration"].to_numpy())
        if d.size:
            axs[1].loglog(d, 1 - np.arange(1, d.size + 1) / d.size + 1e-12, color=st[0],
                          ls=st[1], label=f"{label} ({count_label(d.size, 'clog')})")
    axs[1].set(xlabel=r"$\tau$ [s]", ylabel=r"$P(T > \tau)$", ylim=(1e-3, 1.1),
               title="(b) $D$ = 12 mm, released clogs")
    axs[1].legend()
    return save_figure(fig, path)


def fig10(t, path):
    """Arch sizes per orifice and mixture (cf. Fig. 10), counts on the bars."""
    plt = pyplot()
    c = t["clogs"].query("significant and arch_size > 0")
    fig, axs = plt.subplots(1, 2, figsize=(PAGE * 0.75, 2.7), sharey=True)
    dcol = {0.011: "#009E73", 0.012: "#CC79A7", 0.013: "#56B4E9"}
    hatch = {0.011: "", 0.012: "//", 0.013: ".."}
    for ax, x in zip(axs, (0.05, 0.10)):
        drawn, ns = [], []
        for j, D in enumerate((0.011, 0.012, 0.013)):
            s = c.query("x_hf == @x and D == @D")["arch_size"]
            k = s.value_counts().reindex(range(2, 7), fill_value=0)
            h = k / max(len(s), 1) * 100
            bars = ax.bar(np.arange(2, 7) + (j - 1) * 0.27, h.values, width=0.27,
                          color=dcol[D], hatch=hatch[D], edgecolor="white", lw=0.3,
                          label=f"$D$ = {D * 1e3:g} mm ({DD} = {D / PAPER_SCENE.diameter:.2f})")
            drawn.append((bars, k.values))
            ns.append(len(s))
        ax.set(xlabel="grains in the arch", ylim=(0, 112), xticks=range(2, 7),
               title=f"{XHF} = {x * 100:g} %: {' / '.join(map(str, ns))} clogs")
        for bars, k in drawn:
            bar_counts(ax, bars, k, inside=False)
    axs[0].set_ylabel("share of clogs [%]")
    h, lab = axs[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="outside upper center", ncol=3)
    return save_figure(fig, path)


def fig11(t, path):
    """X_hf in the arches (all, four-grain, two-grain) and in the next shell (cf. Fig. 11),
    numbers of clogs on the bars."""
    plt = pyplot()
    c = t["clogs"].query("significant and arch_size > 0 and x_hf > 0 and "
                         "D in [0.011, 0.012, 0.013]")
    rows = []
    for (x, D), s in c.groupby(["x_hf", "D"]):
        for label, q in (("all arches", s), ("4-grain arches", s[s.arch_size == 4]),
                         ("2-grain arches", s[s.arch_size == 2])):
            if q["arch_size"].sum():
                rows.append((x, D, label, q["arch_hard"].sum() / q["arch_size"].sum(), len(q)))
        rows.append((x, D, "next shell", s["shell_hard"].sum() / s["shell_size"].sum(), len(s)))
    df = pd.DataFrame(rows, columns=["x", "D", "kind", "X", "n"])
    fig, ax = plt.subplots(figsize=(PAGE * 0.75, 2.6))
    kinds = ["all arches", "4-grain arches", "2-grain arches", "next shell"]
    kcol = ("#D55E00", "#E69F00", "#CC79A7", "#999999")
    groups = df[["x", "D"]].drop_duplicates().sort_values(["x", "D"]).to_numpy()
    drawn = []
    for k, kind in enumerate(kinds):
        vals, ns = [], []
        for g in groups:
            q = df.loc[(df.x == g[0]) & (df.D == g[1]) & (df.kind == kind)]
            vals.append(q["X"].mean() if len(q) else 0.0)
            ns.append(int(q["n"].sum()))
        bars = ax.bar(np.arange(len(groups)) + (k - 1.5) * 0.2, vals, width=0.2, color=kcol[k],
                      label=kind)
        drawn.append((bars, ns))
    ax.set_ylim(0, max(0.45, float(df["X"].max()) * 1.15) if len(df) else 0.45)
    for bars, ns in drawn:
        bar_counts(ax, bars, ns)
    for i, (x, D) in enumerate(groups):
        ax.hlines(x, i - 0.45, i + 0.45, colors="k", linestyles="--", lw=0.8)
    ax.set_xticks(range(len(groups)), [f"{x * 100:g} %, {D * 1e3:g} mm" for x, D in groups])
    ax.set(ylabel=r"hard share $X_{\mathrm{hf}}$ [-]",
           xlabel=f"{XHF} and orifice width $D$ (dashed: {XHF}; numbers: clogs)")
    ax.legend(ncol=4, loc="upper left")
    return save_figure(fig, path)


def fig17(t, path):
    """Passing-time distribution, log-log (cf. the DEM's Fig. 17; here the reduced model)."""
    plt = pyplot()
    p = t["passing"].query("D == 0.012")
    fig, ax = plt.subplots(figsize=(COLUMN, 2.6))
    bins = np.logspace(-3.5, 0, 50)
    for x, sub in p.groupby("x_hf"):
        h, e = np.histogram(sub["dt"], bins=bins, density=True)
        st = x_style(x)
        ax.loglog(np.sqrt(e[1:] * e[:-1]), h, color=st["color"], marker=st["marker"],
                  markevery=5, label=f"{x_label(x)} ({len(sub)} passings)")
    ax.set(xlabel=r"passing time $\delta t$ [s]", ylabel=r"$p(\delta t)$ [1/s]",
           title="reduced model, $D$ = 12 mm, one discharge each")
    ax.legend()
    return save_figure(fig, path)


FIGURES = {
    "fig02_mass_time": (fig02, "m(t) with clogs, 10 % hard, 11 mm (Fig. 2)"),
    "fig03_pressure": (fig03, "orifice pressure vs fill height (Fig. 3)"),
    "fig04_mass_orifices_mixtures": (fig04, "m(t) for three orifices and mixtures, raw and "
                                     "trimmed (Fig. 4)"),
    "fig05_flow_rate": (fig05, "flow rate vs height and vs D with Beverloo fits (Fig. 5)"),
    "fig06_flow_vs_hard_near": (fig06, "flow rate vs hard grains near the orifice (Fig. 6)"),
    "fig08_clog_duration": (fig08, "clog duration vs hard grains near, survival (Fig. 8)"),
    "fig10_arch_sizes": (fig10, "arch sizes per D and mixture (Fig. 10)"),
    "fig11_xhf_arches": (fig11, "X_hf in arches and next shell (Fig. 11)"),
    "fig17_passing_times": (fig17, "passing-time distribution, reduced model (cf. Fig. 17)"),
}

from .figures_dem import DEM_FIGURES  # noqa: E402

FIGURES.update(DEM_FIGURES)
