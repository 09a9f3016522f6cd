"""The relax campaign's held-out verdicts: the rules of
``calibration/data/relax_campaign/PLAN.md`` ("Verdict rules", fixed before the runs),
each held-out scene on its own, against the model at a parameter set run on each
record's span and protocol (:func:`calibration.validate.model_runs`).

    python calibration/data/relax_campaign/holdout_validation.py [--params dem] [--seeds 20]

1. flow rate within 5 % of the DEM's mean (unresolved when the DEM's own 95 %
   half-width reaches the miss);
2. stops >= 1 s per 1000 grains within the DEM's 95 % interval (Garwood, widened by the
   fills' measured dispersion);
3. X_hf in the arches of those stops within the DEM's 95 % interval (Wilson on the
   pooled arch grains, widened by the fills' dispersion);
4. the share of those stops that end by themselves within the DEM's 95 % Wilson
   interval;
5. their durations: the DEM's and the model's Kaplan-Meier curves (flushed and blocked
   stops censored) by the log-rank test, passed at p >= 0.05; its power stated by the
   same test on model-made records of a law with twice the release scale (the share of
   ``POWER_TRIALS`` trials it rejects);
6. a scene outside the set's fitted range ([meta.range]) is reported with the warning
   that names the width (or any other coordinate); its verdicts stand either way.

A model value is judged against an interval only where its own Monte Carlo standard
error leaves the nearest bound more than 1.96 of them away (else "unresolved": more
seeds decide it). The overall verdict: passed when every resolved target of every
scene passes. Writes ``holdout_validation.md`` beside the plan.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from clogmodel import analysis
from clogmodel.analysis import binomial_ci
from clogmodel.record import Record

from .holdout_scenes import _in_interval, _verdict, poisson_ci

RELAX = Path(__file__).resolve().parents[1] / "data" / "relax_campaign"
HELD_OUT = ("held_fills", "held_width", "held_x", "held_D")
FLOW_TOL = 0.05       # rule 1
LOGRANK_ALPHA = 0.05  # rule 5
POWER_TRIALS = 20     # rule 5's power: trials of a law with twice the scale
POWER_SCALE = 2.0


def stops(r: Record):
    """The record's stops of at least its stop threshold (the DEM's 1 s)."""
    return analysis.significant_clogs(r, analysis.stop_threshold(r))


def dispersion(k: np.ndarray, n: np.ndarray, binomial: bool = False) -> float:
    """The fills' dispersion of counts k out of n (per record) about their pooled rate:
    Pearson chi2 / dof against Poisson counts (a rare event per grain), or against
    binomial ones (``binomial``: a share, the variance e (1 - share)); at least 1 (1
    with one record)."""
    if k.size < 2 or n.sum() <= 0 or k.sum() <= 0:
        return 1.0
    share = k.sum() / n.sum()
    e = n * share
    var = e * (1.0 - share) if binomial else e
    ok = var > 0
    if not ok.any():
        return 1.0
    chi2 = float(np.sum((k[ok] - e[ok]) ** 2 / var[ok]))
    return max(1.0, chi2 / (k.size - 1))


def _counts(recs) -> dict:
    """Per record: grains out, stops, stops that ended by themselves, hard arch grains
    and arch grains of the stops, flow rate [kg/s]; durations [s] and events (ended by
    themselves) of every stop."""
    out = {k: [] for k in ("grains", "stops", "released", "hard", "arch", "flow")}
    t, e = [], []
    for r in recs:
        c = stops(r)
        h = analysis.hard_fraction_in_arches(r, threshold=analysis.stop_threshold(r))
        out["grains"].append(len(r.exits))
        out["stops"].append(len(c))
        out["released"].append(int((c["ended"] == "released").sum()))
        out["hard"].append(h["hard"])
        out["arch"].append(h["grains"])
        out["flow"].append(analysis.summary(r)["flow_rate"])
        t.append(c["duration"].to_numpy(float))
        e.append((c["ended"] == "released").to_numpy(int))
    res = {k: np.asarray(v, float) for k, v in out.items()}
    res["t"] = np.concatenate(t) if t else np.zeros(0)
    res["e"] = np.concatenate(e) if e else np.zeros(0, int)
    return res


def logrank(t1, e1, t2, e2) -> float:
    """The log-rank test's p of two samples of durations (events 1, censored 0); nan
    with fewer than 5 events in either."""
    if e1.sum() < 5 or e2.sum() < 5:
        return math.nan
    from statsmodels.duration.survfunc import survdiff
    _, p = survdiff(np.concatenate([t1, t2]), np.concatenate([e1, e2]),
                    np.concatenate([np.zeros(t1.size), np.ones(t2.size)]))
    return float(p)


def _reps(sims: list[list[Record]]) -> list[dict]:
    """The model's counts per replicate: replicate j holds run j of every record."""
    n = min(len(s) for s in sims)
    return [_counts([s[j] for s in sims]) for j in range(n)]


def _mc(values) -> tuple[float, float]:
    """(mean, its Monte Carlo standard error) over the replicates."""
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


def _row(rule, name, dem, model, verdict, note=""):
    return {"rule": rule, "observable": name, "dem": dem, "model": model,
            "verdict": verdict, "note": note}


def scene_verdicts(recs: list[Record], sims: list[list[Record]],
                   power: float | None = None) -> list[dict]:
    """Rules 1-5 on one scene: the DEM ``recs`` against the model runs ``sims[i]`` of
    record i (the same count each). ``power``: rule 5's measured power, reported."""
    d, reps = _counts(recs), _reps(sims)
    rows = []
    # 1. flow rate
    fl = d["flow"][np.isfinite(d["flow"])]
    dm = float(fl.mean())
    half = (float(stats.t.ppf(0.975, fl.size - 1) * fl.std(ddof=1) / math.sqrt(fl.size))
            / dm if fl.size > 1 else math.inf)
    mm, ms = _mc(r["flow"].mean() for r in reps)
    err = mm / dm - 1.0
    rows.append(_row(1, "flow rate [g/s]", f"{1e3 * dm:.3g} (+-{100 * half:.1f} %)",
                     f"{1e3 * mm:.3g} ({100 * err:+.1f} %)", _verdict(err, FLOW_TOL, half)))
    # 2. stops per 1000 grains
    phi = dispersion(d["stops"], d["grains"])
    lo, hi = poisson_ci(int(d["stops"].sum()), int(d["grains"].sum()), phi=phi)
    v, s = _mc(1e3 * r["stops"].sum() / r["grains"].sum() for r in reps)
    rows.append(_row(2, "stops >= 1 s per 1000 grains",
                     f"{1e3 * d['stops'].sum() / d['grains'].sum():.3g} [{lo:.3g}, {hi:.3g}]",
                     f"{v:.3g} +- {s:.2g}", _in_interval(v, s, lo, hi),
                     f"dispersion {phi:.2g}"))
    # 3. X_hf in the arches of the stops
    if d["arch"].sum() > 0 and recs[0].scene.x_hf > 0:
        phi = dispersion(d["hard"], d["arch"], binomial=True)
        k, n = int(d["hard"].sum()), int(d["arch"].sum())
        lo, hi = binomial_ci(round(k / phi), max(1, round(n / phi)))
        v, s = _mc(r["hard"].sum() / r["arch"].sum() for r in reps if r["arch"].sum() > 0)
        rows.append(_row(3, "X_hf in arches", f"{k / n:.3g} [{lo:.3g}, {hi:.3g}]",
                         f"{v:.3g} +- {s:.2g}", _in_interval(v, s, lo, hi),
                         f"dispersion {phi:.2g}"))
    else:
        rows.append(_row(3, "X_hf in arches", "-", "-", None, "no hard grains or no arches"))
    # 4. the share of stops that end by themselves
    k, n = int(d["released"].sum()), int(d["stops"].sum())
    lo, hi = binomial_ci(k, n)
    v, s = _mc(r["released"].sum() / r["stops"].sum() for r in reps if r["stops"].sum() > 0)
    rows.append(_row(4, "share ending by themselves", f"{k}/{n} [{lo:.3g}, {hi:.3g}]",
                     f"{v:.3g} +- {s:.2g}", _in_interval(v, s, lo, hi) if n else None))
    # 5. durations, log-rank
    flat = _counts([x for s_ in sims for x in s_])
    p = logrank(d["t"], d["e"], flat["t"], flat["e"])
    pw = "" if power is None else f"; power against twice the scale {power:.2f}"
    rows.append(_row(5, "stop durations (log-rank)", f"n = {d['t'].size}",
                     f"n = {flat['t'].size}", None if not math.isfinite(p) else
                     bool(p >= LOGRANK_ALPHA), ("fewer than 5 self-ended stops"
                                                if not math.isfinite(p) else f"p = {p:.3g}") + pw))
    return rows


def logrank_power(recs: list[Record], params, sims: list[list[Record]], seed: int,
                  trials: int = POWER_TRIALS, scale: float = POWER_SCALE) -> float:
    """Rule 5's power: the share of ``trials`` sets of model-made records (one run per
    DEM record, a release law of ``scale`` times the set's scale) that the log-rank
    test against ``sims`` rejects at 5 %."""
    from calibration.validate import model_runs
    alt = params.with_changes({"release": {"scale": params.release.scale * scale}})
    flat = _counts([x for s_ in sims for x in s_])
    runs = model_runs(recs, alt, n_seeds=trials, seed=seed)
    rej = 0
    for j in range(trials):
        a = _counts([runs[i][j] for i in range(len(recs))])
        p = logrank(a["t"], a["e"], flat["t"], flat["e"])
        rej += bool(math.isfinite(p) and p < LOGRANK_ALPHA)
    return rej / trials


def overall(scenes: list[list[dict]]) -> bool:
    """Passed when every resolved target of every scene passes."""
    return not any(r["verdict"] is False for rows in scenes for r in rows)


def _cell(v) -> str:
    return {True: "pass", False: "**FAIL**", None: "n/a"}.get(v, str(v)) \
        if not isinstance(v, str) else v


def report(named: list[tuple[str, str, list[dict]]], params_name: str, seeds: int) -> str:
    """The markdown report: a table per scene (its label, its range warning), then the
    overall verdict line."""
    lines = ["# The relax campaign's held-out scenes against the set", "",
             f"Set `{params_name}`, {seeds} model runs per DEM record over its span and "
             "protocol; the rules of PLAN.md (fixed before the runs). Made by "
             "`python calibration/data/relax_campaign/holdout_validation.py`.", ""]
    for label, warn, rows in named:
        lines += [f"## {label}", ""] + ([f"Outside the set's range: {warn}.", ""] if warn
                                        else [])
        lines += ["| rule | observable | DEM | model | verdict | note |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {r['rule']} | {r['observable']} | {r['dem']} | {r['model']} | "
                  f"{_cell(r['verdict'])} | {r['note']} |" for r in rows]
        lines.append("")
    ok = overall([rows for _, _, rows in named])
    n_res = sum(r["verdict"] in (True, False) for _, _, rows in named for r in rows)
    lines.append(f"**Verdict: {'passed' if ok else 'FAILED'}** ({n_res} resolved targets over "
                 f"{len(named)} scenes).")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="dem", help="the set (default: %(default)s)")
    ap.add_argument("--seeds", type=int, default=20, help="model runs per DEM record")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(RELAX / "holdout_validation.md"))
    a = ap.parse_args(argv)
    from calibration.data import DataError, load_records, record_dirs
    from calibration.validate import group_by_scene, model_runs, scene_labels
    from clogmodel.scenefile import fitted_range, load_scene_file
    from clogmodel.validity import outside_range
    dirs = record_dirs(*(RELAX / "out" / p for p in HELD_OUT))
    if not dirs:
        print("holdout_validation: no held-out records yet (PLAN.md: run after the set)",
              file=sys.stderr)
        return 2
    try:
        _, params = load_scene_file(None, (), a.params)
        records = load_records(dirs)            # each read as its discharge (without_tail)
    except DataError as e:
        print(f"holdout_validation: error: {e}", file=sys.stderr)
        return 2
    span = fitted_range(a.params)
    groups = group_by_scene(records)
    labels = scene_labels(records, groups)
    named = []
    for g, label in zip(groups, labels):
        recs = [records[i] for i in g]
        sims = model_runs(recs, params, n_seeds=a.seeds, seed=a.seed)
        power = logrank_power(recs, params, sims, seed=a.seed + 1)
        warn = "; ".join(outside_range(recs[0].scene, span))
        named.append((label, warn, scene_verdicts(recs, sims, power)))
        print(f"holdout_validation: {label} done", file=sys.stderr)
    Path(a.out).write_text(report(named, a.params, a.seeds))
    ok = overall([rows for _, _, rows in named])
    print(f"holdout_validation: verdict: {'passed' if ok else 'FAILED'} -> {a.out}")
    return 0 if ok else 1
