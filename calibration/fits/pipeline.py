"""All the fits in their order (:func:`calibrate`, the fits named in ``FITS``): each on
the base with the laws fitted before it applied, the Beverloo and emptying fits in turn
until they agree. Part of :mod:`calibration.fits`."""

from __future__ import annotations

import math

import numpy as np

from clogmodel.params import Params
from clogmodel.record import Record

from ..data import DataError
from .common import FitResult, _base
from .blocking import fit_blocking, fit_thomas_durian
from .flow import emptying_form, fit_beverloo, fit_emptying, fit_opening
from .arches import fit_arch_sites, fit_arch_sizes, fit_eq2, fit_lateral_weight
from .passing import fit_crowding, fit_passing_sigma
from .pressure import fit_pressure, fit_reservoir
from .release import fit_release
from .width import fit_width


# ------------------------------------------------------------------------- all
FITS = ("reservoir", "blocking", "thomas_durian", "eq2", "arch_sites", "crowding", "pressure",
        "width", "beverloo", "emptying", "opening", "arch_sizes", "lateral_weight", "release",
        "passing_sigma")


def _with_fit(base: Params, fr: FitResult | None) -> Params:
    """``base`` with a fit's parameters applied (the Beverloo fit counts the crowded
    intervals as the uncrowded flow would pass them, by the fitted crowding law)."""
    if fr is None or not fr.params:
        return base
    d: dict = {}
    for (sec, key), v in fr.params.items():
        d.setdefault(sec, {})[key] = v
    return base.with_changes(d)


EMPTY_PASSES = 16       # Beverloo and emptying fits in turn, at most (they converge
#                         geometrically, the step halving each pass: 12 on the DEM)
EMPTY_TOL = 0.002       # ... until C, B and h_e change by less than this, relatively
EMPTY_DECISIONS = 3     # the emptying's form decided on a converged law, at most


def _run_fit(out: dict, name: str, call) -> None:
    """out[name] = call(), or a FitResult with the DataError's note."""
    try:
        out[name] = call()
    except DataError as e:
        fr = FitResult(name)
        fr.add_note(f"not fitted: {e}")
        out[name] = fr


def _beverloo_emptying(out: dict, calls: dict) -> None:
    """The Beverloo law and the emptying each read the other (the law's zero-pressure
    end is set by the thin bed's chunks, where the emptying acts): the emptying on the
    law, the law with the emptying taken out, in turn until C, B and h_e move by less
    than EMPTY_TOL (at most EMPTY_PASSES), the emptying's form (EMPTY_FORMS) held.

    The form is decided by fit_emptying's tests once on the first law, then again on
    each converged one, until the law converged with a form decides that form (at most
    EMPTY_DECISIONS): a 5 % decision taken inside the iteration could flip between one
    pass and the next and end on either. No emptying on the first law leaves the first
    Beverloo fit standing. The passes and decisions go into both notes."""
    _run_fit(out, "emptying", calls["emptying"])
    form = emptying_form(out["emptying"])
    if form == "none":
        return                           # no emptying: the first Beverloo fit stands
    forms, passes = [form], 0
    for _ in range(EMPTY_DECISIONS):
        bev, n, done = _iterate_emptying(out, calls, form)
        passes += n
        _run_fit(out, "emptying", lambda: calls["emptying"](bev, intervals=True))
        if emptying_form(out["emptying"]) == form:
            break
        form = emptying_form(out["emptying"])
        forms.append(form)
    else:                                # the decision does not settle: the last form held
        _run_fit(out, "emptying", lambda: calls["emptying"](bev, intervals=True, form=form))
        forms.append(f"{form} held")
    note = (f"the Beverloo law and the emptying fitted in turn: {passes} pass(es)"
            + ("" if done else f", not converged to {EMPTY_TOL:g} (the last kept)")
            + f"; the emptying's form decided on the converged law: {', then '.join(forms)}")
    out["emptying"].add_note(note + ".")
    out["beverloo"].add_note(note + ".")


def _iterate_emptying(out: dict, calls: dict, form: str) -> tuple:
    """The emptying (point estimates, ``form`` held) and the Beverloo law fitted in
    turn until C, B, h_e and 1/a move by less than EMPTY_TOL: (the law the last
    emptying was fitted on, the passes, whether it converged)."""
    keys = (("flow", "beverloo_c"), ("flow", "emptying_boost"), ("flow", "emptying_height"))

    def values():     # C, B, h_e and 1/a (0 for the exponential's a = inf)
        got = {**out["beverloo"].params, **out["emptying"].params}
        a = float(got.get(("flow", "emptying_exponent"), math.inf))
        return np.array([float(got.get(k, math.nan)) for k in keys] + [1.0 / a])
    last, done = values(), False
    for n in range(1, EMPTY_PASSES + 1):
        bev = out["beverloo"]            # the law the emptying is fitted on
        _run_fit(out, "emptying", lambda: calls["emptying"](intervals=False, form=form))
        _run_fit(out, "beverloo", calls["beverloo"])
        now = values()
        done = bool(np.all(np.abs(now - last) <= EMPTY_TOL * np.abs(now)))
        last = now
        if done or not np.all(np.isfinite(now)):   # converged, or nothing to iterate on
            break
    return bev, n, done


def calibrate(records: list[Record], base: Params | None = None, seed: int = 0,
              selection: str = "aic", progress: bool = False) -> dict:
    """Run every fit; returns {name: FitResult}. A fit that cannot use the data
    returns a FitResult with a note (never raises for thin data). ``seed`` seeds the
    model runs of the hidden-stop correction of mass curves (:func:`fit_beverloo`).
    ``selection``: how the blocking law's form is chosen (:func:`fit_blocking`): "aic",
    the relax campaign's rule (every form, the lowest AIC), or "lr", the sequential
    likelihood-ratio tests the elastic set ``dem-hertz`` was made with; ``progress``: a
    line on stderr while the blocking forms are fitted."""
    if selection not in ("aic", "lr"):
        raise ValueError(f"selection = {selection!r}: 'aic' or 'lr'")
    base = _base(base)
    out = {}
    # the reservoir's grains divide the near counts of the blocking and arch-site fits
    calls = {"reservoir": lambda: fit_reservoir(records, base),
             "blocking": lambda: fit_blocking(records, _with_fit(_with_fit(
                 base, out.get("pressure")), out.get("reservoir")), law_pressure=True,
                 selection=selection, progress=progress),
             "thomas_durian": lambda: fit_thomas_durian(records),
             "eq2": lambda: fit_eq2(records),
             # the sites' pressure factor is the fitted soft blocking law's
             "arch_sites": lambda: fit_arch_sites(records, _with_fit(_with_fit(_with_fit(
                 base, out.get("pressure")), out.get("reservoir")), out.get("blocking")),
                 law_pressure=True),
             "beverloo": lambda: fit_beverloo(
                 records, _with_fit(_with_fit(_with_fit(base, out.get("crowding")),
                                              out.get("pressure")), out.get("emptying")),
                 seed=seed, law_pressure=True,
                 width=bool(out["width"].data.get("wall_term"))),
             "emptying": lambda bev=None, intervals=True, form=None: fit_emptying(
                 records, _with_fit(_with_fit(_with_fit(base, out.get("crowding")),
                                              out.get("pressure")),
                                    out.get("beverloo") if bev is None else bev),
                 seed=seed, intervals=intervals, form=form),
             "crowding": lambda: fit_crowding(records, base),
             "opening": lambda: fit_opening(records, _with_fit(_with_fit(_with_fit(_with_fit(
                 base, out.get("crowding")), out.get("pressure")), out.get("beverloo")),
                 out.get("emptying"))),
             "pressure": lambda: fit_pressure(records, base),
             "width": lambda: fit_width(records, _with_fit(base, out.get("reservoir")),
                                        seed=seed),
             "arch_sizes": lambda: fit_arch_sizes(records, base),
             "lateral_weight": lambda: fit_lateral_weight(records, base),
             "release": lambda: fit_release(records, base),
             "passing_sigma": lambda: fit_passing_sigma(
                 records, base=_with_fit(base, out.get("emptying")))}
    # the others read P(h), the reservoir and the width form (which may refit P(h))
    first = ("pressure", "reservoir", "width")
    order = first + tuple(f for f in FITS if f not in first)
    for name in order:
        if name == "emptying":
            continue                     # fitted with the Beverloo law, in turn
        _run_fit(out, name, calls[name])
        if name == "width" and "pressure" in out["width"].data:
            out["pressure"] = out["width"].data["pressure"]   # the chosen form's P(h)
        if name == "beverloo":
            _beverloo_emptying(out, calls)
    return {name: out[name] for name in FITS}
