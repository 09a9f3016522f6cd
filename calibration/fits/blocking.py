"""The blocking law's fits: p_hyd(P) and p_hf by maximum likelihood on the per-passage
events (:func:`fit_blocking`, with the grains near the orifice a record counts its hard
ones among, :func:`near_capacity`), and the Thomas-Durian blocking probability from the
avalanche sizes (:func:`fit_thomas_durian`). Part of :mod:`calibration.fits`."""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pandas as pd
from scipy import stats

from clogmodel import analysis
from clogmodel.laws import half_disc_fraction, saturated_friction, soft_pressure_factor, \
    stretched_orifice_length, weighted_share
from clogmodel.params import Params
from clogmodel.physics import orifice_pressure, reservoir_size
from clogmodel.record import Record

from ..data import SINCE_NONE, DataError, passage_events
from ..likelihood import binom_ll, hessian_cov, mle
from .common import Estimate, FitResult, Z, _base, _log_ci, _unidentified, _zero_event_ub


# ------------------------------------------------------------------------ blocking
SINCE_CAP = 1000           # [grains] trials this long after a restart, or before any, pool
RESTART_GRAINS_MAX = 50.0  # [grains] the restart's decay fitted up to this (e^-20 at the cap)
RESTART_NEAR = 20          # [grains] blocks this soon after restarts make the term fittable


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
    if "since" not in e:
        e = e.assign(since=SINCE_NONE)
    # the hard share of the grains near the orifice as the grain arrived (the fill's
    # x_hf where the record does not say)
    known = (e["near"] >= 0) if "near" in e and "near_capacity" in e else np.zeros(len(e), bool)
    xn = np.where(known, np.minimum(e["near"].to_numpy(float) / (
        e["near_capacity"].to_numpy(float) if "near_capacity" in e else 1.0), 1.0),
        e["x_hf"].to_numpy(float))
    # the grains since the flow restarted, capped where the restart's excess is gone
    sr = np.minimum(e["since"].to_numpy(np.int64), SINCE_CAP)
    g = e.assign(Pr=e["pressure"].round(3), xn=np.round(xn, 9), sr=sr).groupby(
        ["hard", "Pr", "orifice", "xmu", "x_hf", "xn", "sr"], sort=False)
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
    # hard grains crowding the orifice (blocking.near_hard_gain): needs mixture trials
    # whose near count is known, at more than one near share
    use_crowd = bool(np.unique(np.round(xn - x, 9)[(x > 0) & (k > 0)]).size >= 2) and \
        bool(np.any(known & (e["x_hf"] > 0)))
    fF = np.exp(bp.friction_gain * xb * saturated_friction(mu, bp.friction_saturation))
    sr = agg["sr"].to_numpy(float)
    # a restart's excess (blocking.restart_gain): needs blocks soon after restarts and
    # trials long after them (or before the first stop) to compare with
    use_restart = bool(np.sum(k[sr < RESTART_NEAR]) >= 5 and np.any(sr >= SINCE_CAP))
    return SimpleNamespace(sr=sr, use_restart=use_restart,
                           agg=agg, hard=hard, P=P, D=D, k=k, m=m, n_s=n_s, n_h=n_h,
                           k_s=k_s, k_h=k_h, several_D=several_D, dD=dD, fD=fD,
                           use_s=use_s, use_h=use_h, use_D=use_D, P_span=P_span,
                           use_P=use_P, xmu=xmu, x=x, mu=mu, use_F=use_F,
                           use_sat=use_sat, use_L=use_L, fF=fF, xn=xn, xb=xb,
                           use_local=use_local, use_crowd=use_crowd, local=None)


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
                    stretch: bool = False, local: str | None = None, crowd: bool = False,
                    restart: bool = False):
    """The blocking law's parameter names, probabilities p(theta) per aggregate row,
    negative log-likelihood and start point (with or without the pressure law; with
    ``sat`` the friction's effect saturating at a fitted mu*; with ``stretch`` the
    orifice length stretched by friction, l (1 + beta x_hf mu_eff), beta fitted; the
    friction's gain on the hard fraction :func:`_gain_x` says by ``local``, by default
    the law's form the counts carry, ``c.local``; with ``crowd`` both p times
    exp(g (x_near - x_hf)), g = near_hard_gain fitted; with ``restart`` both p times
    1 + r exp(-n / n_r), n the grains since the flow restarted, r = restart_gain and n_r =
    restart_grains fitted on the log scale, n_r at most RESTART_GRAINS_MAX)."""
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
    if crowd:
        names.append("near_hard_gain")
    if restart:
        names += ["log_restart_gain", "log_restart_grains"]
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
        if crowd:
            off = off + kw["near_hard_gain"] * (c.xn - c.x)
        if restart:
            off = off + np.log1p(math.exp(kw["log_restart_gain"])
                                 * np.exp(-c.sr / math.exp(kw["log_restart_grains"])))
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

    top = np.full(len(names), np.inf)
    if restart:     # n_r within the capped counts' reach
        top[names.index("log_restart_grains")] = math.log(RESTART_GRAINS_MAX)

    def nll(th):
        if not np.all(np.isfinite(th)) or np.any(np.abs(th) > bound) or np.any(th > top):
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
        elif nm == "near_hard_gain":
            x0.append(0.0)
        elif nm == "log_restart_gain":
            x0.append(math.log(0.5))
        elif nm == "log_restart_grains":
            x0.append(math.log(10.0))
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


STEP_EXPONENT = 20.0   # [-] the pressure law's cap: a fitted exponent beyond it is a step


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
    if pval < 0.05 and n > STEP_EXPONENT:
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
    if "local_weight" in kw and "lr_local" not in res.data:     # chosen by AIC
        w, sw = kw["local_weight"], skw["local_weight"]
        est["local_weight"] = Estimate(
            w, sw, (w - Z * sw, w + Z * sw), k_s + k_h, "",
            "the friction's gain and stretch on x_hf + w (x_near - x_hf), x_near the hard "
            "share near the orifice; the form chosen by AIC; Wald interval")
    if "near_hard_gain" in kw:
        g, sg = kw["near_hard_gain"], skw["near_hard_gain"]
        est["near_hard_gain"] = Estimate(
            g, sg, (g - Z * sg, g + Z * sg), k_s + k_h, "",
            "both p x exp(g (x_near - x_hf)), x_near the hard share near the orifice; "
            "Wald interval")
    for nm, key in (("log_restart_gain", "restart_gain"), ("log_restart_grains", "restart_grains")):
        if nm in kw:
            v, sv = kw[nm], skw[nm]
            est[key] = Estimate(math.exp(v), math.exp(v) * sv, _log_ci(v, sv), k_s + k_h, "",
                                "both p x (1 + r exp(-n / n_r)), n the grains since the flow "
                                "restarted after a stop; log-scale Wald interval")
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
                                                                STEP_EXPONENT)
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
    if "blocking_forms" in res.data and c.use_restart:
        # tested among the forms (kept or not): the restart's excess fitted, else none
        if "restart_gain" in est:
            res.params[("blocking", "restart_gain")] = float(est["restart_gain"].value)
            res.params[("blocking", "restart_grains")] = float(est["restart_grains"].value)
        else:
            res.params[("blocking", "restart_gain")] = 0.0
    if "blocking_forms" in res.data and c.use_crowd:
        # tested among the forms (kept or not): the crowding's gain fitted, else none
        res.params[("blocking", "near_hard_gain")] = (
            float(np.clip(est["near_hard_gain"].value, -50.0, 50.0))
            if "near_hard_gain" in est else 0.0)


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
                 law_pressure: bool = False, selection: str = "lr",
                 progress: bool = False) -> FitResult:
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
    the clogs by that error).

    ``selection``: how the law's parts are chosen. "lr" (the elastic campaign's, kept
    so that its set ``dem-hertz`` is remade): the pressure law, the friction's
    saturation and stretch by sequential 5 % likelihood-ratio tests, then the local
    weight, and the parts retested on the local form. "aic" (the relaxing campaign's
    plan): every identifiable combination of the five parts (pressure law, saturation,
    stretch, local weight w, the crowding gain near_hard_gain) fitted on the same
    trials, the lowest AIC taken, and among the forms within 2 of it the fewest
    parameters (:mod:`calibration.fits.blocking_forms`; the table in
    ``data["blocking_forms"]``; ``progress``: a line on stderr as the forms are fitted,
    some minutes on a campaign's trials)."""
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
    if selection not in ("lr", "aic"):
        raise ValueError(f"selection = {selection!r}: 'lr' or 'aic'")
    pre = res.note
    if selection == "aic":
        from .blocking_forms import fit_forms
        fits, chosen = fit_forms(res, c, bp, progress=progress)
    else:
        fits, chosen = _blocking_laws(res, c, bp)
    est: dict = {}
    if fits and selection == "aic":
        est = _blocking_fitted(res, fits, chosen, c)
    elif fits:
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


# ---------------------------------------------------------------------- Thomas-Durian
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
