"""The range of scenes a fitted parameter set was fitted on, and scenes outside it.

A fitted set (``clog calibrate``'s file, the built-in ``dem``) holds in ``[meta.range]``
the span of its records' scenes along the coordinates below; a model run on a scene
outside that span extrapolates, and the commands say so in one line. The coordinates
are the ones the reduced model's laws depend on:

=====================  =====  =================================================
key                    unit   what
=====================  =====  =================================================
``silo.orifice``       [m]    orifice width D
``silo.width``         [m]    cell width (the model has no width term)
``mixture.x_hf``       [-]    hard-grain fraction x_hf
``mu_soft_hard``       [-]    soft-hard friction coefficient (its pair's)
``fill.height``        [m]    initial fill height (spanned from 0: a discharge
                              passes through every height below its fill)
=====================  =====  =================================================
"""
from __future__ import annotations

import math
from typing import Iterable, Mapping

from .scene import Scene

__all__ = ["RANGE_KEYS", "coordinates", "scene_span", "outside_range"]

RANGE_KEYS = {"silo.orifice": "m", "silo.width": "m", "mixture.x_hf": "",
              "mu_soft_hard": "", "fill.height": "m"}
# a scene this close to the span's ends (relative to the value, or absolutely for
# coordinates that can be 0) counts as inside: the records' own rounding
REL_TOL, ABS_TOL = 0.02, 1e-9


def coordinates(scene: Scene) -> dict[str, float]:
    """The scene's values along :data:`RANGE_KEYS` (SI)."""
    mu = (scene.pair(scene.soft.name, scene.hard.name).friction
          if scene.soft.name != scene.hard.name else 0.0)
    return {"silo.orifice": scene.silo.orifice, "silo.width": scene.silo.width,
            "mixture.x_hf": scene.x_hf, "mu_soft_hard": mu,
            "fill.height": scene.initial_fill_height}


def scene_span(scenes: Iterable[Scene]) -> dict[str, list[float]]:
    """{key: [lowest, highest]} over the scenes (empty for no scene). A pure fill's
    soft-hard friction does not enter the model, so only mixtures span mu_soft_hard."""
    cs = [coordinates(s) for s in scenes]
    out: dict[str, list[float]] = {}
    for k in RANGE_KEYS:
        v = [c[k] for c in cs if k != "mu_soft_hard" or c["mixture.x_hf"] > 0]
        if v:
            out[k] = [0.0 if k == "fill.height" else float(min(v)), float(max(v))]
    return out


def _fmt(v: float, unit: str) -> str:
    return f"{v:.3g} {unit}".rstrip() if unit else f"{v:.3g}"


def outside_range(scene: Scene, span: Mapping[str, list] | None) -> list[str]:
    """One phrase per coordinate of ``scene`` outside ``span`` (a [meta.range] table),
    e.g. ``silo.width = 0.2 m (fitted 0.15 m)``; [] when inside or without a span.
    Keys the span lacks, or that the scene does not use (mu_soft_hard for a pure
    fill), are not judged."""
    if not span:
        return []
    c = coordinates(scene)
    out = []
    for k, unit in RANGE_KEYS.items():
        if k not in span or (k == "mu_soft_hard" and c["mixture.x_hf"] == 0):
            continue
        lo, hi = (float(x) for x in span[k])
        v = c[k]
        tol = max(REL_TOL * max(abs(lo), abs(hi)), ABS_TOL)
        if v < lo - tol or v > hi + tol or not math.isfinite(v):
            fitted = _fmt(lo, unit) if lo == hi else f"{lo:.3g}-{_fmt(hi, unit)}"
            out.append(f"{k} = {_fmt(v, unit)} (fitted {fitted})")
    return out
