"""The stop hazard per grain against the grains out since the flow restarted (after a
stop >= 1 s, however it ended), in the relax campaign's 11 mm, 10 % fit records and in
the `dem` model on the same spans: the measurement behind PLAN.md addendum 7. A
description of fit records only.

    python calibration/data/relax_campaign/restart_hazard.py [--runs 10]
"""
import argparse

import numpy as np

from avalanche_after_stops import pooled_after_stops
from clogmodel.scenefile import load_scene_file

PARTS = ("out/fit/records/00002-*", "out/fit_friction/records/00001-*",
         "out/fit_friction/records/00002-*")     # 11 mm, 10 %, mu 0.2, 0.05, 0.3
BINS = ((1, 5), (6, 10), (11, 20), (21, 40), (41, 80), (81, None))


def hazard(sizes) -> list:
    """(stops, grain passages at risk, stops per passage) in each bin of BINS of the
    grains since the restart, from the avalanche sizes (each ends in a stop)."""
    s = np.asarray(sizes)
    out = []
    for lo, hi in BINS:
        hi = np.inf if hi is None else hi
        at_risk = s >= lo
        ended = int((at_risk & (s <= hi)).sum())
        exposure = float(np.clip(np.minimum(s, hi) - lo + 1, 0, None)[at_risk].sum())
        out.append((ended, exposure, ended / exposure if exposure else np.nan))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=10, help="model runs per record")
    a = ap.parse_args()
    _, params = load_scene_file(None, (), "dem")
    by_end, model_by_end, n_recs = pooled_after_stops(PARTS, params, a.runs)
    dem = [n for v in by_end.values() for n in v]
    mod = [n for v in model_by_end.values() for n in v]
    print(f"{n_recs} records; {len(dem)} DEM avalanches after stops, {len(mod)} model")
    for (lo, hi), d, m in zip(BINS, hazard(dem), hazard(mod)):
        print(f"grains {lo}-{hi or 'up'}: DEM {d[0]}/{d[1]:.0f} = {100 * d[2]:.2f} %, model "
              f"{m[0]}/{m[1]:.0f} = {100 * m[2]:.2f} %, ratio {d[2] / m[2]:.2f}")


if __name__ == "__main__":
    main()
