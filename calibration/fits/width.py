"""The cell's width in the flow law, its form chosen by the relax campaign's rule
(calibration/data/relax_campaign/PLAN.md, law change 3): where the records hold two
cell widths at least, four forms fitted on the same records and compared by AIC on the
flow fit's likelihood (the lowest; within 2 of it the fewest parameters, then the
fewest width terms):

- W0: no width term;
- W1: Janssen's width, the screening lengths those of the reference cell scaled with
  the width, L (W / W_ref) (pressure.reference_width; no parameter in the flow law, the
  pressure law refitted so);
- W2: Beverloo's wall term in a finite cell, C (1 + b (W_ref / W - 1)) (flow.width_gain
  b fitted; 1 at W_ref = flow.reference_width);
- W1 + W2.

Part of :mod:`calibration.fits` (:func:`fit_width`)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from clogmodel.params import Params
from clogmodel.record import Record

from .common import FitResult, _base
from .flow import fit_beverloo
from .pressure import fit_pressure

__all__ = ["WIDTH_FORMS", "fit_width"]

WIDTH_FORMS = ({"janssen_width": False, "wall_term": False},
               {"janssen_width": True, "wall_term": False},
               {"janssen_width": False, "wall_term": True},
               {"janssen_width": True, "wall_term": True})


def _choose(table: pd.DataFrame) -> int:
    """The rule (the lowest AIC; within 2 of it the fewest parameters), then the
    fewest width terms: W1 adds no parameter to the flow law, so without this a W1
    within noise of the simpler form would be taken on a likelihood difference of
    nothing (PLAN.md addendum 2)."""
    ok = table[np.isfinite(table["aic"])]
    near = ok[ok["aic"] <= ok["aic"].min() + 2.0].assign(
        terms=lambda t: t["janssen_width"].astype(int) + t["wall_term"].astype(int))
    return int(near.sort_values(["k", "terms", "aic"], kind="stable").index[0])


def fit_width(records: list[Record], base: Params | None = None, seed: int = 0) -> FitResult:
    """The width form of the flow law (the module's docstring) by AIC on the flow
    fit's log-likelihood (:func:`calibration.fits.flow.fit_beverloo`'s ``loglik``, the
    pressure law of each form applied, ``law_pressure``). ``data["forms"]`` holds the
    table, ``data["form"]`` the chosen form, ``data["pressure"]`` that form's pressure
    fit (the one :func:`calibration.fits.calibrate` then applies) and
    ``data["wall_term"]`` whether the Beverloo fit is to fit b. With one cell width no
    form is compared and nothing is set (the set's range names the width)."""
    from .pipeline import _with_fit as _with     # (pipeline imports this module)
    base = _base(base)
    res = FitResult("width")
    widths = sorted({round(r.scene.silo.width, 9) for r in records})
    res.data["widths"] = widths
    res.data["wall_term"] = False
    if len(widths) < 2:
        res.add_note(f"one cell width ({widths[0]:g} m): no width term compared (the "
                     "model applies none; the set's range names the width)."
                     if widths else "no records.")
        return res
    w_ref = base.flow.reference_width
    rows, fits = [], []
    for form in WIDTH_FORMS:
        pr = fit_pressure(records, base, width=w_ref if form["janssen_width"] else None)
        fb = fit_beverloo(records, _with(base, pr), seed=seed, law_pressure=True,
                          width=form["wall_term"])
        ll, k = fb.data.get("loglik", math.nan), fb.data.get("k", math.nan)
        rows.append({**form, "k": k, "loglik": ll, "aic": 2 * k - 2 * ll})
        fits.append((pr, fb))
    table = pd.DataFrame(rows)
    if not np.isfinite(table["aic"]).any():
        res.add_note("the flow fit failed for every width form: no width term.")
        return res
    i = _choose(table)
    table["chosen"] = table.index == i
    form = WIDTH_FORMS[i]
    res.data.update(forms=table, form=form, pressure=fits[i][0],
                    wall_term=form["wall_term"])
    res.n = int(fits[i][1].n)
    if not form["janssen_width"]:
        res.params[("pressure", "reference_width")] = math.inf
    if not form["wall_term"]:
        res.params[("flow", "width_gain")] = 0.0
    name = {(False, False): "W0, none", (True, False): "W1, Janssen's width",
            (False, True): "W2, the wall term", (True, True): "W1 + W2"}[
        (form["janssen_width"], form["wall_term"])]
    res.add_note(f"cell widths {', '.join(f'{w:g}' for w in widths)} m: the width form "
                 f"by AIC on the flow fit's likelihood (4 forms; the lowest, fewest "
                 f"parameters within 2): {name} (AIC {table.loc[i, 'aic']:.1f}; the "
                 f"lowest {table['aic'].min():.1f}).")
    return res
