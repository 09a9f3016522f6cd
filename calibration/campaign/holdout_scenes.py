"""The held-out validation's scenes (:mod:`calibration.campaign.holdout`): the campaign's
parts, the targets and their verdicts, and the rows of one scene's table (the DEM against
the model on its records: flow rate, clogs, X_hf, W(h), and the rows shown beside them).
"""
from __future__ import annotations

import functools
import math
import tomllib

import numpy as np
from scipy import stats

from clogmodel.analysis import binomial_ci
from clogmodel.stats import Z95

from . import CAMPAIGN, part_dirs

FLOW_TOL, W_TOL = 0.05, 0.10
Z_BINS = float(stats.norm.isf(0.05 / 20))   # 95 % over 10 bins at once (Bonferroni)
_PARTS = tomllib.loads((CAMPAIGN / "parts.toml").read_text())     # the campaign's parts
HELD_OUT = tuple(_PARTS["held_out"])
FIT_PARTS = tuple(_PARTS["fit"])       # make_dem_set.FIT_DIRS
DRAWS = 30          # record-bootstrap refits of the arch composition's laws (--draws)
DRAW_RUNS = 40      # model runs per scene on each draw, at least (its Monte Carlo noise
#                     about a third of the fit's spread)
ALL_PARTS = FIT_PARTS + HELD_OUT
RESOLVE = 4         # a clog or X_hf verdict the model's own sampling leaves unresolved:
#                     the scene rerun once with this many times the runs (--seeds)
MC_ROWS = ("clogs per 1000 out", "X_hf in arches")
FIT_Z_SEEDS = 20    # model runs per fit record for the in-sample X_hf residuals
NEAR_SEEDS = 5      # model runs per record for the spread near the orifice
NEAR_MIN_CLOGS = 50 # DEM clogs a scene needs for its share before a clog there


def poisson_ci(k: int, n: int, per: float = 1e3, phi: float = 1.0) -> tuple[float, float]:
    """Exact (Garwood) 95 % interval of a rate k / n, times ``per``; with dispersion
    ``phi`` >= 1 (counts that scatter phi times a Poisson count's variance) the
    Garwood interval of the k / phi effective counts, scaled back."""
    ke = k / phi
    lo = stats.chi2.ppf(0.025, 2 * ke) / 2 if k > 0 else 0.0
    hi = stats.chi2.ppf(0.975, 2 * ke + 2) / 2
    return per * lo * phi / n, per * hi * phi / n


def arch_counts(obs: list[dict]) -> tuple[int, int]:
    """(hard arch grains, arch grains) pooled over records' observables
    (:func:`calibration.validate.observables`)."""
    return sum(o["arch_hard"] for o in obs), sum(o["arch_grains"] for o in obs)


def pooled_xhf(obs: list[dict]) -> float:
    """X_hf [-] pooled over records' observables: hard arch grains over arch grains
    (nan without arches)."""
    h, g = arch_counts(obs)
    return h / g if g else math.nan


def _pooled(obs: list[dict]) -> dict:
    fr = [o["flow_rate"] for o in obs if np.isfinite(o["flow_rate"])]
    out = {"flow": (float(np.mean(fr)) if fr else math.nan,
                    float(np.std(fr, ddof=1) / math.sqrt(len(fr))) if len(fr) > 1 else math.nan),
           "clogs": (sum(o["clogs"] for o in obs), sum(o["grains_out"] for o in obs)),
           "arch": arch_counts(obs)}
    bins = set.intersection(*[set(o["W_h"]) for o in obs]) if obs else set()
    out["W"] = {b: float(np.mean([o["W_h"][b] for o in obs])) for b in sorted(bins)}
    return out


def _verdict(err: float, tol: float, half: float):
    """A target's verdict: True within the tolerance; else "unresolved" when the DEM's
    own 95 % half-width (``half``, relative) reaches the tolerance (its mean is not
    known to the tolerance, so the miss may be its noise), else False."""
    if abs(err) <= tol:
        return True
    return "unresolved" if half >= tol else False   # plain bools: the tally counts "is True"


def _in_interval(v: float, se: float, lo: float, hi: float):
    """A model value ``v`` (its Monte Carlo standard error ``se``) against the DEM's
    interval [lo, hi]: True inside, False outside, each only when the nearest bound lies
    more than 1.96 se away; else "unresolved" (the model's own sampling reaches the
    bound: more model runs, ``--seeds``, decide it)."""
    inside = lo <= v <= hi
    if min(abs(v - lo), abs(v - hi)) <= Z95 * se:
        return "unresolved"
    return bool(inside)


def resolved_runs(recs, idx, params, rows, n_seeds: int, sims):
    """The model runs of one scene's records ``recs`` (their indices ``idx`` among the
    held-out records, which seed them as :func:`calibration.validate.model_runs` did):
    ``sims`` itself unless a clog or X_hf row of ``rows`` is unresolved by the model's
    own Monte Carlo error, then RESOLVE times ``n_seeds`` runs a record (the first
    ``n_seeds`` of them the same runs: child seeds are a prefix). Its noise is ours to
    shrink, whichever side of the bound the value then falls; a verdict still
    unresolved stays so."""
    if not any(r["obs"] in MC_ROWS and r["ok"] == "unresolved" for r in rows):
        return sims
    from calibration.validate import model_runs
    return [model_runs([r], params, n_seeds=RESOLVE * n_seeds, seed=int(i))[0]
            for r, i in zip(recs, idx)]


def _scene_label(sc, n: int) -> str:
    return (f"{1e3 * sc.silo.orifice:g} mm, {100 * sc.x_hf:g} %, mu "
            f"{sc.pair(sc.soft.name, sc.hard.name).friction:g}, "
            f"{100 * sc.silo.width:g} cm, {n} fill{'s' if n > 1 else ''}")


def _mc_se(vals) -> float:
    """The standard error [same unit] of the mean of the replicate values ``vals``."""
    v = np.asarray([x for x in vals if np.isfinite(x)], float)
    return float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


def near_before_clogs(recs) -> np.ndarray:
    """The hard share [-] of the grains near the orifice as each significant clog's
    completing grain arrived (:func:`calibration.data.arrival_near`: a DEM's count at
    the last exit before the clog over the grains its half circle holds there,
    :func:`calibration.fits.near_capacity` at the ``dem`` set's radius: under a bed
    thinner than it the circle holds fewer; a model run's reservoir count over its
    size), over the records ``recs``; unknown ones left out."""
    from calibration.data import clogs_arrival_near
    from calibration.fits import near_capacity
    from clogmodel import analysis, physics
    radius = _dem_params().reservoir.radius
    out = []
    for r in recs:
        c = analysis.significant_clogs(r)
        n = clogs_arrival_near(r, c).astype(float)
        h = physics.fill_height(r.scene, r.n_grains - c["n_out"].to_numpy(float))
        # a model run: its own reservoir, whatever the set's radius
        cap = float(max(r.meta["reservoir_size"], 1)) if "reservoir_size" in r.meta \
            else near_capacity(r, radius, h)
        out.append((np.minimum(n / cap, 1.0))[n >= 0])
    return np.concatenate(out) if out else np.zeros(0)


@functools.lru_cache(maxsize=1)
def _dem_params():
    from clogmodel.scenefile import load_scene_file
    return load_scene_file(None, (), "dem-hertz")[1]


def arch_sites_by_height(recs) -> tuple:
    """(hard, sites) of the arch grains besides the completing one, of the significant
    clogs in the lower and in the upper half of each record's initial bed: two pairs."""
    from calibration.data import other_arch_sites
    from clogmodel import analysis
    lo, hi = [0, 0], [0, 0]
    for r in recs:
        c = analysis.significant_clogs(r)
        other = other_arch_sites(r, c)
        if other is None or "fill_height" not in c:
            continue
        ok, hard, n = other
        up = c["fill_height"].to_numpy()[ok] >= 0.5 * r.scene.initial_fill_height
        for part, m in ((lo, ~up), (hi, up)):
            part[0] += int(hard[m].sum())
            part[1] += int(n[m].sum())
    return tuple(lo), tuple(hi)


def _sites_row(recs, sims) -> dict:
    """The hard share of the arch sites besides the completing grain in the lower and
    the upper half of the bed: shown beside the targets, not one of them (a check of
    the sites' pressure law, arch.site_pressure: pressure lets soft grains through)."""
    (k0, n0), (k1, n1) = arch_sites_by_height(recs)
    n_rep = min(len(s) for s in sims)
    reps = [arch_sites_by_height([s[j] for s in sims]) for j in range(n_rep)]
    obs = "hard share of the other arch sites, lower / upper half of the bed (shown)"
    if not (n0 and n1):
        return {"obs": obs, "dem": "-", "model": "-", "error": "-", "band": "-", "ok": None}
    m = [[r[i][0] / r[i][1] for r in reps if r[i][1]] for i in (0, 1)]
    ci = [binomial_ci(k, n) for k, n in ((k0, n0), (k1, n1))]
    return {"obs": obs, "dem": f"{k0 / n0:.3f} / {k1 / n1:.3f}",
            "model": f"{np.mean(m[0]):.3f} / {np.mean(m[1]):.3f}",
            "error": f"{np.mean(m[0]) - k0 / n0:+.3f} / {np.mean(m[1]) - k1 / n1:+.3f}",
            "band": f"[{ci[0][0]:.3f}, {ci[0][1]:.3f}] / [{ci[1][0]:.3f}, {ci[1][1]:.3f}]",
            "ok": None}


def completing_hard(recs) -> tuple[int, int]:
    """(clogs whose completing grain is hard, clogs) [-] of the significant clogs of
    ``recs`` that have an arch: which species closed each arch."""
    from clogmodel import analysis
    k = n = 0
    for r in recs:
        c = analysis.significant_clogs(r)
        c = c[c["arch_size"] > 0]
        k += int((c["completing"] == r.scene.hard.name).sum())
        n += len(c)
    return k, n


def _completing_row(recs, sims) -> dict:
    """The share of clogs a hard grain completed: shown beside the targets, not one of
    them (X_hf in arches is the completing grain and the other sites together; this
    row and the sites' row say which of the two a miss comes from)."""
    obs = "clogs a hard grain completed (shown)"
    k, n = completing_hard(recs)
    n_rep = min(len(s) for s in sims)
    mv = [a / b for a, b in (completing_hard([s[j] for s in sims]) for j in range(n_rep))
          if b]
    if n < 2 or not mv:
        return {"obs": obs, "dem": "-", "model": "-", "error": "-", "band": "-", "ok": None}
    lo, hi = binomial_ci(k, n)          # Wilson
    m = float(np.mean(mv))
    return {"obs": obs, "dem": f"{k / n:.3f} ({k}/{n})", "model": f"{m:.3f} ± {_mc_se(mv):.3f}",
            "error": f"{m - k / n:+.3f}", "band": f"[{lo:.3f}, {hi:.3f}]", "ok": None}


def arch_clusters(recs) -> tuple[float, float]:
    """(X_hf, its standard error) [-] of the arch grains of the significant clogs of
    ``recs``, the clog the sampling unit (a ratio estimator's se: the grains of one arch
    share the hard grains near the orifice as it formed, so they scatter a little more
    than independent grains do, 1.13 times a binomial's variance over the campaign's
    clogs). (nan, nan) without arches."""
    from clogmodel import analysis
    h, n = [], []
    for r in recs:
        c = analysis.significant_clogs(r)
        c = c[c["arch_size"] > 0]
        h.append(c["arch_hard"].to_numpy(float))
        n.append(c["arch_size"].to_numpy(float))
    h, n = np.concatenate(h), np.concatenate(n)
    if h.size < 2:
        return math.nan, math.nan
    x = h.sum() / n.sum()
    return float(x), float(math.sqrt(h.size / (h.size - 1) * np.sum((h - x * n) ** 2))
                           / n.sum())


def xhf_draws(recs, params, draws: list[dict], seed: int) -> np.ndarray:
    """The model's X_hf [-] on the records ``recs`` under each of the parameter changes
    ``draws`` (:func:`calibration.uncertainty.arch_composition_draws`) to ``params``:
    hard arch grains over arch grains of DRAW_RUNS runs or more (a share of them per
    record), pooled."""
    from calibration.validate import model_runs, observables
    out = []
    seeds = max(2, math.ceil(DRAW_RUNS / len(recs)))
    for b, change in enumerate(draws):
        sims = model_runs(recs, params.with_changes(change), n_seeds=seeds,
                          seed=seed + 10_000 * (b + 1))
        out.append(pooled_xhf([observables(s) for runs in sims for s in runs]))
    return np.asarray(out, float)


def _prediction_row(recs, x_model: float, xd: np.ndarray) -> dict:
    """The row of the DEM's X_hf against the model's 95 % prediction interval: the
    model's X_hf +- 1.96 sqrt(s_fit^2 + s_DEM^2), s_fit the spread of its X_hf over the
    record-bootstrap refits of the arch composition's laws (``xd``, which holds the
    draws' own Monte Carlo noise too: a little wide), s_DEM the DEM's clustered
    standard error (:func:`arch_clusters`). Shown beside the X_hf target, which
    holds the model's value exact: it says whether a miss is more than the fit records
    can pin down."""
    obs = "X_hf against the model's 95 % prediction interval (shown)"
    x, s_dem = arch_clusters(recs)
    xd = xd[np.isfinite(xd)]
    if not (np.isfinite(x) and np.isfinite(x_model)) or xd.size < 2:
        return {"obs": obs, "dem": "-", "model": "-", "error": "-", "band": "-",
                "ok": None}
    s_fit = float(np.std(xd, ddof=1))
    half = Z95 * math.hypot(s_fit, s_dem)
    lo, hi = x_model - half, x_model + half
    return {"obs": obs, "dem": f"{x:.3f} ± {s_dem:.3f}",
            "model": f"{x_model:.3f} ± {s_fit:.3f} (fit)", "error": f"{x_model - x:+.3f}",
            "band": f"[{lo:.3f}, {hi:.3f}]", "ok": None,
            "shown": "yes" if lo <= x <= hi else "**no**"}


def _near_row(recs, sims) -> dict:
    """The row of the hard share near the orifice before a clog: shown beside the
    targets, not one of them (a check of the friction's local law: clogs come where hard
    grains crowd the orifice)."""
    d = near_before_clogs(recs)
    n_rep = min(len(s) for s in sims)
    mv = [v.mean() for v in (near_before_clogs([s[j] for s in sims]) for j in range(n_rep))
          if v.size]
    if d.size < 2 or not mv:
        return {"obs": "hard share near the orifice before a clog", "dem": "-",
                "model": "-", "error": "-", "band": "-", "ok": None}
    half = Z95 * d.std(ddof=1) / math.sqrt(d.size)
    m, ms = float(np.mean(mv)), _mc_se(mv)
    return {"obs": "hard share near the orifice before a clog (shown, not a target)",
            "dem": f"{d.mean():.3f} ({d.size} clogs)", "model": f"{m:.3f} ± {ms:.3f}",
            "error": f"{m - d.mean():+.3f}", "band": f"[{d.mean() - half:.3f}, "
            f"{d.mean() + half:.3f}]", "ok": None}


def scene_rows(recs, sims, x_hf, noise=None, xd=None) -> tuple[list[dict], bool]:
    """Rows (observable, DEM, model, error, interval, ok) of one scene, and its verdict.
    ``noise``: the DEM's relative fill-to-fill spread of one record's flow rate and
    5 cm W(h) bin (:func:`dem_noise`); the flow and W(h) rows are "unresolved" where
    the DEM's 95 % half-width over these records reaches the target. ``xd``: the
    model's X_hf over the fit's record-bootstrap draws (:func:`xhf_draws`), for the
    prediction-interval row (shown)."""
    from calibration.validate import W_BIN, observables
    d = _pooled([observables(r) for r in recs])
    n_rep = min(len(s) for s in sims)
    reps = [_pooled([observables(s[j]) for s in sims]) for j in range(n_rep)]
    rows = []
    n_rec = len(recs)
    hf = Z95 * noise["flow"] / math.sqrt(n_rec) if noise else 0.0
    hw = Z_BINS * noise["W"] / math.sqrt(n_rec) if noise else 0.0
    fm = float(np.nanmean([r["flow"][0] for r in reps]))
    err = fm / d["flow"][0] - 1
    rows.append({"obs": "flow rate [g/s]", "dem": f"{1e3 * d['flow'][0]:.2f} ± "
                 f"{1e3 * d['flow'][1]:.2f}", "model": f"{1e3 * fm:.2f}",
                 "error": f"{100 * err:+.1f} %", "band": f"± {100 * FLOW_TOL:g} %"
                 + (f" (DEM ± {100 * hf:.1f} %)" if noise else ""),
                 "ok": _verdict(err, FLOW_TOL, hf) if noise else bool(abs(err) <= FLOW_TOL)})
    k, n = d["clogs"]
    cv = [1e3 * r["clogs"][0] / r["clogs"][1] for r in reps]
    cm, cs = float(np.mean(cv)), _mc_se(cv)
    lo, hi = poisson_ci(k, n, phi=noise["clogs"] if noise else 1.0)
    rows.append({"obs": "clogs per 1000 out", "dem": f"{1e3 * k / n:.2f} ({k} clogs)",
                 "model": f"{cm:.2f} ± {cs:.2f}", "error": f"{cm - 1e3 * k / n:+.2f}",
                 "band": f"[{lo:.2f}, {hi:.2f}]", "ok": _in_interval(cm, cs, lo, hi)})
    if x_hf > 0:
        h, g = d["arch"]
        xm = [r["arch"][0] / r["arch"][1] for r in reps if r["arch"][1] > 0]
        if g > 0 and xm:
            lo, hi = binomial_ci(h, g)      # Wilson
            x, xs = float(np.mean(xm)), _mc_se(xm)
            rows.append({"obs": "X_hf in arches", "dem": f"{h / g:.3f} ({h}/{g})",
                         "model": f"{x:.3f} ± {xs:.3f}", "error": f"{x - h / g:+.3f}",
                         "band": f"[{lo:.3f}, {hi:.3f}]", "ok": _in_interval(x, xs, lo, hi)})
            if xd is not None:
                rows.append(_prediction_row(recs, x, xd))
        else:
            rows.append({"obs": "X_hf in arches", "dem": "no arches" if g == 0 else "-",
                         "model": "-", "error": "-", "band": "-", "ok": None})
        rows.append(_near_row(recs, sims))
        rows.append(_completing_row(recs, sims))
        rows.append(_sites_row(recs, sims))
    worst, wb, nb = 0.0, None, 0
    for b, w in d["W"].items():
        vals = [r["W"].get(b, math.nan) for r in reps]
        if w > 0 and np.isfinite(vals).sum() >= 3:
            e = float(np.nanmean(vals)) / w - 1
            nb += 1
            if abs(e) >= abs(worst):
                worst, wb = e, b
    rows.append({"obs": "W(h), worst 5 cm bin", "dem": f"{nb} bins", "model": "-" if wb is None
                 else f"h = {(wb + 0.5) * W_BIN:.3f} m", "error": f"{100 * worst:+.1f} %",
                 "band": f"± {100 * W_TOL:g} %" + (f" (DEM ± {100 * hw:.0f} %)" if noise else ""),
                 "ok": (_verdict(worst, W_TOL, hw) if noise else bool(abs(worst) <= W_TOL))
                 if nb else None})
    return rows, all(r["ok"] is True or r["ok"] is None for r in rows)


@functools.cache
def _part_records(part: str) -> tuple:
    """The shipped records of one campaign part (``CAMPAIGN/part/records``), each read
    as its discharge; read once however many tables use them."""
    from calibration.data import load_records
    dirs = part_dirs([part])
    return tuple(load_records(dirs)) if dirs else ()


def _records(parts) -> list:
    return [r for part in parts for r in _part_records(part)]
