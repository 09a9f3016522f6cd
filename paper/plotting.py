"""Matplotlib helpers shared by :mod:`paper.figures` and :mod:`paper.figures_dem`: the
headless pyplot and the one way figures are saved."""
from __future__ import annotations

from pathlib import Path

__all__ = ["pyplot", "save_figure"]


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path):
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return Path(path)
