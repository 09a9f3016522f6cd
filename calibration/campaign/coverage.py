"""How often the X_hf checks of holdout_validation.py pass a right model and fail a
wrong one: their size and power on model-made records.

    python calibration/data/dem_campaign/prediction_coverage.py [--trials 60] [--draws 30]

Each trial makes a campaign with known truth, the `dem` set: one model record on the
scene and span of each fit record of the shipped campaign (parts.toml's fitted parts,
under the DEM's clog protocol), and one per record of a held-out scene (12.5 mm, 7 %:
14 records, where the sites' rise with D extrapolates). The arch composition's laws
are refitted on the model-made fit records (:func:`calibration.uncertainty.
arch_composition_fit`; the rest of the set held at the truth; the sites' law then
closed on the model's arches, :func:`calibration.closure.site_closure`, as
make_dem_set.py does), the model predicts the
held-out scene's X_hf with them, and two checks judge the made held-out X_hf:

- the X_hf target: the prediction within the made records' 95 % Wilson interval;
- the prediction interval of holdout_validation.py: the prediction +- 1.96
  sqrt(s_fit^2 + s_obs^2), s_fit over ``--draws`` record-bootstrap refits.

Size: both checks on held-out records made by the truth. Power: on held-out records
made with a site ratio 1.5 times the truth's at that scene (arches that hold more hard
grains than the law fitted elsewhere says). Prints one JSON line and writes
``prediction_coverage.md`` in calibration/data/dem_campaign.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import CAMPAIGN
from . import holdout as hv

HELD_SCENE = ("fills", "fills3")      # the 7 % scene at 12.5 mm: its records' spans
WRONG_SITES = 1.5                     # the wrong held-out scene's site ratio factor
CLOSURE_SEEDS = 40                    # as make_dem_set.py's sites' closure


def _held_records():
    from clogmodel.scene import pair_key
    out = []
    for part in ("holdout",) + HELD_SCENE:
        for r in hv._part_records(part):
            sc = r.scene
            mu = sc.pairs[pair_key(sc.species[0].name, sc.species[1].name)].friction
            if abs(sc.silo.orifice - 0.0125) < 1e-9 and abs(sc.x_hf - 0.07) < 1e-9 \
                    and abs(mu - 0.2) < 1e-9:
                out.append(r)
    return out


def trial(k: int, truth, fit_recs, held_recs, n_draws: int) -> dict:
    """One trial's verdicts (seeds from ``k``)."""
    from calibration.closure import site_closure
    from calibration.uncertainty import arch_composition_draws, arch_composition_fit
    from calibration.validate import group_by_scene, model_runs, observables
    from clogmodel.analysis import binomial_ci
    made_fit = [s[0] for s in model_runs(fit_recs, truth, n_seeds=1, seed=1000 * k)]
    # as make_dem_set.py: the laws fitted, then the sites' law closed on the model's arches
    fitted = truth.with_changes(arch_composition_fit(made_fit, truth))
    # the model runs over the DEM records' heights the made ones stand for (closure.py)
    idx = group_by_scene(fit_recs)
    c = site_closure([[made_fit[i] for i in g] for g in idx], fitted, model_runs,
                     n_seeds=CLOSURE_SEEDS, seed=3000 * k,
                     spans=[[fit_recs[i] for i in g] for g in idx])
    point = c.params
    draws = arch_composition_draws(made_fit, truth, n_draws, seed=k, shift=(c.a, c.b))
    xd = hv.xhf_draws(held_recs, truth, draws, seed=5000 * k)
    n = max(2, math.ceil(100 / len(held_recs)))
    x_pred = hv.pooled_xhf([observables(s) for runs in model_runs(
        held_recs, point, n_seeds=n, seed=7000 * k) for s in runs])
    wrong = truth.with_changes({"arch": {"site_ratio": WRONG_SITES * truth.arch.site_ratio}})
    out = {}
    for name, params in (("truth", truth), ("wrong", wrong)):
        made = [s[0] for s in model_runs(held_recs, params, n_seeds=1, seed=9000 * k)]
        x, _ = hv.arch_clusters(made)
        lo, hi = binomial_ci(*hv.arch_counts([observables(r) for r in made]))
        row = hv._prediction_row(made, x_pred, xd)
        out[name] = {"x": x, "target": bool(lo <= x_pred <= hi),
                     "interval": row.get("shown") == "yes"}
    out["x_pred"], out["s_fit"] = x_pred, float(np.std(xd, ddof=1))
    out["shift"] = (c.a, c.b)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--draws", type=int, default=hv.DRAWS)
    ap.add_argument("--out", default=str(CAMPAIGN / "prediction_coverage.md"))
    a = ap.parse_args(argv)
    if a.trials < 1 or a.draws < 2:
        ap.error("--trials needs 1 or more, --draws 2 or more")
    from clogmodel.scenefile import load_scene_file
    truth = load_scene_file(None, (), "dem-hertz")[1]
    fit_recs = list(hv._records(hv.FIT_PARTS))
    held = _held_records()
    t0, res = time.perf_counter(), []
    for k in range(a.trials):
        res.append(trial(k + 1, truth, fit_recs, held, a.draws))
        el = time.perf_counter() - t0
        print(f"  trial {k + 1}/{a.trials}: x_pred {res[-1]['x_pred']:.3f}, made "
              f"{res[-1]['truth']['x']:.3f} (wrong {res[-1]['wrong']['x']:.3f}); "
              f"ETA {el / (k + 1) * (a.trials - k - 1):.0f} s", file=sys.stderr)
    c = {f"{m}_{chk}": sum(r[m][chk] for r in res) for m in ("truth", "wrong")
         for chk in ("target", "interval")}
    summary = {"trials": a.trials, "draws": a.draws, "held_records": len(held),
               "truth_passes_target": c["truth_target"],
               "truth_passes_interval": c["truth_interval"],
               "wrong_fails_target": a.trials - c["wrong_target"],
               "wrong_fails_interval": a.trials - c["wrong_interval"],
               "s_fit_median": float(np.median([r["s_fit"] for r in res])),
               "shift_mean": [float(v) for v in np.mean([r["shift"] for r in res], 0)],
               "shift_sd": [float(v) for v in np.std([r["shift"] for r in res], 0, ddof=1)]
               if a.trials > 1 else [math.nan, math.nan],
               "seconds": round(time.perf_counter() - t0, 1)}
    lines = ["# Size and power of the held-out X_hf checks, on model-made records", "",
             f"Made by `python calibration/data/dem_campaign/prediction_coverage.py "
             f"--trials {a.trials} --draws {a.draws}` ({summary['seconds']:.0f} s). "
             "Truth: the `dem` set. Each trial: one model record per fit record's scene "
             "and span, the arch composition's laws refitted on them and the sites' law "
             "closed on the model's arches (as make_dem_set.py), the X_hf of a "
             f"held-out scene (12.5 mm, 7 %, {len(held)} records) predicted and judged "
             "against records made by the truth (size) and by a site ratio "
             f"{WRONG_SITES:g} times the truth's (power).", "",
             "| check | truth passes | wrong (site ratio x "
             f"{WRONG_SITES:g}) fails |", "|---|---|---|",
             f"| the X_hf target (prediction within the made records' Wilson interval) "
             f"| {c['truth_target']} of {a.trials} | {a.trials - c['wrong_target']} of "
             f"{a.trials} |",
             f"| the prediction interval (the fit's bootstrap spread and the records' "
             f"sampling) | {c['truth_interval']} of {a.trials} | "
             f"{a.trials - c['wrong_interval']} of {a.trials} |", "",
             f"The fit's spread s_fit: median {summary['s_fit_median']:.3f} over the "
             "trials. The sites' closure on records the model made itself (where the "
             "fitted law is already the model's own and should move little): a = "
             f"{summary['shift_mean'][0]:+.3f} (sd {summary['shift_sd'][0]:.3f}), b = "
             f"{summary['shift_mean'][1]:+.3f} /mm (sd {summary['shift_sd'][1]:.3f}) "
             "over the trials."]
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(json.dumps(summary))
    return 0
