"""Validation on DEM scenes the fit never saw (the campaign's step 3).

    python calibration/data/dem_campaign/holdout_validation.py [RUNDIR ...] [--seeds 100]

Default records: ``holdout/records`` of the campaign (7 % hard, D = 14.5 mm, and a
20 cm cell: a composition, an orifice and a width outside the fit of ``dem``) and
``points/records`` (12 mm and 11 mm at 10 %, mu 0.05 and 0.2: inside the fit's ranges,
not among its points), ``replicates/``, ``fills/``, ``fills2/`` and ``fills3/`` (more
fills of those scenes) and ``width_discharge/`` (whole discharges at 15 and 20 cm);
records of one scene are pooled. Each
record is read as its discharge (:func:`calibration.data.without_tail`), and the model
runs on each record's scene and span under the DEM's clog protocol
(:func:`calibration.validate.model_runs`), for three parameter sets:

- ``dem``: fitted to the campaign (parts.toml's fitted parts), the set on trial;
- ``paper-magnitudes``: placed by hand at the paper's experimental magnitudes;
- ``dem, p_hyd x 3``: the fitted set with a soft blocking probability three times too
  large, a wrong model that must fail.

Per scene (records of one scene pooled; never across scenes), the held-out targets:

flow rate        mean avalanche flow rate [g/s] within 5 % of the DEM's mean
clogs / 1000     significant clogs per 1000 grains out within the DEM's 95 % interval
                 (exact Poisson interval of the pooled count, over the fills' measured
                 dispersion: :func:`dem_noise`)
X_hf             hard grains among the arch grains within the DEM's 95 % Wilson interval
W(h)             avalanche flow rate per 5 cm fill-height bin within 10 % in every bin
                 with flow in all the scene's records

beside them, shown and not counted, the hard grains near the orifice as each clog's
completing grain arrived (a DEM's clogs come where hard grains crowd the orifice, which
the friction's local law, blocking.friction_local, is to reproduce), the clogs a hard
grain completed and the hard share of the other arch sites in the lower and upper half
of the bed (pressure lets soft grains through: arch.site_pressure; the two rows split
X_hf into the arch's completing grain and the rest), the DEM's X_hf against the model's 95 %
prediction interval (the target holds the model's value exact; the interval adds the
fit's own uncertainty, the spread of the model's X_hf over ``--draws`` record-bootstrap
refits of the arch composition's laws, :mod:`calibration.uncertainty`, each shifted by
the set's closure of the sites' law, :mod:`calibration.closure`, to the DEM's
sampling, clustered by clog), and `clog
validate`'s statistical tests (prediction t tests against the model's own
replicate spread, Holm-corrected at 5 %), whose size and power are stated in
:mod:`calibration.validate`. The targets are tolerances, not tests: with 2 records a
scene the DEM's own noise is of the order of the 5 % and 10 % bands (stated per row as
the DEM's standard error where it has one). A scene whose clog or X_hf verdict the
model's own Monte Carlo error leaves unresolved is rerun once with RESOLVE times the
runs. Last, X_hf scene by scene on the fit scenes (in sample) and the never-fitted
ones (out of sample), z and chi2 of each; the clogs a hard grain completed on the fit
scenes, with that residual's trend along the orifice and the friction; and the hard
share near the orifice as the grains pass, its mean and spread on every mixture scene.
Writes ``holdout_validation.md`` in calibration/data/dem_campaign (about 10 minutes
on 2 cores).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from clogmodel.analysis import binomial_ci  # noqa: F401  (the scenes' rows use it)
from clogmodel.stats import Z95  # noqa: F401

from . import CAMPAIGN
# main's, and every name of the scenes and the sections: the holdout's names (tests and
# calibration.campaign.coverage read them here)
from .holdout_scenes import ALL_PARTS, DRAWS, DRAW_RUNS, FIT_PARTS, FIT_Z_SEEDS, \
    FLOW_TOL, HELD_OUT, MC_ROWS, NEAR_MIN_CLOGS, NEAR_SEEDS, RESOLVE, W_TOL, Z_BINS, \
    _completing_row, _dem_params, _in_interval, _mc_se, _near_row, _part_records, \
    _pooled, _prediction_row, _records, _scene_label, _sites_row, _verdict, \
    arch_clusters, arch_counts, arch_sites_by_height, completing_hard, near_before_clogs, \
    poisson_ci, pooled_xhf, resolved_runs, scene_rows, xhf_draws
from .holdout_sections import _arch_scatter, _centre_groups, _noise_groups, _self_check, \
    arch_dispersion, completing_residual, completing_section, dem_noise, fit_residuals, \
    near_at_passages, near_spread_rows, near_spread_section, residual_section, \
    residual_trend, spread_share, xhf_residual


def _progress(done: int, total: int, what: str, t0: float) -> None:
    """One line on stderr: which part runs now, the time so far and, once a set has run,
    the time left (the sets take about as long each; the fit scenes' runs about half a
    set)."""
    el = time.monotonic() - t0
    eta = f", about {el / done * (total - done + 0.5) / 60:.0f} min left" if done else ""
    part = f"set {done + 1} of {total}" if done < total else f"the {total} sets done"
    print(f"holdout_validation: {what} ({part}; {el / 60:.1f} min so far{eta})",
          file=sys.stderr, flush=True)


def _tag(scene, key, span, fit_keys) -> str:
    """"outside: ..." (the set's range, :mod:`clogmodel.validity`), "fitted scene, new
    fills", or "held out"."""
    from clogmodel.validity import outside_range
    out = outside_range(scene, span)
    if out:
        return "outside the set's range: " + "; ".join(out)
    return "a fitted scene, new fills" if key in fit_keys else "held out"


def _scene_title(sc, n: int, tag: str) -> str:
    return (f"D = {1e3 * sc.silo.orifice:g} mm, x_hf = {100 * sc.x_hf:g} %, width "
            f"{100 * sc.silo.width:g} cm, mu_hyd-hf = "
            f"{sc.pair(sc.soft.name, sc.hard.name).friction:g} ({n} record"
            f"{'s' if n > 1 else ''}; {tag})")


def _cell(row: dict) -> str:
    ok = row["ok"]
    if ok is None:
        return row.get("shown", "-")
    return {True: "yes", False: "**no**"}.get(ok, str(ok))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rundirs", nargs="*", help="held-out records (default: "
                    + ", ".join(f"{p}/records" for p in HELD_OUT) + ")")
    ap.add_argument("--seeds", type=int, default=100,
                    help="model runs per record (default 100: the model's own standard "
                         "error on clogs and X_hf about 1 %%)")
    ap.add_argument("--draws", type=int, default=DRAWS,
                    help="record-bootstrap refits of the arch composition for X_hf's "
                         "prediction interval (default %(default)s; 0: none)")
    ap.add_argument("--out", default=str(CAMPAIGN / "holdout_validation.md"))
    ap.add_argument("--note", default="",
                    help="a paragraph under the title (what the records are, when made)")
    a = ap.parse_args(argv)
    if a.seeds < 2 or a.draws < 0 or a.draws == 1:
        ap.error("--seeds needs 2 or more, --draws 0 or 2 or more")
    from calibration.data import load_records
    from calibration.validate import compare, group_by_scene, model_runs, scene_key
    from clogmodel.scenefile import fitted_range, load_scene_file

    records = load_records([Path(x) for x in a.rundirs]) if a.rundirs else _records(HELD_OUT)
    fit_keys = {scene_key(r) for r in _records(FIT_PARTS)}
    span = fitted_range("dem-hertz")
    _, dem = load_scene_file(None, (), "dem-hertz")
    _, hand = load_scene_file(None, (), "paper-magnitudes")
    wrong = dem.with_changes({"blocking": {"p_hyd_ref": 3 * dem.blocking.p_hyd_ref}})
    sets = {"dem-hertz": dem, "paper-magnitudes": hand, "dem-hertz, p_hyd x 3": wrong}
    groups = group_by_scene(records)
    tags = [_tag(records[g[0]].scene, scene_key(records[g[0]]), span, fit_keys)
            for g in groups]
    judged = [i for g, t in zip(groups, tags) if t == "held out" for i in g]
    centre = _centre_groups()
    noise = dem_noise(_noise_groups())
    lines = ["# Held-out validation of the `dem` set on DEM scenes it never saw", ""]
    lines += [a.note, ""] if a.note else []
    lines += [f"Made by `python calibration/data/dem_campaign/holdout_validation.py` "
              f"({a.seeds} model runs per record over its own span, under the DEM's clog "
              "protocol). Targets (tolerances): flow rate within 5 %, clogs per 1000 grains "
              "out and X_hf within the DEM's 95 % interval, W(h) within 10 % in every 5 cm "
              "bin; a flow or W(h) miss the DEM's own 95 % half-width reaches (given in "
              "brackets, from its fill-to-fill noise: see *The DEM against itself*) is "
              "*unresolved*; so is a clog or X_hf verdict whose nearest bound lies within "
              "1.96 of the model's own Monte Carlo standard errors (given as ±), after "
              f"the scene is rerun once with {RESOLVE} times the runs. "
              "`clog validate` (statistical tests, Holm at 5 %) is the last "
              "column. The verdicts count the held-out scenes inside the set's range "
              "([meta.range] of `dem`: the scenes it was fitted on); scenes outside it and new "
              "fills of fitted scenes are shown, not counted.", ""]
    from calibration.closure import closure_shift
    from calibration.uncertainty import arch_composition_draws
    from clogmodel.params import param_set_meta
    draws = arch_composition_draws(list(_records(FIT_PARTS)), dem, a.draws, seed=1,
                                   shift=closure_shift(param_set_meta("dem-hertz"))) \
        if a.draws else []
    pred = [0, 0]       # held-out scenes within X_hf's prediction interval, of those with it
    out_res = []        # (label, X_hf residual) of every never-fitted mixture scene, dem
    out_done = []       # (label, D, DEM's and model's completing hard share), the same
    tally, failed = {}, {}
    t0 = time.monotonic()
    for k, (name, p) in enumerate(sets.items()):
        _progress(k, len(sets), name, t0)
        sims = model_runs(records, p, n_seeds=a.seeds, seed=0)
        rows_v = compare([records[i] for i in judged], [sims[i] for i in judged])
        failed[name] = sorted({r[0].split("] ")[-1] for r in rows_v if r[3] is False})
        tally[name] = {}
        for idx, tag in zip(groups, tags):
            recs = [records[i] for i in idx]
            sc = recs[0].scene
            xd = None
            if name == "dem-hertz" and draws and 0 < sc.x_hf < 1 and np.isfinite(
                    arch_clusters(recs)[0]):
                xd = xhf_draws(recs, p, draws, seed=int(idx[0]))
            sub = [sims[i] for i in idx]
            rows, _ = scene_rows(recs, sub, sc.x_hf, noise, xd)
            more = resolved_runs(recs, idx, p, rows, a.seeds, sub)
            if more is not sub:
                rows, _ = scene_rows(recs, more, sc.x_hf, noise, xd)
                rows.append({"obs": "model runs a record (shown)", "dem": "-",
                             "model": f"{len(more[0])}", "error": "-",
                             "band": "rerun: the model's noise left a verdict unresolved",
                             "ok": None})
            if name == "dem-hertz" and 0 < sc.x_hf < 1:
                fin = xd[np.isfinite(xd)] if xd is not None else np.zeros(0)
                res = xhf_residual(recs, more, float(np.std(fin, ddof=1))
                                   if fin.size >= 2 else math.nan)
                if res is not None:
                    out_res.append((_scene_label(sc, len(recs)), res))
                c = completing_residual(recs, more)
                if c is not None:
                    out_done.append((_scene_label(sc, len(recs)), c[0], c[2] / c[3], c[4]))
            if tag == "held out" and name == "dem-hertz":
                for r in rows:
                    if "shown" in r:
                        pred[0] += r["shown"] == "yes"
                        pred[1] += 1
            if tag == "held out":
                for r in rows:
                    if r["ok"] is not None:
                        c = tally[name].setdefault(r["obs"], [0, 0, 0])
                        c[0] += r["ok"] is True
                        c[1] += r["ok"] == "unresolved"
                        c[2] += 1
            if name == "dem-hertz":
                lines += [f"## {_scene_title(sc, len(recs), tag)}", "",
                          "| observable | DEM | `dem` model | error | target | within |",
                          "|---|---|---|---|---|---|"]
                lines += [f"| {r['obs']} | {r['dem']} | {r['model']} | {r['error']} | "
                          f"{r['band']} | {_cell(r)} |" for r in rows] + [""]
        print(f"  {name}: " + ", ".join(f"{o} {k}+{u}?/{n}" for o, (k, u, n) in
                                        tally[name].items())
              + f"; validate fails: {', '.join(failed[name]) or 'none'}", file=sys.stderr)
    every = _records(ALL_PARTS)
    lines += _self_check(centre, noise, arch_dispersion(
        [[every[i] for i in g] for g in group_by_scene(every)]))
    _progress(len(sets), len(sets), "the fit scenes' X_hf", t0)
    fit_x, fit_c = fit_residuals(dem)
    lines += residual_section(fit_x, out_res)
    lines += completing_section(fit_c, out_done)
    lines += near_spread_section(near_spread_rows(dem))
    obs = list(tally["dem-hertz"])
    n_judged = sum(t == "held out" for t in tags)
    lines += ["## Verdicts on the held-out scenes inside the set's range", "",
              f"{n_judged} scenes; each cell: scenes within the target (and unresolved), of "
              "the scenes with the observable. `clog validate` runs on their records.", "",
              "| set | " + " | ".join(obs) + " | `clog validate` fails on |",
              "|---|" + "---|" * (len(obs) + 1)]
    for name in sets:
        lines.append(f"| {name} | " + " | ".join(
            (lambda k, u, n: f"{k} of {n}" + (f" ({u} unresolved)" if u else ""))(
                *tally[name].get(o, (0, 0, 0))) for o in obs)
            + f" | {', '.join(failed[name]) or 'nothing'} |")
    if pred[1]:
        lines += ["", f"Shown, not one of the held-out targets: the DEM's X_hf lies within "
                  f"the `dem` model's 95 % prediction interval in {pred[0]} of {pred[1]} "
                  f"held-out scenes: the interval holds the fit's own uncertainty "
                  f"({len(draws)} record-bootstrap refits of the arch sites' law and of "
                  "p_hyd_ref and p_hf_ref, the rest of the set held: "
                  "calibration.uncertainty; the sites' law of each shifted as the set's "
                  "own is closed on the model's arches: calibration.closure) and the "
                  "DEM's sampling, clustered by clog. "
                  "The target holds the model's value exact."]
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"holdout_validation: {len(records)} records of {len(groups)} scenes -> {a.out}")
    return 0
