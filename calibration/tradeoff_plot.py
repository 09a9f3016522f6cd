"""The speed/accuracy trade as a figure: each level's error against its wall time per
discharge, one panel per observable, with the 95 % upper bound err + 1.96 se as a bar
and a tolerance, where one is given, as a line; the model's levels and an engine's
(``kind`` "engine: ...") told apart. Written beside ``clog tradeoff``'s table."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["plot_tradeoff", "drawable", "PLOTTED"]

PLOTTED = ("flow_rate", "clogs", "X_hf", "mean_avalanche")
LABEL = {"flow_rate": "flow rate (relative)", "clogs": "clogs (relative)",
         "X_hf": "X_hf in arches (absolute)", "mean_avalanche": "mean avalanche (relative)",
         "released_share": "released share (absolute)", "W_profile": "W(h) (relative)"}


def _drawn(df: pd.DataFrame, observables) -> list:
    return [k for k in observables if f"err_{k}" in df and np.isfinite(df[f"err_{k}"]).any()
            and "wall_per_discharge_s" in df]


def drawable(df: pd.DataFrame, observables=PLOTTED) -> bool:
    """Whether ``df`` has an error to draw (a table of errors against wall time)."""
    return bool(_drawn(df, observables))


def plot_tradeoff(df: pd.DataFrame, path, tolerance: dict | None = None,
                  observables=PLOTTED, title: str = "") -> Path:
    """Draw ``df`` (:func:`calibration.tradeoff.tradeoff`'s table: ``level``,
    ``wall_per_discharge_s`` [s], ``err_*``, ``se_*``, optionally ``kind``) to the PNG
    ``path``: x the wall time per discharge [s] (log), y the error with a bar up to
    err + 1.96 se; ``tolerance`` ({observable: max error}) as dashed lines. Observables
    the table lacks, or no level models, are left out. Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .tradeoff import UCB_Z

    obs = _drawn(df, observables)
    if not obs:
        raise ValueError("no observable with an error to draw")
    tolerance = tolerance or {}
    n = len(obs)
    cols = 2 if n > 1 else 1
    rows = math.ceil(n / cols)
    from matplotlib.ticker import NullFormatter
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows),
                             constrained_layout=True, squeeze=False)
    walls = df["wall_per_discharge_s"].to_numpy(float)
    walls = walls[np.isfinite(walls) & (walls > 0)]
    xlim = (walls.min() / 3, walls.max() * 3) if walls.size else None   # a decade at least
    engine = df["kind"].astype(str).str.startswith("engine") if "kind" in df \
        else pd.Series(False, index=df.index)
    for ax, k in zip(axes.flat, obs):
        for is_engine, marker, color in ((False, "o", "tab:blue"), (True, "s", "tab:red")):
            sub = df[engine == is_engine]
            e = sub[f"err_{k}"].to_numpy(float)
            se = np.nan_to_num(sub[f"se_{k}"].to_numpy(float))
            x = sub["wall_per_discharge_s"].to_numpy(float)
            ok = np.isfinite(e) & (x > 0)
            if not ok.any():
                continue
            ax.errorbar(x[ok], e[ok], yerr=[np.zeros(ok.sum()), UCB_Z * se[ok]], fmt=marker,
                        color=color, capsize=3, ms=5,
                        label="DEM levels" if is_engine else "model levels")
            # labels of levels at about the same wall time (the model's) in a column
            # at the right of their points, in the order of their errors
            order = np.argsort(e[ok])
            for rank, q in enumerate(order):
                ax.annotate(str(sub["level"].to_numpy()[ok][q]), (x[ok][q], e[ok][q]),
                            textcoords="offset points", xytext=(6, 9 * rank - 4),
                            fontsize=7)
        if k in tolerance:
            ax.axhline(tolerance[k], ls="--", color="k", lw=1, label=f"tolerance {tolerance[k]:g}")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        if xlim:
            ax.set_xlim(*xlim)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("wall time per discharge [s]")
        ax.set_ylabel(f"error of {LABEL.get(k, k)}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title or "speed against accuracy (bars: up to err + 1.96 se)", fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
