"""Fits of the reduced model's laws to records, each with its uncertainty.

Every fit takes a list of :class:`clogmodel.record.Record` (either engine, or an
experiment converted by :mod:`calibration.data`) and the base :class:`Params` (for
the reference values and for whatever the data cannot determine), and returns a
:class:`FitResult`: named :class:`Estimate` s (value, standard error, 95 % interval,
n, unit, note), the model parameters it determines (``params``, {(section, key):
value}), those it set out to determine but could not (``kept``, {(section, key):
why}: the parameter file does not present them as estimates), a note on what the
data could not determine, and the data to plot.

A fit never crashes on thin data: no blocking events give an upper bound, a
parameter the data cannot identify is left at its base value and the note says so.
Values are nan only where an Estimate says ``identified = False``.

Units: [m], [s], [Pa], [kg/s]; probabilities and ratios [-].
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pandas as pd
from scipy import optimize, stats

from clogmodel import analysis
from clogmodel.laws import beverloo_rate, emptying_factor, half_disc_fraction, \
    janssen_pressure, opening_factor, saturated_friction, soft_pressure_factor, \
    stretched_orifice_length, weighted_share
from clogmodel.params import Params, default_params
from clogmodel.physics import fill_height as physics_fill_height
from clogmodel.physics import emptying_factors, mean_passing_time, mixture_friction, \
    orifice_pressure, reservoir_size
from clogmodel.record import Record

from .likelihood import binom_ll, hessian_cov, logit_offset, mle, site_logistic
from .data import DataError, clogs_arrival_near, clogs_flowing_pressure, end_height, \
    flowing_series, other_arch_sites, passage_events, passing_intervals, series_height

__all__ = ["Estimate", "FitResult", "fit_blocking", "fit_thomas_durian", "fit_eq2",
           "fit_arch_sites", "fit_crowding",
           "fit_beverloo", "fit_pressure", "fit_arch_sizes", "fit_lateral_weight",
           "fit_release", "fit_passing_sigma", "fit_reservoir", "calibrate", "LEVEL"]

LEVEL = 0.95
Z = float(stats.norm.ppf(0.5 + LEVEL / 2))


@dataclass
class Estimate:
    """One fitted quantity: value, standard error se, 95 % interval ci = (lo, hi),
    n (the events or points behind it), unit, note. ``upper_bound`` is set (and
    value is the bound's point estimate 0) when no event was seen; ``identified``
    is False when the data do not determine it (value and se are then nan)."""
    value: float
    se: float
    ci: tuple
    n: int
    unit: str = ""
    note: str = ""
    upper_bound: float | None = None
    identified: bool = True

    def __post_init__(self):
        self.value = float(self.value)
        self.se = float(self.se)
        self.ci = (float(self.ci[0]), float(self.ci[1]))
        self.n = int(self.n)

    def covers(self, truth: float) -> bool:
        """True when the 95 % interval contains ``truth``."""
        return bool(self.ci[0] <= truth <= self.ci[1])

    def as_dict(self) -> dict:
        d = {"value": self.value, "se": self.se, "ci": list(self.ci), "n": self.n,
             "unit": self.unit}
        if self.note:
            d["note"] = self.note
        if self.upper_bound is not None:
            d["upper_bound"] = self.upper_bound
        if not self.identified:
            d["identified"] = False
        return d


def _unidentified(n: int, unit: str, note: str) -> Estimate:
    return Estimate(math.nan, math.nan, (math.nan, math.nan), n, unit, note, identified=False)


@dataclass
class FitResult:
    """The outcome of one fit (see the module docstring)."""
    name: str
    estimates: dict = field(default_factory=dict)
    n: int = 0
    note: str = ""
    params: dict = field(default_factory=dict)
    data: dict = field(default_factory=dict)
    kept: dict = field(default_factory=dict)   # {(section, key): why it was not estimated}

    def __getitem__(self, key) -> Estimate:
        return self.estimates[key]

    def add_note(self, text: str) -> None:
        self.note = f"{self.note} {text}".strip() if self.note else text


def _base(base: Params | None) -> Params:
    return default_params() if base is None else base


def _log_ci(logv: float, se: float, upper: float = math.inf) -> tuple[float, float]:
    """Wald interval on the log scale; ``upper`` caps it (1 for a probability)."""
    with np.errstate(over="ignore"):
        return (min(float(np.exp(logv - Z * se)), upper),
                min(float(np.exp(logv + Z * se)), upper))


def _log_ci_t(logv: float, se: float, q: float) -> tuple[float, float]:
    """Interval exp(logv -+ q se) of a positive quantity (q: a normal or t quantile)."""
    if not (math.isfinite(se) and math.isfinite(q)):
        return (math.nan, math.nan)
    with np.errstate(over="ignore"):
        return float(np.exp(logv - q * se)), float(np.exp(logv + q * se))


def _zero_event_ub(n: int, level: float = LEVEL) -> tuple[float, float]:
    """(one-sided upper bound, two-sided upper end) of a rate with 0 events in n."""
    a = 1 - level
    return 1 - a ** (1 / n), 1 - (a / 2) ** (1 / n)


# ------------------------------------------------------------------------ blocking
def near_capacity(record: Record, radius: float, h) -> np.ndarray:
    """The grains [-] among which ``record`` counted its hard grains near the orifice,
    at fill heights h [m]: a particle engine's (a DEM's) half circle of ``radius`` [m]
    above the orifice holds the reservoir's grains (:func:`clogmodel.physics.
    reservoir_size`) times the share of it below h (:func:`clogmodel.laws.
    half_disc_fraction`), at least 1: under a bed thinner than its radius it holds
    fewer (the DEM's count over x_hf falls to 0.6 at 1.5-2 cm of fill and 0.15 at 0.5-1
    cm, as the share does; its share of the grains there is what the model's reservoir
    holds). The reduced model's own records count their reservoir, always full."""
    R = reservoir_size(record.scene, radius)
    h = np.asarray(h, float)
    if record.engine == "clogmodel":
        return np.full(h.shape, float(R))
    return np.maximum(R * half_disc_fraction(h, radius), 1.0)


def _blocking_events(records: list[Record], res: FitResult, radius: float,
                     law=None) -> list:
    """The per-passage event tables of the records that have them, each with the
    grains the half circle of ``radius`` [m] holds at each trial's fill height
    (``near_capacity``, :func:`near_capacity`, of which ``near`` are hard); notes on
    the records skipped and the clogs left out. ``law`` (PressureParams): each trial's
    pressure [Pa] is that law's P(h) at its fill height, the pressure the model
    applies, instead of the record's."""
    ev, skipped = [], 0
    for r in records:
        try:
            e = passage_events(r)
            e = e.assign(near_capacity=near_capacity(r, radius,
                                                     e["fill_height"].to_numpy(float)))
        except DataError:
            skipped += 1
            continue
        if law is not None:
            e["pressure"] = orifice_pressure(r.scene, law, e["fill_height"].to_numpy())
        ev.append(e)
    if skipped:
        res.add_note(f"{skipped} record(s) without passage species skipped (mass curves).")
    unknown = sum(e.attrs.get("unknown_completing", 0) for e in ev)
    if unknown:
        res.add_note(f"{unknown} clog(s) without a completing grain (no arch found) left out "
                     "of the blocking trials.")
    return ev


def _blocking_counts(e: pd.DataFrame, bp) -> SimpleNamespace:
    """The events aggregated to blocks k of trials m per (hard, pressure P [Pa],
    orifice D [m]), with the totals and which parts of the law the data can fit."""
    if "xmu" not in e:
        e = e.assign(xmu=0.0)
    if "x_hf" not in e:
        e = e.assign(x_hf=0.0)
    # the hard share of the grains near the orifice as the grain arrived (the fill's
    # x_hf where the record does not say)
    known = (e["near"] >= 0) if "near" in e and "near_capacity" in e else np.zeros(len(e), bool)
    xn = np.where(known, np.minimum(e["near"].to_numpy(float) / (
        e["near_capacity"].to_numpy(float) if "near_capacity" in e else 1.0), 1.0),
        e["x_hf"].to_numpy(float))
    g = e.assign(Pr=e["pressure"].round(3), xn=np.round(xn, 9)).groupby(
        ["hard", "Pr", "orifice", "xmu", "x_hf", "xn"], sort=False)
    agg = g["blocked"].agg(["sum", "count"]).reset_index()
    hard = agg["hard"].to_numpy() == 1
    # a DEM bar can read a few hundredths of a pascal below zero (the contacts' viscous
    # damping pulls as they part); the law's (P/P_c)^n needs P >= 0
    P = np.maximum(agg["Pr"].to_numpy(float), 0.0)
    D = agg["orifice"].to_numpy(float)
    k = agg["sum"].to_numpy(float)
    m = agg["count"].to_numpy(float)
    n_s, n_h = int(m[~hard].sum()), int(m[hard].sum())
    k_s, k_h = int(k[~hard].sum()), int(k[hard].sum())
    several_D = np.unique(D).size > 1
    dD = (D - bp.reference_orifice) * 1e3  # [mm]
    x = agg["x_hf"].to_numpy(float)
    xmu = agg["xmu"].to_numpy(float)
    mu = np.where(x > 0, xmu / np.where(x > 0, x, 1.0), 0.0)
    xn = agg["xn"].to_numpy(float)
    # the base law's hard share of the friction (physics.local_friction_factors)
    xb = weighted_share(x, xn, bp.local_weight) if bp.friction_local else x
    # the base law's orifice length at each mixture (physics.orifice_length)
    l_mix = stretched_orifice_length(bp.orifice_length, bp.orifice_length_friction,
                                     xb * saturated_friction(mu, bp.friction_saturation))
    fD = np.exp(-(D - bp.reference_orifice) / l_mix)
    use_s, use_h = k_s > 0, k_h > 0
    use_D = several_D and (use_s or use_h)
    P_span = float(np.ptp(P[~hard])) if n_s else 0.0
    use_P = use_s and P_span > 10.0 and k_s >= 10 and bp_pressure_ok(P, bp)
    # the soft-hard friction's gain: needs blocks at two mixtures of x_hf mu at least
    use_F = (use_s or use_h) and np.unique(np.round(xmu[(xmu > 0) & (k > 0)], 9)).size >= 2
    # its saturation: needs blocks at three frictions at least
    use_sat = use_F and np.unique(np.round(mu[(x > 0) & (k > 0)], 9)).size >= 3
    # friction's stretch of the orifice length: needs the friction's gain and blocks of
    # mixtures at two orifices at least
    use_L = use_F and use_D and np.unique(D[(x > 0) & (k > 0)]).size >= 2
    # the friction acting locally: needs mixture trials whose near count is known
    use_local = use_F and bool(np.any(known & (e["x_hf"] > 0)))
    fF = np.exp(bp.friction_gain * xb * saturated_friction(mu, bp.friction_saturation))
    return SimpleNamespace(agg=agg, hard=hard, P=P, D=D, k=k, m=m, n_s=n_s, n_h=n_h,
                           k_s=k_s, k_h=k_h, several_D=several_D, dD=dD, fD=fD,
                           use_s=use_s, use_h=use_h, use_D=use_D, P_span=P_span,
                           use_P=use_P, xmu=xmu, x=x, mu=mu, use_F=use_F,
                           use_sat=use_sat, use_L=use_L, fF=fF, xn=xn, xb=xb,
                           use_local=use_local, local=None)


def _mu_eff(c: SimpleNamespace, kw: dict, bp, sat: bool) -> np.ndarray:
    """mu_eff [-] per aggregate row: saturated at the fitted mu* (``sat``), the raw
    mu_hyd-hf of the linear law being fitted, or the base's saturation."""
    if c.use_F and sat:
        return saturated_friction(c.mu, math.exp(kw["log_mu_sat"]))
    if c.use_F:
        return c.mu
    return saturated_friction(c.mu, bp.friction_saturation)


def _gain_x(c: SimpleNamespace, kw: dict, local: str | None) -> np.ndarray:
    """The hard fraction [-] the friction's gain and stretch act on per aggregate row:
    the fill's x_hf (``local`` None), the hard share near the orifice as the grain
    arrived ("local"), or between them, x_hf + w (x_near - x_hf) with w =
    ``local_weight`` fitted ("mix") or the kept one, ``c.w`` ("weighted")."""
    if local == "local":
        return c.xn
    if local == "mix":
        return weighted_share(c.x, c.xn, kw["local_weight"])
    if local == "weighted":
        return weighted_share(c.x, c.xn, c.w)
    return c.x


def _blocking_model(c: SimpleNamespace, bp, with_P: bool, sat: bool = False,
                    stretch: bool = False, local: str | None = None):
    """The blocking law's parameter names, probabilities p(theta) per aggregate row,
    negative log-likelihood and start point (with or without the pressure law; with
    ``sat`` the friction's effect saturating at a fitted mu*; with ``stretch`` the
    orifice length stretched by friction, l (1 + beta x_hf mu_eff), beta fitted; the
    friction's gain on the hard fraction :func:`_gain_x` says by ``local``, by default
    the law's form the counts carry, ``c.local``)."""
    local = c.local if local is None else local
    hard, P, k, m, dD, fD = c.hard, c.P, c.k, c.m, c.dD, c.fD
    use_s, use_h, use_D = c.use_s, c.use_h, c.use_D
    names = []
    if use_s:
        names.append("log_p_hyd")
        if with_P:
            names += ["log_pc", "log_n"]
    if use_h:
        names.append("log_p_hf")
    if use_D:
        names.append("inv_lD_per_mm")
    if c.use_F:
        # saturating: A = gain mu* (the largest log-gain per unit x_hf) and log mu*, so
        # that every parameter stays of order one where gain and mu* trade
        names += ["friction_A", "log_mu_sat"] if sat else ["friction_gain"]
    if stretch:
        names.append("log_beta")
    if local == "mix":
        names.append("local_weight")
    rows = (~hard & use_s) | (hard & use_h)

    def probs(th):
        kw = dict(zip(names, th))
        if use_D:
            beta = math.exp(kw["log_beta"]) if stretch else bp.orifice_length_friction
            # the pure fill's 1/l [1/mm] over the mixture's stretch (the law at l = 1)
            # a fixed (base) stretch acts at the base law's share, a fitted one at the
            # share the law being fitted says
            xs = _gain_x(c, kw, local) if stretch or local is not None else c.xb
            off = -kw["inv_lD_per_mm"] * dD / stretched_orifice_length(
                1.0, beta, xs * _mu_eff(c, kw, bp, sat))
        else:
            off = np.log(fD)
        if c.use_F and sat:
            ms = math.exp(kw["log_mu_sat"])      # A x (1 - e^{-mu/mu*}) = gain x mu_eff
            off = off + kw["friction_A"] / ms * _gain_x(c, kw, local) * saturated_friction(
                c.mu, ms)
        elif c.use_F:
            off = off + kw["friction_gain"] * (c.xmu if local is None
                                               else _gain_x(c, kw, local) * c.mu)
        else:
            off = off + np.log(c.fF)
        p = np.zeros(P.size)
        if use_s:
            ps = np.exp(kw["log_p_hyd"] + off)
            if with_P:
                with np.errstate(over="ignore"):
                    ps = ps / soft_pressure_factor(P, math.exp(kw["log_pc"]),
                                                   math.exp(kw["log_n"]))
            p = np.where(~hard, ps, p)
        if use_h:
            p = np.where(hard, np.exp(kw["log_p_hf"] + off), p)
        return p

    # the guard against overflow: |theta| <= 50 on the log scales, the linear gains
    # (friction_gain, friction_A) up to the params' own bound
    bound = np.array([1e3 if nm in ("friction_gain", "friction_A") else 50.0
                      for nm in names])

    def nll(th):
        if not np.all(np.isfinite(th)) or np.any(np.abs(th) > bound):
            return 1e300
        p = probs(th)
        return -binom_ll(k[rows], m[rows], p[rows])

    x0 = []
    for nm in names:
        if nm == "log_p_hyd":
            x0.append(math.log(c.k_s / c.n_s / np.average(fD[~hard], weights=m[~hard])))
        elif nm == "log_pc":
            x0.append(math.log(bp.pressure_scale))
        elif nm == "log_n":
            x0.append(math.log(bp.pressure_exponent))
        elif nm == "log_p_hf":
            x0.append(math.log(c.k_h / c.n_h / np.average(fD[hard], weights=m[hard])))
        elif nm == "friction_gain":
            x0.append(bp.friction_gain)
        elif nm == "log_mu_sat":
            x0.append(math.log(min(bp.friction_saturation, 0.2)))
        elif nm == "friction_A":
            x0.append(bp.friction_gain * min(bp.friction_saturation, 0.2))
        elif nm == "log_beta":
            x0.append(math.log(max(bp.orifice_length_friction, 10.0)))
        elif nm == "local_weight":
            x0.append(0.5)
        else:
            x0.append(1e-3 / bp.orifice_length if math.isfinite(bp.orifice_length) else 0.0)
    return names, probs, nll, np.array(x0)


def _blocking_mle(c: SimpleNamespace, bp) -> dict:
    """{with_P: (names, theta, cov, nll at the optimum, probs)}: the constant soft p
    fit, and the pressure-law fit where the data allow it."""
    fits = {}
    if c.use_s or c.use_h:
        for with_P in ((False, True) if c.use_P else (False,)):
            names, probs, nll, x0 = _blocking_model(c, bp, with_P)
            if not with_P:
                x, cov, f = mle(nll, x0)
                fits[with_P] = (names, x, cov, f, probs)
                continue
            # from the constant fit (its soft level raised a little), the pressure law at
            # the base's and at a gentle, kPa-scale fall: the likelihood can have a
            # second valley
            const = dict(zip(*fits[False][:2]))
            x0 = np.array([const.get(nm, v) for nm, v in zip(names, x0)])
            x0[0] += 0.3
            gentle = x0.copy()
            gentle[names.index("log_pc")], gentle[names.index("log_n")] = math.log(1e3), 0.0
            fits[with_P] = _best_start(names, probs, nll, [x0, gentle])
    return fits


def _blocking_choose(res: FitResult, fits: dict) -> bool:
    """Keep the pressure law (True) only if a likelihood-ratio test against a
    constant soft p rejects the constant at 5 % and the law's fit is no degenerate
    step (an exponent beyond 20, the law's cap: a drop at one pressure that a few
    blocks of a short bed can make, not a law they identify)."""
    if True not in fits:
        return False
    lr = 2 * (fits[False][3] - fits[True][3])
    pval = float(stats.chi2.sf(max(lr, 0.0), 2))
    res.data["lr_pressure"] = (lr, pval)
    names, x, cov = fits[True][:3]
    n = math.exp(x[names.index("log_n")]) if "log_n" in names else 1.0
    if pval < 0.05 and n > 20.0:
        res.add_note(f"the pressure law's fit is a step (exponent {n:.3g}, LR test p = "
                     f"{pval:.2g}{', singular information' if cov is None else ''}): not "
                     "identified, constant soft p, pressure_dependence = false.")
        return False
    if pval < 0.05:
        return True
    res.add_note(f"no significant pressure dependence (LR test p = {pval:.2g}): "
                 "constant soft p, pressure_dependence = false.")
    return False


def _blocking_saturation(res: FitResult, fits: dict, chosen: bool, c: SimpleNamespace,
                         bp) -> None:
    """Where blocks span three frictions: refit the chosen law with the friction's effect
    saturating at mu* (blocking.friction_saturation) and keep it (in ``fits[chosen]``)
    only if a likelihood-ratio test against the linear law rejects it at 5 %."""
    if not c.use_sat or chosen not in fits:
        return
    names, probs, nll, _ = _blocking_model(c, bp, chosen, sat=True)
    base = fits[chosen]
    g0 = base[1][-1]            # the linear law's friction_gain (its last parameter)
    starts = []
    for mu_s in (0.1, 0.3):     # two starts: mu* is a scale
        # A such that the linear law's effect at mu = 0.2 is kept (gain and mu* trade)
        A = g0 * 0.2 * mu_s / float(saturated_friction(0.2, mu_s))
        starts.append(np.r_[base[1][:-1], A, math.log(mu_s)])
    sat = _best_start(names, probs, nll, starts)
    _lr_keep(res, fits, chosen, sat, "lr_saturation",
             "no significant saturation of the friction's effect (LR test p = {p}): linear "
             "in mu_hyd-hf, friction_saturation = inf.")


def _best_start(names, probs, nll, starts) -> tuple:
    """(names, theta, cov, nll, probs) of the best maximum-likelihood fit over the start
    points ``starts``."""
    best = None
    for x0 in starts:
        x, cov, f = mle(nll, np.asarray(x0, float))
        if best is None or f < best[3]:
            best = (names, x, cov, f, probs)
    return best


def _lr_keep(res: FitResult, fits: dict, chosen: bool, alt: tuple, key: str,
             note: str) -> None:
    """Keep the fit ``alt`` (one parameter more than ``fits[chosen]``) in its place
    only if a likelihood-ratio test (1 degree of freedom) rejects the simpler law at
    5 %; (LR, p) in ``res.data[key]``, else ``note`` (its {p} filled) added."""
    lr = 2 * (fits[chosen][3] - alt[3])
    pval = float(stats.chi2.sf(max(lr, 0.0), 1))
    res.data[key] = (lr, pval)
    if pval < 0.05:
        fits[chosen] = alt
    else:
        res.add_note(note.format(p=f"{pval:.2g}"))


def _blocking_stretch(res: FitResult, fits: dict, chosen: bool, c: SimpleNamespace,
                      bp) -> None:
    """Where mixtures block at two orifices or more: refit the chosen law with the
    orifice length stretched by friction, l (1 + beta x_hf mu_eff)
    (blocking.orifice_length_friction), and keep it (in ``fits[chosen]``) only if a
    likelihood-ratio test against the unstretched law rejects that at 5 %."""
    if not c.use_L or chosen not in fits:
        return
    base = fits[chosen]
    sat = "log_mu_sat" in base[0]
    names, probs, nll, _ = _blocking_model(c, bp, chosen, sat=sat, stretch=True)
    # two starts: beta is a scale
    best = _best_start(names, probs, nll, [np.r_[base[1], lb] for lb in (math.log(10.0),
                                                                         math.log(100.0))])
    _lr_keep(res, fits, chosen, best, "lr_stretch",
             "no significant stretch of the orifice length by friction (LR test p = {p}): "
             "orifice_length_friction = 0.")


def _blocking_laws(res: FitResult, c: SimpleNamespace, bp) -> tuple:
    """The blocking law's parts chosen in turn on the counts' form (``c.local``): the
    pressure law, the friction's saturation, the orifice length's stretch; (fits, the
    pressure law chosen or None)."""
    fits = _blocking_mle(c, bp)
    if not fits:
        return fits, None
    chosen = _blocking_choose(res, fits)
    _blocking_saturation(res, fits, chosen, c, bp)
    _blocking_stretch(res, fits, chosen, c, bp)
    return fits, chosen


def _fill_pass_note(tests: dict) -> str:
    """The note of the first pass (the gain on the fill's x_hf) in one sentence."""
    parts = [f"{k[3:]} LR p = {v[1]:.2g}" for k, v in tests.items()]
    return ("the friction's gain and stretch act on the hard grains near the orifice "
            "(friction_local); the law's parts retested on that form (on the fill's x_hf: "
            + ", ".join(parts) + ").")


def _blocking_local(res: FitResult, fits: dict, chosen: bool, c: SimpleNamespace,
                    bp) -> None:
    """Where mixture trials know the hard grains near the orifice: do the friction's
    gain and stretch act on them (blocking.friction_local) or on the fill's x_hf? The
    chosen law is refitted with both on x_hf + w (x_near - x_hf), w fitted (``local_weight``),
    and on x_near itself (w = 1, as many parameters as the fill's law); the local law
    takes the fill's place (``fits[chosen]``) only if likelihood-ratio tests against
    the free w reject w = 0 at 5 %: at w = 1 if they do not reject w = 1, else at the
    fitted w where 0 < w < 1 (``res.data["local_weight"]``, blocking.local_weight).
    (LR, p) of both, w and its standard error in ``res.data["lr_local"]``."""
    if not c.use_local or chosen not in fits or c.local:
        return
    base = fits[chosen]
    sat, stretch = "log_mu_sat" in base[0], "log_beta" in base[0]
    names, probs, nll, _ = _blocking_model(c, bp, chosen, sat=sat, stretch=stretch,
                                           local="local")
    loc = _best_start(names, probs, nll, [base[1]])
    names, probs, nll, _ = _blocking_model(c, bp, chosen, sat=sat, stretch=stretch,
                                           local="mix")
    mix = _best_start(names, probs, nll, [np.r_[base[1], 0.0], np.r_[loc[1], 1.0]])
    lr0, lr1 = 2 * (base[3] - mix[3]), 2 * (loc[3] - mix[3])
    p0, p1 = (float(stats.chi2.sf(max(v, 0.0), 1)) for v in (lr0, lr1))
    w = float(mix[1][-1])
    cov = mix[2]
    if cov is None and stretch and mix[1][names.index("log_beta")] < math.log(1e-3):
        # the stretch vanished on the mixed form (beta -> 0, a flat direction, and the
        # retest on that form drops it): w's se with beta held at its bound
        cov = hessian_cov(nll, mix[1], fixed=names.index("log_beta"))
    sw = math.sqrt(cov[-1, -1]) if cov is not None else math.nan
    res.data["lr_local"] = (lr0, p0, lr1, p1, w, sw)
    res.data["local_fit"] = mix
    # w = 1 rejected: the fitted w where it lies between the fill's share and the
    # local one, else (past 1: the local share counts more than itself) the local law
    weighted = p1 < 0.05 and 0.0 < w < 1.0
    res.data["friction_local"] = p0 < 0.05 and w > 0.0
    res.data["local_weight"] = w if weighted else 1.0
    if res.data["friction_local"]:
        fits[chosen] = mix if weighted else loc
    else:
        res.add_note(f"the friction's gain kept on the fill's x_hf: on the hard grains near "
                     f"the orifice w = {w:.2g} +- {sw:.2g} (LR tests: w = 0 p = {p0:.2g}, "
                     f"w = 1 p = {p1:.2g}).")


def _saturation_estimates(res: FitResult, est: dict, names, x, cov, n: int) -> None:
    """friction_saturation mu* [-] and friction_gain = A / mu* [-] of the saturating
    law, Wald intervals (mu* on the log scale, the gain by the delta method)."""
    i, j = names.index("friction_A"), names.index("log_mu_sat")
    A, lm = x[i], x[j]
    ms = math.exp(lm)
    if cov is not None:
        sl, cAl = math.sqrt(cov[j, j]), cov[i, j]
        # g = A e^{-l}: dg/dA = e^{-l}, dg/dl = -g
        g = A / ms
        sg = math.sqrt(max(cov[i, i] / ms ** 2 + g ** 2 * sl ** 2 - 2 * g * cAl / ms, 0.0))
    else:
        g, sg, sl = A / ms, math.nan, math.nan
    lr, pv = res.data.get("lr_saturation", (math.nan, math.nan))
    est["friction_gain"] = Estimate(g, sg, (g - Z * sg, g + Z * sg), n, "",
                                    "p x exp(friction_gain x_hf mu_eff); delta-method "
                                    "Wald interval")
    est["friction_saturation"] = Estimate(
        ms, ms * sl, _log_ci(lm, sl), n, "", f"mu_eff = mu* (1 - exp(-mu/mu*)); LR test "
        f"against linear p = {pv:.2g}; log-scale Wald interval")


def _blocking_fitted(res: FitResult, fits: dict, chosen: bool, c: SimpleNamespace) -> dict:
    """The estimates of the fitted parameters (p_hyd_ref, p_hf_ref [-], pressure_scale
    [Pa], pressure_exponent [-], orifice_length [m], their ratio) with Wald intervals
    on the log scale; stores the shown fit in ``res.data``."""
    k_s, n_s, k_h, n_h = c.k_s, c.n_s, c.k_h, c.n_h
    est: dict = {}
    # the estimates of the law chosen: a constant soft p when the LR test keeps it (the
    # pressure fit's p_hyd_ref is p at zero pressure, which a constant law would apply
    # at every pressure)
    shown = chosen if chosen in fits else False
    names, x, cov, f, probs = fits[shown]
    res.data.update(names=names, theta=x, cov=cov, probs=probs, agg=c.agg,
                    pressure_law=chosen)
    se = np.sqrt(np.diag(cov)) if cov is not None else np.full(x.size, math.nan)
    if cov is None:
        res.add_note("singular information matrix: standard errors not available.")
    kw = dict(zip(names, x))
    skw = dict(zip(names, se))
    if "log_p_hyd" in kw:
        a, sa = kw["log_p_hyd"], skw["log_p_hyd"]
        est["p_hyd_ref"] = Estimate(math.exp(a), math.exp(a) * sa, _log_ci(a, sa, 1.0), k_s, "",
                                    f"{k_s} blocks in {n_s} soft passages"
                                    + ("; at zero pressure" if chosen else
                                       "; pressure-independent"))
    if "log_pc" in kw:
        for nm, key, unit in (("log_pc", "pressure_scale", "Pa"),
                              ("log_n", "pressure_exponent", "")):
            v, s = kw[nm], skw[nm]
            est[key] = Estimate(math.exp(v), math.exp(v) * s, _log_ci(v, s), k_s, unit,
                                "Wald interval; under-covers with one run (about 0.8 "
                                "measured for the exponent)" if key == "pressure_exponent"
                                else "")
    if "log_p_hf" in kw:
        cc, sc = kw["log_p_hf"], skw["log_p_hf"]
        est["p_hf_ref"] = Estimate(math.exp(cc), math.exp(cc) * sc, _log_ci(cc, sc, 1.0), k_h,
                                   "", f"{k_h} blocks in {n_h} hard passages")
    if "inv_lD_per_mm" in kw:
        q, sq = kw["inv_lD_per_mm"], skw["inv_lD_per_mm"]
        lo, hi = q - Z * sq, q + Z * sq
        if q > 0:
            est["orifice_length"] = Estimate(1e-3 / q, 1e-3 * sq / q ** 2,
                                             (1e-3 / hi, 1e-3 / lo if lo > 0 else math.inf),
                                             k_s + k_h, "m")
        else:
            est["orifice_length"] = Estimate(math.inf, math.nan, (1e-3 / hi if hi > 0
                                             else math.inf, math.inf), k_s + k_h, "m",
                                             "blocking does not fall with D here")
    if "friction_gain" in kw:
        q, sq = kw["friction_gain"], skw["friction_gain"]
        est["friction_gain"] = Estimate(q, sq, (q - Z * sq, q + Z * sq), k_s + k_h, "",
                                        "p x exp(friction_gain x_hf mu_eff); Wald "
                                        "interval")

    if "friction_A" in kw:
        _saturation_estimates(res, est, names, x, cov, k_s + k_h)
    if "log_beta" in kw:
        v, sv = kw["log_beta"], skw["log_beta"]
        _, pv = res.data.get("lr_stretch", (math.nan, math.nan))
        est["orifice_length_friction"] = Estimate(
            math.exp(v), math.exp(v) * sv, _log_ci(v, sv), k_s + k_h, "",
            f"orifice_length (1 + beta x_hf mu_eff), orifice_length the pure fill's; LR "
            f"test against no stretch p = {pv:.2g}; log-scale Wald interval")
    if c.local:
        for key in ("friction_gain", "orifice_length_friction"):
            if key in est:
                est[key].note = est[key].note.replace(
                    "x_hf mu_eff", "x mu_eff (x the hard share near the orifice)")
    if "lr_local" in res.data:
        lr0, p0, lr1, p1, w, sw = res.data["lr_local"]
        est["local_weight"] = Estimate(
            w, sw, (w - Z * sw, w + Z * sw), k_s + k_h, "",
            f"the friction's gain and stretch on x_hf + w (x_near - x_hf), x_near the hard "
            f"share near "
            f"the orifice; LR tests w = 0 p = {p0:.2g}, w = 1 p = {p1:.2g}: "
            + (("local (friction_local)" if res.data.get("local_weight", 1.0) == 1.0
                else "local at the fitted w (friction_local, local_weight)")
               if res.data["friction_local"] else "the fill's x_hf"))
    if "log_p_hyd" in kw and "log_p_hf" in kw and cov is not None:
        i, j = names.index("log_p_hf"), names.index("log_p_hyd")
        lr_ = x[i] - x[j]
        slr = math.sqrt(max(cov[i, i] + cov[j, j] - 2 * cov[i, j], 0.0))
        est["ratio"] = Estimate(math.exp(lr_), math.exp(lr_) * slr, _log_ci(lr_, slr),
                                k_s + k_h, "", "p_hf_ref / p_hyd_ref"
                                + (" (soft at zero pressure)" if chosen else ""))
    return est


def _blocking_bounds(est: dict, c: SimpleNamespace) -> None:
    """Species without blocks: a 95 % upper bound on p [-]; without trials: not
    identified (in place, for the species ``est`` lacks)."""
    hard, m, fD = c.hard, c.m, c.fD
    for key, n, kk, mask, what in (("p_hyd_ref", c.n_s, c.k_s, ~hard, "soft"),
                                   ("p_hf_ref", c.n_h, c.k_h, hard, "hard")):
        if key in est:
            continue
        if n == 0:
            est[key] = _unidentified(0, "", f"no {what} passages (x_hf = "
                                     f"{'1' if what == 'soft' else '0'}): not identifiable")
            continue
        ub1, ub2 = _zero_event_ub(n)
        f = float(np.average((fD * c.fF)[mask], weights=m[mask]))
        if ub1 / f < 1:
            note = (f"no {what} blocking in {n} passages: p < {ub1 / f:.3g} (95 % upper "
                    "bound" + (", averaged over the fill pressure)" if what == "soft" else ")"))
        else:  # a bound above 1 says nothing about a probability
            note = f"no {what} blocking in {n} passages: too few to bound p below 1 at 95 %"
        est[key] = Estimate(0.0, math.nan, (0.0, min(ub2 / f, 1.0)), n, "", note,
                            upper_bound=min(ub1 / f, 1.0))


def _blocking_scope_notes(res: FitResult, c: SimpleNamespace, bp) -> None:
    """Notes on what one orifice D [m] or one pressure leaves at the base values."""
    if not c.several_D:
        Ds = float(c.D[0])
        if abs(Ds - bp.reference_orifice) > 1e-12:
            res.add_note(f"one orifice (D = {Ds:g} m): p at the reference orifice "
                         f"{bp.reference_orifice:g} m uses the base orifice_length "
                         f"{bp.orifice_length:g} m.")
        else:
            res.add_note("one orifice: orifice_length not identifiable (kept).")
    if c.use_s and not c.use_P:
        res.add_note("soft passages at (nearly) one pressure or < 10 soft blocks: "
                     "pressure law not fitted, constant soft p.")


def _blocking_params(res: FitResult, est: dict, chosen, c: SimpleNamespace) -> None:
    """The [blocking] parameters the estimates determine (probabilities capped at 1,
    pressure_scale [Pa], pressure_exponent capped at 20, orifice_length [m])."""
    for key in ("p_hyd_ref", "p_hf_ref"):
        if est[key].identified:
            res.params[("blocking", key)] = min(est[key].value, 1.0)
    if chosen is not None and c.use_s:
        res.params[("blocking", "pressure_dependence")] = bool(chosen)
        if chosen:
            res.params[("blocking", "pressure_scale")] = est["pressure_scale"].value
            res.params[("blocking", "pressure_exponent")] = min(est["pressure_exponent"].value,
                                                                20.0)
    if "orifice_length" in est and math.isfinite(est["orifice_length"].value):
        res.params[("blocking", "orifice_length")] = est["orifice_length"].value
    if "friction_gain" in est and math.isfinite(est["friction_gain"].value):
        res.params[("blocking", "friction_gain")] = est["friction_gain"].value
        # the gain was fitted on the linear law unless the saturation was kept
        res.params[("blocking", "friction_saturation")] = (
            est["friction_saturation"].value if "friction_saturation" in est else math.inf)
    if "friction_gain" in est:
        # the gain fitted: on the local form where the tests chose it, else on the
        # fill's x_hf (untested too: the records hold no near counts)
        res.params[("blocking", "friction_local")] = bool(res.data.get("friction_local"))
        if res.data.get("friction_local"):
            res.params[("blocking", "local_weight")] = float(res.data["local_weight"])
    if c.use_L and "orifice_length" in est:
        # tested (kept or not): the stretch fitted, else none
        res.params[("blocking", "orifice_length_friction")] = (
            est["orifice_length_friction"].value if "orifice_length_friction" in est else 0.0)


def _blocking_glm(res: FitResult, c: SimpleNamespace) -> None:
    """Model-free cross-check: log p linear in P [kPa] per species (statsmodels
    binomial GLM, log link), in ``res.data["glm"]``; skipped on any failure."""
    if not (c.use_s and c.use_h and c.P_span > 10.0):
        return
    hard, P, k, m = c.hard, c.P, c.k, c.m
    try:
        import statsmodels.api as sm
        X = np.column_stack([(~hard).astype(float), hard.astype(float),
                             np.where(~hard, P / 1e3, 0.0)])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            glm = sm.GLM(np.column_stack([k, m - k]), X,
                         family=sm.families.Binomial(link=sm.families.links.Log())
                         ).fit(start_params=[math.log(c.k_s / c.n_s),
                                             math.log(c.k_h / c.n_h), 0.0])
        res.data["glm"] = glm
    except Exception:  # noqa: BLE001 - a cross-check only
        pass


def fit_blocking(records: list[Record], base: Params | None = None,
                 law_pressure: bool = False) -> FitResult:
    """p_hyd(P) and p_hf by maximum likelihood on the per-passage events.

    Each trial (see :func:`calibration.data.passage_events`) is Bernoulli with the
    model's law: soft p = p_hyd_ref f_D / (1 + (P/pressure_scale)^pressure_exponent),
    hard p = p_hf_ref f_D, f_D = exp(-(D - D_ref)/orifice_length), P [Pa], D [m].
    orifice_length [m] is fitted when the records span several orifices, else the
    base value is used (D_ref = the base reference_orifice). The pressure law is
    fitted when the soft trials span a pressure range and hold >= 10 blocks; it is
    kept (pressure_dependence = true) only if a likelihood-ratio test against a
    constant soft p rejects the constant at 5 %. Wald intervals on the log scale
    from the numerical Hessian. A species with trials but no block gets an upper
    bound; a species without trials is not identified. Also gives the ratio
    p_hf_ref/p_hyd_ref and a log-linear binomial GLM (statsmodels, log link) of
    log p on species and P as a model-free cross-check (``data["glm"]``).

    ``law_pressure``: each trial at the base pressure law's P(h) [Pa] at its fill
    height, the pressure the model applies, rather than at the record's flowing
    pressure (:func:`calibrate` does so with the fitted law: a Janssen law misses a
    DEM's flowing P(h) by up to 20 % at some heights (x 1.2 at 2-10 cm, x 0.92 at
    20-30 cm), and a p(P) fitted on the measured P, applied at the law's, would move
    the clogs by that error)."""
    bp = _base(base).blocking
    res = FitResult("blocking")
    ev = _blocking_events(records, res, _base(base).reservoir.radius,
                          _base(base).pressure if law_pressure else None)
    if not ev:
        res.add_note("no record with per-passage species: p_hyd and p_hf not identified.")
        for k in ("p_hyd_ref", "p_hf_ref"):
            res.estimates[k] = _unidentified(0, "", "no passage events")
        return res
    e = pd.concat(ev, ignore_index=True)
    res.n = len(e)
    res.data["events"] = e
    c = _blocking_counts(e, bp)
    pre = res.note
    fits, chosen = _blocking_laws(res, c, bp)
    est: dict = {}
    if fits:
        _blocking_local(res, fits, chosen, c, bp)
        if res.data.get("friction_local"):
            # the law's parts tested again on the local form (the fill's form may have
            # leant on them to mimic it): its notes replace the first pass's
            c.w = res.data["local_weight"]
            c.local = "local" if c.w == 1.0 else "weighted"
            tests = ("lr_pressure", "lr_saturation", "lr_stretch")
            res.data["fill_form"] = {k: res.data.pop(k) for k in tests if k in res.data}
            res.note = pre
            fits, chosen = _blocking_laws(res, c, bp)
            res.add_note(_fill_pass_note(res.data["fill_form"]))
        est = _blocking_fitted(res, fits, chosen, c)
    _blocking_bounds(est, c)
    res.estimates = est
    res.data.update(n_soft=c.n_s, n_hard=c.n_h, k_soft=c.k_s, k_hard=c.k_h)
    _blocking_scope_notes(res, c, bp)
    _blocking_params(res, est, chosen, c)
    _blocking_glm(res, c)
    return res


def bp_pressure_ok(P: np.ndarray, bp) -> bool:
    """Whether the soft pressure law can be fitted: a pressure span above 10 Pa
    (the caller also asks for >= 10 soft blocks)."""
    return float(np.ptp(P)) > 10.0


# -------------------------------------------------------------- Thomas-Durian, Eq. 2
def fit_thomas_durian(records: list[Record], threshold: float | None = None) -> FitResult:
    """Blocking probability p from the avalanche sizes (Appendix A): p = 1/<s> with
    an exact 95 % interval, pooled over the records. Avalanches are separated by
    stops >= threshold [s] (default: each record's analysis.stop_threshold)."""
    sizes = np.concatenate([analysis.avalanche_sizes(r, threshold) for r in records]) \
        if records else np.zeros(0)
    res = FitResult("thomas_durian", n=int(sizes.size))
    res.data["sizes"] = sizes
    if sizes.size == 0:
        res.estimates["p"] = _unidentified(0, "", "no complete avalanche")
        res.add_note("no avalanche ended by a stop: p not identified.")
        return res
    td = analysis.thomas_durian(sizes)
    se = td["p_mle"] * math.sqrt(max(1 - td["p_mle"], 0) / sizes.size)
    res.estimates["p"] = Estimate(td["p_mle"], se, td["ci"], int(sizes.size), "",
                                  "1/<s>; a mean over species and fill pressure")
    res.estimates["p_fit"] = Estimate(td["p_fit"], math.nan, (math.nan, math.nan),
                                      int(sizes.size), "", "exponent fit of Pi(S), no interval")
    res.add_note("avalanches only end at stops >= the threshold, so p is the "
                 "probability of a significant stop per grain.")
    return res


def fit_eq2(records: list[Record], threshold: float | None = None) -> FitResult:
    """p_hf/p_hyd from the arch composition by Eq. 2, per mixture x_hf [-]: the
    records of one composition are pooled (their hard and arch grains summed), each
    composition with 0 < x_hf < 1 gives ``X_hf_x=<x>`` and ``ratio_x=<x>`` (Wilson
    interval of X transformed by Eq. 2), and ``ratio`` combines them on the log scale
    (inverse-variance weights). Records at x_hf = 0 or 1 are skipped (Eq. 2 is
    undefined there), and the note says how many."""
    from clogmodel.laws import eq2_ratio
    res = FitResult("eq2")
    groups: dict = {}
    for r in records:
        x = round(float(r.scene.x_hf), 9)
        h = analysis.hard_fraction_in_arches(r, threshold=threshold)
        g = groups.setdefault(x, [0, 0, 0])
        g[0] += h["hard"]
        g[1] += h["grains"]
        g[2] += 1
    return _eq2_combine(res, groups, "X(1-x)/(x(1-X)); arch grains besides the completing "
                        "one follow Eq. 1 only approximately")


def _eq2_combine(res: FitResult, groups: dict, note: str) -> FitResult:
    """Eq. 2 per composition of ``groups`` ({x_hf: [hard, grains, records]}) and the
    ratio combined over the compositions on the log scale, into ``res``."""
    from clogmodel.laws import eq2_ratio
    skipped = sum(g[2] for x, g in groups.items() if not 0 < x < 1)
    if skipped:
        res.add_note(f"{skipped} record(s) at x_hf = 0 or 1 skipped (Eq. 2 undefined there).")
    logs, ws = [], []
    for x in sorted(groups):
        hard, grains, nrec = groups[x]
        if not 0 < x < 1:
            continue
        res.n += grains
        if grains == 0:
            res.add_note(f"x_hf = {x:g}: no arch compositions.")
            continue
        X = hard / grains
        lo, hi = analysis.binomial_ci(hard, grains)
        r = float(eq2_ratio(X, x))
        ci = (float(eq2_ratio(lo, x)), float(eq2_ratio(hi, x)))
        res.estimates[f"X_hf_x={x:g}"] = Estimate(X, math.sqrt(X * (1 - X) / grains), (lo, hi),
                                                 grains, "", f"{nrec} record(s)")
        ok = 0 < ci[0] and math.isfinite(ci[1]) and r > 0
        se_log = (math.log(ci[1]) - math.log(ci[0])) / (2 * Z) if ok else math.nan
        res.estimates[f"ratio_x={x:g}"] = Estimate(r, r * se_log if ok else math.nan, ci, grains,
                                                   "", "X(1-x)/(x(1-X))")
        if ok and se_log > 0:
            logs.append(math.log(r))
            ws.append(1 / se_log ** 2)
    res.data["groups"] = groups
    if not logs:
        res.estimates["ratio"] = _unidentified(res.n, "", "needs 0 < x_hf < 1 and arches")
        res.add_note("Eq. 2 undefined here (x_hf at 0 or 1, or no arch compositions).")
        return res
    w = np.asarray(ws)
    lm = float(np.dot(w, logs) / w.sum())
    sl = float(1 / math.sqrt(w.sum()))
    if len(logs) > 1:
        q = float(np.dot(w, (np.asarray(logs) - lm) ** 2))
        pq = float(stats.chi2.sf(q, len(logs) - 1))
        res.data["heterogeneity"] = (q, pq)
        note += (f"; {len(logs)} compositions combined on the log scale (heterogeneity "
                 f"chi2 = {q:.2g}, p = {pq:.2g})")
    if len(logs) == 1:   # keep the single-mixture names of earlier versions
        x1 = [k for k in res.estimates if k.startswith("X_hf_x=")][0]
        res.estimates["X_hf"] = res.estimates[x1]
    res.estimates["ratio"] = Estimate(math.exp(lm), math.exp(lm) * sl, _log_ci(lm, sl),
                                      res.n, "", note)
    return res


def fit_arch_sites(records: list[Record], base: Params | None = None,
                   threshold: float | None = None, law_pressure: bool = False) -> FitResult:
    """p_hf/p_hyd of the arch's sites besides the completing grain (``arch.site_ratio``
    [-] at blocking.reference_orifice, its rise with D, ``arch.site_ratio_length`` [m],
    and with pressure, ``arch.site_pressure``) on their composition: the hard grains
    among the arch grains of each significant clog with a known completing grain, that
    grain left out. Each site is hard with the weight x r / (x r + 1 - x), x the hard
    share of the grains near the orifice as the completing grain arrived (the model
    draws the sites there: :func:`calibration.data.arrival_near` over the reservoir the
    base's radius holds), the fill's x_hf where a record does not say. Where every x is
    the fill's, r is Eq. 2 per composition, combined (``ratio``, as :func:`fit_eq2`);
    else the maximum-likelihood r over all clogs (a logistic fit with offset logit x).
    Where the base's soft blocking falls with pressure, r times its factor (1 +
    (P/P_c)^n)^w is tested (:func:`_sites_pressure`). Per (composition, orifice) the
    same; log r against D by weighted least squares, the slope kept when a z test
    rejects a zero slope at 5 %. A DEM's completing grains are enriched more than the
    rest of their arch (ratios about 4.7 and 3), which one ratio for every site cannot
    hold, and its wider arches hold more hard grains. ``law_pressure``: each clog's
    pressure [Pa] the base pressure law's P(h) at its fill height (as
    :func:`fit_blocking`'s), else the record's flowing pressure."""
    bb = _base(base)
    D_ref = bb.blocking.reference_orifice
    res = FitResult("arch_sites")
    groups: dict = {}
    sites: dict = {}          # (x_hf, D): [hard sites, sites, local x, P [Pa]] per clog
    local = False
    for r in records:
        c = analysis.significant_clogs(r, threshold)
        other = other_arch_sites(r, c)
        if other is None:
            continue        # a record without arch compositions (a mass curve)
        ok, hard, n_sites = other
        sc = r.scene
        x = round(float(sc.x_hf), 9)
        xl = clog_near_share(r, c[ok], bb.reservoir.radius)
        local |= bool(np.any(np.isfinite(xl)))
        g = groups.setdefault(x, [0, 0, 0])
        g[0] += int(hard.sum())
        g[1] += int(n_sites.sum())
        g[2] += 1
        if law_pressure:      # the base law's P(h) at each clog: the model's pressure
            P = orifice_pressure(sc, bb.pressure, physics_fill_height(
                sc, (r.n_grains - c["n_out"].to_numpy(np.int64)[ok]).astype(float)))
        else:
            P = clogs_flowing_pressure(r, c)[ok] if "pressure" in c else np.zeros(ok.sum())
        d = sites.setdefault((x, round(float(sc.silo.orifice), 9)), [[], [], [], []])
        for v, a in zip(d, (hard, n_sites, np.where(np.isfinite(xl), xl, x),
                            np.maximum(np.nan_to_num(P), 0.0))):
            v.append(a)
    mix = {key: [np.concatenate(a) for a in v] for key, v in sites.items() if 0 < key[0] < 1}
    lp = _sites_pressure(res, mix, bb.blocking) if local else None
    if not local:
        _eq2_combine(res, groups, "X(1-x)/(x(1-X)) of the arch grains besides the "
                     "completing one")
    else:
        _sites_local(res, mix, groups, lp)
    e = res.estimates.get("ratio")
    if e is None or not e.identified or not (math.isfinite(e.value) and e.value > 0):
        return res
    res.params[("arch", "site_ratio")] = e.value
    res.params[("arch", "site_ratio_length")] = math.inf
    # the ratio fitted without the pressure factor unless its test kept it
    res.params[("arch", "site_pressure")] = lp is not None
    res.params[("arch", "site_pressure_exponent")] = res.data.get("site_pressure_w", 1.0)
    if lp is not None or local:
        _sites_vs_D_joint(res, mix, bb.blocking, D_ref, lp is not None)
    else:
        rows = []
        for (x, D), (h, n, xl, P) in mix.items():
            fit = _site_mle(h, n, xl)
            if fit is not None:
                rows.append((D,) + fit)
        _arch_sites_vs_D(res, rows, D_ref)
    return res


def clog_near_share(r: Record, clogs: pd.DataFrame, radius: float) -> np.ndarray:
    """The hard share [-] of the grains near the orifice as each of the clogs ``clogs``
    saw its completing grain arrive (:func:`calibration.data.clogs_arrival_near` over
    the grains the half circle of ``radius`` [m] holds at the clog's fill height,
    :func:`near_capacity`); nan where unknown."""
    try:
        n = clogs_arrival_near(r, clogs).astype(float)
    except (KeyError, ValueError):
        return np.full(len(clogs), math.nan)
    h = physics_fill_height(r.scene, r.n_grains - clogs["n_out"].to_numpy(float))
    return np.where(n >= 0, np.minimum(n / near_capacity(r, radius, h), 1.0), math.nan)


def _site_mle(h, n, x, lp=None):
    """(log r, its se) of arch sites each hard with q = r x / (r x + 1 - x) at hard
    share ``x`` [-] (times the pressure factor e^lp on r where given); None when the
    sites are all soft or all hard."""
    off = logit_offset(x) + (0.0 if lp is None else lp)
    fit = site_logistic(h, n, off)
    if fit is None:
        return None
    return float(fit[0][0]), math.sqrt(fit[1][0, 0])


def _sites_pressure(res: FitResult, mix: dict, bp):
    """Where the base's soft blocking falls with pressure: does the site ratio rise with
    it as the soft blocking law's factor, r (1 + (P/P_c)^n)^w? w fitted against w = 0
    and w = 1 (likelihood-ratio tests at 5 %); kept (arch.site_pressure: the arch's
    other soft grains squeezed through as the completing one is) if w = 0 is
    rejected and 0 < w <= 10 (the exponent's bound; a negative w, sites softer under
    pressure, is no law of this form), at w = 1 (the soft law's own factor) where that
    is not rejected, else at the fitted w (arch.site_pressure_exponent); the ratio's
    interval is then the joint fit's (``res.data["site_ratio_joint_se"]``), and the
    per-orifice ratios' are widened by the same factor. Returns the kept factor's log as a
    function of P [Pa], or None; (LR, p) of both, w and its se in
    ``res.data["lr_site_pressure"]``, the kept w in ``res.data["site_pressure_w"]``."""
    if not bp.pressure_dependence or not mix:
        return None

    def lp(P):
        with np.errstate(over="ignore"):
            return np.log(np.minimum(soft_pressure_factor(P, bp.pressure_scale,
                                                          bp.pressure_exponent), 1e12))
    h, n, x, P = (np.concatenate([v[i] for v in mix.values()]) for i in range(4))
    off, z = logit_offset(x), lp(P)
    if np.ptp(z) <= 0:
        return None
    f0, f1, fw = (site_logistic(h, n, off), site_logistic(h, n, off + z),
                  site_logistic(h, n, off, z))
    if f0 is None or f1 is None or fw is None:
        return None
    lr0, lr1 = 2 * (fw[2] - f0[2]), 2 * (fw[2] - f1[2])
    p0, p1 = (float(stats.chi2.sf(max(v, 0.0), 1)) for v in (lr0, lr1))
    w, sw = float(fw[0][1]), math.sqrt(fw[1][1, 1])
    res.data["lr_site_pressure"] = (lr0, p0, lr1, p1, w, sw)
    keep = p0 < 0.05 and 0 < w <= 10    # a falling or a runaway w: no law kept
    wk = 1.0 if p1 >= 0.05 else w
    res.estimates["site_pressure_weight"] = Estimate(
        w, sw, (w - Z * sw, w + Z * sw), int(n.sum()), "",
        f"r (1 + (P/P_c)^n)^w, the soft blocking law's P_c and n; LR tests w = 0 p = "
        f"{p0:.2g}, w = 1 p = {p1:.2g}: " + (f"kept, w = {wk:.3g} (site_pressure)" if keep
                                             else "no pressure dependence"))
    if not keep:
        return None
    res.data["site_pressure_w"] = wk
    if wk != 1.0:   # w estimated with r: r's interval is the joint fit's, not r's at w
        res.data["site_ratio_joint_se"] = math.sqrt(fw[1][0, 0])
    return lambda P: wk * lp(P)


def _sites_local(res: FitResult, mix: dict, groups: dict, lp=None) -> None:
    """The site ratio over all clogs of mixtures at their local hard shares (the
    maximum-likelihood r, :func:`_site_mle`; at zero pressure where ``lp`` gives the
    pressure factor's log), and the hard share of the sites per composition, into
    ``res``."""
    skipped = sum(g[2] for x, g in groups.items() if not 0 < x < 1)
    if skipped:
        res.add_note(f"{skipped} record(s) at x_hf = 0 or 1 skipped (no site ratio there).")
    for xf, (hard, grains, nrec) in sorted(groups.items()):
        if 0 < xf < 1 and grains:
            X = hard / grains
            res.estimates[f"X_hf_x={xf:g}"] = Estimate(
                X, math.sqrt(X * (1 - X) / grains), analysis.binomial_ci(hard, grains),
                grains, "", f"{nrec} record(s)")
            res.n += grains
    res.data["groups"] = groups
    h, n, x, P = ([v[i] for v in mix.values()] for i in range(4))
    fit = _site_mle(np.concatenate(h), np.concatenate(n), np.concatenate(x),
                    None if lp is None else lp(np.concatenate(P))) if h else None
    if fit is None:
        res.estimates["ratio"] = _unidentified(res.n, "", "needs 0 < x_hf < 1 and arches "
                                               "with hard and soft sites")
        return
    lm, sl = fit
    joint = res.data.get("site_ratio_joint_se")
    sl = sl if joint is None else max(sl, joint)
    res.estimates["ratio"] = Estimate(math.exp(lm), math.exp(lm) * sl, _log_ci(lm, sl),
                                      res.n, "", "maximum likelihood at each clog's hard "
                                      "share near the orifice"
                                      + ("; at zero pressure" if lp is not None else "")
                                      + ("; interval of the joint fit with the pressure "
                                         "factor's exponent" if joint is not None else ""))


def _write_sites_vs_D(res: FitResult, a: float, sa: float, b: float, sb: float,
                      D_ref: float, note: str) -> None:
    """The kept rise of the site ratio with D: log r = a + b (D - D_ref) [mm] (se sa,
    sb) as site_ratio = e^a at D_ref [m] and site_ratio_length = 1 mm / b [m]."""
    res.estimates["site_ratio_at_reference"] = Estimate(
        math.exp(a), math.exp(a) * sa, _log_ci(a, sa), res.n, "", f"at D = {D_ref:g} m; {note}")
    lo, hi = b - Z * sb, b + Z * sb
    res.estimates["site_ratio_length"] = Estimate(
        1e-3 / b, 1e-3 * sb / b ** 2, (1e-3 / hi, 1e-3 / lo if lo > 0 else math.inf),
        res.n, "m", "r(D) = site_ratio exp((D - D_ref)/site_ratio_length)")
    res.params[("arch", "site_ratio")] = math.exp(a)
    res.params[("arch", "site_ratio_length")] = 1e-3 / b


def _sites_vs_D_joint(res: FitResult, mix: dict, bp, D_ref: float, pressure: bool) -> None:
    """The sites' rise with D fitted with everything else at once, over every clog of
    ``mix``: sites hard with q = sigmoid(a + b (D - D_ref)[mm] + w z + logit x), z the
    log of the soft blocking law's pressure factor (with w free where
    :func:`_sites_pressure` fitted it, at 1 where it kept the law's own factor, absent
    where it kept none). One fit, so the intervals of a and b hold w's uncertainty
    (per-orifice ratios at a fixed w would not, and widening them all by w's share
    would take the slope's precision away too). b kept (site_ratio = e^a,
    site_ratio_length = 1 mm / b, and the joint w) when its z test gives p < 0.05 and
    b > 0."""
    if len({key[1] for key in mix}) < 2:
        return
    h, n, x, P, D = (np.concatenate(v) for v in zip(*[
        (hh, nn, xx, PP, np.full(len(hh), key[1])) for key, (hh, nn, xx, PP) in mix.items()]))
    off = logit_offset(x)
    cols = [(D - D_ref) * 1e3]
    w = res.data.get("site_pressure_w") if pressure else None
    if w is not None:
        with np.errstate(over="ignore"):
            z = np.log(np.minimum(soft_pressure_factor(P, bp.pressure_scale,
                                                       bp.pressure_exponent), 1e12))
        if w == 1.0:
            off = off + z
        else:
            cols.append(z)
    fit = site_logistic(h, n, off, np.column_stack(cols))
    if fit is None:
        return
    th, cov, _ = fit
    a, b, sa, sb = th[0], th[1], math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
    pval = float(2 * stats.norm.sf(abs(b) / sb))
    res.data["site_ratio_vs_D"] = (a, b, cov, pval)
    note = (f"log ratio vs D (one fit over every clog{', with w' if len(cols) > 1 else ''}):"
            f" slope {b:.3g} +- {sb:.2g} per mm, z test p = {pval:.2g}")
    if not (pval < 0.05 and b > 0):
        res.add_note(note + ": no D dependence kept (site_ratio_length = inf).")
        return
    _write_sites_vs_D(res, a, sa, b, sb, D_ref, note)
    if len(cols) > 1 and 0 < th[2] <= 10:
        sw = math.sqrt(cov[2, 2])
        res.estimates["site_pressure_weight_with_D"] = Estimate(
            th[2], sw, (th[2] - Z * sw, th[2] + Z * sw), res.n, "",
            "w fitted with the D slope (written)")
        res.params[("arch", "site_pressure_exponent")] = float(th[2])


def _arch_sites_vs_D(res: FitResult, rows: list, D_ref: float) -> None:
    """log ratio = a + b (D - D_ref) [mm] over the (x_hf, D) groups' (D [m], log r, se)
    ``rows``, weights 1/se^2; b kept (site_ratio = e^a at D_ref, site_ratio_length =
    1 mm / b) when its z test gives p < 0.05 and b > 0."""
    if len({r[0] for r in rows}) < 2:
        return
    D, y, se = (np.array(v) for v in zip(*rows))
    M = np.column_stack([np.ones_like(D), (D - D_ref) * 1e3])
    W = 1 / se ** 2
    cov = np.linalg.inv(M.T @ (M * W[:, None]))
    a, b = cov @ (M.T @ (W * y))
    sb = math.sqrt(cov[1, 1])
    pval = float(2 * stats.norm.sf(abs(b) / sb))
    res.data["site_ratio_vs_D"] = (a, b, cov, pval)
    note = f"log ratio vs D: slope {b:.3g} +- {sb:.2g} per mm, z test p = {pval:.2g}"
    if pval < 0.05 and b > 0:
        _write_sites_vs_D(res, a, math.sqrt(cov[0, 0]), b, sb, D_ref, note)
    else:
        res.add_note(note + ": no D dependence kept (site_ratio_length = inf).")


# ------------------------------------------------------------------------ crowding
CROWD_BIN = 0.05        # [m] height bins of the crowding fit
CROWD_MIN_N = 20        # intervals of each class a record's bin needs


def _crowding_bins(records: list[Record], thr: float) -> list:
    """Per 5 cm bin of fill height [m]: (lower edge [m], log of the crowded/uncrowded
    mean passing time, its se), the log ratios of each record's bin (crowded: more
    than thr hard grains near the orifice) pooled over the records by inverse
    variance, so that composition, friction and pressure are the same on both sides
    of every ratio (pooled passages of several compositions would read the slower
    flow of the richer mixtures as crowding)."""
    acc: dict = {}
    for r in records:
        if r.scene.x_hf <= 0:
            continue
        iv = passing_intervals(r)
        if iv.dt.size == 0 or (iv.near < 0).all():
            continue
        b = np.floor(iv.height / CROWD_BIN).astype(np.int64)
        for k in np.unique(b):
            m = b == k
            c, u = iv.dt[m & (iv.near > thr)], iv.dt[m & (iv.near <= thr)]
            if c.size < CROWD_MIN_N or u.size < CROWD_MIN_N:
                continue
            se2 = (c.var(ddof=1) / (c.size * c.mean() ** 2)
                   + u.var(ddof=1) / (u.size * u.mean() ** 2))
            acc.setdefault(int(k), []).append((math.log(c.mean() / u.mean()), se2))
    out = []
    for k in sorted(acc):
        w = np.array([1 / v for _, v in acc[k]])
        lr = float(np.dot(w, [x for x, _ in acc[k]]) / w.sum())
        out.append((k * CROWD_BIN, lr, float(1 / math.sqrt(w.sum()))))
    return out


def _crowding_onset(bins: list) -> int:
    """The index of the bin where crowding sets in: the change point that fits the log
    ratios best (weighted least squares) as 0 below it and one constant from it up."""
    lr = np.array([b[1] for b in bins])
    w = np.array([1 / b[2] ** 2 for b in bins])
    best, start = math.inf, 0
    for i in range(len(bins)):
        L = np.dot(w[i:], lr[i:]) / w[i:].sum()
        sse = float(np.dot(w[:i], lr[:i] ** 2) + np.dot(w[i:], (lr[i:] - L) ** 2))
        if sse < best:
            best, start = sse, i
    return start


def fit_crowding(records: list[Record], base: Params | None = None) -> FitResult:
    """The slowing of the flow by hard grains crowding the orifice (flow.crowding_*)
    from the records' exits with their hard grains near the orifice: per 5 cm height
    bin the crowded (more than crowding_threshold near, the base's) over the uncrowded
    mean passing time within each record (:func:`_crowding_bins`). crowding_min_height
    [m] is the change point of the log ratios (0 below, one constant above:
    :func:`_crowding_onset`);
    crowding_slowdown = 1 - 1/ratio from the inverse-variance mean of the log ratios
    above it. Crowding is kept (flow.crowding = true) only when that ratio's 95 %
    interval lies above 1. Records without per-exit hard counts (hard_near) or pure
    fills say nothing."""
    fp = _base(base).flow
    res = FitResult("crowding")
    bins = _crowding_bins(records, fp.crowding_threshold)
    res.data["bins"] = bins
    if not bins:
        res.add_note("no exits with hard grains near the orifice counted: crowding kept.")
        for key in ("crowding_slowdown", "crowding_min_height"):
            res.kept[("flow", key)] = "no per-exit hard counts in the records"
        return res
    start = _crowding_onset(bins)
    above = bins[start:]
    w = np.array([1 / se ** 2 for *_, se in above])
    lr = float(np.dot(w, [b[1] for b in above]) / w.sum())
    sl = float(1 / math.sqrt(w.sum()))
    res.n = len(above)
    h0 = float(above[0][0])
    ratio, lo, hi = math.exp(lr), math.exp(lr - Z * sl), math.exp(lr + Z * sl)
    res.estimates["crowded_time_ratio"] = Estimate(
        ratio, ratio * sl, (lo, hi), len(above), "",
        f"mean passing time with > {fp.crowding_threshold:g} hard grains near over "
        f"without, {len(above)} bins of {CROWD_BIN:g} m from {h0:g} m up")
    res.estimates["crowding_slowdown"] = Estimate(1 - 1 / ratio, sl / ratio, (1 - 1 / lo,
                                                  1 - 1 / hi), len(above), "")
    res.estimates["crowding_min_height"] = Estimate(h0, math.nan, (h0, h0), len(bins), "m",
                                                    "the change point of the log ratios "
                                                    "over the height bins")
    if lo > 1:
        res.params[("flow", "crowding")] = True
        res.params[("flow", "crowding_slowdown")] = min(1 - 1 / ratio, 0.99)
        res.params[("flow", "crowding_min_height")] = h0
    else:
        res.add_note("crowded passages not significantly slower: crowding off.")
        res.params[("flow", "crowding")] = False
    return res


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
                         mixture_friction(sc)))
    return pd.DataFrame(rows, columns=["record", "D", "d", "x_hf", "areal", "g", "P", "h",
                                       "W", "se", "grains", "W_rec", "xmu"])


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


LINEAR_FLOW = ("friction_slowdown",)   # flow parameters fitted on their natural scale


def _beverloo_model(pts: pd.DataFrame, fp) -> SimpleNamespace:
    """The Beverloo law W [kg/s] on the points as a function of the log parameters,
    which of k, G and the hard suppression the data identify, the bounds and the start
    point."""
    D, d, x, A, g, P = (pts[c].to_numpy(float) for c in ("D", "d", "x_hf", "areal", "g", "P"))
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
        (["softness_exponent"] if fit_a else []) + (["friction_slowdown"] if fit_F else [])

    def model_nat(_, *th):
        kw = dict(zip(names, th))
        C = kw["beverloo_c"]
        k = kw.get("beverloo_k", fp.beverloo_k)
        G = kw.get("softness_gain", fp.softness_gain)
        s = np.exp(-x / kw["hard_suppression"]) / fp.softness_pressure if fit_S else supp
        a = kw.get("softness_exponent", fp.softness_exponent)
        F = kw.get("friction_slowdown", fp.friction_slowdown)
        return beverloo_rate(C * (1 + G * s * P) ** a * np.exp(-F * xmu), A, g, D, k * d)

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
    return SimpleNamespace(names=names, model=model, fit_k=fit_k, fit_G=fit_G, fit_S=fit_S,
                           fit_a=fit_a, fit_F=fit_F, lo=lo, hi=hi, lp0=lp0)


def _beverloo_estimates(res: FitResult, names, th, cov, hi, tq: float, n: int) -> None:
    """C, k, G [-] from the log-scale fit: t intervals transformed back, 0 where the
    fit ran to zero; sets the [flow] parameters."""
    for i, nm in enumerate(names):
        s = float(math.sqrt(cov[i, i])) if np.isfinite(cov[i, i]) else math.nan
        if nm in LINEAR_FLOW:       # a natural-scale parameter: a plain t interval
            v = float(th[i])
            res.estimates[nm] = Estimate(v, s, (v - tq * s, v + tq * s), n, "",
                                         "t interval; C x exp(-friction_slowdown x_hf "
                                         "mu_hyd-hf)")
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


def fit_beverloo(records: list[Record], base: Params | None = None,
                 chunk: int = 500, seed: int = 0, law_pressure: bool = False) -> FitResult:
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
    W(h) would follow the law's error)."""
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
    bm = _beverloo_model(pts, fp)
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


# ----------------------------------------------------------------------- pressure
def _pressure_rows(records: list[Record]) -> list:
    """Per record (x_hf, L [m], se of L [m], kind): the Janssen screening length by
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
        if np.all(np.abs(P) < 1e-9):
            rows.append((sc.x_hf, 0.0, 0.0, "none"))
            continue
        hyd = np.abs(P - rho_g * h).max() <= 1e-9 * max(P.max(), 1.0)
        if hyd:
            rows.append((sc.x_hf, math.inf, 0.0, "hydrostatic"))
            continue
        try:
            (L,), cov = optimize.curve_fit(lambda hh, L: janssen_pressure(rho_g, L, hh), h, P,
                                           p0=[max(h.max(), 0.05)], bounds=(1e-5, 1e5))
            sL = float(math.sqrt(cov[0, 0])) if np.isfinite(cov[0, 0]) else 0.0
        except (RuntimeError, ValueError):
            continue
        rows.append((sc.x_hf, float(L), sL, "janssen"))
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
    from .data import arrival_near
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


def fit_pressure(records: list[Record], base: Params | None = None) -> FitResult:
    """Janssen screening lengths from the pressure series P(h) [Pa] vs [m].

    Each record: L [m] by least squares of P = rho0 phi g L (1 - exp(-h/L)). Records
    of several mixtures: 1/L = (1-x)/L_soft + x/L_hard by least squares; one mixture
    with x > 0: L_soft from L with the base L_hard. Records whose pressure was not
    measured (converted mass curves) are skipped."""
    pp = _base(base).pressure
    res = FitResult("pressure")
    rows = _pressure_rows(records)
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


# ------------------------------------------------------------------------ arches
ARCH_NODE_MIN = 30   # arches a measured node of the size table needs


def fit_arch_sizes(records: list[Record], base: Params | None = None) -> FitResult:
    """Arch size distribution (sizes 2..6) against rho = D/d [-]: shares with 95 %
    Wilson intervals per rho. ``params`` merges the measured rows into the base
    table: an orifice with at least ARCH_NODE_MIN arches is a node (a node of 3 or 10
    arches is noise, not a distribution: the sparser ones give none, and the note says
    so), the base nodes within the measured span (or within 0.05 of a measured rho)
    are dropped, and the outermost nodes' distributions hold to the span's ends."""
    ap = _base(base).arch
    res = FitResult("arch_sizes")
    tab = {}
    for r in records:
        c = r.clogs
        s = c["arch_size"].to_numpy()
        s = s[(s >= 2) & (s <= 6)]
        if s.size == 0:
            continue
        rho = round(r.scene.silo.orifice / r.scene.diameter, 4)
        tab.setdefault(rho, np.zeros(5, int))
        tab[rho] += np.bincount(s - 2, minlength=5)
    res.data["table"] = tab
    if not tab:
        res.add_note("no arch sizes recorded: arch table kept.")
        return res
    for rho, cnt in sorted(tab.items()):
        n = int(cnt.sum())
        res.n += n
        for j in range(5):
            lo, hi = analysis.binomial_ci(int(cnt[j]), n)
            p = cnt[j] / n
            res.estimates[f"rho={rho:g},size={j + 2}"] = Estimate(
                float(p), math.sqrt(p * (1 - p) / n), (lo, hi), n)
    nodes = {float(v): list(map(float, w)) for v, w in zip(ap.size_nodes, ap.size_weights)}
    dense = {rho: cnt for rho, cnt in tab.items() if cnt.sum() >= ARCH_NODE_MIN}
    sparse = sorted(set(tab) - set(dense))
    if sparse:
        res.add_note(f"orifices with fewer than {ARCH_NODE_MIN} arches give no node of the "
                     "size table: " + ", ".join(f"rho {r:g} ({int(tab[r].sum())})"
                                               for r in sparse) + ".")
    if dense:
        lo_all, hi_all = min(tab), max(tab)
        for v in [v for v in nodes if lo_all - 0.05 <= v <= hi_all + 0.05]:
            del nodes[v]
        for rho, cnt in dense.items():
            nodes[float(rho)] = [float(c) / float(cnt.sum()) for c in cnt]
        # the outermost dense distributions hold to the ends of the measured span
        nodes.setdefault(float(lo_all), nodes[float(min(dense))])
        nodes.setdefault(float(hi_all), nodes[float(max(dense))])
    keys = sorted(nodes)
    res.params[("arch", "size_nodes")] = keys
    res.params[("arch", "size_weights")] = [nodes[k] for k in keys]
    return res


def _lateral_pmf(size: int, n_hard: int, w: float) -> np.ndarray:
    """P(j hard grains on the 2 lateral sites) when n_hard hard grains are placed one
    by one, each on a free site with weight w (lateral) or 1 (central)."""
    prob = np.zeros(3)
    prob[0] = 1.0
    for step in range(n_hard):
        new = np.zeros(3)
        for j in range(3):
            if prob[j] == 0:
                continue
            lat_free = 2 - j
            cen_free = size - 2 - (step - j)
            tot = w * lat_free + cen_free
            if tot <= 0:
                continue
            if lat_free > 0:
                new[j + 1] += prob[j] * w * lat_free / tot
            if cen_free > 0:
                new[j] += prob[j] * cen_free / tot
        prob = new
    return prob


def fit_lateral_weight(records: list[Record], base: Params | None = None) -> FitResult:
    """Lateral-site preference w [-] of hard grains in arches, by maximum likelihood
    of the number of hard grains on the two lateral sites given the arch size and
    its hard grains (sequential weighted placement, as in the model). Arches of size
    2, or all soft or all hard, carry no information."""
    res = FitResult("lateral_weight")
    cnt: dict = {}
    for r in records:
        c = r.clogs
        s, h, j = (c[k].to_numpy() for k in ("arch_size", "arch_hard", "arch_hard_lateral"))
        ok = (s >= 3) & (h > 0) & (h < s) & (j >= 0)
        for key in zip(s[ok], h[ok], j[ok]):
            key = tuple(int(v) for v in key)
            cnt[key] = cnt.get(key, 0) + 1
    n = sum(cnt.values())
    res.n = n
    obs_lat = sum(j * c for (_, _, j), c in cnt.items())
    obs_hard = sum(h * c for (_, h, _), c in cnt.items())
    res.data.update(counts=cnt, lateral_share=obs_lat / obs_hard if obs_hard else math.nan)
    if n == 0:
        res.estimates["lateral_weight"] = _unidentified(0, "", "no informative arch")
        res.add_note("no arch with both species on >= 3 sites: lateral_weight kept.")
        return res
    keys = list(cnt)
    c = np.array([cnt[k] for k in keys], float)

    def nll(lw):
        w = math.exp(lw)
        p = np.array([_lateral_pmf(s, h, w)[j] for s, h, j in keys])
        return -float(np.sum(c * np.log(np.maximum(p, 1e-300))))

    opt = optimize.minimize_scalar(nll, bounds=(-8, 8), method="bounded",
                                   options={"xatol": 1e-7})
    lw = float(opt.x)
    eps = 1e-3
    curv = (nll(lw + eps) - 2 * nll(lw) + nll(lw - eps)) / eps ** 2
    if abs(lw) > 7.9 or curv <= 0:
        res.estimates["lateral_weight"] = Estimate(math.exp(lw), math.nan,
                                                   (math.nan, math.nan), n, "",
                                                   "at the search bound: not identified")
        res.add_note("lateral weight at a bound (all hard grains lateral or central).")
        return res
    se = 1 / math.sqrt(curv)
    res.estimates["lateral_weight"] = Estimate(math.exp(lw), math.exp(lw) * se,
                                               _log_ci(lw, se), n, "",
                                               "weight of a lateral site, central = 1")
    res.params[("arch", "lateral_weight")] = math.exp(lw)
    return res


# ------------------------------------------------------------------------ release
def _lomax_parts(t, scale, alpha):
    z = np.log1p(t / scale)
    logS = -alpha * z
    logf = math.log(alpha) - np.log(scale) - (alpha + 1) * z
    return logf, logS


NO_RELEASE_ENGINES = ("dem_reference",)   # engines whose clogs cannot release by themselves
RELEASE_KEYS = ("permanent_soft", "permanent_per_hard", "scale", "hard_factor", "tail_exponent")


def _release_drop_dem(records: list[Record], res: FitResult) -> list[Record] | None:
    """The records without the DEM's (said in a note); None when only DEM records
    were given (then every release key is in ``kept``)."""
    dem = [r for r in records if r.meta.get("engine") in NO_RELEASE_ENGINES]
    if not dem:
        return records
    records = [r for r in records if r.meta.get("engine") not in NO_RELEASE_ENGINES]
    why = (f"{len(dem)} DEM record(s) ({', '.join(sorted({r.engine for r in dem}))}) left "
           "out: Hertz-Mindlin grains have no viscoelastic relaxation and the protocol "
           "flushes every stop, so a DEM clog never dissolves by itself; the release law "
           "must come from experiments (the paper's Fig. 8)")
    res.add_note(why + ".")
    res.data["dem_records"] = len(dem)
    if not records:
        for k in RELEASE_KEYS:
            res.estimates[k] = _unidentified(0, "s" if k == "scale" else "", "DEM records only")
            res.kept[("release", k)] = ("not from the DEM: its clogs never dissolve by "
                                        "themselves (no viscoelastic relaxation)")
        res.add_note("release law not fitted (the base values are kept).")
        return None
    return records


def _release_durations(records: list[Record]) -> pd.DataFrame | None:
    """All clogs: duration t [s], released or not, hard grains in the arch and near
    it, the record's truncation duration [s]; None without clogs."""
    parts = []
    for r in records:
        c = r.clogs
        if len(c) == 0:
            continue
        near = (c["arch_hard"].clip(lower=0) + c["shell_hard"].clip(lower=0)).to_numpy(float)
        parts.append(pd.DataFrame({
            "t": c["duration"].to_numpy(float), "event": (c["ended"] == "released").to_numpy(),
            "arch_hard": c["arch_hard"].clip(lower=0).to_numpy(float), "near": near,
            "trunc": float(r.meta.get("min_clog_duration", 0.0))}))
    if not parts:
        return None
    return pd.concat(parts, ignore_index=True)


def _release_share_km(res: FitResult, d: pd.DataFrame, ev: np.ndarray, n_cens: int, sm) -> None:
    """The share of clogs that did not release (binomial interval) and the
    Kaplan-Meier survival of all durations."""
    lo, hi = analysis.binomial_ci(n_cens, len(d))
    res.estimates["not_released_share"] = Estimate(
        n_cens / len(d), math.sqrt(n_cens / len(d) * (1 - n_cens / len(d)) / len(d)), (lo, hi),
        len(d), "", "flushed or still blocked (includes slow non-permanent clogs)")
    try:
        km = sm.SurvfuncRight(np.maximum(d["t"].to_numpy(), 1e-12), ev.astype(int))
        res.data["km"] = km
    except Exception as ex:  # noqa: BLE001
        res.add_note(f"Kaplan-Meier failed: {ex}")


def _release_all_permanent(res: FitResult, d: pd.DataFrame, n_cens: int) -> None:
    """No clog released: every clog looks permanent, the Lomax law not identified."""
    res.add_note(f"no clog released by itself ({n_cens} flushed/blocked): Lomax law not "
                 "identified; every clog looks permanent.")
    ub = _zero_event_ub(len(d))
    res.estimates["permanent_share"] = Estimate(1.0, math.nan, (1 - ub[1], 1.0), len(d), "",
                                                f"all {len(d)} clogs permanent")
    for k in ("scale", "tail_exponent"):
        res.estimates[k] = _unidentified(len(d), "s" if k == "scale" else "",
                                         "no released clog")
    res.params[("release", "permanent_soft")] = 1.0


def _release_cox(res: FitResult, d: pd.DataFrame, ev: np.ndarray, n_ev: int, sm) -> None:
    """Cox PH hazard ratio of release with vs without hard grains near."""
    try:
        ph = sm.PHReg(d["t"].to_numpy(), (d["near"].to_numpy() > 0).astype(float)[:, None],
                      status=ev.astype(int)).fit()
        b, sb = float(ph.params[0]), float(ph.bse[0])
        res.estimates["hazard_ratio_hard_near"] = Estimate(
            math.exp(b), math.exp(b) * sb, _log_ci(b, sb), n_ev, "",
            "Cox PH: hazard of release with vs without hard grains near")
    except Exception as ex:  # noqa: BLE001
        res.add_note(f"PHReg failed: {ex}")


def _release_model(d: pd.DataFrame, ev: np.ndarray, lp, fit_perm: bool, fit_hard_perm: bool,
                   fit_hf: bool, have_arch_hard: bool):
    """The cure-rate Lomax likelihood of the durations t [s] (a statsmodels
    GenericLikelihoodModel, right-censored and left-truncated), its parameter names,
    ``unpack`` (theta -> permanent_soft, permanent_per_hard, scale [s], hard_factor,
    alpha) and the start point."""
    from statsmodels.base.model import GenericLikelihoodModel
    names = (["logit_perm_soft"] if fit_perm else []) + \
            (["logit_perm_hard"] if fit_hard_perm else []) + ["log_scale"] + \
            (["log_hard_factor"] if fit_hf else []) + ["log_alpha"]
    t = d["t"].to_numpy(float)
    ah = d["arch_hard"].to_numpy(float)
    nr = d["near"].to_numpy(float)
    tr = d["trunc"].to_numpy(float)

    def unpack(th):
        kw = dict(zip(names, th))
        ps = 1 / (1 + math.exp(-kw["logit_perm_soft"])) if fit_perm else 0.0
        ph_ = 1 / (1 + math.exp(-kw["logit_perm_hard"])) if fit_hard_perm else (
            lp.permanent_per_hard if fit_perm and not have_arch_hard else 0.0)
        hf = math.exp(kw["log_hard_factor"]) if fit_hf else lp.hard_factor
        return ps, ph_, math.exp(kw["log_scale"]), hf, math.exp(kw["log_alpha"])

    class Cure(GenericLikelihoodModel):
        def nloglikeobs(self, th):
            ps, ph_, sc, hf, al = unpack(th)
            stay = np.clip((1 - ps) * (1 - ph_) ** ah, 1e-300, 1.0)
            scale = sc * hf ** nr
            logf, logS = _lomax_parts(t, scale, al)
            ll_ev = np.log(stay) + logf
            ll_c = np.log(np.maximum((1 - stay) + stay * np.exp(logS), 1e-300))
            ll = np.where(ev, ll_ev, ll_c)
            if np.any(tr > 0):
                _, logS0 = _lomax_parts(tr, scale, al)
                ll = ll - np.log(np.maximum((1 - stay) + stay * np.exp(logS0), 1e-300))
            return -ll

    def logit(p):
        p = min(max(p, 1e-3), 1 - 1e-3)
        return math.log(p / (1 - p))

    p0 = {"logit_perm_soft": logit(max(lp.permanent_soft, 0.05)),
          "logit_perm_hard": logit(max(lp.permanent_per_hard, 0.05)),
          "log_scale": math.log(max(float(np.median(t[ev])), 1e-3)),
          "log_hard_factor": math.log(lp.hard_factor), "log_alpha": math.log(lp.tail_exponent)}
    start = np.array([p0[k] for k in names])
    mod = Cure(np.zeros(len(d)), np.ones((len(d), len(names))))
    return names, unpack, mod, start


def _release_estimates(res: FitResult, names, th, se, n: int, n_ev: int) -> None:
    """permanent_soft, permanent_per_hard [-] (logit-scale intervals), scale [s],
    hard_factor, tail_exponent [-] (log-scale intervals); a flat direction (se > 3)
    is not identified and kept."""
    for i, nm in enumerate(names):
        v, s = th[i], se[i]
        if not math.isfinite(s) or s > 3.0:
            key = {"logit_perm_soft": "permanent_soft", "logit_perm_hard": "permanent_per_hard",
                   "log_scale": "scale", "log_hard_factor": "hard_factor",
                   "log_alpha": "tail_exponent"}[nm]
            res.estimates[key] = _unidentified(n, "s" if key == "scale" else "",
                                               "flat likelihood (se > 3 on the log scale)")
            res.add_note(f"{key} not identified by these durations (kept).")
            continue
        if nm.startswith("logit"):
            key = "permanent_soft" if nm == "logit_perm_soft" else "permanent_per_hard"
            p = 1 / (1 + math.exp(-v))
            ci = (1 / (1 + math.exp(-(v - Z * s))), 1 / (1 + math.exp(-(v + Z * s))))
            res.estimates[key] = Estimate(p, p * (1 - p) * s, ci, n)
            res.params[("release", key)] = p
        else:
            key = {"log_scale": "scale", "log_hard_factor": "hard_factor",
                   "log_alpha": "tail_exponent"}[nm]
            res.estimates[key] = Estimate(math.exp(v), math.exp(v) * s, _log_ci(v, s),
                                          n_ev, "s" if key == "scale" else "")
            res.params[("release", key)] = math.exp(v)


def _release_notes(res: FitResult, n: int, fit_perm: bool, have_hard: bool,
                   have_arch_hard: bool, tr: np.ndarray) -> None:
    """The permanence upper bound without censored clogs, and notes on what the
    durations leave at the base values and on truncation [s]."""
    if not fit_perm:
        ub1, ub2 = _zero_event_ub(n)
        res.estimates["permanent_soft"] = Estimate(0.0, math.nan, (0.0, ub2), n, "",
                                                   f"no censored clog: < {ub1:.3g}",
                                                   upper_bound=ub1)
        res.params[("release", "permanent_soft")] = 0.0
        res.params[("release", "permanent_per_hard")] = 0.0
        res.add_note("no clog was flushed or stayed blocked: permanence upper bound only.")
    if not have_hard:
        res.add_note("no hard grains near any clog: hard_factor and permanent_per_hard kept.")
    elif not have_arch_hard and fit_perm:
        res.add_note("no hard grain in any arch: permanent_per_hard kept.")
    if np.any(tr > 0):
        res.add_note(f"clogs shorter than {tr.max():g} s unseen: left-truncated likelihood.")


def fit_release(records: list[Record], base: Params | None = None) -> FitResult:
    """Release law of clogs by maximum likelihood of the durations [s].

    A clog is permanent with probability 1 - (1 - permanent_soft)(1 -
    permanent_per_hard)^(hard arch grains), else it dissolves after a Lomax time
    with scale [s] * hard_factor^(hard grains in the arch and next shell) and tail
    exponent alpha. "flushed" and "blocked" clogs are right-censored at their
    duration; a record with ``min_clog_duration`` only lists clogs at least that
    long (left truncation). Also: Kaplan-Meier survival of all durations, a Cox
    model (statsmodels PHReg) of the hazard ratio with hard grains near, and the
    share of clogs that did not release.

    Records of the DEM (``meta["engine"]`` in NO_RELEASE_ENGINES) are left out, and
    the note says why: its grains have no viscoelastic relaxation, so its clogs never
    dissolve and their durations are the protocol's flush times, not a release law.
    Given only DEM records the law is not fitted (every key in ``kept``)."""
    import statsmodels.api as sm
    lp = _base(base).release
    res = FitResult("release")
    records = _release_drop_dem(records, res)
    if records is None:
        return res
    d = _release_durations(records)
    if d is None:
        res.add_note("no clogs: release law kept.")
        res.estimates["scale"] = _unidentified(0, "s", "no clogs")
        return res
    res.n = len(d)
    res.data["durations"] = d
    ev = d["event"].to_numpy()
    n_ev, n_cens = int(ev.sum()), int((~ev).sum())
    _release_share_km(res, d, ev, n_cens, sm)
    if n_ev == 0:
        _release_all_permanent(res, d, n_cens)
        return res
    have_hard = bool((d["near"] > 0).any())
    have_arch_hard = bool((d["arch_hard"] > 0).any())
    if have_hard and n_ev >= 5:
        _release_cox(res, d, ev, n_ev, sm)
    fit_perm = n_cens > 0
    fit_hard_perm = fit_perm and have_arch_hard
    names, unpack, mod, start = _release_model(d, ev, lp, fit_perm, fit_hard_perm, have_hard,
                                               have_arch_hard)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f0 = mod.fit(start_params=start, method="nm", maxiter=4000, disp=False)
            fit = mod.fit(start_params=f0.params, method="bfgs", maxiter=500, disp=False)
            cov = np.asarray(fit.cov_params())
    except Exception as ex:  # noqa: BLE001
        res.add_note(f"release MLE failed ({type(ex).__name__}: {ex}).")
        return res
    th = np.asarray(fit.params, float)
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) if np.all(np.isfinite(cov)) else \
        np.full(len(th), math.nan)
    res.data["fit"] = fit
    res.data["unpack"] = unpack
    res.data["theta"] = th
    _release_estimates(res, names, th, se, len(d), n_ev)
    _release_notes(res, len(d), fit_perm, have_hard, have_arch_hard,
                   d["trunc"].to_numpy(float))
    return res


# ------------------------------------------------------------------- passing times
def fit_passing_sigma(records: list[Record], chunk: int = 200,
                      base: Params | None = None) -> FitResult:
    """Log-normal shape sigma [-] of the passing times: the spread of log dt about
    its mean over chunks of ``chunk`` consecutive clean intervals (the mean passing
    time drifts with the fill); chi-square 95 % interval. Crowding by hard grains or
    measurement noise inflate it. The base's emptying factor is taken out of the times
    first (it drifts tenfold over a record's last chunk)."""
    res = FitResult("passing_sigma")
    fp = None if base is None else base.flow
    ss, dof, n = 0.0, 0, 0
    allres = []
    for r in records:
        iv = _without_emptying(passing_intervals(r), fp, r)
        z = np.log(iv.dt[iv.dt > 0])
        for a in range(0, z.size, chunk):
            seg = z[a:a + chunk]
            if seg.size < 5:
                continue
            rr = seg - seg.mean()
            ss += float(rr @ rr)
            dof += seg.size - 1
            n += seg.size
            allres.append(rr)
    res.n = n
    if dof < 2:
        res.estimates["passing_sigma"] = _unidentified(n, "", "fewer than 2 intervals")
        res.add_note("too few clean passing intervals: passing_sigma kept.")
        return res
    s2 = ss / dof
    sig = math.sqrt(s2)
    lo = math.sqrt(ss / stats.chi2.ppf(0.5 + LEVEL / 2, dof))
    hi = math.sqrt(ss / stats.chi2.ppf(0.5 - LEVEL / 2, dof))
    res.estimates["passing_sigma"] = Estimate(sig, sig / math.sqrt(2 * dof), (lo, hi), n)
    res.data["residuals"] = np.concatenate(allres)
    if sig < 3:
        res.params[("flow", "passing_sigma")] = sig
    return res


# ------------------------------------------------------------------------- all
FITS = ("reservoir", "blocking", "thomas_durian", "eq2", "arch_sites", "crowding", "pressure",
        "beverloo", "emptying", "opening", "arch_sizes", "lateral_weight", "release",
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


def calibrate(records: list[Record], base: Params | None = None, seed: int = 0) -> dict:
    """Run every fit; returns {name: FitResult}. A fit that cannot use the data
    returns a FitResult with a note (never raises for thin data). ``seed`` seeds the
    model runs of the hidden-stop correction of mass curves (:func:`fit_beverloo`)."""
    base = _base(base)
    out = {}
    # the reservoir's grains divide the near counts of the blocking and arch-site fits
    calls = {"reservoir": lambda: fit_reservoir(records, base),
             "blocking": lambda: fit_blocking(records, _with_fit(_with_fit(
                 base, out.get("pressure")), out.get("reservoir")), law_pressure=True),
             "thomas_durian": lambda: fit_thomas_durian(records),
             "eq2": lambda: fit_eq2(records),
             # the sites' pressure factor is the fitted soft blocking law's
             "arch_sites": lambda: fit_arch_sites(records, _with_fit(_with_fit(_with_fit(
                 base, out.get("pressure")), out.get("reservoir")), out.get("blocking")),
                 law_pressure=True),
             "beverloo": lambda: fit_beverloo(
                 records, _with_fit(_with_fit(_with_fit(base, out.get("crowding")),
                                              out.get("pressure")), out.get("emptying")),
                 seed=seed, law_pressure=True),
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
             "arch_sizes": lambda: fit_arch_sizes(records, base),
             "lateral_weight": lambda: fit_lateral_weight(records, base),
             "release": lambda: fit_release(records, base),
             "passing_sigma": lambda: fit_passing_sigma(
                 records, base=_with_fit(base, out.get("emptying")))}
    first = ("pressure", "reservoir")      # the others read P(h) and the reservoir
    order = first + tuple(f for f in FITS if f not in first)
    for name in order:
        if name == "emptying":
            continue                     # fitted with the Beverloo law, in turn
        _run_fit(out, name, calls[name])
        if name == "beverloo":
            _beverloo_emptying(out, calls)
    return {name: out[name] for name in FITS}
