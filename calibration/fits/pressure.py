"""The pressure and reservoir fits: the Janssen screening lengths from the pressure
series P(h) (:func:`fit_pressure`) and the reservoir's radius from the records' counts
of hard grains near the orifice (:func:`fit_reservoir`). Part of :mod:`calibration.fits`."""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats

from clogmodel.laws import janssen_pressure
from clogmodel.params import Params
from clogmodel.record import Record

from ..data import flowing_series, series_height
from .common import Estimate, FitResult, LEVEL, Z, _base, _log_ci_t, _unidentified


# ----------------------------------------------------------------------- pressure
def _pressure_rows(records: list[Record]) -> list:
    """Per record ((x_hf, L [m], se of L [m], kind), cell width [m]): the Janssen
    screening length by
    least squares of the flowing bed's P(h) [Pa] on h [m]
    (:func:`calibration.data.flowing_series`, :func:`calibration.data.series_height`),
    or "none" (zero pressure) or "hydrostatic" (L = inf); records without a measured series, or whose
    fit fails, give none."""
    rows = []
    for r in records:
        if r.meta.get("pressure_measured", True) is False or len(r.series) < 3:
            continue
        s, sc = flowing_series(r), r.scene   # the model's P(h) is the flowing bed's
        if len(s) < 3:
            continue
        h, P = series_height(r, s), s["pressure"].to_numpy(float)
        rho_g = sc.areal_density / sc.silo.gap * sc.silo.gravity
        W = sc.silo.width
        if np.all(np.abs(P) < 1e-9):
            rows.append(((sc.x_hf, 0.0, 0.0, "none"), W))
            continue
        hyd = np.abs(P - rho_g * h).max() <= 1e-9 * max(P.max(), 1.0)
        if hyd:
            rows.append(((sc.x_hf, math.inf, 0.0, "hydrostatic"), W))
            continue
        try:
            (L,), cov = optimize.curve_fit(lambda hh, L: janssen_pressure(rho_g, L, hh), h, P,
                                           p0=[max(h.max(), 0.05)], bounds=(1e-5, 1e5))
            sL = float(math.sqrt(cov[0, 0])) if np.isfinite(cov[0, 0]) else 0.0
        except (RuntimeError, ValueError):
            continue
        rows.append(((sc.x_hf, float(L), sL, "janssen"), W))
    return rows


def _pressure_mixtures(res: FitResult, x: np.ndarray, L: np.ndarray, sL: np.ndarray) -> None:
    """Several mixtures: 1/L = (1-x)/L_soft + x/L_hard [1/m] by least squares, Wald
    intervals on 1/L transformed back to L_soft, L_hard [m]."""
    M = np.column_stack([1 - x, x])
    y = 1 / L
    coef, *_ = np.linalg.lstsq(M, y, rcond=None)
    resid = y - M @ coef
    dof = len(y) - 2
    s2 = float(resid @ resid / dof) if dof > 0 else 0.0
    s2 = max(s2, float(np.mean((sL / L ** 2) ** 2)))
    cov = s2 * np.linalg.inv(M.T @ M)
    for i, key in enumerate(("screening_length_soft", "screening_length_hard")):
        inv, sinv = float(coef[i]), float(math.sqrt(max(cov[i, i], 0.0)))
        if inv <= 0:   # the estimate at the bound 1/L = 0: no screening (written)
            res.estimates[key] = Estimate(math.inf, math.nan, (1 / (inv + Z * sinv)
                                          if inv + Z * sinv > 0 else math.inf, math.inf),
                                          len(y), "m", "1/L <= 0: no screening (L = inf "
                                          "written, the bound of 1/L >= 0)")
            res.params[("pressure", key)] = math.inf
            continue
        lo_inv, hi_inv = inv - Z * sinv, inv + Z * sinv
        res.estimates[key] = Estimate(1 / inv, sinv / inv ** 2,
                                      (1 / hi_inv, 1 / lo_inv if lo_inv > 0 else math.inf),
                                      len(y), "m")
        res.params[("pressure", key)] = 1 / inv
    if s2 == 0:
        res.add_note("noise-free pressure series (a model's law): se = 0.")


def _pressure_one_mixture(res: FitResult, x0: float, L: np.ndarray, sL: np.ndarray,
                          pp) -> None:
    """One mixture x0: L_soft [m] from the mean L with the base L_hard (pure soft:
    L_soft = mean L), log-scale t intervals; L_hard not estimated."""
    Lm = float(np.mean(L))
    sm_ = float(np.std(L, ddof=1) / math.sqrt(len(L))) if len(L) > 1 else float(sL[0])
    inv_soft = (1 / Lm - x0 / pp.screening_length_hard) / (1 - x0) if x0 < 1 else math.nan
    # positive lengths: intervals on the log scale (a t quantile with few records)
    tq = float(stats.t.ppf(0.5 + LEVEL / 2, len(L) - 1)) if len(L) > 1 else Z
    sl = sm_ / Lm                        # se of log L
    why = (f"one mixture (x_hf = {x0:g}): the hard grains' screening length cannot be "
           "told from the soft one")
    if x0 > 0:
        res.estimates["screening_length_hard"] = _unidentified(len(L), "m", why)
        res.kept[("pressure", "screening_length_hard")] = why
    if x0 == 0:
        res.estimates["screening_length_soft"] = Estimate(
            Lm, sm_, _log_ci_t(math.log(Lm), sl, tq), len(L), "m", "log-scale interval")
        res.params[("pressure", "screening_length_soft")] = Lm
        res.add_note("pure soft records: screening_length_hard not estimated (not written).")
        res.kept[("pressure", "screening_length_hard")] = "no hard grains in the records"
    elif x0 < 1 and inv_soft > 0:
        v = 1 / inv_soft
        sv = sm_ / Lm ** 2 / (1 - x0) / inv_soft ** 2
        res.estimates["screening_length_soft"] = Estimate(
            v, sv, _log_ci_t(math.log(v), sv / v, tq), len(L), "m",
            f"one mixture (x = {x0:g}): uses the base screening_length_hard "
            f"{pp.screening_length_hard:g} m; log-scale interval")
        res.params[("pressure", "screening_length_soft")] = v
        res.add_note("one mixture: screening_length_hard not estimated (not written; the "
                     "soft length assumes the base hard one).")
    else:
        res.estimates["screening_length_soft"] = _unidentified(
            len(L), "m", "not separable from the hard length with one mixture")
        res.kept[("pressure", "screening_length_soft")] = "one mixture: not separable"
        res.add_note(f"one mixture x = {x0:g}: the mixture L = {Lm:.4g} m cannot be split; "
                     "neither screening length estimated (not written).")


def fit_reservoir(records: list[Record], base: Params | None = None) -> FitResult:
    """The reservoir's radius [m] (reservoir.radius) from the records' counts of the
    hard grains near the orifice as each grain arrived (:func:`calibration.data.
    arrival_near`), over the first half of each discharge: the bed still covers the
    half circle and has not segregated there (a DEM's exits then carry the fill's hard
    share, 0.095-0.100 at 10 %), so the half circle holds R = mean count / x_hf grains.
    R is turned into the radius of a half circle at the scene's packing (as
    :func:`clogmodel.physics.reservoir_size` counts it) and pooled over the records as
    a ratio, sum(count / packing) / sum(x_hf), its standard error from the records'
    scatter about it. A DEM counts its grains within 5 d: its half circle holds about
    50 grains where the fill's nominal packing puts 46, and the blocking and arch-site
    fits, which divide its counts by the reservoir's grains, must divide by the
    grains it holds. The share is the fill's x_hf, not the exits' (0.095-0.100 at 10 %
    in a DEM's first half: hard grains linger a little): the model's reservoir holds
    the fill's share on average, so the DEM's counts are shares of the grains that make
    its mean share the fill's. Records without counts or without hard grains give none;
    the base's radius is kept."""
    from ..data import arrival_near
    res = FitResult("reservoir")
    num, den, n_ex = [], [], 0
    for r in records:
        sc = r.scene
        near = arrival_near(r)[0]
        near = near[: len(near) // 2]
        near = near[near >= 0]
        if not (0 < sc.x_hf < 1) or near.size < 20:
            continue
        per_area = sc.areal_density / sc.grain_mass       # grains per m^2 of face
        num.append(float(near.sum()) / per_area)
        den.append(sc.x_hf * near.size)
        n_ex += near.size
    if not num:
        res.add_note("no counts of hard grains near the orifice: the base's radius kept.")
        res.kept[("reservoir", "radius")] = "no counts near the orifice"
        return res
    num, den = np.array(num), np.array(den)
    if num.sum() <= 0:
        res.add_note("no hard grain ever counted near the orifice: the base's radius kept.")
        res.kept[("reservoir", "radius")] = "no hard grain counted near the orifice"
        return res
    area = float(num.sum() / den.sum())              # the half circle's area [m^2]
    k = num.size
    se_a = (float(np.sqrt(np.sum((num - area * den) ** 2) * k / (k - 1))) / den.sum()
            if k > 1 else math.nan)
    radius = math.sqrt(2 * area / math.pi)
    se_r = radius * se_a / (2 * area)
    res.n = n_ex
    res.estimates["radius"] = Estimate(
        radius, se_r, (radius - Z * se_r, radius + Z * se_r) if k > 1 else (math.nan,
                                                                             math.nan),
        k, "m", f"the half circle's grains over {k} record(s) with hard grains, the first "
        "half of each discharge; ratio estimator, se from the records' scatter")
    res.params[("reservoir", "radius")] = radius
    return res


def fit_pressure(records: list[Record], base: Params | None = None,
                 width: float | None = None) -> FitResult:
    """Janssen screening lengths from the pressure series P(h) [Pa] vs [m].

    Each record: L [m] by least squares of P = rho0 phi g L (1 - exp(-h/L)). Records
    of several mixtures: 1/L = (1-x)/L_soft + x/L_hard by least squares; one mixture
    with x > 0: L_soft from L with the base L_hard. Records whose pressure was not
    measured (converted mass curves) are skipped. ``width`` [m] (Janssen's width,
    pressure.reference_width): each record's L is read as L (W / width) of its cell
    width W, the lengths fitted are those of a cell of ``width``, and the law scales
    them with the scene's width; None: no width dependence (the base's kept)."""
    pp = _base(base).pressure
    res = FitResult("pressure")
    rows = _pressure_rows(records)
    if width is not None:
        rows = [(x, L / (W / width), sL / (W / width), k) for (x, L, sL, k), W in rows]
        res.params[("pressure", "reference_width")] = float(width)
    else:
        rows = [rw for rw, _ in rows]
    res.n = len(rows)
    res.data["rows"] = rows
    res.data["records"] = [r for r in records if r.meta.get("pressure_measured", True)
                           is not False and len(r.series) >= 3]
    if not rows:
        res.add_note("no measured pressure series: pressure law kept (screening lengths not "
                     "estimated, not written).")
        for key in ("screening_length_soft", "screening_length_hard"):
            res.kept[("pressure", key)] = "no measured pressure series"
        return res
    kinds = {k for *_, k in rows}
    if kinds == {"none"}:
        res.params[("pressure", "model")] = "none"
        res.add_note("zero orifice pressure in every record.")
        return res
    if kinds == {"hydrostatic"}:
        res.params[("pressure", "model")] = "hydrostatic"
        res.add_note("P = rho0 phi g h exactly: hydrostatic.")
        return res
    rows = [rw for rw in rows if rw[3] == "janssen"]
    x = np.array([rw[0] for rw in rows])
    L = np.array([rw[1] for rw in rows])
    sL = np.array([rw[2] for rw in rows])
    res.params[("pressure", "model")] = "janssen"
    xs = np.unique(np.round(x, 9))
    res.estimates["L_records"] = Estimate(float(np.mean(L)), float(np.std(L)),
                                          (float(L.min()), float(L.max())), len(L), "m",
                                          "mean, spread and range of the per-record L")
    if xs.size >= 2:
        _pressure_mixtures(res, x, L, sL)
    else:
        _pressure_one_mixture(res, float(xs[0]), L, sL, pp)
    return res
