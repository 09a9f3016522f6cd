"""Size and power of ``clog validate`` on model-made records; prints one JSON line.

Each trial makes ``--records`` records with the reduced model at the built-in
parameters (the truth: inputs, not fitted) on one scene, then validates them
(:func:`calibration.validate.validate`, ``--seeds`` model runs per record, seeds
independent of the records') against

* the true parameters: the share that passes is the test's 1 - size (target >= 0.95),
* each of p_hyd_ref, p_hf_ref and beverloo_c changed by ``--change`` (+20 %): the
  share that fails is the power against that change (target >= 0.90).

Trial t uses record seeds derive_seeds(seed + t, records) and validation seed
1000 + seed + t, so the whole measurement is reproducible. Shares come with 95 %
Wilson intervals.

    python calibration/validate_power.py                   # the full measurement
    python calibration/validate_power.py --trials 4 --workers 2
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

CHANGED = ("p_hyd_ref", "p_hf_ref", "beverloo_c")
SECTION = {"p_hyd_ref": "blocking", "p_hf_ref": "blocking", "beverloo_c": "flow"}


def conditions(change: float):
    """{name: params}: the truth and each parameter changed by the factor 1 + change."""
    from clogmodel import default_params
    b = default_params()
    out = {"truth": b}
    for k in CHANGED:
        v = getattr(getattr(b, SECTION[k]), k) * (1 + change)
        out[k] = b.with_changes({SECTION[k]: {k: v}})
    return out


def trial(t: int, *, records: int, seeds: int, change: float, seed: int, grains: int) -> dict:
    """One trial: {condition: passed (bool)} and the failing rows' names."""
    from clogmodel import Scene, default_params
    from clogmodel.engines import engine
    from clogmodel.seeds import derive_seeds
    simulate = engine("clogmodel").simulate      # the records: the reduced model's
    from calibration.validate import passed, validate
    scene = Scene(grains=grains)
    truth = default_params()
    recs = [simulate(scene, truth, seed=int(s)) for s in derive_seeds(seed + t, records)]
    out = {}
    for name, p in conditions(change).items():
        rows = validate(recs, p, n_seeds=seeds, seed=1000 + seed + t)
        out[name] = {"passed": passed(rows), "failed": [r[0] for r in rows if r[3] is False]}
    return out


def _wilson(k: int, n: int) -> list[float]:
    from clogmodel.analysis import binomial_ci
    lo, hi = binomial_ci(k, n)
    return [round(lo, 4), round(hi, 4)]


def measure(trials: int = 100, records: int = 16, seeds: int = 20, change: float = 0.2,
            seed: int = 0, grains: int = 10000, workers: int = 1) -> dict:
    """The measurement (see the module docstring) as a dict."""
    t0 = time.perf_counter()
    kw = dict(records=records, seeds=seeds, change=change, seed=seed, grains=grains)
    res = []

    def note(r):      # one line per finished trial on stderr: a stopped run still says
        res.append(r)
        print(json.dumps({"trial_done": len(res), **{k: v["passed"] for k, v in r.items()}}),
              file=sys.stderr, flush=True)

    if workers > 1:
        import multiprocessing as mp
        from functools import partial
        with mp.get_context("spawn").Pool(workers) as pool:
            for r in pool.imap_unordered(partial(trial, **kw), range(trials)):
                note(r)
    else:
        for t in range(trials):
            note(trial(t, **kw))
    out = {"trials": trials, "records_per_trial": records, "model_runs_per_record": seeds,
           "scene": f"built-in (paper) scene, {grains} grains, run to empty",
           "truth": "built-in parameters (paper-magnitudes)", "change": change,
           "seed": seed}
    n_pass = sum(r["truth"]["passed"] for r in res)
    out["pass_rate_truth"] = round(n_pass / trials, 4)
    out["pass_rate_truth_ci95"] = _wilson(n_pass, trials)
    out["size"] = round(1 - n_pass / trials, 4)
    out["power"] = {}
    for k in CHANGED:
        n_fail = sum(not r[k]["passed"] for r in res)
        out["power"][k] = {"fail_rate": round(n_fail / trials, 4),
                           "ci95": _wilson(n_fail, trials)}
    fails = {}
    for r in res:
        for row in r["truth"]["failed"]:
            fails[row] = fails.get(row, 0) + 1
    out["truth_failures_by_row"] = fails
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--records", type=int, default=16, help="records per trial")
    ap.add_argument("--seeds", type=int, default=20, help="model runs per record")
    ap.add_argument("--change", type=float, default=0.2, help="relative parameter change")
    ap.add_argument("--grains", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args(argv)
    print(json.dumps(measure(a.trials, a.records, a.seeds, a.change, a.seed, a.grains,
                             a.workers)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
