"""How well the fit knows what a prediction leans on: record-bootstrap refits.

A held-out scene's prediction carries the fit's own uncertainty besides the model's
Monte Carlo noise. :func:`arch_composition_draws` gives it for the hard share of the
arches (X_hf): the fit records are drawn with replacement (a record, one fill, is the
independent unit: the clogs of one fill share its packing), and on each draw the two
laws that set an arch's composition are refitted:

- the arch sites besides the completing grain (:func:`calibration.fits.fit_arch_sites`:
  site_ratio, its rise with D and with pressure);
- the completing grain's species, through the levels p_hyd_ref and p_hf_ref of the
  blocking law, every other part of the base's law held (its orifice length, pressure
  law, friction gain and local weight): :func:`blocking_levels`. The hard share of the
  completing grains is set by their ratio; the law's shape moves the clogs' number far
  more than their composition, and a full blocking refit per draw costs a minute.

Each draw is a dict of parameter changes for ``Params.with_changes``; the model run on
each gives the spread of its X_hf that the fit records allow. For a set whose sites'
law is closed on the model's arches (:mod:`calibration.closure`), ``shift`` applies the
set's closure to every draw's law, so that the draws scatter around the set's own law.
Reads records and parameters only (no engine).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import optimize

from clogmodel.laws import soft_pressure_factor
from clogmodel.params import Params
from clogmodel.record import Record

from .closure import closed_sites
from .likelihood import binom_ll
from .fits import FitResult, _blocking_counts, _blocking_events, fit_arch_sites

__all__ = ["arch_composition_draws", "arch_composition_fit", "blocking_levels"]


def blocking_levels(events: list, base: Params) -> tuple[float, float] | None:
    """(p_hyd_ref, p_hf_ref) [-] by maximum likelihood on the per-passage ``events``
    (:func:`calibration.fits._blocking_events` tables), every other part of the base's
    blocking law held: its orifice factor, friction factor (at the law's local share)
    and the soft pressure law at each trial's pressure [Pa]. None when either species
    has no block or no trial."""
    if not events:
        return None
    bp = base.blocking
    c = _blocking_counts(pd.concat(events, ignore_index=True), bp)
    if not (c.use_s and c.use_h):
        return None
    with np.errstate(over="ignore"):
        lfp = (np.log(soft_pressure_factor(c.P, bp.pressure_scale, bp.pressure_exponent))
               if bp.pressure_dependence else np.zeros(c.P.size))
    off = np.log(c.fD) + np.log(c.fF) - np.where(c.hard, 0.0, lfp)

    def nll(th):
        lp = np.where(c.hard, th[1], th[0]) + off
        return -binom_ll(c.k, c.m, np.exp(np.minimum(lp, 0.0)))
    x0 = np.log([bp.p_hyd_ref, bp.p_hf_ref])
    r = optimize.minimize(nll, x0, method="Nelder-Mead",
                          options={"xatol": 1e-9, "fatol": 1e-10, "maxiter": 4000})
    return float(math.exp(r.x[0])), float(math.exp(r.x[1]))


def _site_changes(records: list[Record], base: Params, shift) -> dict | None:
    fr = fit_arch_sites(records, base, law_pressure=True)
    if ("arch", "site_ratio") not in fr.params:
        return None
    sites = {k: (float(v) if not isinstance(v, bool) else v)
             for (sec, k), v in fr.params.items() if sec == "arch"}
    if shift is None:
        return sites
    try:
        ap = closed_sites(base.with_changes({"arch": sites}), *shift).arch
    except ValueError:      # a draw's law would fall with D: its level shifted, flat
        ap = closed_sites(base.with_changes({"arch": sites | {
            "site_ratio_length": math.inf}}), shift[0], 0.0).arch
    return sites | {"site_ratio": ap.site_ratio, "site_ratio_length": ap.site_ratio_length}


def arch_composition_fit(records: list[Record], base: Params, shift=None) -> dict:
    """The arch composition's laws refitted on all of ``records`` (the point estimate
    the draws of :func:`arch_composition_draws` scatter around): a dict of changes to
    ``base`` as one draw is, a law that cannot be fitted keeping the base's values.
    ``shift``: (a, b) of :func:`calibration.closure.site_closure`, applied to the
    refitted sites' law (None: the law as fitted)."""
    return _refit(records, _events(records, base), list(range(len(records))), base, shift)


def _events(records: list[Record], base: Params) -> list:
    """Each record's blocking trials once (None: a mass curve, no passages)."""
    res = FitResult("draws")
    out = []
    for r in records:
        e = _blocking_events([r], res, base.reservoir.radius, base.pressure)
        out.append(e[0] if e else None)
    return out


def _refit(records: list[Record], events: list, idx, base: Params, shift=None) -> dict:
    change: dict = {}
    sites = _site_changes([records[i] for i in idx], base, shift)
    if sites is not None:
        change["arch"] = sites
    lev = blocking_levels([events[i] for i in idx if events[i] is not None], base)
    if lev is not None:
        change["blocking"] = {"p_hyd_ref": lev[0], "p_hf_ref": lev[1]}
    return change


def arch_composition_draws(records: list[Record], base: Params, n: int,
                           seed: int, shift=None) -> list[dict]:
    """``n`` record-bootstrap refits of the arch composition's laws (see the module):
    each a dict {"arch": {...}, "blocking": {"p_hyd_ref", "p_hf_ref"}} of changes to
    ``base``, the set being tried (its other values held). Draws on which a law cannot
    be fitted (no hard block, sites all of one species) keep the base's values of that
    law. ``seed`` seeds the resampling (numpy's default generator): the same seed gives
    the same draws."""
    if n < 1:
        raise ValueError(f"n = {n}: needs at least one draw")
    if not records:
        raise ValueError("no records to draw from")
    events = _events(records, base)
    rng = np.random.default_rng(seed)
    return [_refit(records, events, rng.integers(0, len(records), len(records)), base,
                   shift) for _ in range(n)]
