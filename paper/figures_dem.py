"""The DEM-side figures (the paper's Fig. 12-18): data in, picture out.

Each ``demNN`` takes the dict of tables (the ``dem_*`` tables of :mod:`paper.data`,
made from the shipped DEM campaign (calibration/data/dem_campaign) or, without it, the
reduced-scene records in ``paper/dem_data/``, and
``dem_reference/data/ref3000`` or from ``clog paper --dem RUNDIR ...``) and a path,
draws and returns the path. None simulates. Every title names the scene (grains,
width, simulated time) so that nobody takes these for the paper's 10,000-grain,
40 cm runs. A panel without data says so in the picture.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .plotting import (COLUMN, MU, PAGE, XHF, count_label, mu_label, mu_style, pyplot,
                       save_figure, seeds_words, wrap, x_label, x_style)

__all__ = ["DEM_FIGURES", "scene_label", "pick", "first_seed", "flow_by_orifice",
           "column_means"]

MU_LEVELS = (0.05, 0.2, 0.3)
X_COLORS = {0.0: "tab:blue", 0.05: "tab:orange", 0.1: "tab:red"}


def _color(x):
    return x_style(x)["color"]


def scene_label(s: pd.DataFrame) -> str:
    """'600 grains, 10 cm, 3-8 s' from rows of dem_summary."""
    if s is None or len(s) == 0:
        return "no DEM records"
    g = sorted({int(v) for v in s["grains"]})
    w = sorted({float(v) * 100 for v in s["width"]})
    t0, t1 = float(s["t_end"].min()), float(s["t_end"].max())
    tt = f"{t0:.0f} s" if abs(t1 - t0) < 0.5 else f"{t0:.0f}-{t1:.0f} s"
    return (f"DEM, {'/'.join(map(str, g))} grains, {'/'.join(f'{v:g}' for v in w)} cm wide, "
            f"{tt} simulated")


def pick(t, D=None, x=None, mu=None, grains=None) -> pd.DataFrame:
    """Rows of dem_summary that match (None: any; mu is ignored for pure hydrogel)."""
    s = t.get("dem_summary", pd.DataFrame())
    if len(s) == 0:
        return s
    ok = np.ones(len(s), bool)
    if D is not None:
        ok &= np.isclose(s["D"], D)
    if x is not None:
        ok &= np.isclose(s["x_hf"], x)
    if mu is not None:
        ok &= np.isclose(s["mu"], mu) | np.isclose(s["x_hf"], 0.0)
    if grains is not None:
        ok &= s["grains"] == grains
    return s[ok]


def first_seed(runs: pd.DataFrame) -> pd.DataFrame:
    """One run per condition: the lowest fill seed of each (x_hf, mu, D, grains)."""
    if len(runs) == 0:
        return runs
    keep = runs.groupby(["x_hf", "mu", "D", "grains"])["seed"].transform("min")
    return runs[runs["seed"] == keep]


def flow_by_orifice(runs: pd.DataFrame, col: str = "flow_band") -> pd.DataFrame:
    """Flow rate ``col`` (default: within the bed-height band FLOW_BAND of
    :mod:`paper.data`) per (x_hf, mu, D) averaged over seeds: W, se (the larger of
    the spread over seeds and the runs' own standard errors), seeds."""
    rows = []
    runs = runs[np.isfinite(runs[col])] if len(runs) else runs
    for (x, mu, D), g in runs.groupby(["x_hf", "mu", "D"]):
        w = g[col].to_numpy(float)
        within = float(np.sqrt(np.nansum(g[f"{col}_se"].to_numpy(float) ** 2))) / len(w)
        between = float(w.std(ddof=1) / np.sqrt(len(w))) if len(w) > 1 else 0.0
        rows.append({"x_hf": x, "mu": mu, "D": D, "W": float(w.mean()),
                     "se": max(within, between), "seeds": len(w)})
    return pd.DataFrame(rows, columns=["x_hf", "mu", "D", "W", "se", "seeds"])


def column_means(col: pd.DataFrame) -> pd.DataFrame:
    """Settled columns averaged over fill seeds per (x_hf, mu, grains): h, F, W, F/W
    (FW) and its standard error FW_se (nan with one seed), seeds."""
    if len(col) == 0:
        return pd.DataFrame(columns=["x_hf", "mu", "grains", "width", "h", "F", "W", "FW",
                                     "FW_se", "seeds"])
    c = col.assign(FW=col["F"] / col["W"])
    g = c.groupby(["x_hf", "mu", "grains"])
    out = g.agg(width=("width", "first"), h=("h", "mean"), F=("F", "mean"), W=("W", "mean"),
                FW=("FW", "mean"), FW_sd=("FW", "std"), seeds=("FW", "size")).reset_index()
    out["FW_se"] = out["FW_sd"] / np.sqrt(out["seeds"])
    return out.drop(columns="FW_sd")


def in_band(p: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Passing times of records whose bed starts below the top of FLOW_BAND (the
    reduced scenes) cut to that band of heights; taller records (ref3000) whole."""
    from .data import FLOW_BAND
    if len(p) == 0 or "h" not in p:
        return p
    low = set(runs.loc[runs["h0"] < FLOW_BAND[1], "run"])
    ok = (p["h"] >= FLOW_BAND[0]) & (p["h"] < FLOW_BAND[1])
    return p[ok | ~p["run"].isin(low)]


def _rows(t, name, runs):
    df = t.get(name, pd.DataFrame())
    if len(df) == 0 or len(runs) == 0:
        return df.iloc[0:0]
    return df[df["run"].isin(list(runs["run"]))]


def _nodata(ax, text="no DEM data"):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")


def _main_runs(t):
    """The main runs' grain count (the most common: the campaign's 15 cm cells, or the
    reduced scenes'), not ref3000's."""
    s = t.get("dem_summary", pd.DataFrame())
    if len(s) == 0:
        return None
    return int(s["grains"].mode().iloc[0])


def _series_style(x, mu):
    """One style per series: the composition's for pure hydrogel, the friction's for
    mixtures (whose panels hold several mu), so that no two series share a colour."""
    return x_style(0.0) if float(x) == 0 else mu_style(mu)


# Line style and marker face of a mixture's series, richest composition first: series of
# one mu share a colour (_series_style), so within a panel each composition needs its own.
_COMPOSITION_LINES = (("-", None), ("--", "white"), ("-.", "white"), (":", "white"),
                      ("--", None), ("-.", None), (":", None))


def _composition_lines(xs) -> dict:
    """{x_hf: (line style, marker face)} for the mixtures among ``xs`` (pure hydrogel has
    its own colour and keeps the solid line): distinct for up to seven compositions."""
    mixes = sorted({float(x) for x in xs if float(x) > 0}, reverse=True)
    lines = {x: _COMPOSITION_LINES[i % len(_COMPOSITION_LINES)] for i, x in enumerate(mixes)}
    return {0.0: ("-", None), **lines}


def _series_label(x, mu):
    return "pure hydrogel" if float(x) == 0 else f"{x_label(x)}, {mu_label(mu)}"


def dem12(t, path):
    """m(t) raw and trimmed, D = 11 mm, mu_hyd-hf = 0.2, x_hf = 0, 5, 10 % (Fig. 12)."""
    plt = pyplot()
    n = _main_runs(t)
    runs = first_seed(pick(t, D=0.011, mu=0.2, grains=n))
    fig, axs = plt.subplots(2, 1, figsize=(COLUMN, 4.4))
    m = _rows(t, "dem_mass", runs)
    c = _rows(t, "dem_clogs", runs)
    for r in runs.sort_values("x_hf").itertuples():
        mm = m[m["run"] == r.run]
        st = x_style(r.x_hf)
        k = int(((c["run"] == r.run) & c["significant"]).sum())
        lab = f"{x_label(r.x_hf)} ({r.grains_out} grains out, {count_label(k, 'stop')})"
        tt = np.r_[0.0, mm["t"].to_numpy(), r.t_end]       # the last plateau too
        mg = np.r_[0.0, mm["m"].to_numpy(), mm["m"].iloc[-1] if len(mm) else 0.0] * 1e3
        axs[0].plot(tt, mg, color=st["color"], drawstyle="steps-post", label=lab)
        cc = c[c["run"] == r.run]
        for ended, mk in (("flushed", "v"), ("released", "o")):
            q = cc[cc["ended"] == ended]
            axs[0].plot(q["start"], np.interp(q["start"], tt, mg), mk, ms=4, mfc="none",
                        color=st["color"])
        axs[1].plot(mm["t_trimmed"], mm["m"] * 1e3, color=st["color"], marker=st["marker"],
                    markevery=max(len(mm) // 6, 1))
    if len(runs) == 0:
        _nodata(axs[0])
    axs[0].set(xlabel="time $t$ [s]", ylabel="discharged mass $m$ [g]",
               title=wrap(f"(a) $D$ = 11 mm, {mu_label(0.2)}: raw\n{scene_label(runs)}", 55))
    axs[1].set(xlabel="trimmed time [s]", ylabel="discharged mass $m$ [g]",
               title="(b) stops $\\geq$ 1 s trimmed")
    axs[0].plot([], [], "kv", mfc="none", label="stop ended by a flush")
    axs[0].plot([], [], "ko", mfc="none", label="stop ended by itself")
    axs[0].legend()
    return save_figure(fig, path)


def dem13(t, path):
    """h(t) on the trimmed clock, 5 %, mu = 0.05, D = 12 mm, with h vs remaining mass
    (Fig. 13a)."""
    plt = pyplot()
    n = _main_runs(t)
    runs = first_seed(pick(t, D=0.012, x=0.05, mu=0.05, grains=n))
    if len(runs) == 0:
        runs = first_seed(pick(t, D=0.012, x=0.05, grains=n))
    fig, axs = plt.subplots(1, 2, figsize=(PAGE * 0.75, 2.5))
    m = _rows(t, "dem_mass", runs)
    for r in runs.itertuples():
        mm = m[m["run"] == r.run]
        st = mu_style(r.mu)
        axs[0].plot(mm["t_trimmed"], mm["h"] * 100, color=st["color"], label=mu_label(r.mu))
        left = (r.grains * r.grain_mass - mm["m"]) * 1e3
        axs[1].plot(left, mm["h"] * 100, color=st["color"])
        if len(mm) > 1:
            axs[1].plot(left.iloc[[0, -1]], mm["h"].iloc[[0, -1]] * 100, "k:", lw=0.7,
                        label="straight chord")
    if len(runs) == 0:
        _nodata(axs[0])
        _nodata(axs[1])
    axs[0].set(xlabel="trimmed time [s]", ylabel="bed height $h$ [cm]",
               title=wrap(f"(a) {XHF} = 5 %, $D$ = 12 mm\n{scene_label(runs)}", 45))
    axs[1].set(xlabel="mass in the silo [g]", ylabel="bed height $h$ [cm]",
               title="(b) $h$ against the mass left (cf. inset)")
    if len(runs):
        axs[0].legend()
        axs[1].legend()
    return save_figure(fig, path)


def dem14(t, path):
    """Flow rate against bed height at D = 12 mm for each mu_hyd-hf (Fig. 13b, 14)."""
    plt = pyplot()
    n = _main_runs(t)
    fig, axs = plt.subplots(1, 3, figsize=(PAGE, 2.5), sharey=True)
    fh = t.get("dem_flow_h", pd.DataFrame())
    for ax, mu in zip(axs, MU_LEVELS):
        runs = pick(t, D=0.012, mu=mu, grains=n)
        drawn = 0
        runs = runs.sort_values(["x_hf", "seed"])
        # the k-th fill of a composition (sweep seeds are long numbers: not in a legend)
        k_of = runs.groupby("x_hf").cumcount().to_numpy() + 1
        n_of = runs.groupby("x_hf")["seed"].transform("size").to_numpy()
        for r, k, nk in zip(runs.itertuples(), k_of, n_of):
            f = fh[fh["run"] == r.run] if len(fh) else fh
            if len(f) == 0:
                continue
            if k > 8:        # eight fills a composition have a style each: enough to read
                continue
            st = x_style(r.x_hf)
            # fills 1-8: four line styles, hollow markers for fills 2-5
            ax.plot(f["h"] * 100, f["W"] * 1e3, ls=("-", "--", ":", "-.")[(k - 1) % 4],
                    color=st["color"], marker=st["marker"],
                    mfc="white" if 2 <= k <= 5 else None,
                    label=f"{x_label(r.x_hf)}" + (f", fill {k} of {nk}" if nk > 1 else "")
                    + f" ({r.t_end:.0f} s)")
            drawn += 1
        if not drawn:
            _nodata(ax)
        ax.set(xlabel="bed height $h$ [cm]", title=f"{mu_label(mu)}")
    axs[0].set_ylabel("flow rate $W$ [g/s]")
    seen = {}
    for ax in axs:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncol=3)
    fig.suptitle(wrap(f"Flow rate against bed height, $D$ = 12 mm, 2 cm bins; "
                      f"{scene_label(pick(t, grains=n))}"))
    return save_figure(fig, path)


def dem15(t, path):
    """Flow rate during avalanches against D for three mu_hyd-hf (Fig. 15)."""
    plt = pyplot()
    n = _main_runs(t)
    fig, axs = plt.subplots(1, 3, figsize=(PAGE, 2.6), sharey=True)
    for ax, mu in zip(axs, MU_LEVELS):
        runs = pick(t, mu=mu, grains=n)
        drawn = 0
        fr = flow_by_orifice(runs)
        for x, g in fr.groupby("x_hf"):
            g = g.sort_values("D")
            st = x_style(x)
            ax.errorbar(g["D"] * 1e3, g["W"] * 1e3, yerr=2 * g["se"] * 1e3, ls="-",
                        marker=st["marker"], color=st["color"],
                        label=f"{x_label(x)} "
                              f"({seeds_words(int(g['seeds'].min()), int(g['seeds'].max()))})")
            drawn += 1
        big = pick(t, mu=mu)
        big = big[big["grains"] != n] if n is not None else big
        # one legend entry per scene size (several runs of it share the star)
        for (gr, w, x), rr in big.groupby(["grains", "width", "x_hf"]):
            ax.errorbar(rr["D"] * 1e3, rr["flow_rate"] * 1e3,
                        yerr=2 * rr["flow_rate_se"] * 1e3, fmt="*", ms=8,
                        color=x_style(x)["color"],
                        label=f"{gr} grains, {w * 100:g} cm ({count_label(len(rr), 'run')})")
        if not drawn:
            _nodata(ax)
        else:
            ax.legend()
        ax.set(xlabel="orifice width $D$ [mm]", title=mu_label(mu))
    axs[0].set_ylabel("flow rate $W$ [g/s] (± 2 se)")
    from .data import FLOW_BAND
    fig.suptitle(wrap(f"Flow rate during avalanches, bed height {FLOW_BAND[0] * 100:g}-"
                      f"{FLOW_BAND[1] * 100:g} cm (the paper: 40-50 cm); stars: a whole run; "
                      f"{scene_label(pick(t, grains=n))}", 100))
    return save_figure(fig, path)


def dem16(t, path):
    """Bottom force against column height for settled columns (Fig. 16)."""
    plt = pyplot()
    col = t.get("dem_columns", pd.DataFrame())
    fig, axs = plt.subplots(1, 3, figsize=(PAGE, 2.7))
    if len(col) == 0:
        _nodata(axs[0])
        _nodata(axs[1])
    # (c) during discharge: the pressure on the 4 cm bar around the orifice, by height
    n = _main_runs(t)
    runs = first_seed(pick(t, D=0.012, grains=n))
    ser = _rows(t, "dem_series", runs)
    lines = _composition_lines(runs["x_hf"]) if len(runs) else {}
    for r in runs.sort_values(["x_hf", "mu"]).itertuples():
        q = ser[(ser["run"] == r.run) & (ser["t"] > 0)]
        if len(q) < 5:
            continue
        b = np.floor(q["fill_height"] / 0.02)
        g = q.groupby(b)["pressure"].mean()
        st = _series_style(r.x_hf, r.mu)
        ls, mfc = lines[float(r.x_hf)]
        axs[2].plot((g.index + 0.5) * 2, g.to_numpy(), ls=ls, color=st["color"],
                    marker=st["marker"], mfc=mfc,
                    label=f"{_series_label(r.x_hf, r.mu)} ({r.t_end:.0f} s)")
    if len(runs) == 0:
        _nodata(axs[2])
    else:
        axs[2].legend(fontsize=5.5)
    axs[2].set(xlabel="bed height $h$ [cm]", ylabel="pressure on the 4 cm bar $P$ [Pa]",
               title="(c) discharges, $D$ = 12 mm")
    for (x, mu), g in column_means(col).groupby(["x_hf", "mu"]) if len(col) else []:
        g = g.sort_values("h")
        st = _series_style(x, mu)
        lab = _series_label(x, mu) + ("*" if x > 0 and mu > 0.5 else "")
        axs[0].plot(g["h"] * 100, g["F"], ls="-", color=st["color"], marker=st["marker"])
        sd = seeds_words(int(g["seeds"].min()), int(g["seeds"].max()))
        axs[1].errorbar(g["h"] * 100, g["FW"], yerr=2 * g["FW_se"].fillna(0), ls="-",
                        color=st["color"], marker=st["marker"], label=f"{lab}, {sd}")
    if len(col):
        g = col.sort_values("h")
        axs[0].plot(g["h"] * 100, g["W"], ":", color="k", lw=0.8, label="weight (hydrostatic)")
        w = sorted({float(v) * 100 for v in col["width"]})
        n = f"{int(col['grains'].min())} to {int(col['grains'].max())} grains"
        fig.suptitle(f"(a, b) settled closed DEM columns, {'/'.join(f'{v:g}' for v in w)} cm "
                     f"wide, {n} (bottom lowered by 0.1 $d$);\n(c) {scene_label(runs)}; "
                     f"* {MU} = 0.6 is not among the paper's values")
    axs[0].set(xlabel="bed height $h$ [cm]", ylabel="bottom force $F$ [N]",
               title="(a) settled columns (series as in b)")
    axs[1].set(xlabel="bed height $h$ [cm]", ylabel="$F$ / weight [-]", ylim=(0, 1.1),
               title="(b) $F$ / weight (± 2 se over fill seeds)")
    axs[1].axhline(1, color="k", lw=0.6, ls=":")
    if len(col):
        axs[0].legend(loc="upper left")
        axs[1].legend(fontsize=5.5, loc="lower left")
    return save_figure(fig, path)


def dem17(t, path):
    """Passing-time density, log-log with a linear inset, D = 12 mm (Fig. 17)."""
    plt = pyplot()
    from .data import FLOW_BAND
    runs = pick(t, D=0.012)
    p = _rows(t, "dem_passing", runs)
    p = in_band(p, runs)
    fig, (ax, ins) = plt.subplots(1, 2, figsize=(PAGE, 2.8))
    bins = np.logspace(-4, 0, 41)
    lin = np.arange(0, 0.0305, 0.001)
    # pooled per scene size and composition (the paper: the peak does not depend on mu);
    # the main scene size solid, each other size its own dashes with open markers
    sizes = list(runs["grains"].value_counts().index) if len(runs) else []
    dash = dict(zip(sizes, [("-", None), ("--", "white"), (":", "white"), ("-.", "white")]))
    for (g, x), rr in runs.groupby(["grains", "x_hf"]):
        dt = p.loc[p["run"].isin(rr["run"]), "dt"].to_numpy()
        if dt.size < 20:
            continue
        h, e = np.histogram(dt, bins=bins, density=True)
        ok = h > 0
        mus = sorted({float(m) for m in rr["mu"]}) if x > 0 else []
        lab = (x_label(x) + (f", {MU} {'/'.join(f'{m:g}' for m in mus)}" if mus else "")
               + f" ({g} grains, {count_label(len(rr), 'run')}, {dt.size} passings)")
        ls, mfc = dash.get(g, ("-.", "white"))
        st = x_style(x)
        ax.loglog(np.sqrt(e[1:] * e[:-1])[ok], h[ok], ls, color=st["color"],
                  marker=st["marker"], markevery=4, mfc=mfc, label=lab)
        hl, el = np.histogram(dt, bins=lin)
        ins.plot(0.5 * (el[1:] + el[:-1]) * 1e3, hl / max(dt.size, 1) / 1e-3, ls,
                 color=st["color"], marker=st["marker"], markevery=3, mfc=mfc)
    ax.axvline(0.006, color="k", lw=0.7, ls=":")
    ins.axvline(6, color="k", lw=0.7, ls=":")
    ins.set(xlabel=r"$\delta t$ [ms]", ylabel=r"$p(\delta t)$ [1/s]",
            title="(b) linear axes, 1 ms bins (the paper's inset)")
    if len(p) == 0:
        _nodata(ax)
    ax.set(xlabel=r"passing time $\delta t$ [s]", ylabel=r"$p(\delta t)$ [1/s]",
           title=wrap(f"(a) $D$ = 12 mm; dotted: the paper's peak, 6 ms; beds below "
                      f"{FLOW_BAND[1] * 100:g} cm cut to $h$ = {FLOW_BAND[0] * 100:g}-"
                      f"{FLOW_BAND[1] * 100:g} cm\n{scene_label(runs)}", 60))
    ax.legend(fontsize=5.5, loc="lower left")
    return save_figure(fig, path)


def dem18(t, path):
    """X_hf of the arches of DEM clogs, all and two-grain, against the bulk (Fig. 18)."""
    plt = pyplot()
    c = t.get("dem_clogs", pd.DataFrame())
    c = c[c["significant"] & (c["arch_size"] > 0) & (c["x_hf"] > 0)] if len(c) else c
    fig, ax = plt.subplots(figsize=(PAGE, 3.0))
    if len(c) == 0:
        _nodata(ax, "no DEM clogs of mixtures")
        ax.set_title(r"$X_{\mathrm{hf}}$ in DEM arches: no data")
        return save_figure(fig, path)
    groups = c.groupby(["mu", "x_hf", "D", "grains"])
    labels = []
    for i, ((mu, x, D, n), g) in enumerate(groups):
        col = mu_style(mu)["color"]
        for k, (kind, q) in enumerate((("all", g), ("2-grain", g[g["arch_size"] == 2]))):
            X = q["arch_hard"].sum() / q["arch_size"].sum() if len(q) else np.nan
            xpos = i + (k - 0.5) * 0.38
            if np.isfinite(X):
                ax.bar(xpos, X, width=0.36, color=col, hatch="" if k == 0 else "////",
                       edgecolor="white" if k else None, alpha=1.0 if k == 0 else 0.6)
            ax.text(xpos, (X if np.isfinite(X) else 0) + 0.01, str(len(q)), ha="center",
                    fontsize=6)
        ax.hlines(x, i - 0.45, i + 0.45, colors="k", linestyles="--", lw=0.8)
        labels.append(f"{mu:g}\n{x * 100:g} %\n{D * 1e3:g} mm" + (f"\n{n} gr." if n > 1000
                                                                  else ""))
    from matplotlib.patches import Patch
    handles = [Patch(color=mu_style(m)["color"], label=mu_label(m)) for m in MU_LEVELS
               if np.isclose(c["mu"], m).any()]
    handles += [Patch(facecolor="0.6", hatch="////", edgecolor="white",
                      label="2-grain arches (hatched)")]
    # pooled over mu, D and scene per bulk x_hf, with the 95 % Wilson interval
    from clogmodel.analysis import binomial_ci
    i0 = len(labels)
    ax.axvline(i0 - 0.5, color="k", lw=0.8, ls=":")
    for j, (x, g) in enumerate(c.groupby("x_hf")):
        hard, size = int(g["arch_hard"].sum()), int(g["arch_size"].sum())
        X = hard / size
        lo, hi = binomial_ci(hard, size)
        ax.bar(i0 + j, X, width=0.5, color="0.45")
        ax.errorbar(i0 + j, X, yerr=[[X - lo], [hi - X]], color="k", capsize=4)
        ax.text(i0 + j + 0.28, X + 0.01, str(len(g)), fontsize=6)
        ax.hlines(x, i0 + j - 0.45, i0 + j + 0.45, colors="k", linestyles="--", lw=0.8)
        labels.append(f"pooled\n{x * 100:g} %")
    handles.append(Patch(color="0.45", label="all pooled, 95 % CI"))
    ax.set_xticks(range(len(labels)), labels, fontsize=6)
    ax.set_xlabel(f"{MU}, {XHF} and orifice width $D$ (numbers: clogs; dashed: {XHF})")
    ax.set_ylabel(r"hard share in the arch $X_{\mathrm{hf}}$ [-]")
    ax.legend(handles=handles, ncol=len(handles), loc="upper left")
    ax.set_ylim(0, max(0.6, ax.get_ylim()[1] * 1.15))
    s = t["dem_summary"]
    ax.set_title(f"Hard share in the arches of DEM clogs: {count_label(len(c), 'clog')} from "
                 f"{scene_label(s[s['x_hf'] > 0])}")
    return save_figure(fig, path)


NO_SNAPSHOTS = ("no DEM snapshots: run `clog dem run --snapshot-every 0.05`\n"
                "and pass the run with `clog paper --dem RUNDIR`")


def _snapshot_set(t):
    """The tables Fig. 7 and 9 draw: the reduced scenes' when one of their runs has
    snapshots (`clog paper --dem RUNDIR` with --snapshot-every), else the shipped
    full-scale record's (dem_reference/data/paper_D12, its snapshots every 0.5 s)."""
    if len(t.get("dem_spacetime", ())) or not len(t.get("dem_paper_spacetime", ())):
        return t
    return {"dem_spacetime": t["dem_paper_spacetime"],
            "dem_arch_pics": t.get("dem_paper_arch_pics", pd.DataFrame()),
            "dem_clogs": t.get("dem_paper_clogs", pd.DataFrame()),
            "dem_summary": t.get("dem_paper_summary", pd.DataFrame())}


def _snap_run(t):
    """The run whose snapshots Fig. 7 shows: the one with the most stops >= 1 s among
    the runs that have snapshots (None: none)."""
    st = t.get("dem_spacetime", pd.DataFrame())
    if len(st) == 0:
        return None
    c = t.get("dem_clogs", pd.DataFrame())
    runs = list(dict.fromkeys(st["run"]))
    n = {r: int(((c["run"] == r) & c["significant"]).sum()) if len(c) else 0 for r in runs}
    return max(runs, key=lambda r: (n[r], r))


def dem07(t, path):
    """Space-time of the vertical strip above the orifice (cf. Fig. 7): (a) grains by
    species, (b) their speed, with the stops shaded: the material above keeps moving
    after the orifice has clogged."""
    plt = pyplot()
    from matplotlib.colors import LogNorm
    t = _snapshot_set(t)
    fig, axs = plt.subplots(2, 1, figsize=(COLUMN * 1.6, 4.0), sharex=True)
    run = _snap_run(t)
    if run is None:
        for ax in axs:
            _nodata(ax, NO_SNAPSHOTS)
        axs[0].set(ylabel="height $y$ [cm]", title="(a) space-time above the orifice")
        axs[1].set(xlabel="time $t$ [s]", ylabel="height $y$ [cm]")
        return save_figure(fig, path)
    st = t["dem_spacetime"]
    st = st[st["run"] == run]
    soft, hard = st[st["species"] == 0], st[st["species"] != 0]
    dtau = float(np.median(np.diff(np.unique(st["t"])))) if st["t"].nunique() > 1 else 0.05
    kw = {"marker": "s", "s": 4, "linewidths": 0}
    axs[0].scatter(soft["t"], soft["y"] * 100, color="#E69F00", label="hydrogel", **kw)
    axs[0].scatter(hard["t"], hard["y"] * 100, color="k", label="hard", **kw)
    sc = axs[1].scatter(st["t"], st["y"] * 100, c=np.clip(st["v"], 1e-4, None),
                        norm=LogNorm(1e-4, 1.0), cmap="viridis", **kw)
    fig.colorbar(sc, ax=axs[1], label="grain speed [m/s]")
    c = t.get("dem_clogs", pd.DataFrame())
    c = c[(c["run"] == run) & c["significant"]] if len(c) else c
    for ax in axs:
        for r in c.itertuples():
            ax.axvspan(r.start, r.end, color="0.85", lw=0, zorder=0)
    s = pick(t)
    s = s[s["run"] == run]
    lab = (f"{x_label(s['x_hf'].iloc[0])}, {mu_label(s['mu'].iloc[0])}, "
           f"$D$ = {s['D'].iloc[0] * 1e3:g} mm; {scene_label(s)}" if len(s) else "")
    axs[0].set(ylabel="height $y$ [cm]",
               title=wrap(f"(a) the strip one grain wide above the orifice, every "
                          f"{dtau * 1e3:.0f} ms; shaded: stops ($\\geq$ 1 s); {lab}", 75))
    axs[0].legend(loc="upper right", markerscale=2)
    axs[1].set(xlabel="time $t$ [s]", ylabel="height $y$ [cm]",
               title="(b) the same grains by speed (motion during a stop shows here)")
    return save_figure(fig, path)


def dem09(t, path):
    """Blocking arches in DEM snapshots (cf. Fig. 9): the grains near the orifice in the
    middle of a stop, hard dark, soft light, the arch outlined; one panel per arch size
    (the first stop of each size)."""
    plt = pyplot()
    from matplotlib.patches import Circle
    t = _snapshot_set(t)
    p = t.get("dem_arch_pics", pd.DataFrame())
    if len(p) == 0:
        fig, ax = plt.subplots(figsize=(COLUMN, 1.8))
        _nodata(ax, NO_SNAPSHOTS)
        ax.set(xlabel="$x$ [mm]", ylabel="$y$ [mm]", title="blocking arches (DEM)")
        return save_figure(fig, path)
    picks = []
    for size, g in p.groupby("arch_size"):
        k = g[["run", "clog"]].drop_duplicates().iloc[0]
        picks.append(g[(g["run"] == k.run) & (g["clog"] == k.clog)])
    picks = picks[:4]
    fig, axs = plt.subplots(1, len(picks), figsize=(min(PAGE, 1.75 * len(picks) + 0.4), 2.0),
                            squeeze=False, sharey=True)
    for ax, g in zip(axs[0], picks):
        for r in g.itertuples():
            ax.add_patch(Circle((r.x * 1e3, r.y * 1e3), r.radius * 1e3,
                                facecolor="0.15" if r.species else "#F5D28A",
                                edgecolor="#D55E00" if r.in_arch else "0.5",
                                lw=1.6 if r.in_arch else 0.4, zorder=3 if r.in_arch else 2))
        D = float(g["D"].iloc[0]) * 1e3
        ax.plot([-4 * 6, -D / 2], [0, 0], color="k", lw=2)
        ax.plot([D / 2, 4 * 6], [0, 0], color="k", lw=2)
        n_arch = int(g["in_arch"].sum())
        ax.set(xlim=(-18, 18), ylim=(-6, 24), aspect="equal", xlabel="$x$ [mm]",
               title=f"{int(g['arch_size'].iloc[0])}-grain arch, $D$ = {D:g} mm"
                     + ("" if n_arch else " (not traced)"))
    axs[0][0].set_ylabel("$y$ [mm]")
    fig.suptitle(wrap(f"Arches of DEM stops (outlined; hard grains dark) from "
                      f"{count_label(p['run'].nunique(), 'run')} with snapshots",
                      28 * len(picks)))
    return save_figure(fig, path)


def dem_paper_scale(t, path):
    """The paper's own scene in the DEM, from the pour to empty (dem_reference/data/
    paper_D12): (a) m(t) with the stops, (b) h(t), (c) the flow rate against the bed
    height over the whole height, (d) the bar pressure during the discharge against the
    bed height, (e) the passing-time distribution, (f) the hard grains in the arches."""
    plt = pyplot()
    s = t.get("dem_paper_summary", pd.DataFrame())
    fig, axs = plt.subplots(3, 2, figsize=(PAGE, 7.6))
    a = axs.ravel()
    if len(s) == 0:
        for ax in a:
            _nodata(ax, "no full-scale DEM record\n(dem_reference/data/paper_D12)")
        return save_figure(fig, path)
    r = s.iloc[0]
    run = r["run"]
    st = x_style(r["x_hf"])
    sel = lambda name: (lambda df: df[df["run"] == run] if len(df) else df)(  # noqa: E731
        t.get(name, pd.DataFrame()))
    m, ser, fh, p, c = (sel(f"dem_paper_{k}") for k in ("mass", "series", "flow_h",
                                                          "passing", "clogs"))
    tt = np.r_[0.0, m["t"].to_numpy(), r["t_end"]]
    mg = np.r_[0.0, m["m"].to_numpy(), m["m"].iloc[-1] if len(m) else 0.0]
    a[0].plot(tt, mg, color=st["color"], drawstyle="steps-post",
              label=f"{int(r['grains_out']):,} grains out")
    for ended, mk in (("flushed", "v"), ("released", "o"), ("blocked", "x")):
        q = c[c["ended"] == ended] if len(c) else c
        if len(q):
            a[0].plot(q["start"], np.interp(q["start"], tt, mg), mk, ms=4, mfc="none",
                      color="k", label=f"{count_label(len(q), 'stop')} ended: {ended}")
    a[0].set(xlabel="time $t$ [s]", ylabel="discharged mass $m$ [kg]",
             title="(a) mass against time")
    a[0].legend(fontsize="small")
    a[1].plot(ser["t"], ser["fill_height"] * 100, color=st["color"])
    a[1].set(xlabel="time $t$ [s]", ylabel="bed height $h$ [cm]", title="(b) bed height")
    ok = fh[np.isfinite(fh["W"])] if len(fh) else fh
    a[2].plot(ok["h"] * 100, ok["W"] * 1e3, "o-", color=st["color"], ms=3,
              label="5 cm bins, avalanches only")
    a[2].set(xlabel="bed height $h$ [cm]", ylabel="flow rate $W$ [g/s]", ylim=(0, None),
             title="(c) flow rate against bed height")
    a[2].legend(fontsize="small")
    q = ser[ser["t"] > 0] if len(ser) else ser
    a[3].plot(q["fill_height"] * 100, q["pressure"] / 1e3, ".", ms=1.5, color=st["color"],
              alpha=0.5, label="every 0.05 s")
    a[3].set(xlabel="bed height $h$ [cm]", ylabel="pressure on the 4 cm bar [kPa]",
             title="(d) orifice pressure during the discharge")
    a[3].legend(fontsize="small", markerscale=4)
    dt = p["dt"].to_numpy(float) if len(p) else np.zeros(0)
    dt = dt[dt > 0]
    if dt.size:
        bins = np.logspace(np.log10(dt.min()), np.log10(dt.max()), 40)
        a[4].hist(dt * 1e3, bins=bins * 1e3, color=st["color"], alpha=0.7,
                  label=f"{dt.size:,} passing times")
        a[4].set_xscale("log")
        a[4].set_yscale("log")
        a[4].legend(fontsize="small")
    a[4].set(xlabel="passing time [ms]", ylabel="successive grains [count]",
             title="(e) passing times")
    if len(c) and c["arch_size"].sum() > 0:
        k = c.loc[c["arch_size"] > 0, "arch_hard"].to_numpy(int)   # stops with an arch
        vals, counts = np.unique(k, return_counts=True)
        bars = a[5].bar(vals, counts, color=st["color"])
        a[5].bar_label(bars, fontsize="small")
        a[5].set_xticks(vals)
        a[5].set_ylim(0, 1.15 * counts.max())
        a[5].set_title(f"(f) hard grains per arch; {XHF} in arches "
                       f"{r['X_hf']:.2f} [{r['X_hf_lo']:.2f}, {r['X_hf_hi']:.2f}]",
                       fontsize="small")
    else:
        _nodata(a[5], "no arches")
        a[5].set_title("(f) hard grains per arch")
    a[5].set(xlabel="hard grains in the arch", ylabel="arches [count]")
    fig.suptitle(f"DEM, the paper's scene: {int(r['grains']):,} grains, "
                 f"{r['width'] * 100:g} cm wide, {XHF} = {r['x_hf']:g}, "
                 f"$D$ = {r['D'] * 1e3:g} mm, {mu_label(r['mu'])}\npoured, then "
                 f"discharged until {r['end_reason'].replace('_', ' ')} at "
                 f"{r['t_end']:.0f} s (fill seed {int(r['seed'])})", fontsize="medium")
    return save_figure(fig, path)


DEM_FIGURES = {
    "fig07_dem_space_time": (dem07, "DEM space-time above the orifice: the material keeps "
                             "moving after a stop (cf. Fig. 7; from DEM snapshots)"),
    "fig09_dem_arches": (dem09, "DEM blocking arches from snapshots (cf. Fig. 9)"),
    "fig12b_dem_paper_scene": (dem_paper_scale, "DEM of the paper's own scene (40 cm, "
                               "10,000 grains, 10 % hard, D = 12 mm) from the pour to empty: "
                               "m(t), h(t), W(h), orifice pressure, passing times, hard "
                               "grains in arches"),
    "fig12_dem_mass_time": (dem12, "DEM m(t), raw and trimmed, D = 11 mm, mu_hyd-hf = 0.2 "
                            "(Fig. 12)"),
    "fig13_dem_height_time": (dem13, "DEM bed height h(t) on the trimmed clock, 5 %, "
                              "D = 12 mm (Fig. 13)"),
    "fig14_dem_flow_vs_height": (dem14, "DEM flow rate vs bed height, D = 12 mm, three "
                                 "mu_hyd-hf (Fig. 13b-14)"),
    "fig15_dem_flow_vs_orifice": (dem15, "DEM flow rate vs orifice for three mu_hyd-hf "
                                  "(Fig. 15)"),
    "fig16_dem_bottom_force": (dem16, "DEM bottom force vs bed height, settled columns "
                               "and during discharge (Fig. 16; the columns: paper/dem_data)"),
    "fig17_dem_passing_times": (dem17, "DEM passing-time distribution, D = 12 mm (Fig. 17; "
                                "and ref3000)"),
    "fig18_dem_xhf_arches": (dem18, "DEM X_hf in the blocking arches (Fig. 18; counts on "
                             "the bars)"),
}
