"""The flow rate's fits: the Beverloo law on the clean passing intervals, with the
hidden-stop correction of a mass curve (:func:`fit_beverloo`, :func:`hidden_stop_time`),
the opening transient (:func:`fit_opening`) and the emptying's slowdown of the last
grains (:func:`fit_emptying`). Part of :mod:`calibration.fits`."""

from __future__ import annotations

import dataclasses
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pandas as pd
from scipy import optimize, stats

from clogmodel.laws import beverloo_rate, emptying_factor, opening_factor
from clogmodel.params import Params
from clogmodel.physics import emptying_factors, mean_passing_time, mixture_friction, \
    orifice_pressure
from clogmodel.record import Record

from ..data import end_height, passing_intervals
from .common import Estimate, FitResult, LEVEL, Z, _base, _log_ci, _unidentified


# ------------------------------------------------------------------------ flow rate
MIN_CHUNK = 50        # clean passing intervals per flow-rate point, at least
POINTS_PER_RECORD = 8  # adaptive chunking aims at this many points per record
HIDDEN_STOP_RUNS = 24  # model runs behind the hidden-stop correction of a mass curve


def hides_short_stops(record: Record) -> bool:
    """True for a record whose clogs shorter than its stop threshold are unknown (a
    converted mass curve, :func:`calibration.data.experiment_record`): its passing
    intervals still hold those short stops."""
    return record.meta.get("engine") == "experiment" or record.meta.get("clogs_from") == "stops"


def hidden_stop_time(record: Record, base: Params | None = None, *, runs: int = HIDDEN_STOP_RUNS,
                     seed: int = 0, bins: int = 8) -> dict:
    """Mean time [s] per passing interval spent in stops shorter than the record's
    stop threshold (``min_clog_duration``) [s], against the fill height [m], from
    ``runs`` runs of the reduced model (the ``clogmodel`` engine of the registry) on
    the record's scene with ``base``'s blocking and release laws (seeds
    ``derive_seeds(seed, runs)``). A mass curve cannot tell such a stop from a slow
    passage, so its mean interval is m/W plus this time. Returns {"edges" [m],
    "extra" [s], "se" [s] per height bin (nan where no run reached it), "runs"}."""
    from clogmodel.engines import engine
    from clogmodel.physics import fill_height
    from clogmodel.seeds import derive_seeds
    base = _base(base)
    simulate = engine("clogmodel").simulate
    thr = float(record.meta.get("min_clog_duration", base.analysis.stop_threshold))
    scene = record.scene
    h_top = float(fill_height(scene, np.array([scene.grains]))[0])
    edges = np.linspace(0.0, h_top * (1 + 1e-9) + 1e-12, bins + 1)
    per = np.full((runs, bins), np.nan)
    for i, s in enumerate(derive_seeds(seed, runs)):
        r = simulate(scene, base, seed=int(s))
        n = len(r.exits)
        if n < 2:
            continue
        dt = np.diff(r.exits["t"].to_numpy(float))
        extra = np.zeros(n - 1)
        c = r.clogs
        short = (c["duration"] < thr).to_numpy()
        j = c["n_out"].to_numpy(np.int64)[short] - 1   # interval j ends at exit j + 1
        d = c["duration"].to_numpy(float)[short]
        ok = (j >= 0) & (j < n - 1)
        np.add.at(extra, j[ok], d[ok])
        keep = dt < thr                                  # the mass curve's own rule
        h = fill_height(scene, (scene.grains - np.arange(1, n)).astype(float))
        b = np.clip(np.searchsorted(edges, h, side="right") - 1, 0, bins - 1)
        cnt = np.bincount(b[keep], minlength=bins)
        tot = np.bincount(b[keep], weights=extra[keep], minlength=bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            per[i] = np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)
    good = np.isfinite(per)
    ng = good.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.where(ng > 0, np.nanmean(np.where(good, per, np.nan), 0), np.nan)
        sd = np.where(ng > 1, np.nanstd(np.where(good, per, np.nan), 0, ddof=1), np.nan)
    return {"edges": edges, "extra": mean, "se": sd / np.sqrt(np.maximum(ng, 1)),
            "runs": runs, "threshold": thr}


def _chunks(n: int, chunk: int, min_chunk: int = MIN_CHUNK) -> list[tuple[int, int]]:
    """Adaptive chunking of n consecutive intervals: about POINTS_PER_RECORD chunks of
    equal length, each between min_chunk and chunk intervals; none when n < min_chunk."""
    if n < min_chunk:
        return []
    size = int(min(max(n // POINTS_PER_RECORD, min_chunk), max(chunk, min_chunk)))
    k = max(n // size, 1)
    cuts = np.linspace(0, n, k + 1).round().astype(int)
    return list(zip(cuts[:-1], cuts[1:]))


def _crowded(iv, fp) -> np.ndarray:
    """Which passing intervals the model would slow by crowding: more than
    crowding_threshold hard grains near the orifice, at least crowding_min_height [m]
    of fill."""
    return (iv.near > fp.crowding_threshold) & (iv.height >= fp.crowding_min_height)


def _record_flow(fp, record: Record):
    """``fp`` with the emptying measured from the record's own end
    (:func:`calibration.data.end_height`), as the model runs when compared with it."""
    end = end_height(record)
    if fp is None or not fp.emptying_boost or end == fp.emptying_end:
        return fp
    return dataclasses.replace(fp, emptying_end=end)


def _without_emptying(iv, fp, record: Record):
    """The intervals as a full bed would pass them: each time divided by the emptying
    factor of ``fp`` at its fill height, measured from the record's end (the model
    multiplies the law's time by it); ``iv`` itself when the emptying is off (or fp is
    None)."""
    slow = None if fp is None else emptying_factors(_record_flow(fp, record), iv.height)
    if slow is None:
        return iv
    return type(iv)(iv.dt / slow, iv.mass, iv.pressure, iv.height, iv.near)


def _flow_points(records, chunk: int, fp=None, hidden: dict | None = None, pp=None):
    """Flow-rate points from chunks of clean passing intervals (:func:`_chunks`). W is
    the chunk's mass over its time (a ratio estimator); its se comes from the spread
    of the record's intervals about the record's rate (the same for every chunk of a
    record of its length, so that the weights do not follow the noise). With
    ``fp.crowding``, the crowded intervals (more than crowding_threshold hard grains
    near the orifice above crowding_min_height) count with their time times (1 -
    crowding_slowdown): the model applies crowding on top of the fitted law, so the law
    is fitted to the uncrowded flow, of every passage. ``hidden`` ({record index:
    :func:`hidden_stop_time`}) removes the stops a mass curve cannot see from its
    intervals' time (their se added in quadrature). ``pp`` (PressureParams): each
    interval's pressure [Pa] is the law's at its fill height, as the model applies it,
    instead of the record's measured one. The emptying (``fp.emptying_boost``) is
    taken out of the intervals' times as the crowding is (:func:`_without_emptying`)."""
    rows = []
    for i, r in enumerate(records):
        iv = passing_intervals(r)
        if fp is not None and fp.crowding:
            # the crowded intervals as the uncrowded flow would pass them (the model
            # multiplies their time by 1/(1 - crowding_slowdown)); left out, they would
            # leave a mixture's fit only its moments with few hard grains near
            dt = np.where(_crowded(iv, fp), iv.dt * (1.0 - fp.crowding_slowdown), iv.dt)
            iv = type(iv)(dt, iv.mass, iv.pressure, iv.height, iv.near)
        iv = _without_emptying(iv, fp, r)
        sc = r.scene
        if pp is not None:
            iv = type(iv)(iv.dt, iv.mass, orifice_pressure(sc, pp, iv.height), iv.height,
                          iv.near)
        hs = (hidden or {}).get(i)
        N = iv.dt.size
        if N < MIN_CHUNK:
            continue
        ex = np.zeros(N)
        se_ex = np.zeros(N)
        if hs is not None:
            e = hs["edges"]
            j = np.clip(np.searchsorted(e, iv.height, side="right") - 1, 0, e.size - 2)
            ex, se_ex = np.nan_to_num(hs["extra"][j]), np.nan_to_num(hs["se"][j])
        # the spread of the record's intervals about its own rate gives every chunk's
        # se: a se from the chunk's own intervals would weight the chunks that happen
        # to be fast (fewer slow passages or hidden stops) more, biasing W high
        T_all = float(iv.dt.sum() - ex.sum())
        if T_all <= 0:
            continue
        W_rec = float(iv.mass.sum()) / T_all
        resid = iv.mass - W_rec * (iv.dt - ex)
        s_rec = math.sqrt(float(resid @ resid) / (N - 1))
        mean_dt = T_all / N
        for a, b in _chunks(N, chunk):
            n = b - a
            T = float(iv.dt[a:b].sum() - ex[a:b].sum())
            if T <= 0:
                continue
            W = float(iv.mass[a:b].sum()) / T
            se = s_rec / (math.sqrt(n) * mean_dt)
            se_T = float(se_ex[a:b].mean()) * n    # the bins' MC errors are not independent
            se = math.hypot(se, W * se_T / (n * mean_dt))
            rows.append((i, sc.silo.orifice, sc.diameter, sc.x_hf, sc.areal_density,
                         sc.silo.gravity, float(iv.pressure[a:b].mean()),
                         float(iv.height[a:b].mean()), W, se, n, W_rec,
                         mixture_friction(sc), sc.silo.width))
    return pd.DataFrame(rows, columns=["record", "D", "d", "x_hf", "areal", "g", "P", "h",
                                       "W", "se", "grains", "W_rec", "xmu", "cell"])


def _beverloo_hidden(records: list[Record], base, seed: int, res: FitResult) -> dict:
    """{record index: hidden_stop_time} for the converted mass curves, with a note on
    the mean hidden-stop time per interval [ms] taken out."""
    hidden = {}
    for i, r in enumerate(records):
        if hides_short_stops(r):
            hidden[i] = hidden_stop_time(r, base, seed=seed + i)
    if hidden:
        ex = np.concatenate([np.atleast_1d(h["extra"]) for h in hidden.values()])
        res.data["hidden_stops"] = hidden
        res.add_note(f"{len(hidden)} mass curve(s): stops shorter than the threshold are "
                     "hidden in their passing intervals; their mean time per interval "
                     f"({1e3 * float(np.nanmean(ex)):.3g} ms, {HIDDEN_STOP_RUNS} model runs at "
                     "the base blocking and release laws) is taken out before the fit.")
    return hidden


LINEAR_FLOW = ("friction_slowdown", "width_gain")   # fitted on their natural scale


def _beverloo_model(pts: pd.DataFrame, fp, fit_W: bool = False) -> SimpleNamespace:
    """The Beverloo law W [kg/s] on the points as a function of the log parameters,
    which of k, G and the hard suppression the data identify, the bounds and the start
    point; with ``fit_W`` the width term's b (flow.width_gain) fitted where the points
    hold two cell widths at least (else the base's b applies, as it does off)."""
    D, d, x, A, g, P = (pts[c].to_numpy(float) for c in ("D", "d", "x_hf", "areal", "g", "P"))
    cell = pts["cell"].to_numpy(float) if "cell" in pts else np.full(D.size, fp.reference_width)
    fit_W = bool(fit_W and np.unique(np.round(cell, 9)).size >= 2)
    wall = fp.reference_width / cell - 1.0   # the width factor's term, per point
    supp = np.exp(-x / fp.hard_suppression) / fp.softness_pressure
    rhos = np.unique(np.round(D / d, 6))
    fit_k = rhos.size >= 2
    # the gain is identifiable only where it moves W: a relative change of at least
    # 10 % across the data at the base gain (hard grains suppress it)
    fit_G = fp.softness_gain * float(np.ptp(P * supp)) > 0.10 or (
        fp.softness_gain == 0 and float(np.ptp(P * supp * fp.softness_pressure)) > 50.0)
    # how hard grains suppress the gain: needs the gain at two compositions at least,
    # one of them a mixture with a pressure span
    xs = np.unique(np.round(x, 9))
    fit_S = fit_G and xs.size >= 2 and float(np.ptp(P[x > 0])) > 50.0 if (x > 0).any() \
        else False
    # the soft-hard friction's slowdown: needs two mixtures of x_hf mu at least
    xmu = pts["xmu"].to_numpy(float) if "xmu" in pts else np.zeros(D.size)
    fit_F = np.unique(np.round(xmu[xmu > 0], 9)).size >= 2
    # the shape of the gain, (1 + G P/P0)^a: needs the gain and a pressure span of a
    # few times P0 over which a curvature shows (a = 1 is the linear law)
    fit_a = fit_G and float(np.ptp(P)) > 1.5 * fp.softness_pressure and len(pts) >= 20
    names = ["beverloo_c"] + (["beverloo_k"] if fit_k else []) + \
        (["softness_gain"] if fit_G else []) + (["hard_suppression"] if fit_S else []) + \
        (["softness_exponent"] if fit_a else []) + (["friction_slowdown"] if fit_F else []) + \
        (["width_gain"] if fit_W else [])

    def model_nat(_, *th):
        kw = dict(zip(names, th))
        C = kw["beverloo_c"]
        k = kw.get("beverloo_k", fp.beverloo_k)
        G = kw.get("softness_gain", fp.softness_gain)
        s = np.exp(-x / kw["hard_suppression"]) / fp.softness_pressure if fit_S else supp
        a = kw.get("softness_exponent", fp.softness_exponent)
        F = kw.get("friction_slowdown", fp.friction_slowdown)
        b = kw.get("width_gain", fp.width_gain)
        return beverloo_rate(C * (1 + G * s * P) ** a * np.exp(-F * xmu) * (1 + b * wall),
                             A, g, D, k * d)

    def model(_, *lth):
        # every parameter on the log scale but the slowdown, which may take either sign
        th = [v if nm in LINEAR_FLOW else math.exp(v) for nm, v in zip(names, lth)]
        with np.errstate(over="ignore"):
            return model_nat(_, *th)

    p0 = [fp.beverloo_c] + ([fp.beverloo_k] if fit_k else []) + \
        ([max(fp.softness_gain, 0.1)] if fit_G else []) + \
        ([max(fp.hard_suppression, 0.05)] if fit_S else [])
    kmax = float((D / d).min()) - 1e-6
    # a suppression length past 10 (x_hf / 10 < 1 %) is no suppression at all
    lo = [-np.inf] * (1 + fit_k + fit_G + fit_S)
    hi = [np.inf] + ([math.log(kmax)] if fit_k else []) + ([np.inf] if fit_G else []) + \
        ([math.log(10.0)] if fit_S else [])
    lp0 = [min(max(math.log(max(v, 1e-6)), l + 1e-6), h - 1e-6) for v, l, h in zip(p0, lo, hi)]
    if fit_a:       # at most 3 (a steeper rise than P^3 is no soft-grain law)
        lo, hi, lp0 = lo + [-np.inf], hi + [math.log(3.0)], lp0 + [
            min(math.log(fp.softness_exponent), math.log(3.0) - 1e-6)]
    if fit_F:
        lo, hi, lp0 = lo + [-np.inf], hi + [np.inf], lp0 + [fp.friction_slowdown]
    if fit_W:       # the factor stays positive at every width of the points
        lo_b = max(-1.0 / float(wall.max()), -1e3) if wall.max() > 0 else -1e3
        hi_b = min(-1.0 / float(wall.min()), 1e3) if wall.min() < 0 else 1e3
        lo, hi, lp0 = lo + [0.999 * lo_b], hi + [0.999 * hi_b], lp0 + [
            min(max(fp.width_gain, 0.999 * lo_b), 0.999 * hi_b)]
    return SimpleNamespace(names=names, model=model, fit_k=fit_k, fit_G=fit_G, fit_S=fit_S,
                           fit_a=fit_a, fit_F=fit_F, fit_W=fit_W, lo=lo, hi=hi, lp0=lp0)


def _beverloo_estimates(res: FitResult, names, th, cov, hi, tq: float, n: int) -> None:
    """C, k, G [-] from the log-scale fit: t intervals transformed back, 0 where the
    fit ran to zero; sets the [flow] parameters."""
    for i, nm in enumerate(names):
        s = float(math.sqrt(cov[i, i])) if np.isfinite(cov[i, i]) else math.nan
        if nm in LINEAR_FLOW:       # a natural-scale parameter: a plain t interval
            v = float(th[i])
            res.estimates[nm] = Estimate(v, s, (v - tq * s, v + tq * s), n, "",
                                         "t interval; C x exp(-friction_slowdown x_hf "
                                         "mu_hyd-hf)" if nm == "friction_slowdown" else
                                         "t interval; C x (1 + width_gain (reference_width"
                                         " / W - 1)), W the cell's width")
            res.params[("flow", nm)] = v
            continue
        at_bound = th[i] >= hi[i] - 1e-6 or th[i] < -20
        with np.errstate(over="ignore"):
            v = float(np.exp(th[i]))
            ci = (float(np.exp(th[i] - tq * s)), float(np.exp(th[i] + tq * s))) \
                if math.isfinite(tq * s) else (math.nan, math.nan)
        if th[i] < -20:    # the log-scale fit ran to zero: the data show no such term
            res.estimates[nm] = Estimate(0.0, math.nan, (0.0, math.nan), n, "",
                                         "at its lower bound 0: not resolved from zero "
                                         "(0 written)")
            res.params[("flow", nm)] = 0.0
            continue
        res.estimates[nm] = Estimate(v, v * s, ci, n, "",
                                     "at its bound" if at_bound else
                                     "log-scale t interval")
        res.params[("flow", nm)] = v


def _beverloo_notes(res: FitResult, fp, fit_k: bool, fit_G: bool, chi2: float,
                    fit_S: bool = False) -> None:
    """Notes on what was kept at the base values and on a poor reduced chi^2."""
    if not fit_k:
        res.add_note(f"one D/d: k kept at {fp.beverloo_k:g}, C is conditional on it.")
    if not fit_G:
        res.add_note("no pressure span where the soft gain acts (hard grains suppress it): "
                     "softness_gain kept.")
    elif fit_S:
        res.add_note(f"softness_gain per softness_pressure {fp.softness_pressure:g} Pa; "
                     "hard_suppression fitted from the compositions.")
    else:
        res.add_note(f"softness_gain assumes the base hard_suppression "
                     f"{fp.hard_suppression:g} and softness_pressure {fp.softness_pressure:g} Pa.")
    if chi2 > 2:
        res.add_note(f"reduced chi^2 = {chi2:.2g}: the law misses structure (e.g. crowding "
                     "by hard grains); intervals are scaled by it.")


def _flow_loglik(W: np.ndarray, pred: np.ndarray, rel: np.ndarray) -> float:
    """The flow fit's log-likelihood: each point normal about the law's ``pred`` with
    sd s rel pred (a chunk's relative se ``rel`` times the law's rate, as the
    re-weighted fit weighs it), the scale s at its maximum (the mean squared relative
    residual); what the width forms are compared on (:func:`fit_width`)."""
    sd = rel * pred
    if not np.all(sd > 0):
        return -math.inf
    s2 = float(np.mean(((W - pred) / sd) ** 2))
    n = W.size
    return -0.5 * n * (math.log(2 * math.pi * s2) + 1.0) - float(np.sum(np.log(sd)))


def fit_beverloo(records: list[Record], base: Params | None = None,
                 chunk: int = 500, seed: int = 0, law_pressure: bool = False,
                 width: bool = False) -> FitResult:
    """Beverloo C, k and the soft-grain pressure gain from the flow rates.

    The flow rate W [kg/s] is measured in chunks of consecutive clean passing
    intervals (no clog inside): about POINTS_PER_RECORD chunks per record, each of
    MIN_CHUNK (50) to ``chunk`` intervals, so that short records (the DEM's) still give
    points; a record with fewer than MIN_CHUNK clean intervals gives none (said). The
    points are fitted by weighted nonlinear least squares (scipy curve_fit, each
    point's se from the spread of its intervals, the covariance scaled by the
    residuals) to W = C (1 + G exp(-x_hf/hard_suppression) P/softness_pressure) rho0
    phi gap sqrt(g) (D - k d)^1.5, with softness_pressure [Pa] from the base, and
    hard_suppression [-] from it too unless the points hold two compositions, a mixture
    among them with a pressure span (then fitted, at most 10: beyond, hard grains
    suppress nothing); the gain's shape, W ~ (1 + G P/P0)^a, where the pressures span
    more than 2 P0 (a at most 3), and the soft-hard friction's slowdown exp(-f x_hf mu)
    where the points hold two mixtures of x_hf mu (f on its natural scale, a t
    interval). C, k, G, a and hard_suppression are positive constants: they are fitted as logarithms
    and their intervals (Student t on the log scale) transformed back, so they never
    cross zero. k needs two orifices at least, G a pressure span. With crowding on in
    the base, crowded intervals are left out (see :func:`_flow_points`).

    A converted mass curve (:func:`hides_short_stops`) hides the stops shorter than
    its threshold inside its intervals, which would bias C low; their mean time per
    interval is taken out, from model runs at the base's blocking and release laws
    (:func:`hidden_stop_time`, seeds from ``seed``), and the note says so.

    ``law_pressure``: the gain is fitted on the base pressure law's P(h) [Pa] at each
    interval's fill height, the pressure the model applies, rather than on the record's
    measured pressure (:func:`calibrate` does so with the fitted law: where the law
    misses the measured P(h), as a Janssen law misses a DEM's bottom 15 cm by 50-100
    Pa, the flow law fitted on the measured P would then be applied at another P, and
    W(h) would follow the law's error).

    ``width``: the cell's width term b (flow.width_gain, C (1 + b (W_ref/W - 1)))
    fitted where the records hold two widths; off, the base's b applies. The fit's
    log-likelihood (:func:`_flow_loglik`) is in ``data["loglik"]``."""
    fp = _base(base).flow
    res = FitResult("beverloo")
    hidden = _beverloo_hidden(records, base, seed, res)
    pts = _flow_points(records, chunk, fp, hidden, _base(base).pressure if law_pressure
                       else None)
    starved = [i for i, r in enumerate(records) if i not in set(pts["record"])]
    if starved:
        res.add_note(f"{len(starved)} record(s) with fewer than {MIN_CHUNK} clean passing "
                     "intervals give no flow-rate point.")
    res.n = len(pts)
    res.data["points"] = pts
    if len(pts) < 2:
        res.add_note("fewer than 2 flow-rate points: Beverloo not fitted.")
        res.estimates["beverloo_c"] = _unidentified(len(pts), "", "no flow data")
        return res
    bm = _beverloo_model(pts, fp, fit_W=width)
    model = bm.model
    W, se = pts["W"].to_numpy(float), pts["se"].to_numpy(float)
    se = np.where(se > 0, se, max(float(np.median(se[se > 0])) if np.any(se > 0) else 1e-9,
                                  1e-12))
    # a chunk's se scales with its own rate (se/W = cv of its intervals / sqrt n): the
    # record's relative se times the law's W at the chunk, re-weighted from the fit
    # (iteratively re-weighted least squares; the chunk's own W would weight the slow
    # chunks up and bias W low). A record whose rate falls fourfold as it empties has
    # its slow end, where the discharge spends its time, weighted as its fast one.
    rel = se / pts["W_rec"].to_numpy(float)
    th, cov, sigma = None, None, se
    for _ in range(4):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                th, cov = optimize.curve_fit(model, np.zeros(len(W)), W,
                                             p0=bm.lp0 if th is None else th, sigma=sigma,
                                             absolute_sigma=False, bounds=(bm.lo, bm.hi),
                                             method="trf", max_nfev=20000)
        except (RuntimeError, ValueError) as ex:
            res.add_note(f"Beverloo fit failed: {ex}")
            res.estimates["beverloo_c"] = _unidentified(len(pts), "", "fit failed")
            return res
        pred = model(None, *th)
        sigma = np.where(pred > 0, rel * pred, se)
    se = sigma
    dof = len(W) - len(th)
    tq = float(stats.t.ppf(0.5 + LEVEL / 2, dof)) if dof > 0 else math.nan
    _beverloo_estimates(res, bm.names, th, cov, bm.hi, tq, len(W))
    res.data["model"] = model
    res.data["theta"] = th
    chi2 = float(np.sum(((W - model(None, *th)) / se) ** 2) / max(dof, 1))
    res.data["reduced_chi2"] = chi2
    res.data["loglik"] = _flow_loglik(W, model(None, *th), rel)
    res.data["k"] = len(th)
    _beverloo_notes(res, fp, bm.fit_k, bm.fit_G, chi2, bm.fit_S)
    return res


# ------------------------------------------------------------------------ opening
OPEN_WINDOW = 150         # grains out: the opening transient is fitted on the first ones
OPEN_STEADY = (150, 500)  # grains out: each record's own steady level, against the law
OPEN_OUTLIER = 10.0       # an interval this many times the law's is a short stop, not flow


def _opening_rows(records: list[Record], fp, pp) -> tuple[np.ndarray, np.ndarray]:
    """(n, ratio): for every clean passing interval of the first OPEN_WINDOW grains out
    of each record, the grains out before it and its time over the fitted law's mean
    passing time at its fill height [-] (crowded intervals by the crowding law too),
    divided by the record's own ratio over OPEN_STEADY grains out, so that what the
    law misses in a record's level does not read as a transient. Intervals over
    OPEN_OUTLIER times the law's (the DEM's short stops) are left out."""
    ns, rs = [], []
    for r in records:
        sc = r.scene
        if not sc.height_per_grain > 0:
            continue
        iv, law = _law_intervals(r, fp, pp)
        if iv.dt.size < OPEN_STEADY[1] // 2:
            continue
        n = r.n_grains - np.round(iv.height / sc.height_per_grain).astype(np.int64)
        slow = emptying_factors(_record_flow(fp, r), iv.height)
        if slow is not None:
            law = law * slow
        ok = np.isfinite(law) & (law > 0)
        ratio = np.where(ok, iv.dt / np.where(ok, law, 1.0), np.nan)
        ok &= ratio < OPEN_OUTLIER
        st = ok & (n >= OPEN_STEADY[0]) & (n < OPEN_STEADY[1])
        if st.sum() < 50:
            continue
        level = float(iv.dt[st].sum() / law[st].sum())
        w = ok & (n >= 1) & (n < OPEN_WINDOW)
        ns.append(n[w])
        rs.append(ratio[w] / level)
    if not ns:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(ns).astype(float), np.concatenate(rs)


def _opening_curve(n, la, ln0):
    """The opening's factor (:func:`clogmodel.laws.opening_factor`) [-] at grains out n,
    on the log scale of its parameters: A = e^la, n0 = e^ln0."""
    return opening_factor(n, math.exp(la), math.exp(ln0))


def _opening_lsq(n: np.ndarray, y: np.ndarray):
    """(theta, cov, rss) of the least-squares fit of :func:`_opening_curve` to the
    ratios ``y`` at grains out ``n`` from two starts of n0 (a scale), or None."""
    best = None
    for ln0 in (math.log(5.0), math.log(30.0)):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                th, cov = optimize.curve_fit(_opening_curve, n, y, p0=[math.log(0.2), ln0],
                                             bounds=([-12, math.log(0.5)], [math.log(100),
                                                     math.log(OPEN_WINDOW)]), method="trf")
        except (RuntimeError, ValueError):
            continue
        rss = float(np.sum((y - _opening_curve(n, *th)) ** 2))
        if best is None or rss < best[2]:
            best = (th, cov, rss)
    return best


def fit_opening(records: list[Record], base: Params | None = None) -> FitResult:
    """The opening transient: the n-th grain out passes in the law's time divided by
    1 + opening_boost exp(-n/opening_grains) (flow.opening_boost A [-],
    flow.opening_grains n0 [-]).

    Least squares of each early interval's time over the law's (``base``: the fitted
    flow, crowding and pressure laws; :func:`_opening_rows`) on 1/(1 + A e^{-n/n0}),
    A and n0 on the log scale; kept only if an F test against no transient (A = 0)
    rejects it at 5 %, else opening_boost = 0 is written. Fitted on the opening only:
    a restart after a clog is not one (its arch leaves a loosened bed above it)."""
    fp, pp = _base(base).flow, _base(base).pressure
    res = FitResult("opening")
    n, y = _opening_rows(records, fp, pp)
    res.n = int(n.size)
    if n.size < 30:
        res.add_note(f"{n.size} early passing intervals: opening transient not fitted.")
        return res
    best = _opening_lsq(n, y)
    if best is None:
        res.add_note("opening transient: fit failed; not fitted.")
        return res
    th, cov, rss = best
    dof = n.size - 2
    # the F test of the two-parameter factor against none (the factor 1)
    pval = _quasi_f(float(np.sum((y - 1.0) ** 2)), rss, 2, dof)
    res.data.update(n=n, ratio=y, theta=th, pval=pval)
    if not pval < 0.05:
        res.add_note(f"no significant opening transient (F test p = {pval:.2g}): "
                     "opening_boost = 0.")
        res.params[("flow", "opening_boost")] = 0.0
        return res
    tq = float(stats.t.ppf(0.5 + LEVEL / 2, dof))
    for i, (key, note) in enumerate((("opening_boost", f"F test against none p = "
                                      f"{pval:.2g}; log-scale t interval"),
                                     ("opening_grains", "e-folding in grains out"))):
        v, sv = float(th[i]), float(math.sqrt(cov[i, i]))
        res.estimates[key] = Estimate(math.exp(v), math.exp(v) * sv,
                                      (math.exp(v - tq * sv), math.exp(v + tq * sv)),
                                      int(n.size), "", note)
        res.params[("flow", key)] = math.exp(v)
    return res


# ----------------------------------------------------------------------- emptying
EMPTY_WINDOW = 150           # grains left: the emptying is fitted on the last ones
EMPTY_STEADY = (150, 500)    # grains left: each record's own level, against the law
EMPTY_BOOT = 200             # record-cluster bootstrap resamples of its interval


def _law_intervals(record: Record, fp, pp):
    """(iv, law): the record's clean passing intervals and the law's mean passing time
    [s] at each one's fill height (the base pressure law's P(h); crowded intervals by
    the crowding law), without the emptying factor."""
    iv = passing_intervals(record)
    sc = record.scene
    law = mean_passing_time(sc, fp, orifice_pressure(sc, pp, iv.height))
    if fp.crowding:
        law = np.where(_crowded(iv, fp), law / (1.0 - fp.crowding_slowdown), law)
    return iv, law


def _emptying_rows(records: list[Record], fp, pp) -> tuple[np.ndarray, np.ndarray,
                                                            np.ndarray]:
    """(h, ratio, record): for every clean passing interval with fewer than
    EMPTY_STEADY[1] grains left above the record's end, the fill height [m] before it
    above that end (:func:`calibration.data.end_height`: a DEM bed stalls, or is cut,
    with 2-60 grains left, and slows as it nears that end, not an empty bed), its time
    over the law's mean passing time there [-], and the record's index. Every interval
    is kept, the short stops too: the last grains' slowdown is what the factor stands
    for. A record with fewer than 50 intervals between EMPTY_WINDOW and EMPTY_STEADY[1]
    grains left (where it sets its own level, :func:`_emptying_levels`) or fewer than 10
    within EMPTY_WINDOW is left out."""
    hs, rs, ks = [], [], []
    for i, r in enumerate(records):
        sc = r.scene
        if not sc.height_per_grain > 0 or len(r.exits) < EMPTY_STEADY[1]:
            continue
        iv, law = _law_intervals(r, fp, pp)
        iv = type(iv)(iv.dt, iv.mass, iv.pressure,
                      np.maximum(iv.height - end_height(r), 0.0), iv.near)
        left = np.round(iv.height / sc.height_per_grain)
        ok = np.isfinite(law) & (law > 0)
        st = ok & (left >= EMPTY_STEADY[0]) & (left < EMPTY_STEADY[1])
        w = ok & (left < EMPTY_WINDOW)
        if st.sum() < 50 or w.sum() < 10:
            continue
        use = w | st
        hs.append(iv.height[use])
        rs.append(iv.dt[use] / law[use])
        ks.append(np.full(int(use.sum()), i))
    if not hs:
        z = np.zeros(0)
        return z, z, np.zeros(0, np.int64)
    return np.concatenate(hs), np.concatenate(rs), np.concatenate(ks)


def _emptying_levels(y: np.ndarray, f: np.ndarray, grp: np.ndarray) -> np.ndarray:
    """Each record's own level [-] at the factors f: the mean of its ratios y over f
    (the quasi-likelihood's profile of a level per record, grp its rows' indices 0..K-1),
    so that what the law misses in a record's level does not read as the emptying, nor
    the emptying's own tail, which still acts 150-500 grains above the end, as a level;
    at every row."""
    n = np.bincount(grp)
    return (np.bincount(grp, y / f) / np.maximum(n, 1))[grp]


EMPTY_TAIL = (0.3, 100.0)    # the tail's exponent a is fitted within these bounds


def _emptying_curve(h, theta):
    """The emptying's factor (:func:`clogmodel.laws.emptying_factor`) [-] at fill
    height h [m], on the log scale of its parameters theta = (log B, log h_e [m]) (the
    exponential) or (log B, log h_e, log a) (the power-law tail)."""
    a = math.exp(theta[2]) if len(theta) > 2 else math.inf
    return emptying_factor(h, math.exp(theta[0]), math.exp(theta[1]), a)


def _gamma_deviance(y: np.ndarray, mu: np.ndarray) -> float:
    """The gamma deviance 2 sum((y - mu)/mu - log(y/mu)) of positive ratios y about
    the means mu: the quasi-likelihood of times whose spread grows with their mean
    (log-normal passing times), whose minimum is where the score sum (y - mu)/mu^2
    dmu/dtheta vanishes."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d = 2.0 * np.sum((y - mu) / mu - np.log(y / mu))
    return float(d) if np.isfinite(d) else math.inf


def _emptying_bounds(hpg: float, tail: bool) -> list:
    """Bounds of theta (:func:`_emptying_curve`): B in [1e-3, 1e4], h_e from a fifth of
    the height a grain takes (hpg [m]) to the window's, a within EMPTY_TAIL."""
    b = [(math.log(1e-3), math.log(1e4)),
         (math.log(0.2 * hpg), math.log(EMPTY_WINDOW * hpg))]
    return b + [tuple(math.log(v) for v in EMPTY_TAIL)] if tail else b


def _emptying_lsq(h: np.ndarray, y: np.ndarray, grp: np.ndarray, hpg: float,
                  tail: bool = False, starts=None):
    """(theta, cov, deviance) of the quasi-likelihood fit of a level per record times
    :func:`_emptying_curve` to the ratios y at heights h [m] of the records' rows
    ``grp`` (indices 0..K-1; the levels profiled, :func:`_emptying_levels`), the gamma
    deviance minimised (an interval's spread grows with its mean), or None; cov from
    the expected information at the levels times the Pearson dispersion. ``tail``: with
    the power-law tail's exponent. Starts: ``starts`` (a list of theta), else B = 5 and
    h_e at 1, 3 and 20 grain heights (a at 1 and 3)."""
    bounds = _emptying_bounds(hpg, tail)
    if starts is None:
        starts = [[math.log(5.0), math.log(k * hpg)] + ([math.log(a)] if tail else [])
                  for k in (1.0, 3.0, 20.0) for a in ((1.0, 3.0) if tail else (0,))]

    def mean(t):
        f = _emptying_curve(h, t)
        return _emptying_levels(y, f, grp) * f

    best = None
    for t0 in starts:
        t0 = np.clip(np.asarray(t0, float)[:len(bounds)], [b[0] for b in bounds],
                     [b[1] for b in bounds])
        o = optimize.minimize(lambda t: _gamma_deviance(y, mean(t)), t0,
                              method="L-BFGS-B", bounds=bounds)
        if np.isfinite(o.fun) and (best is None or o.fun < best.fun):
            best = o
    if best is None:
        return None
    th = best.x
    f = _emptying_curve(h, th)
    lev = _emptying_levels(y, f, grp)
    mu = lev * f
    J = np.empty((h.size, th.size))
    for i in range(th.size):        # d mu / d theta by central differences, levels held
        e = np.zeros(th.size)
        e[i] = 1e-6
        J[:, i] = lev * (_emptying_curve(h, th + e) - _emptying_curve(h, th - e)) / 2e-6
    phi = float(np.sum(((y - mu) / mu) ** 2)) / max(h.size - th.size - grp.max() - 1, 1)
    try:
        cov = phi * np.linalg.inv((J / mu[:, None] ** 2).T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((th.size, th.size), math.nan)
    return th, cov, float(best.fun)


def _quasi_f(dev0: float, dev1: float, k: int, dof: int) -> float:
    """p of the quasi-likelihood F test of a fit with ``k`` more parameters (gamma
    deviance dev1, ``dof`` residual degrees of freedom) against the simpler one
    (dev0)."""
    F = (dev0 - dev1) / k / (dev1 / dof)
    return float(stats.f.sf(max(F, 0.0), k, dof))


EMPTY_FORMS = ("none", "exponential", "power")   # the emptying's forms, nested


def emptying_form(fr: FitResult) -> str:
    """The form an emptying fit kept: "none" (emptying_boost = 0 or not fitted),
    "exponential" (emptying_exponent = inf) or "power" (a power-law tail)."""
    if not fr.params.get(("flow", "emptying_boost")):
        return "none"
    a = float(fr.params.get(("flow", "emptying_exponent"), math.inf))
    return "exponential" if math.isinf(a) else "power"


def fit_emptying(records: list[Record], base: Params | None = None,
                 seed: int = 0, intervals: bool = True, form: str | None = None) -> FitResult:
    """The emptying: at fill height h [m] above the discharge's end a grain passes in
    the law's time times 1 + B (1 + h/(a h_e))^(-a) (flow.emptying_boost B [-],
    flow.emptying_height h_e [m], flow.emptying_exponent a [-], the exponential 1 + B
    e^{-h/h_e} at a = inf; the end: flow.emptying_end, a record's own).

    Quasi-likelihood (gamma deviance) fit of each late interval's time over the law's
    (``base``: the fitted flow, crowding and pressure laws; :func:`_emptying_rows`),
    B, h_e and a on the log scale. The exponential is kept only if a quasi-F test
    against no slowdown (B = 0) rejects none at 5 %, else emptying_boost = 0 is
    written; the power-law tail (a fitted in EMPTY_TAIL) only if its own F test against
    the exponential rejects the exponential at 5 %, a is inside its bounds and its 95 %
    interval stays below the upper one (:func:`_tail_fixed`), else a = inf. Each
    record's level over its last EMPTY_STEADY[1] grains is profiled out
    (:func:`_emptying_levels`). The intervals of one record's end share its heap, so
    the 95 % intervals are percentiles of a record-cluster bootstrap (EMPTY_BOOT
    resamples, seeded by ``seed``; with ``intervals`` False the fit's own log-scale
    Wald intervals, for point estimates only).

    ``form`` (one of EMPTY_FORMS) holds the form instead of deciding it: the tests
    above are reported, not applied (calibrate iterates the Beverloo law and the
    emptying with the form held, and decides it on the converged law)."""
    if form is not None and form not in EMPTY_FORMS:
        raise ValueError(f"emptying form {form!r}: one of {', '.join(EMPTY_FORMS)}")
    fp, pp = _base(base).flow, _base(base).pressure
    res = FitResult("emptying")
    h, y, rec = _emptying_rows(records, fp, pp)
    hpg = float(np.median([r.scene.height_per_grain for r in records
                           if r.scene.height_per_grain > 0] or [math.nan]))
    ids, grp = np.unique(rec, return_inverse=True)
    n_win = int(np.sum(h < EMPTY_WINDOW * hpg)) if h.size else 0
    res.n = n_win
    if n_win < 30:
        res.add_note(f"{n_win} late passing intervals: emptying not fitted.")
        return res
    best = _emptying_lsq(h, y, grp, hpg)
    if best is None:
        res.add_note("emptying: fit failed; not fitted.")
        return res
    dof = h.size - ids.size - 2
    pval = _quasi_f(_gamma_deviance(y, _emptying_levels(y, np.ones(h.size), grp)),
                    best[2], 2, dof)
    res.data.update(h=h, ratio=y / _emptying_levels(y, _emptying_curve(h, best[0]), grp),
                    theta=best[0], pval=pval)
    if form == "none" or (form is None and not pval < 0.05):
        res.add_note(f"no significant slowdown as the silo empties (F test p = {pval:.2g}): "
                     "emptying_boost = 0." if form is None else
                     f"no emptying (the form held; F test against none p = {pval:.2g}).")
        res.params[("flow", "emptying_boost")] = 0.0
        return res
    expo = best
    best, p_tail = (expo, math.nan) if form == "exponential" else \
        _emptying_tail(h, y, grp, hpg, best, res, keep=form == "power")
    th, cov, _ = best
    boot = _emptying_boot(h, y, grp, hpg, seed, th) if intervals else np.zeros((0, th.size))
    if form is None and th.size > 2 and not _tail_fixed(th, cov, boot):
        # the F test takes the intervals as independent; the tail is kept only where
        # its interval (the bootstrap's over the records' ends) stays off the bound
        res.add_note("the tail's 95 % interval reaches a = "
                     f"{EMPTY_TAIL[1]:g} (the data do not fix it): the exponential kept.")
        th, cov = expo[0], expo[1]
        boot = _emptying_boot(h, y, grp, hpg, seed, th) if intervals \
            else np.zeros((0, th.size))
    res.data["theta"] = th
    res.data["ratio"] = y / _emptying_levels(y, _emptying_curve(h, th), grp)
    keys = [("emptying_boost", "", f"F test against none p = {pval:.2g} (the intervals "
                                   "taken as independent: a record's end shares its "
                                   "heap, so p is optimistic)"),
            ("emptying_height", "m", "the fill height over which it first falls by e")]
    if th.size > 2:
        keys.append(("emptying_exponent", "", f"the tail's power; F test against the "
                                              f"exponential p = {p_tail:.2g}"))
    for i, (key, unit, note) in enumerate(keys):
        v = float(th[i])
        ci = (math.exp(float(np.quantile(boot[:, i], 0.5 - LEVEL / 2))),
              math.exp(float(np.quantile(boot[:, i], 0.5 + LEVEL / 2)))) if len(boot) \
            else _log_ci(v, float(math.sqrt(cov[i, i])))
        se = math.exp(v) * (float(np.std(boot[:, i], ddof=1)) if len(boot) > 1
                            else float(math.sqrt(cov[i, i])))
        res.estimates[key] = Estimate(math.exp(v), se, ci, n_win, unit,
                                      f"{note}; {ids.size} records' ends, "
                                      + ("record-cluster bootstrap interval" if len(boot)
                                         else "log-scale Wald interval"))
        res.params[("flow", key)] = math.exp(v)
    res.params.setdefault(("flow", "emptying_exponent"), math.inf)
    return res


def _emptying_tail(h, y, grp, hpg: float, expo: tuple, res: FitResult,
                   keep: bool = False) -> tuple:
    """The power-law tail against the exponential fit ``expo`` (theta, cov, deviance):
    (the kept fit, the F test's p); kept where the test rejects the exponential at 5 %
    and the fitted a lies inside EMPTY_TAIL (at a bound the data do not fix it), or
    wherever it fits with ``keep`` (the form held), with a note either way."""
    starts = [list(expo[0]) + [math.log(a)] for a in (1.0, 3.0, 10.0)]
    starts += [[math.log(5.0), math.log(k * hpg), math.log(a)]
               for k in (1.0, 3.0, 20.0) for a in (1.0, 3.0)]
    tail = _emptying_lsq(h, y, grp, hpg, tail=True, starts=starts)
    if tail is None:
        if keep:
            res.add_note("the power-law tail did not fit: the exponential kept.")
        return expo, math.nan
    p = _quasi_f(expo[2], tail[2], 1, h.size - grp.max() - 4)
    a = math.exp(float(tail[0][2]))
    inside = EMPTY_TAIL[0] * 1.001 < a < EMPTY_TAIL[1] / 1.001
    held, keep = keep, keep or (p < 0.05 and inside)
    res.data["tail"] = (a, p)
    res.add_note(f"the slowdown's tail: a = {a:.3g}, F test against the exponential p = "
                 f"{p:.2g}: " + ("the power-law tail held" if held else
                                 "the test keeps a power-law tail" if keep else
                                 "the exponential kept (emptying_exponent = inf)"
                                 + ("" if inside else "; a at its bound")) + ".")
    return (tail, p) if keep else (expo, p)


def _tail_fixed(theta, cov, boot) -> bool:
    """Whether the upper end of the tail exponent's 95 % interval (the bootstrap's
    percentile where ``boot`` has rows, else the log-scale Wald interval) lies below
    EMPTY_TAIL's bound."""
    if len(boot):
        hi = float(np.quantile(boot[:, 2], 0.5 + LEVEL / 2))
    else:
        hi = float(theta[2] + Z * math.sqrt(max(float(cov[2, 2]), 0.0)))
    return bool(np.isfinite(hi) and math.exp(hi) < EMPTY_TAIL[1] / 1.001)


def _emptying_boot(h, y, grp, hpg: float, seed: int, theta) -> np.ndarray:
    """Log-scale theta of EMPTY_BOOT fits (from ``theta``) to records drawn with
    replacement (their rows; ``grp`` the rows' record indices 0..K-1, a record drawn
    twice counted twice under one level), in the form of ``theta`` (the exponential or
    the tail's)."""
    rng = np.random.default_rng(seed)
    K = int(grp.max()) + 1
    rows_of = [np.nonzero(grp == k)[0] for k in range(K)]
    out = []
    for _ in range(EMPTY_BOOT):
        pick = np.concatenate([rows_of[k] for k in rng.choice(K, K)])
        _, g = np.unique(grp[pick], return_inverse=True)
        b = _emptying_lsq(h[pick], y[pick], g, hpg, tail=len(theta) > 2, starts=[theta])
        if b is not None:
            out.append(b[0])
    return np.array(out).reshape(-1, len(theta))
