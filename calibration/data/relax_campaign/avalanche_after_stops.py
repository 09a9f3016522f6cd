"""The avalanche that follows a stop >= 1 s, by how the stop ended (released by itself
or flushed), in the relax campaign's fit records and in the `dem` model run on the same
spans: the share shorter than 10 grains. A description of fit records (docs/
calibration.md, "Where the short avalanches go missing"), not a test.

    python calibration/data/relax_campaign/avalanche_after_stops.py [--runs 10]
"""
import argparse
import glob
from pathlib import Path

import numpy as np

from calibration.data import without_tail
from calibration.validate import model_runs
from clogmodel import analysis as A, load_record
from clogmodel.scenefile import load_scene_file

HERE = Path(__file__).resolve().parent
SCENES = {"11 mm, 10 %, mu 0.2": "out/fit/records/00002-*",
          "11 mm, 10 %, mu 0.05": "out/fit_friction/records/00001-*",
          "12 mm, 10 %, mu 0.2": "out/fit/records/00005-*",
          "12 mm, 10 %, mu 0.05": "out/fit_friction/records/00003-*",
          "11 mm, 5 %, mu 0.2": "out/fit/records/00001-*"}
SHORT = 10      # grains


def after_stops(rec) -> dict:
    """{"released": sizes, "flushed": sizes}: grains out between the end of each stop
    >= 1 s and the start of the next (none after the last)."""
    t = rec.exits["t"].to_numpy()
    c = A.significant_clogs(rec)
    starts = c["start"].to_numpy()
    out = {"released": [], "flushed": []}
    for s, d, e in zip(starts, c["duration"], c["ended"]):
        later = starts[starts > s + d + 1e-9]
        if e in out and later.size:
            out[e].append(int(((t > s + d) & (t <= later.min())).sum()))
    return out


def pooled_after_stops(patterns, params, runs: int) -> tuple[dict, dict, int]:
    """(DEM, model, records): :func:`after_stops` pooled over the fit records matching
    ``patterns`` (relative to this directory, each read to the end of its discharge)
    and over ``runs`` model runs a record on their spans."""
    recs = [without_tail(load_record(d)) for p in patterns
            for d in sorted(glob.glob(str(HERE / p)))]
    dem, mod = {"released": [], "flushed": []}, {"released": [], "flushed": []}
    for r in recs:
        for k, v in after_stops(r).items():
            dem[k] += v
    for made in model_runs(recs, params, runs, 0):
        for r in made:
            for k, v in after_stops(r).items():
                mod[k] += v
    return dem, mod, len(recs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=10, help="model runs per record")
    a = ap.parse_args()
    _, params = load_scene_file(None, (), "dem")
    for name, pat in SCENES.items():
        dem, mod, _ = pooled_after_stops([pat], params, a.runs)
        cells = []
        for k in dem:
            d, m = np.array(dem[k]), np.array(mod[k])
            cells.append(f"after {k}: DEM {np.mean(d < SHORT) if d.size else np.nan:.2f} of "
                         f"{d.size}, model {np.mean(m < SHORT) if m.size else np.nan:.2f} of "
                         f"{m.size}")
        print(f"{name}: share < {SHORT} grains " + "; ".join(cells))


if __name__ == "__main__":
    main()
