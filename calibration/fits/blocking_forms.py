"""The blocking law's form chosen by one rule, fixed before the relaxing campaign's data
(calibration/data/relax_campaign/PLAN.md): every identifiable combination of its six
optional parts fitted on the same per-passage trials, the lowest AIC taken, and among
the forms within 2 of it the one with the fewest parameters (then the lower AIC).

The parts: the pressure law of soft blocking (pressure_dependence), the saturation of
the soft-hard friction's effect (friction_saturation), the friction's stretch of the
orifice length (orifice_length_friction), the friction acting on the hard share near
the orifice pulled towards the fill's, x_hf + w (x_near - x_hf) (friction_local with
local_weight w; off: w = 0, the fill's x_hf), and the hard grains near the orifice
("near_hard"), both p times exp(g (x_near - x_hf)) (near_hard_gain g; off: g = 0; not
flow.crowding, the flow's law), and, added by the plan's addendum 7, a flow that has just
restarted after a stop ("restart"), both p times 1 + r exp(-n / n_r) (restart_gain r,
restart_grains n_r; off: r = 0). Part of
:mod:`calibration.fits` (:func:`calibration.fits.fit_blocking` with
``selection="aic"``)."""

from __future__ import annotations

import itertools
import math
import sys
from types import SimpleNamespace

import warnings

import numpy as np
import pandas as pd
from scipy import optimize

from clogmodel.laws import saturated_friction

from calibration.likelihood import hessian_cov, mle

from .blocking import STEP_EXPONENT, _blocking_model
from .release import choose_form

__all__ = ["TERMS", "blocking_forms", "fit_forms"]

TERMS = ("pressure", "saturation", "stretch", "local", "near_hard", "restart")


def blocking_forms(c: SimpleNamespace) -> list[dict]:
    """The forms the trials identify: each part on or off where the counts ``c``
    (:func:`calibration.fits.blocking._blocking_counts`) can fit it, else off."""
    can = {"pressure": c.use_P, "saturation": c.use_sat, "stretch": c.use_L,
           "local": c.use_local, "near_hard": c.use_crowd,
           "restart": getattr(c, "use_restart", False)}
    axes = [(False, True) if can[t] else (False,) for t in TERMS]
    return [dict(zip(TERMS, on)) for on in itertools.product(*axes)]


def _model(c, bp, form: dict):
    return _blocking_model(c, bp, form["pressure"], sat=form["saturation"],
                           stretch=form["stretch"], local="mix" if form["local"] else None,
                           crowd=form["near_hard"], restart=form.get("restart", False))


def _starts(names, x0, parent: tuple, added: str) -> list[np.ndarray]:
    """Start points for a form from the fit of a form with one part fewer (``parent``:
    names, theta), the ``added`` part at one or two scales (the others at ``x0``, the
    form's default start)."""
    pn, px = parent
    got = dict(zip(pn, px))
    base = np.array([got.get(nm, v) for nm, v in zip(names, x0)], float)
    variants = [base]
    if added == "pressure":
        # as the sequential fit: the soft level raised a little, and a gentle, kPa-scale
        # fall (the likelihood can have a second valley)
        lift = base.copy()
        lift[names.index("log_p_hyd")] += 0.3
        gentle = lift.copy()
        gentle[names.index("log_pc")], gentle[names.index("log_n")] = math.log(1e3), 0.0
        variants = [lift, gentle]
    elif added == "saturation" and "friction_gain" in got:
        variants = []
        for mu_s in (0.1, 0.3):   # A such that the linear law's effect at mu = 0.2 is kept
            v = base.copy()
            v[names.index("friction_A")] = (got["friction_gain"] * 0.2 * mu_s
                                            / float(saturated_friction(0.2, mu_s)))
            v[names.index("log_mu_sat")] = math.log(mu_s)
            variants.append(v)
    elif added == "stretch":
        variants = []
        for lb in (math.log(10.0), math.log(100.0)):
            v = base.copy()
            v[names.index("log_beta")] = lb
            variants.append(v)
    elif added == "local":
        variants = []
        for w in (0.0, 1.0):
            v = base.copy()
            v[names.index("local_weight")] = w
            variants.append(v)
    elif added == "restart":
        variants = []
        for r, n0 in ((0.5, 10.0), (1.0, 4.0)):
            v = base.copy()
            v[names.index("log_restart_gain")] = math.log(r)
            v[names.index("log_restart_grains")] = math.log(n0)
            variants.append(v)
    return variants


def _bfgs(nll, starts: list) -> tuple[np.ndarray, float]:
    """The best (theta, nll) over ``starts`` by BFGS alone: the forms are compared on
    these (BFGS reaches the optimum to about 0.01 in the log-likelihood, far below the
    rule's 2 in AIC, in a tenth of Nelder-Mead's time on the trials' likelihood); the
    chosen form is then polished by the full :func:`calibration.likelihood.mle`."""
    best = (np.asarray(starts[0], float), math.inf)
    for x0 in starts:
        with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            r = optimize.minimize(nll, np.asarray(x0, float), method="BFGS",
                                  options={"maxiter": 2000})
        if r.fun < best[1]:
            best = (r.x, float(r.fun))
    return best


def _pinned(nll, x: np.ndarray, i: int):
    """``nll`` of the parameters other than ``x[i]``, which stays at its value."""
    def sub(y):
        z = x.copy()
        z[np.arange(x.size) != i] = y
        return nll(z)
    return sub


def _fit_bounded(names, nll, starts) -> tuple[np.ndarray, float, int | None]:
    """(theta, nll, pinned) of :func:`_bfgs` with the local weight w kept in [0, 1] (its
    law's range, blocking.local_weight): a w fitted outside is refitted pinned at the
    nearer end (``pinned`` its index, else None)."""
    th, f = _bfgs(nll, starts)
    if "local_weight" not in names:
        return th, f, None
    i = names.index("local_weight")
    if 0.0 <= th[i] <= 1.0:
        return th, f, None
    x = th.copy()
    x[i] = min(max(x[i], 0.0), 1.0)
    y, f = _bfgs(_pinned(nll, x, i), [np.delete(x, i)])
    x[np.arange(x.size) != i] = y
    return x, f, i


def _polish(names, nll, th: np.ndarray, pinned: int | None):
    """The chosen form's fit polished by :func:`calibration.likelihood.mle`, with its
    covariance (a pinned local weight: its row and column nan)."""
    if pinned is None:
        return mle(nll, th)
    y, _, f = mle(_pinned(nll, th, pinned), np.delete(th, pinned))
    x = th.copy()
    x[np.arange(x.size) != pinned] = y
    return x, hessian_cov(nll, x, fixed=pinned), f


def _identified(names, th) -> bool:
    """Whether a fitted form is a law the trials identify: not a pressure law fitted
    as a step (an exponent beyond STEP_EXPONENT, the law's cap; as the sequential path's
    rule)."""
    return not ("log_n" in names and math.exp(th[names.index("log_n")]) > STEP_EXPONENT)


def _choose_identified(table: pd.DataFrame, fitted: dict, c, bp):
    """(row, form, fit) by the rule among the identified forms, polished with its
    covariance; a form whose information matrix is singular there is not identified
    either (marked in the table) and the rule is applied again without it (the fewest
    parameters kept if none is left)."""
    while True:
        ok = table[table["identified"]]
        i = choose_form(ok) if len(ok) else int(table["k"].idxmin())
        form = {t: bool(table.loc[i, t]) for t in TERMS}
        names, probs, nll, _ = _model(c, bp, form)
        _, th, pinned, _ = fitted[tuple(form[t] for t in TERMS)]
        x, cov, f = _polish(names, nll, th, pinned)
        if cov is not None or not len(ok):
            return i, form, (names, x, cov, f, probs)
        table.loc[i, "identified"] = False


def fit_forms(res, c: SimpleNamespace, bp, progress: bool = False) -> tuple[dict, bool | None]:
    """Fit every form of :func:`blocking_forms` (in order of their parts, each also
    started from the best fit of a form with one part fewer) and choose by the rule
    (:func:`calibration.fits.release.choose_form`). Returns ``({pressure: fit},
    pressure)`` of the chosen form as the sequential path does (fit = names, theta,
    cov, nll, probs), or ``({}, None)`` without blocks; the table of forms in
    ``res.data["blocking_forms"]``, the chosen row in ``res.data["blocking_form"]``,
    and ``friction_local``/``local_weight`` in ``res.data`` as the parameters take
    them."""
    if not (c.use_s or c.use_h):
        return {}, None
    forms = sorted(blocking_forms(c), key=lambda f: sum(f.values()))
    fitted: dict = {}
    rows = []
    for form in forms:
        key = tuple(form[t] for t in TERMS)
        names, probs, nll, x0 = _model(c, bp, form)
        parents = [(t, tuple(False if u == t else form[u] for u in TERMS))
                   for t in TERMS if form[t]]
        parents = [(t, fitted[p]) for t, p in parents if p in fitted]
        # from the best fit with one part fewer (the likelihood's valleys: also the
        # second best)
        parents.sort(key=lambda tp: tp[1][3])
        starts = [x0] if not parents else []
        for t, (pn, px, _, _) in parents[:2]:
            starts += _starts(names, x0, (pn, px), t)
        th, f, pinned = _fit_bounded(names, nll, starts)
        fitted[key] = (names, th, pinned, f)
        k = len(names)
        aic = 2.0 * k + 2.0 * f if math.isfinite(f) and f < 1e299 else math.inf
        rows.append({**form, "k": k, "nll": f, "aic": aic})
        if progress:
            print(f"\rblocking forms: {len(rows)}/{len(forms)} fitted", end="",
                  file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    table = pd.DataFrame(rows)
    table["identified"] = [_identified(*fitted[tuple(bool(r[t]) for t in TERMS)][:2])
                           for _, r in table.iterrows()]
    i, form, best = _choose_identified(table, fitted, c, bp)
    res.data["blocking_forms"] = table
    res.data["blocking_form"] = int(i)
    on = [t for t in TERMS if form[t]] or ["none"]
    res.add_note(f"the blocking law's form by AIC ({len(table)} forms fitted on the same "
                 f"trials; the lowest, fewest parameters within 2): {' + '.join(on)} "
                 f"(k = {int(table.loc[i, 'k'])}, AIC {table.loc[i, 'aic']:.1f}; the lowest "
                 f"{table['aic'].min():.1f})"
                 + (f"; {int((~table['identified']).sum())} form(s) not identified (a "
                    "pressure step, or a singular information matrix), not chosen"
                    if not table["identified"].all() else "") + ".")
    if form["local"]:
        names, x = best[0], best[1]
        pinned = fitted[tuple(form[t] for t in TERMS)][2]
        w = float(x[names.index("local_weight")])
        res.data["friction_local"] = w > 0.0
        res.data["local_weight"] = w
        if pinned is not None:
            res.add_note(f"the local weight ran to its bound: fitted at w = {w:g} "
                         f"({'the local share' if w == 1 else 'the fill x_hf'}), the "
                         f"others refitted there.")
    else:
        res.data["friction_local"] = False
    return {form["pressure"]: best}, form["pressure"]
