"""Standard views of a sweep's results (``clog sweep plot DIR``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .sweep import read_results

__all__ = ["plot_sweep"]


def plot_sweep(out_dir) -> list[Path]:
    """Draw mean avalanche size over (D, x_hf), X_hf against x_hf and flow rate against
    D per mixture, for whichever of silo.orifice and mixture.x_hf the sweep varied.
    Returns the PNG paths (in DIR/plots/)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .scene import SceneError

    df = read_results(out_dir)
    if df.empty:
        raise SceneError(f"{out_dir}: no sweep results to plot")
    plots = Path(out_dir) / "plots"
    plots.mkdir(exist_ok=True)
    D, X = "silo.orifice", "mixture.x_hf"
    paths = []
    g = df.groupby([c for c in (D, X) if c in df.columns] or ["point"])
    agg = g.agg(mean_avalanche=("mean_avalanche", "mean"), X_hf=("X_hf", "mean"),
                flow_rate=("flow_rate", "mean"), flow_sd=("flow_rate", "std"),
                runs=("seed", "size")).reset_index()
    if D in agg and X in agg:
        piv = agg.pivot(index=X, columns=D, values="mean_avalanche")
        fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
        im = ax.pcolormesh(piv.columns * 1e3, piv.index, np.log10(piv.values), shading="auto")
        fig.colorbar(im, ax=ax, label="log10 mean avalanche [grains]")
        ax.set_xlabel("orifice D [mm]")
        ax.set_ylabel("x_hf")
        paths.append(plots / "avalanche_D_xhf.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    if X in agg:
        fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
        for key, sub in (agg.groupby(D) if D in agg else [(None, agg)]):
            ax.plot(sub[X], sub["X_hf"], "o-", label=f"D = {key * 1e3:g} mm" if key else None)
        xs = np.linspace(0, agg[X].max(), 10)
        ax.plot(xs, xs, "k--", lw=0.8, label="X = x")
        ax.plot(xs, 2 * xs, "k:", lw=0.8, label="X = 2x")
        ax.set_xlabel("x_hf in the fill")
        ax.set_ylabel("X_hf in arches")
        ax.legend(fontsize=8)
        paths.append(plots / "Xhf_vs_xhf.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    if D in agg:
        fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
        for key, sub in (agg.groupby(X) if X in agg else [(None, agg)]):
            ax.errorbar(sub[D] * 1e3, sub["flow_rate"] * 1e3, yerr=sub["flow_sd"] * 1e3,
                        fmt="o-", capsize=2, label=f"x_hf = {key:g}" if key is not None else None)
        ax.set_xlabel("orifice D [mm]")
        ax.set_ylabel("flow rate during avalanches [g/s]")
        ax.legend(fontsize=8)
        paths.append(plots / "flow_vs_D.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
