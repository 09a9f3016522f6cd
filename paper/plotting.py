"""Matplotlib helpers shared by :mod:`paper.figures` and :mod:`paper.figures_dem`."""
from __future__ import annotations

from pathlib import Path

__all__ = ["_plt", "_save"]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return Path(path)
