"""The range of scenes a fitted parameter set was fitted on, and scenes outside it.

A fitted set (``clog calibrate``'s file, the built-in ``dem``) holds in ``[meta.range]``
the span of its records' scenes along the coordinates below; a model run on a scene
outside that span extrapolates, and the commands say so in one line. The coordinates
are the ones the reduced model's laws depend on:

=====================  =====  =================================================
key                    unit   what
=====================  =====  =================================================
``silo.orifice``       [m]    orifice width D
``silo.width``         [m]    cell width (its width terms, where fitted, hold between the widths fitted)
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

__all__ = ["RANGE_KEYS", "coordinates", "scene_span", "outside_range", "settable_key"]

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


def settable_key(scene: Scene, key: str) -> str:
    """The scene key a user sets (SCENE.toml, --set) for a range coordinate: the
    soft-hard pair's friction for mu_soft_hard (``pairs.hf-hyd.friction``), and
    ``fill.grains`` for fill.height (a built-in or file scene gives its grains, and
    fill.grains with fill.height is refused)."""
    from .scene import pair_key
    if key == "mu_soft_hard":
        return "pairs." + "-".join(pair_key(scene.soft.name, scene.hard.name)) + ".friction"
    if key == "fill.height":
        return "fill.grains"
    return key


def _settable_phrase(scene: Scene, k: str, v: float, lo: float, hi: float, unit: str) -> str:
    fitted = _fmt(lo, unit) if lo == hi else f"{lo:.3g}-{_fmt(hi, unit)}"
    if k == "fill.height":
        hpg = scene.height_per_grain
        return (f"fill.grains = {scene.grains} (a fill {v:.3g} m high; fitted fills "
                f"{fitted}, fill.grains <= {int(hi / hpg):d})")
    return f"{settable_key(scene, k)} = {_fmt(v, unit)} (fitted {fitted})"


def outside_range(scene: Scene, span: Mapping[str, list] | None, *,
                  settable: bool = False) -> list[str]:
    """One phrase per coordinate of ``scene`` outside ``span`` (a [meta.range] table),
    e.g. ``silo.width = 0.2 m (fitted 0.15 m)``; [] when inside or without a span.
    Keys the span lacks, or that the scene does not use (mu_soft_hard for a pure
    fill), are not judged. ``settable``: name the keys a user sets instead of the
    coordinates (:func:`settable_key`: ``pairs.hf-hyd.friction = 0.9 (fitted
    0.05-0.3)``, ``fill.grains = 10000 (a fill 0.765 m high; fitted fills 0-0.459 m,
    fill.grains <= 6000)``): what the command line's warnings say."""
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
            if settable:
                out.append(_settable_phrase(scene, k, v, lo, hi, unit))
                continue
            fitted = _fmt(lo, unit) if lo == hi else f"{lo:.3g}-{_fmt(hi, unit)}"
            out.append(f"{k} = {_fmt(v, unit)} (fitted {fitted})")
    return out
