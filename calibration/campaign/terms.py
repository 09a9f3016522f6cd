"""Terms the `dem` set's arch composition might lack, tested on its fit records.

    python calibration/data/dem_campaign/term_tests.py [--out FILE]

On the never-fitted DEM scenes the model reads X_hf (the hard share of the arch
grains) low, 5 scenes of 5, while the fit scenes scatter about it as a right model's
would (``holdout_validation.md``, *X_hf scene by scene*). Each test here adds one
parameter to a law the set was fitted with, refits it on the fit records
(``parts.toml``'s fitted parts, as ``make_dem_set.py``) and compares the likelihoods
(likelihood ratio, chi2 with 1 degree of freedom). A term is kept where its p, Holm-
corrected over the terms tested here (:func:`calibration.validate.holm`), is below 0.05:
campaign4.toml's rule 4, fixed before any fit with campaign4's records:

blocking (the completing grain; :func:`calibration.fits.fit_blocking` on the set's own
pressure law, the law the set holds):
  hard D slope      p_hf x exp(delta (D - D_ref)/mm): hard grains' arches standing at
                    wider orifices than soft ones'
  hard pressure     p_hf / (1 + (P/P_c)^n)^v: hard grains let through under pressure too
  hard friction     p_hf x exp(g mu_hyd-hf): the soft-hard friction helping a hard
                    keystone more than a soft one
arch sites (the other grains of an arch; :func:`calibration.fits.fit_arch_sites`'s
joint law, logit q = logit x + a + b (D - D_ref)/mm + w log(1 + (P/P_c)^n)):
  sites' friction   + c mu_hyd-hf

Writes ``term_tests.md`` in calibration/data/dem_campaign (about a minute).
"""
from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
from scipy import stats

from . import CAMPAIGN, part_dirs

FIT_PARTS = tuple(tomllib.loads((CAMPAIGN / "parts.toml").read_text())["fit"])


def fit_records() -> list:
    """The fit records of ``dem``, each read as its discharge."""
    from calibration.data import load_records
    return load_records(part_dirs(FIT_PARTS))


def lr_row(term: str, form: str, est: float, se: float, f0: float, f1: float) -> dict:
    """A test's row: the added parameter's estimate and se, LR = 2 (nll0 - nll1), p."""
    lr = max(2.0 * (f0 - f1), 0.0)
    return {"term": term, "form": form, "est": est, "se": se, "lr": lr,
            "p": float(stats.chi2.sf(lr, 1))}


def blocking_tests(records, params) -> list[dict]:
    """The three blocking terms, each on the hard trials of the set's own blocking law
    as fit_blocking fits it on ``records`` (its aggregate trials and probabilities)."""
    from calibration import fits, likelihood
    from clogmodel.laws import soft_pressure_factor
    res = fits.fit_blocking(records, base=params, law_pressure=True)
    names, th, probs, agg = (res.data[k] for k in ("names", "theta", "probs", "agg"))
    hard = agg["hard"].to_numpy() == 1
    k, m = agg["sum"].to_numpy(float), agg["count"].to_numpy(float)
    dD = (agg["orifice"].to_numpy(float) - params.blocking.reference_orifice) * 1e3
    x = agg["x_hf"].to_numpy(float)
    mu = np.where(x > 0, agg["xmu"].to_numpy(float) / np.where(x > 0, x, 1.0), 0.0)
    P = np.maximum(agg["Pr"].to_numpy(float), 0.0)
    ipc, inn = names.index("log_pc"), names.index("log_n")

    def nll_with(log_factor):
        def nll(t):
            p = probs(t[:-1]) * np.exp(np.where(hard, log_factor(t), 0.0))
            if not np.all(np.isfinite(p)) or np.any(p <= 0) or np.any(p >= 1):
                return 1e300
            return -likelihood.binom_ll(k, m, p)
        return nll

    def log_soft(t):
        with np.errstate(over="ignore"):
            return np.log(soft_pressure_factor(P, math.exp(t[ipc]), math.exp(t[inn])))

    terms = (("hard D slope", "p_hf x exp(delta (D - D_ref)/mm), delta [1/mm]",
              lambda t: t[-1] * dD),
             ("hard pressure", "p_hf / (1 + (P/P_c)^n)^v, v [-]",
              lambda t: -t[-1] * log_soft(t)),
             ("hard friction", "p_hf x exp(g mu_hyd-hf), g [-]", lambda t: t[-1] * mu))
    f0 = -likelihood.binom_ll(k, m, probs(th))
    rows = []
    for term, form, lf in terms:
        x1, cov, f1 = likelihood.mle(nll_with(lf), np.r_[th, 0.0])
        se = math.sqrt(cov[-1, -1]) if cov is not None else math.nan
        rows.append(lr_row(term, form, float(x1[-1]), se, f0, f1))
    return rows


def site_arrays(records, params) -> dict:
    """Per clog of a mixture with arch sites besides its completing grain: hard sites,
    sites, the local hard share x, D - D_ref [mm], the log pressure factor z at the
    set's P(h), mu_hyd-hf (as fit_arch_sites reads them, law_pressure)."""
    from calibration import fits
    from calibration.data import other_arch_sites
    from clogmodel import analysis, physics
    bp = params.blocking
    cols = {k: [] for k in ("h", "n", "x", "dD", "z", "mu")}
    for r in records:
        sc = r.scene
        if not 0 < sc.x_hf < 1:
            continue
        c = analysis.significant_clogs(r)
        o = other_arch_sites(r, c)
        if o is None:
            continue
        ok, hard, n = o
        xl = fits.clog_near_share(r, c[ok], params.reservoir.radius)
        h = physics.fill_height(sc, (r.n_grains - c["n_out"].to_numpy(float)[ok]))
        P = np.maximum(physics.orifice_pressure(sc, params.pressure, h), 0.0)
        with np.errstate(over="ignore"):
            z = np.log(physics.soft_pressure_factor(P, bp.pressure_scale,
                                                    bp.pressure_exponent))
        for key, v in (("h", hard), ("n", n), ("x", np.where(np.isfinite(xl), xl, sc.x_hf)),
                       ("dD", np.full(hard.size, (sc.silo.orifice - bp.reference_orifice)
                                      * 1e3)),
                       ("z", z), ("mu", np.full(hard.size,
                                                sc.pair(sc.soft.name, sc.hard.name).friction))):
            cols[key].append(np.asarray(v, float))
    return {k: np.concatenate(v) for k, v in cols.items()}


def site_tests(records, params) -> list[dict]:
    """The sites' friction term on the sites' joint law (its a, b and w refitted)."""
    from calibration import likelihood
    d = site_arrays(records, params)
    off = likelihood.logit_offset(d["x"])
    base = likelihood.site_logistic(d["h"], d["n"], off, np.column_stack([d["dD"], d["z"]]))
    alt = likelihood.site_logistic(d["h"], d["n"], off,
                                   np.column_stack([d["dD"], d["z"], d["mu"]]))
    return [lr_row("sites' friction", "logit q + c mu_hyd-hf, c [-]", float(alt[0][-1]),
                   math.sqrt(alt[1][-1, -1]), -base[2], -alt[2])]


def report(rows: list[dict], n_records: int) -> list[str]:
    """The table, each p beside its Holm-corrected p over all the rows, and the terms
    kept: those whose corrected p is below 0.05."""
    from calibration.validate import holm
    adj = holm([r["p"] for r in rows])
    out = ["# Terms the `dem` set's arch composition might lack, on its fit records", "",
           "Made by `python calibration/data/dem_campaign/term_tests.py`: each adds one "
           f"parameter to a law of the set, refitted on its {n_records} fit records; LR "
           "against the law without it, chi2 on 1 df; a term is kept where its p, "
           f"Holm-corrected over the {len(rows)} terms, is below 0.05 (campaign4.toml's "
           "rule 4). See the script's docstring for why each was a candidate.", "",
           "| term | form | estimate | LR | p | p (Holm) |", "|---|---|---|---|---|---|"]
    out += [f"| {r['term']} | {r['form']} | {r['est']:+.3g} ± {r['se']:.2g} | "
            f"{r['lr']:.2f} | {r['p']:.2g} | {q:.2g} |" for r, q in zip(rows, adj)]
    kept = [r["term"] for r, q in zip(rows, adj) if q < 0.05]
    out += ["", f"Kept at 5 % after Holm over {len(rows)}: "
            + (", ".join(kept) if kept else "none") + "."]
    return out + [""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(CAMPAIGN / "term_tests.md"))
    a = ap.parse_args(argv)
    from clogmodel.scenefile import load_scene_file
    _, params = load_scene_file(None, (), "dem-hertz")
    records = fit_records()
    print(f"term_tests: the blocking law and its three terms on {len(records)} records "
          "(about 5 min)", file=sys.stderr, flush=True)
    rows = blocking_tests(records, params)
    print("term_tests: the sites' law and its friction term", file=sys.stderr, flush=True)
    rows += site_tests(records, params)
    Path(a.out).write_text("\n".join(report(rows, len(records))))
    for r in rows:
        print(f"  {r['term']}: {r['est']:+.3g} +- {r['se']:.2g}, LR {r['lr']:.2f}, "
              f"p {r['p']:.2g}", file=sys.stderr)
    print(f"term_tests: {len(records)} records -> {a.out}")
    return 0
