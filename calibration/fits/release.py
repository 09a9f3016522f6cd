"""The release law's fit: permanent clogs and the Lomax law of the others' durations, by
maximum likelihood of the clog durations (:func:`fit_release`). Part of
:mod:`calibration.fits`."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from clogmodel import analysis
from clogmodel.params import Params
from clogmodel.record import Record, hydrogel_law

from .common import Estimate, FitResult, Z, _base, _log_ci, _unidentified, _zero_event_ub


# ------------------------------------------------------------------------ release
def _lomax_parts(t, scale, alpha):
    z = np.log1p(t / scale)
    logS = -alpha * z
    logf = math.log(alpha) - np.log(scale) - (alpha + 1) * z
    return logf, logS


NO_RELEASE_ENGINES = ("dem_reference",)   # DEM engines: their records are read by can_release
RELEASE_KEYS = ("permanent_soft", "permanent_per_hard", "scale", "hard_factor", "tail_exponent",
                "shell_weight")


def can_release(record: Record) -> bool:
    """Whether a record's clogs could end by themselves as the release law means: any
    record of another engine; a DEM record only if its hydrogel contacts relax (the
    scene's relax fields; a record written before them is elastic) and its protocol
    waited before a flush (``release.flush_wait``; the paper's DEM protocol flushes at
    the first empty 1 s check, so its durations are the protocol's)."""
    if record.meta.get("engine") not in NO_RELEASE_ENGINES:
        return True
    relaxes = hydrogel_law(record.meta) is not None
    wait = ((record.meta.get("params") or {}).get("protocol") or {}).get("flush_wait")
    return relaxes and wait is not None


def _release_drop_dem(records: list[Record], res: FitResult) -> list[Record] | None:
    """The records without the DEM's whose clogs cannot end by themselves (said in a
    note); None when only such records were given (then every release key is in
    ``kept``)."""
    dem = [r for r in records if not can_release(r)]
    if not dem:
        return records
    records = [r for r in records if can_release(r)]
    why = (f"{len(dem)} DEM record(s) ({', '.join(sorted({r.engine for r in dem}))}) left "
           "out: elastic Hertz-Mindlin grains (no viscoelastic relaxation) or the paper's "
           "protocol (a flush at the first empty second), so their clogs do not dissolve "
           "by themselves as the release law means; the release law needs records of the "
           "relaxing hydrogel contact with a flush wait, or experiments (the paper's Fig. 8)")
    res.add_note(why + ".")
    res.data["dem_records"] = len(dem)
    if not records:
        for k in RELEASE_KEYS:
            res.estimates[k] = _unidentified(0, "s" if k == "scale" else "", "DEM records only")
            res.kept[("release", k)] = ("not from these DEM records: their clogs do not "
                                        "dissolve by themselves (elastic law or the "
                                        "paper's protocol)")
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


FORM_DISTS = ("lomax", "exponential")       # the duration law of a clog that ends
FORM_COUNTS = ("shell", "arch", "none")      # what the hard factor counts (PLAN.md)


def _exp_parts(t, scale):
    return -np.log(scale) - t / scale, -t / scale


def _release_model(d: pd.DataFrame, ev: np.ndarray, lp, form: dict):
    """The cure-rate likelihood of the durations t [s] of one form (a statsmodels
    GenericLikelihoodModel, right-censored and left-truncated), its parameter names,
    ``unpack`` (theta -> permanent_soft, permanent_per_hard, scale [s], hard_factor,
    alpha) and the start point. ``form``: dist ("lomax" or "exponential", alpha = inf),
    count (the hard factor on the arch and next shell, the arch alone, or none),
    perm (permanence fitted), perm_hard (its rise per hard arch grain fitted)."""
    from statsmodels.base.model import GenericLikelihoodModel
    fit_perm, fit_hard_perm = form["perm"], form["perm_hard"]
    fit_hf, lomax = form["count"] != "none", form["dist"] == "lomax"
    names = (["logit_perm_soft"] if fit_perm else []) + \
            (["logit_perm_hard"] if fit_hard_perm else []) + ["log_scale"] + \
            (["log_hard_factor"] if fit_hf else []) + (["log_alpha"] if lomax else [])
    t = d["t"].to_numpy(float)
    ah = d["arch_hard"].to_numpy(float)
    nr = d["near"].to_numpy(float) if form["count"] == "shell" else ah
    tr = d["trunc"].to_numpy(float)

    def unpack(th):
        kw = dict(zip(names, th))
        ps = 1 / (1 + math.exp(-kw["logit_perm_soft"])) if fit_perm else 0.0
        ph_ = 1 / (1 + math.exp(-kw["logit_perm_hard"])) if fit_hard_perm else 0.0
        hf = math.exp(kw["log_hard_factor"]) if fit_hf else 1.0
        al = math.exp(kw["log_alpha"]) if lomax else math.inf
        return ps, ph_, math.exp(kw["log_scale"]), hf, al

    def parts(tt, scale, al):
        return _lomax_parts(tt, scale, al) if lomax else _exp_parts(tt, scale)

    class Cure(GenericLikelihoodModel):
        def nloglikeobs(self, th):
            ps, ph_, sc, hf, al = unpack(th)
            stay = np.clip((1 - ps) * (1 - ph_) ** ah, 1e-300, 1.0)
            scale = sc * hf ** nr
            logf, logS = parts(t, scale, al)
            ll_ev = np.log(stay) + logf
            ll_c = np.log(np.maximum((1 - stay) + stay * np.exp(logS), 1e-300))
            ll = np.where(ev, ll_ev, ll_c)
            if np.any(tr > 0):
                _, logS0 = parts(tr, scale, al)
                ll = ll - np.log(np.maximum((1 - stay) + stay * np.exp(logS0), 1e-300))
            return -ll

    def logit(p):
        p = min(max(p, 1e-3), 1 - 1e-3)
        return math.log(p / (1 - p))

    med = max(float(np.median(t[ev])), 1e-3)
    p0 = {"logit_perm_soft": logit(max(lp.permanent_soft, 0.05)),
          "logit_perm_hard": logit(max(lp.permanent_per_hard, 0.05)),
          "log_scale": math.log(med if lomax else med / math.log(2)),
          "log_hard_factor": math.log(max(lp.hard_factor, 1.01)),
          "log_alpha": math.log(min(lp.tail_exponent, 50.0))}
    start = np.array([p0[k] for k in names])
    mod = Cure(np.zeros(len(d)), np.ones((len(d), len(names))))
    return names, unpack, mod, start


def release_forms(fit_perm: bool, have_hard: bool, have_arch_hard: bool) -> list[dict]:
    """The candidate forms the data can identify (PLAN.md of the relax campaign): the
    duration law x what the hard factor counts x the permanence per hard grain."""
    counts = FORM_COUNTS if have_hard else ("none",)
    counts = [c for c in counts if c != "arch" or have_arch_hard]
    perm_hard = (True, False) if (fit_perm and have_arch_hard) else (False,)
    return [{"dist": a, "count": c, "perm": fit_perm, "perm_hard": p}
            for a in FORM_DISTS for c in counts for p in perm_hard]


def choose_form(table: pd.DataFrame) -> int:
    """The selection rule, fixed before the data: the lowest AIC; among the forms
    within 2 of it, the one with the fewest parameters (then the lower AIC). Returns
    the row's index in ``table`` (columns k, aic)."""
    ok = table[np.isfinite(table["aic"])]
    near = ok[ok["aic"] <= ok["aic"].min() + 2.0]
    return int(near.sort_values(["k", "aic"], kind="stable").index[0])


def _fit_form(d, ev, lp, form):
    """(names, unpack, theta, se, log-likelihood, fit) of one form by maximum
    likelihood; None when the optimiser fails."""
    names, unpack, mod, start = _release_model(d, ev, lp, form)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f0 = mod.fit(start_params=start, method="nm", maxiter=4000, disp=False)
            fit = mod.fit(start_params=f0.params, method="bfgs", maxiter=500, disp=False)
    except Exception:  # noqa: BLE001
        return None
    th = np.asarray(fit.params, float)
    ll = -float(np.sum(mod.nloglikeobs(th)))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cov = np.asarray(fit.cov_params())
        se = np.sqrt(np.clip(np.diag(cov), 0, None)) if np.all(np.isfinite(cov)) else \
            np.full(len(th), math.nan)
    except Exception:  # noqa: BLE001   a singular Hessian: the estimates stand, no se
        se = np.full(len(th), math.nan)
    return names, unpack, th, se, ll, fit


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

    Records of the DEM whose clogs cannot end by themselves (:func:`can_release`: the
    elastic law, or the paper's protocol) are left out, and the note says why: their
    durations are the protocol's flush times, not a release law. Given only such
    records the law is not fitted (every key in ``kept``)."""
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
    forms = release_forms(fit_perm, have_hard, have_arch_hard)
    fits = [_fit_form(d, ev, lp, f) for f in forms]
    table = pd.DataFrame([{**f, "k": len(r[0]) if r else math.nan,
                           "loglik": r[4] if r else math.nan} for f, r in zip(forms, fits)])
    table["aic"] = 2 * table["k"] - 2 * table["loglik"]
    res.data["forms"] = table
    if not np.isfinite(table["aic"]).any():
        res.add_note("release MLE failed for every form.")
        return res
    i = choose_form(table)
    form, (names, unpack, th, se, ll, fit) = forms[i], fits[i]
    table["chosen"] = table.index == i
    res.data.update(fit=fit, unpack=unpack, theta=th, form=form)
    _release_estimates(res, names, th, se, len(d), n_ev)
    _release_form_params(res, form, have_hard, have_arch_hard)
    res.add_note(f"form chosen by AIC among {len(forms)} (lowest, or the fewest parameters "
                 f"within 2 of it): {form['dist']}, hard factor on "
                 f"{ {'shell': 'the arch and the next shell', 'arch': 'the arch', 'none': 'nothing'}[form['count']] }"
                 + (", permanence rising per hard arch grain" if form["perm_hard"] else "")
                 + ".")
    _release_notes(res, len(d), fit_perm, have_hard, have_arch_hard,
                   d["trunc"].to_numpy(float))
    return res


def _release_form_params(res: FitResult, form: dict, have_hard: bool,
                         have_arch_hard: bool) -> None:
    """The parameters the chosen form fixes: tail_exponent = inf (the exponential);
    where the data hold hard grains near (else the base values are kept), hard_factor
    = 1 (the form without it) or shell_weight (1 on the arch and the shell, 0 on the
    arch alone); permanent_per_hard = 0 where hard arch grains were seen and the form
    has no such rise."""
    if form["dist"] == "exponential":
        res.params[("release", "tail_exponent")] = math.inf
        res.estimates["tail_exponent"] = Estimate(math.inf, math.nan, (math.inf, math.inf),
                                                  res.n, "", "the exponential form")
    if have_hard and form["count"] == "none":
        res.params[("release", "hard_factor")] = 1.0
    elif have_hard:
        res.params[("release", "shell_weight")] = 1.0 if form["count"] == "shell" else 0.0
    if form["perm"] and have_arch_hard and not form["perm_hard"]:
        res.params[("release", "permanent_per_hard")] = 0.0
