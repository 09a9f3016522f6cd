"""Fit the reduced model to the relax campaign (calibration/data/relax_campaign/PLAN.md):
the parameter set ``dem`` on the relaxing DEM, with the experiment's flush wait.

    python calibration/data/relax_campaign/make_dem_set.py                # when the fit parts are done
    python calibration/data/relax_campaign/make_dem_set.py --partial --out X.toml   # a shakedown

Fits `clog calibrate`'s laws, every form chosen by the plan's AIC rule (the blocking
law's, the release law's, the width's), to the records of the plan's fit parts
(``fit``, ``fit_friction``, ``fit_width`` under ``out/``; never the held-out parts),
each read as its discharge, and writes the set with its provenance and 95 % intervals
under [meta], and clog calibrate's own output in ``fit/`` beside the plan. The sites'
law is closed on the model's own arches as the elastic set's is
(:func:`calibration.campaign.dem_set.close_sites`).

The protocol is the DEM's: a stop is flushed at the first 1 s check once it has lasted
8 s, so ``release.flush_wait`` = 8.5 s (the mean of that wait) and the stop threshold
is 1 s; the release law is fitted to the DEM's stops (their durations censored at the
flush), not copied.

It refuses to run on unfinished fit parts unless ``--partial`` is given with an
``--out`` other than the built-in set's file, and refuses to replace the built-in
``dem`` while the elastic set has not been kept as ``dem-hertz`` (PLAN.md).
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

from .dem_set import ROOT, campaign_base, fit_and_write
from .relax_holdout import RELAX

FIT_PARTS = ("fit", "fit_friction", "fit_width")
OUT = ROOT / "clogmodel" / "data" / "dem.toml"
HERTZ = ROOT / "clogmodel" / "data" / "dem-hertz.toml"
FLUSH_WAIT = 8.5      # [s]: the DEM flushes at the first 1 s check after 8 s, on average 8.5
FIT_DIR = RELAX / "fit"

HEADER = """\
# Parameter set "dem": the reduced model FITTED to the relax campaign
# (calibration/data/relax_campaign/PLAN.md: the relaxing hydrogel contact, tau 2 s,
# phi 0.4; the experiment's protocol, a stop flushed at the first 1 s check once it
# has lasted 8 s; 15 and 20 cm cells, D = 11-13 mm, x_hf = 0-10 %, mu_hyd-hf =
# 0.05-0.3), by calibration/data/relax_campaign/make_dem_set.py. Every law's form
# chosen by the plan's AIC rule, fixed before the runs; [meta] holds the records,
# commit, date, the forms compared and the 95 % interval of every fitted value, and
# [meta.range] the span of the scenes it was fitted on (`clog run` and `clog sweep` warn
# outside it). The release law is fitted to the DEM's stops (censored at the flush).
# flush_wait = 8.5 s and stop_threshold = 1 s follow the DEM protocol. Keys in [meta]
# not_estimated keep the paper-magnitudes value. SI units: [m], [s], [Pa].

"""


def expected_records(part: str) -> int:
    """The records a fit part's sweep file asks for: its points times its repetitions."""
    d = tomllib.loads((RELAX / f"{part}.toml").read_text())
    return len(d.get("points", [])) * int(d["sweep"].get("repetitions", 1))


def part_records(part: str) -> list[Path]:
    """The finished records of a fit part (``out/PART/records/*`` with a record.json)."""
    root = RELAX / "out" / part / "records"
    return sorted(p for p in root.glob("*") if (p / "record.json").is_file()) \
        if root.is_dir() else []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(OUT), help="the set's file (default: %(default)s)")
    ap.add_argument("--fit-dir", default=str(FIT_DIR),
                    help="where clog calibrate's own output goes (default: %(default)s)")
    ap.add_argument("--partial", action="store_true",
                    help="fit the records there are (a shakedown; needs another --out)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    have = {p: part_records(p) for p in FIT_PARTS}
    short = {p: (len(have[p]), expected_records(p)) for p in FIT_PARTS
             if len(have[p]) < expected_records(p)}
    if short and not a.partial:
        print("make_dem_set: the fit parts are not finished ("
              + ", ".join(f"{p}: {n} of {m}" for p, (n, m) in short.items())
              + "); run calibration/data/relax_campaign/run_fit_parts.sh, or --partial "
              "with another --out for a shakedown", file=sys.stderr)
        return 2
    if out.resolve() == OUT.resolve() and (short or not HERTZ.is_file()):
        print(f"make_dem_set: refusing to replace {OUT.relative_to(ROOT)}: "
              + ("--partial records are not the set" if short else
                 "keep the elastic set as clogmodel/data/dem-hertz.toml first (PLAN.md)"),
              file=sys.stderr)
        return 2
    dirs = [d for p in FIT_PARTS for d in have[p]]
    if not dirs:
        print("make_dem_set: no fit records yet", file=sys.stderr)
        return 2
    from calibration.data import load_records
    records = load_records(dirs)
    base = campaign_base(FLUSH_WAIT)
    meta = {
        "name": "dem", "provenance": "fitted", "records_engine": "dem_reference",
        "reference": "the relaxing hydrogel contact (tau 2 s, phi 0.4), the experiment's "
                     "8 s flush wait (calibration/data/relax_campaign/PLAN.md)",
        "generator": "calibration/data/relax_campaign/make_dem_set.py (clog calibrate's "
                     "fits, the plan's AIC rule)",
        "description": f"fitted to {len(records)} DEM records of the relax campaign's fit "
                       "parts (" + ", ".join(f"out/{p}/" for p in FIT_PARTS) + "); 95 % "
                       "intervals under [meta.<fit>]"
                       + (" (PARTIAL: a shakedown)" if short else ""),
        "base": f"paper-magnitudes, with flush_wait {FLUSH_WAIT} s and stop_threshold 1 s",
        "release_source": "fitted to the DEM's stops (durations censored at the flush)",
        "protocol": f"flush_wait {FLUSH_WAIT} s: the DEM flushes at the first 1 s check "
                    "once a stop has lasted 8 s",
        "report": "calibration/data/relax_campaign/fit/report.md",
    }
    d = fit_and_write(records, dirs, base, "aic", out, Path(a.fit_dir), HEADER, meta,
                      progress=True)
    print(f"make_dem_set: {len(records)} records -> {out} (and {a.fit_dir}/)")
    rel = d["release"]
    print("  release: " + ", ".join(f"{k} = {rel[k]:.4g}" if isinstance(rel[k], float)
                                    else f"{k} = {rel[k]}" for k in
                                    ("permanent_soft", "permanent_per_hard", "scale",
                                     "hard_factor", "tail_exponent")))
    return 0
