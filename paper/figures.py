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

__all__ = ["FIGURES", "beverloo_fit", "beverloo_curve"]

PAPER_SCENE = Scene()  # the figures' data are drawn in the paper's scene (paper.data)


from .plotting import pyplot, save_figure  # noqa: F401  (re-exported)


def fig02(t, path):
    """m(t) of the 10 % mixture through 11 mm with clogs marked (cf. Fig. 2)."""
    plt = pyplot()
    m = t["mass"].query("D == 0.011 and x_hf == 0.1")
    c = t["clogs"].query("D == 0.011 and x_hf == 0.1 and run == 0 and significant")
    fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
    ax.plot(m["t"], m["m"] * 1e3, lw=1)
    y = np.interp(c["start"], m["t"], m["m"] * 1e3)
    for ended, col in (("released", "tab:green"), ("flushed", "tab:red")):
        sel = (c["ended"] == ended).to_numpy()
        ax.scatter(c["start"].to_numpy()[sel], y[sel], s=12, color=col, zorder=3,
                   label=f"{ended} ({sel.sum()})")
    ax.set(xlabel="t [s]", ylabel="discharged mass [g]",
           title="10 % hard, D = 11 mm (reduced model)")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def fig03(t, path):
    """Orifice pressure against fill height, pure and 10 % (cf. Fig. 3)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.5, 3.6), constrained_layout=True)
    for x, sub in t["pressure"].groupby("x_hf"):
        ax.plot(sub["h"] * 100, sub["P"] / 1e3, label=f"x_hf = {x:g}")
    ax.set(xlabel="fill height h [cm]", ylabel="orifice pressure P [kPa]")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def fig04(t, path):
    """m(t) for three orifices (5 %) and three mixtures (11.5 mm), raw and trimmed
    (cf. Fig. 4)."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for D in (0.011, 0.012, 0.013):
        m = t["mass"].query("x_hf == 0.05 and D == @D")
        axs[0].plot(m["t"], m["m"] * 1e3, label=f"D = {D * 1e3:g} mm")
    for x in (0.0, 0.05, 0.1):
        m = t["mass"].query("D == 0.0115 and x_hf == @x")
        axs[1].plot(m["t"], m["m"] * 1e3, label=f"x_hf = {x:g}")
        axs[2].plot(m["t_trimmed"], m["m"] * 1e3, label=f"x_hf = {x:g}")
    for ax, title in zip(axs, ("(a) 5 % hard", "(b) D = 11.5 mm", "(c) trimmed (stops >= 1 s)")):
        ax.set(xlabel="t [s]", ylabel="discharged mass [g]", title=title)
        ax.legend(fontsize=8)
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


def w_band(t, lo, hi):
    f = t["flow_h"]
    f = f[(f["h"] > lo) & (f["h"] < hi)]
    g = f.groupby(["D", "x_hf", "run"])["W"].mean().reset_index()
    return g.groupby(["D", "x_hf"])["W"].agg(["mean", "std", "count"]).reset_index()


def fig05(t, path):
    """Flow rate against fill height (11.5 mm) and against D at 40-45 cm with Beverloo
    fits; pure hydrogel at several heights (cf. Fig. 5)."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    f = t["flow_h"].query("D == 0.0115")
    for x, sub in f.groupby("x_hf"):
        g = sub.groupby("h")["W"].mean()
        axs[0].plot(g.index * 100, g.values * 1e3, "o-", ms=3, label=f"x_hf = {x:g}")
    axs[0].set(xlabel="fill height h [cm]", ylabel="flow rate W [g/s]", title="(a) D = 11.5 mm")
    w = w_band(t, 0.40, 0.45)
    Ds = np.linspace(0.0102, 0.0132, 50)
    for x, sub in w.groupby("x_hf"):
        axs[1].errorbar(sub["D"] * 1e3, sub["mean"] * 1e3, yerr=sub["std"] * 1e3, fmt="o",
                        capsize=2, label=f"x_hf = {x:g}")
        C, k, _ = beverloo_fit(sub["D"], sub["mean"])
        axs[1].plot(Ds * 1e3, beverloo_curve(Ds, C, k) * 1e3, "k-", lw=0.7)
    axs[1].set(xlabel="D [mm]", ylabel="W [g/s]", title="(b) 40 cm < h < 45 cm, Beverloo fits")
    for lo, hi in ((0.1, 0.15), (0.25, 0.3), (0.4, 0.45), (0.6, 0.65)):
        sub = w_band(t, lo, hi).query("x_hf == 0.0")
        axs[2].plot(sub["D"] * 1e3, sub["mean"] * 1e3, "o-", ms=3,
                    label=f"{lo * 100:g}-{hi * 100:g} cm")
    axs[2].set(xlabel="D [mm]", ylabel="W [g/s]", title="(c) pure hydrogel")
    for ax in axs:
        ax.legend(fontsize=8)
    return save_figure(fig, path)


def fig06(t, path):
    """Flow rate against hard grains within 5 d of the orifice (cf. Fig. 6)."""
    plt = pyplot()
    f = t["flow_near"].query("D == 0.0115 and x_hf == 0.1")
    fig, ax = plt.subplots(figsize=(4.5, 3.6), constrained_layout=True)
    for band, sub in f.groupby("band"):
        g = sub.groupby("hard_near").apply(
            lambda s: np.average(s["W"], weights=s["grains"]), include_groups=False)
        n = sub.groupby("hard_near")["grains"].sum()
        g = g[n > 200]
        ax.plot(g.index, g.values * 1e3, "o-", label=band)
    ax.set(xlabel="hard grains within 5 d of the orifice", ylabel="W [g/s]",
           title="10 % hard, D = 11.5 mm")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def fig08(t, path):
    """Clog duration against hard grains near the orifice, and P(T > tau) (cf. Fig. 8)."""
    plt = pyplot()
    c = t["clogs"].query("ended == 'released'")
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    sub = c.query("x_hf == 0.05 and D == 0.012")
    for col, label in (("arch_hard", "first layer"), ("near2", "first two layers")):
        s = sub.assign(near2=sub["arch_hard"] + sub["shell_hard"])
        g = s.groupby(col)["duration"].agg(["mean", "std", "count"])
        g = g[g["count"] >= 5]
        axs[0].errorbar(g.index, g["mean"], yerr=g["std"] / np.sqrt(g["count"]), fmt="o-",
                        capsize=2, label=label)
    axs[0].set(xlabel="hard grains near the orifice", ylabel="mean clog duration [s]",
               title="5 % hard, D = 12 mm, released clogs")
    axs[0].legend(fontsize=8)
    near = (c["arch_hard"] + c["shell_hard"]) > 0
    for label, sel in (("pure hydrogel", (c["x_hf"] == 0.0)),
                       ("5 %, no hard grain near", (c["x_hf"] == 0.05) & ~near),
                       ("5 %, hard grains near", (c["x_hf"] == 0.05) & near)):
        d = np.sort(c.loc[sel & (c["D"] == 0.012), "duration"].to_numpy())
        if d.size:
            axs[1].loglog(d, 1 - np.arange(1, d.size + 1) / d.size + 1e-12, label=label)
    axs[1].set(xlabel="tau [s]", ylabel="P(T > tau)", ylim=(1e-3, 1.1))
    axs[1].legend(fontsize=8)
    return save_figure(fig, path)


def fig10(t, path):
    """Arch sizes per orifice and mixture (cf. Fig. 10)."""
    plt = pyplot()
    c = t["clogs"].query("significant and arch_size > 0")
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True, sharey=True)
    for ax, x in zip(axs, (0.05, 0.10)):
        for j, D in enumerate((0.011, 0.012, 0.013)):
            s = c.query("x_hf == @x and D == @D")["arch_size"]
            h = s.value_counts(normalize=True).reindex(range(2, 7), fill_value=0)
            ax.bar(np.arange(2, 7) + (j - 1) * 0.27, h.values, width=0.27,
                   label=f"D = {D * 1e3:g} mm (n = {len(s)})")
        ax.set(xlabel="grains in the arch", title=f"x_hf = {x:g}")
        ax.legend(fontsize=8)
    axs[0].set_ylabel("share of clogs")
    return save_figure(fig, path)


def fig11(t, path):
    """X_hf in the arches (all, four-grain, two-grain) and in the next shell (cf. Fig. 11)."""
    plt = pyplot()
    c = t["clogs"].query("significant and arch_size > 0 and x_hf > 0 and "
                         "D in [0.011, 0.012, 0.013]")
    rows = []
    for (x, D), s in c.groupby(["x_hf", "D"]):
        for label, q in (("all", s), ("4-grain", s[s.arch_size == 4]),
                         ("2-grain", s[s.arch_size == 2])):
            if q["arch_size"].sum():
                rows.append((x, D, label, q["arch_hard"].sum() / q["arch_size"].sum(), len(q)))
        rows.append((x, D, "next shell", s["shell_hard"].sum() / s["shell_size"].sum(), len(s)))
    df = pd.DataFrame(rows, columns=["x", "D", "kind", "X", "n"])
    fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
    kinds = ["all", "4-grain", "2-grain", "next shell"]
    groups = df[["x", "D"]].drop_duplicates().sort_values(["x", "D"]).to_numpy()
    for k, kind in enumerate(kinds):
        vals = [df.loc[(df.x == g[0]) & (df.D == g[1]) & (df.kind == kind), "X"].mean()
                for g in groups]
        ax.bar(np.arange(len(groups)) + (k - 1.5) * 0.2, vals, width=0.2, label=kind)
    for i, (x, D) in enumerate(groups):
        ax.hlines(x, i - 0.45, i + 0.45, colors="k", linestyles="--", lw=0.8)
    ax.set_xticks(range(len(groups)), [f"{x * 100:g} %\n{D * 1e3:g} mm" for x, D in groups])
    ax.set_ylabel("X_hf")
    ax.legend(fontsize=8, ncol=4)
    return save_figure(fig, path)


def fig17(t, path):
    """Passing-time distribution, log-log (cf. the DEM's Fig. 17; here the reduced model)."""
    plt = pyplot()
    p = t["passing"].query("D == 0.012")
    fig, ax = plt.subplots(figsize=(4.5, 3.6), constrained_layout=True)
    bins = np.logspace(-3.5, 0, 50)
    for x, sub in p.groupby("x_hf"):
        h, e = np.histogram(sub["dt"], bins=bins, density=True)
        ax.loglog(np.sqrt(e[1:] * e[:-1]), h, label=f"x_hf = {x:g}")
    ax.set(xlabel="passing time dt [s]", ylabel="p(dt) [1/s]", title="D = 12 mm")
    ax.legend(fontsize=8)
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
