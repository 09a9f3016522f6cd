"""Fit the reduced model to the DEM campaign: the parameter set ``dem`` (its step 2).

    python calibration/data/dem_campaign/make_dem_set.py            # the shipped records
    python calibration/data/dem_campaign/make_dem_set.py RUNDIR...  # other fit records

Fits `clog calibrate`'s laws to the records of the campaign's fitted parts
(``parts.toml``'s ``fit``: ``campaign/``, ``centre/``, ``corner/``, ``friction/``,
``campaign2/``, ``wide/``, ``campaign3/``, ``campaign4/``; never its ``held_out`` parts, kept for
validation), each read as its discharge (the empty-bed stalls cut, :func:`calibration.data.without_tail`),
and writes

- ``clogmodel/data/dem-hertz.toml``: the set ``--params dem-hertz`` (the elastic campaign's;
  ``dem`` is the relax campaign's, or this one's values until that is made), every value written out, with
  its provenance (records, commit, date) and 95 % intervals under [meta];
- ``fit/``: clog calibrate's own output in the campaign's folder (params.toml, report.md and
  the fit figures, as ``clog calibrate --close-sites`` writes them).

The sites' law of the arches is then closed on the model's own arches
(:func:`close_sites`, :mod:`calibration.closure`): fitted on the DEM's hard shares near
the orifice, which the model's clogs do not reproduce, it put too few hard grains in
the model's arches at 12-13 mm on the fit records themselves.

What does not come from the DEM, and why (said in the file as well):

- the release law: Hertz-Mindlin grains have no viscoelastic relaxation and the DEM
  protocol flushes every clog, so no DEM clog ever dissolves by itself. The values are
  the hand-set ones of ``paper-magnitudes``, placed at the paper's experimental
  statements (Fig. 8: about half the clogs at 11 mm dissolve by themselves, durations
  of up to several seconds that grow with the hard grains in the arch and the next
  shell; checked by tests/test_paper_magnitudes.py);
- the clog protocol: the DEM counts the exits every second and flushes at the first
  empty second, 1-2 s after the last exit, so ``flush_wait`` = 1.5 s, the mean of that
  wait; the stop threshold is the DEM's 1 s;
- what a fit leaves undetermined keeps the paper-magnitudes value (listed in
  [meta] ``not_estimated``).
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import tomllib
from pathlib import Path

from . import CAMPAIGN, part_dirs

ROOT = CAMPAIGN.parents[2]
FIT_DIRS = tuple(tomllib.loads((CAMPAIGN / "parts.toml").read_text())["fit"])   # the fitted parts
OUT = ROOT / "clogmodel" / "data" / "dem-hertz.toml"
FLUSH_WAIT = 1.5      # [s]: 1.5 check intervals of the DEM protocol (check_interval 1 s)
CLOSURE_SEEDS = 40    # model runs per fit record in the sites' closure (its noise then a
                      # fortieth of the DEM's counts')

HEADER = """\
# Parameter set "dem-hertz": the reduced model FITTED to the elastic DEM campaign
# (calibration/data/dem_campaign: 15 cm cell, 45 cm beds discharged to empty, D = 11-14 mm,
# x_hf = 0-10 %, mu_hyd-hf = 0.05-0.3), by calibration/data/dem_campaign/make_dem_set.py.
# [meta] holds the records, commit, date and the 95 % interval of every fitted value, and
# [meta.range] the span of the scenes it was fitted on: `clog run` and `clog sweep` warn on a
# scene outside it (this set has no width term, and the DEM's 20 cm cell flows 5 % slower
# than its 15 cm cell over a whole discharge: dem_campaign/width_study.md).
#
# Not from the DEM:
# - [release] (the law by which clogs dissolve by themselves): Hertz-Mindlin grains have no
#   viscoelastic relaxation and the DEM flushes every clog, so no DEM clog dissolves by
#   itself. Its values are paper-magnitudes', placed at the paper's experimental statements
#   (Fig. 8); they are inputs, not fits.
# - flush_wait = 1.5 s and stop_threshold = 1 s follow the DEM protocol (exits counted every
#   1 s, a flush at the first empty second: 1-2 s after the last exit).
# - keys listed in [meta] not_estimated keep the paper-magnitudes value.
# - arch.site_ratio and site_ratio_length are the sites' law closed on the model's own arches
#   ([meta.arch_sites_closure]: the DEM's hard arch sites per fitted scene against the model's
#   runs on the same records); the analytic fit's values are under [meta.arch_sites].
# - flow.emptying_end = 0: the model's own discharge runs to an empty bed. The emptying was
#   fitted from each DEM record's own end (its stall or cut, 2-60 grains left), and the
#   model compared with a record runs to that end (calibration.validate.record_params).
# SI units: [m], [s], [Pa].

"""


def records_dirs(args: list[str]) -> list[Path]:
    if args:
        return [Path(a) for a in args]
    return part_dirs(FIT_DIRS)


def close_sites(records, params):
    """The fitted set with its sites' law closed on the model's own arches and the
    [meta] table that says so (:func:`calibration.closure.close_params`, CLOSURE_SEEDS
    model runs per fit record)."""
    from calibration.closure import close_params
    from calibration.validate import model_runs
    return close_params(records, params, model_runs, n_seeds=CLOSURE_SEEDS, seed=0)


def campaign_base(flush_wait: float):
    """The base of a DEM campaign's set: paper-magnitudes with the DEM protocol's
    ``flush_wait`` [s] and its 1 s stop threshold."""
    from clogmodel.params import default_params
    return default_params().with_changes({"release": {"flush_wait": flush_wait},
                                          "analysis": {"stop_threshold": 1.0}})


def fit_and_write(records, dirs, base, selection: str, out: Path, fit_dir: Path,
                  header: str, meta_extra: dict, progress: bool = False) -> dict:
    """Fit ``records`` (read from ``dirs``) on ``base`` (:func:`campaign_base`) by
    :func:`calibration.fits.calibrate` (``selection`` of the blocking law's form), close
    the sites' law on the model's arches, write clog calibrate's own output to
    ``fit_dir`` (replaced: this script's folder) and the set to ``out`` (``header`` and
    its [meta], updated with ``meta_extra`` and the tail cuts), atomically. Returns the
    set as a dict."""
    from calibration.fits import calibrate
    from calibration.report import fitted_params, toml_dumps, write_report, write_toml
    sources = [str(d.resolve().relative_to(ROOT)) if d.resolve().is_relative_to(ROOT)
               else str(d) for d in dirs]
    fits = calibrate(records, base, seed=0, selection=selection, progress=progress)
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp)
        scenes = [r.scene for r in records]
        closure = close_sites(records, fitted_params(fits, base)[0])   # as --close-sites
        params = write_toml(stage / "params.toml", fits, base, sources, scenes, closure)
        write_report(stage / "report.md", fits, stage / "params.toml", sources, plots=True,
                     closure=closure[1])
        meta = tomllib.loads((stage / "params.toml").read_text())["meta"]
        if fit_dir.exists():
            shutil.rmtree(fit_dir)
        shutil.copytree(stage, fit_dir)
    cut = [r.meta["tail_cut"] for r in records if "tail_cut" in r.meta]
    meta.update(meta_extra)
    meta["tail_cut"] = (f"{len(cut)} of {len(records)} records cut at the end of their "
                        f"discharge ({sum(c['stops'] for c in cut)} empty-bed stops)")
    d = params.to_dict()
    d["meta"] = meta
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(header + toml_dumps(d) + "\n")
    tmp.replace(out)
    return d


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rundirs", nargs="*", help="fit records (default: "
                    + ", ".join(f"{p}/" for p in FIT_DIRS) + ")")
    ap.add_argument("--out", default=str(OUT), help="the set's file (default: %(default)s)")
    ap.add_argument("--fit-dir", default=str(CAMPAIGN / "fit"),
                    help="where clog calibrate's own output goes (default: %(default)s)")
    a = ap.parse_args(argv)
    from calibration.data import load_records

    dirs = records_dirs(a.rundirs)
    if not dirs:
        print("make_dem_set: no records (run the campaign's sweeps first, see README.md)",
              file=sys.stderr)
        return 2
    records = load_records(dirs)
    base = campaign_base(FLUSH_WAIT)
    meta = {
        "name": "dem-hertz", "provenance": "fitted", "records_engine": "dem_reference",
        "generator": "calibration/data/dem_campaign/make_dem_set.py (clog calibrate's fits)",
        "description": f"fitted to {len(records)} DEM records of the shipped campaign "
                       "(" + ", ".join(f"{p}/" for p in FIT_DIRS) + "); 95 % intervals under [meta.<fit>]; release "
                       "law and clog protocol not from the DEM (see the file's header)",
        "base": "paper-magnitudes, with flush_wait 1.5 s and stop_threshold 1 s",
        "release_source": "paper-magnitudes (placed at the paper's Fig. 8 statements): "
                          "no DEM clog dissolves by itself",
        "protocol": f"flush_wait {FLUSH_WAIT} s = 1.5 check intervals of the DEM protocol",
        "report": "calibration/data/dem_campaign/fit/report.md",
    }
    # the sequential LR tests this set was made with (the relax campaign's AIC rule
    # came after it: calibration/data/relax_campaign/PLAN.md)
    out, fit_dir = Path(a.out), Path(a.fit_dir)
    d = fit_and_write(records, dirs, base, "lr", out, fit_dir, HEADER, meta)
    print(f"make_dem_set: {len(records)} records -> {out} (and {fit_dir}/)")
    for sec, keys in (("flow", ("beverloo_c", "beverloo_k")),
                      ("blocking", ("p_hyd_ref", "p_hf_ref", "pressure_dependence")),
                      ("pressure", ("screening_length_soft", "screening_length_hard"))):
        print("  " + ", ".join(f"{sec}.{k} = {d[sec][k]:.4g}" if isinstance(d[sec][k], float)
                               else f"{sec}.{k} = {d[sec][k]}" for k in keys))
    return 0
