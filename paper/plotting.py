"""Matplotlib helpers shared by :mod:`paper.figures` and :mod:`paper.figures_dem`: the
headless pyplot with the one style of every figure, the symbols and series styles, and
the one way figures are saved.

The style is set for print: figures are drawn at the width they take in a two-column
paper (COLUMN = 3.4 in, PAGE = 7.0 in) with 8-9 pt text and saved at 300 dpi, so tick
labels stay readable at print size. Every series of a figure has its own colour and
marker: compositions by :func:`x_style`, inter-species frictions by :func:`mu_style`.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["pyplot", "save_figure", "COLUMN", "PAGE", "STYLE", "x_style", "mu_style",
           "x_label", "mu_label", "wrap", "seeds_words", "count_label", "bar_counts", "XHF", "MU",
           "DD"]

COLUMN = 3.4     # [in] one column of the paper
PAGE = 7.0       # [in] the full page width

XHF = r"$x_{\mathrm{hf}}$"
MU = r"$\mu_{\mathrm{hyd-hf}}$"
DD = r"$D/d$"

STYLE = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 6.5,
    "xtick.labelsize": 7, "ytick.labelsize": 7, "figure.titlesize": 8.5,
    "axes.linewidth": 0.7, "lines.linewidth": 1.1, "lines.markersize": 3.5,
    "xtick.direction": "in", "ytick.direction": "in", "xtick.top": True, "ytick.right": True,
    "xtick.major.width": 0.7, "ytick.major.width": 0.7, "legend.frameon": False,
    "legend.handlelength": 1.6, "errorbar.capsize": 2, "savefig.dpi": 300,
    "figure.constrained_layout.use": True,
    "axes.titlelocation": "left",
}

# compositions: colour-blind-safe (Okabe-Ito), one marker each
_X = {0.0: ("#0072B2", "o"), 0.05: ("#E69F00", "s"), 0.1: ("#D55E00", "^")}
# inter-species friction: its own colours and markers (never the compositions')
_MU = {0.05: ("#009E73", "D"), 0.2: ("#CC79A7", "v"), 0.3: ("#56B4E9", "P"),
       0.6: ("#000000", "X")}


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update(STYLE)
    return plt


def wrap(text: str, width: int = 110) -> str:
    """``text`` broken into lines of at most ``width`` characters (titles that must fit
    the figure at print size; existing line breaks kept)."""
    import textwrap
    text = text.replace(" = ", "\u00a0=\u00a0")        # "D = 11 mm" stays on one line
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def save_figure(fig, path):
    fig.savefig(path, dpi=STYLE["savefig.dpi"])
    pyplot().close(fig)
    return Path(path)


def x_style(x) -> dict:
    """Colour and marker of a composition x_hf."""
    c, m = _X.get(round(float(x), 3), ("0.4", "x"))
    return {"color": c, "marker": m}


def mu_style(mu) -> dict:
    """Colour and marker of an inter-species friction mu_hyd-hf."""
    c, m = _MU.get(round(float(mu), 3), ("0.3", "*"))
    return {"color": c, "marker": m}


def x_label(x) -> str:
    return "pure hydrogel" if float(x) == 0 else f"{XHF} = {float(x) * 100:g} %"


def mu_label(mu) -> str:
    return f"{MU} = {float(mu):g}"


def count_label(n: int, what: str) -> str:
    """'1 clog', '12 clogs'."""
    return f"{n} {what}" if n == 1 else f"{n} {what}s"


def seeds_words(lo: int, hi: int | None = None) -> str:
    """'2 seeds', '1 seed', '2 or 3 seeds' (sample sizes in words)."""
    hi = lo if hi is None else hi
    if lo == hi:
        return count_label(int(lo), "seed")
    return f"{int(lo)} to {int(hi)} seeds"


def bar_counts(ax, bars, counts, fmt="{}", inside=True, **kw):
    """Counts on bars, as the paper prints them: white inside a tall enough bar, black
    above a short one."""
    ymax = ax.get_ylim()[1]
    for b, n in zip(bars, counts):
        h = b.get_height()
        x = b.get_x() + b.get_width() / 2
        if inside and h > 0.12 * ymax:
            ax.text(x, h * 0.5, fmt.format(n), ha="center", va="center", color="white",
                    fontsize=6, rotation=90 if b.get_width() < 0.3 else 0, **kw)
        else:
            ax.text(x, h + 0.01 * ymax, fmt.format(n), ha="center", va="bottom",
                    fontsize=6, **kw)
