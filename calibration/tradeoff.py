"""The speed/accuracy trade across fidelity levels of the reduced model.

``clog tradeoff`` runs each level on the reference's scene, measures its wall time per
discharge and its error on each observable against the reference (records of a
higher-fidelity engine given with ``--reference``, or else runs of the full reduced
model), and writes a table with the statistical uncertainty of every error (the
standard error from the spread over runs, with the number of runs and their seeds).

The levels are cumulative:

=============  ==================================================================
constant_p     one constant p per species (the reference's per-passage rates of
               blocking events that last >= 1 s), constant Beverloo C matched to the
               reference's flow rate, no pressure, i.i.d. arrivals, no arch
               composition, every clog flushed
+ pressure     Janssen orifice pressure, p_hyd(P), C(P), the opening transient,
               the emptying's slowdown of the last grains
+ reservoir    the grains near the orifice are state; crowding slows the flow; the
               friction steadies arches by the hard grains there (friction_local)
+ arch         arch size, species and sites; hard grains in the next shell
full           + the release law (clogs dissolve by themselves)
=============  ==================================================================

Beside them, a ladder may hold an engine's own levels given as records
(``clog tradeoff --level NAME RUNDIR ...``: the DEM single rate or multirate, elastic or
relaxing; :func:`engine_level`): their wall time per discharge is their records' own,
their errors are against the same reference, so the finest DEM as the reference and its
cheaper settings as levels make one table from the constant-p model to the DEM.

Levels without the release law keep only the blocking events that last (their p are
the full model's times the reference's share of lasting events per species). Beyond
that and the constant-p level's rates and flow constant, which stand in for the laws
the level lacks, no level's numbers are tuned to the reference. An observable a level
does not model (X_hf without arches) shows as "not modelled".
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel import Params, Record, Scene, analysis as A, default_params
from clogmodel.engines import engine
from clogmodel.physics import flow_rate
from clogmodel.seeds import derive_seeds

__all__ = ["LEVELS", "level_params", "tradeoff", "pick_level", "OBSERVABLES",
           "upper_bound", "check_one_scene", "MIN_TIMED", "engine_level"]

LEVELS = ("constant_p", "+pressure", "+reservoir", "+arch", "full")
# the hydrogel's contact law: what an engine level may change against the reference's
# scene (elastic against relaxing); every other scene value is the reference's
CONTACT_LAW_KEYS = ("relax_time", "relaxed_fraction")
MIN_TIMED = 20      # wall time: the median of at least this many timed runs per level
UCB_Z = 1.96        # --tolerance judges err + UCB_Z * se
OBSERVABLES = {
    "mean_avalanche": "relative error of the mean avalanche size (stops >= 1 s)",
    "flow_rate": "relative error of the mean flow rate during avalanches",
    "W_profile": "mean relative error of W(h) over 10 cm height bins",
    "X_hf": "absolute error of X_hf in arches",
    "released_share": "absolute error of the share of clogs released by themselves",
    "clogs": "relative error of the number of clogs per discharge",
}


def _rates(records: list[Record]) -> tuple[float, float]:
    """Per-passage rates (soft, hard) of blocking events that stop the flow for at
    least the analysis threshold, in the reference records."""
    from .data import passage_events
    ev = pd.concat([passage_events(r) for r in records])
    soft, hard = ev[ev.hard == 0], ev[ev.hard == 1]
    fs, fh = _significant_share(records)
    ps = soft.blocked.mean() * fs if len(soft) else 0.0
    ph = hard.blocked.mean() * fh if len(hard) else ps
    return float(ps), float(ph)


def _significant_share(records: list[Record]) -> tuple[float, float]:
    """Share of blocking events that stop the flow >= threshold, by completing species
    (soft, hard): a level without the release law has only those."""
    out = []
    for hard in (False, True):
        n = k = 0
        for r in records:
            c = r.clogs
            name = r.scene.hard.name if hard else r.scene.soft.name
            sel = c["completing"].astype(str) == name
            n += int(sel.sum())
            k += int(A.significant_clogs(r).pipe(
                lambda d: (d["completing"].astype(str) == name).sum()))
        out.append(k / n if n else 1.0)
    return out[0], out[1]


def level_params(level: str, scene: Scene, reference: list[Record],
                 full: Params | None = None) -> Params:
    """The parameters of one fidelity level (see the module docstring)."""
    full = full or default_params()
    if level not in LEVELS:
        raise ValueError(f"level {level!r}: one of {', '.join(LEVELS)}")
    i = LEVELS.index(level)
    ch: dict = {}
    if i < 1:
        ps, ph = _rates(reference)
        w_ref = np.nanmean([A.summary(r)["flow_rate"] for r in reference])
        w0 = float(flow_rate(scene, full.flow, 0.0))
        ch["pressure"] = {"model": "none"}
        # the reference's own rates at its scene: no orifice, pressure or friction
        # factor on top (they are in the rates already)
        ch["blocking"] = {"pressure_dependence": False, "p_hyd_ref": ps, "p_hf_ref": ph,
                          "reference_orifice": scene.silo.orifice, "friction_gain": 0.0}
        ch["flow"] = {"beverloo_c": full.flow.beverloo_c * (w_ref / w0 if w0 > 0 else 1.0),
                      "opening_boost": 0.0, "emptying_boost": 0.0}
    if i < 2:
        ch["reservoir"] = {"enabled": False}
        ch.setdefault("flow", {})["crowding"] = False
        # without the reservoir the friction acts on the fill's x_hf
        ch.setdefault("blocking", {})["friction_local"] = False
    if i < 3:
        ch["arch"] = {"enabled": False}
    if i < 4:
        ch["release"] = {"enabled": False}
        if i >= 1:
            # without the release law only the blocking events that last are clogs
            fs, fh = _significant_share(reference)
            ch.setdefault("blocking", {}).update({"p_hyd_ref": full.blocking.p_hyd_ref * fs,
                                                  "p_hf_ref": full.blocking.p_hf_ref * fh})
    return full.with_changes(ch)


def _observables(r: Record) -> dict:
    s = A.summary(r)
    f = A.flow_rate_vs_height(r, bin_width=0.1)
    return {"mean_avalanche": s["mean_avalanche"], "flow_rate": s["flow_rate"],
            "X_hf": s["X_hf"], "released_share": s["released_share"], "clogs": s["clogs"],
            "W_h": dict(zip(np.round(f.h, 3), f.W))}


def _mean_se(v):
    v = np.asarray([x for x in v if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


def _profile(obs):
    bins = sorted({h for o in obs for h in o["W_h"]})
    return {h: _mean_se([o["W_h"].get(h, np.nan) for o in obs]) for h in bins}


def _errors(obs, ref):
    out = {}
    for key in ("mean_avalanche", "flow_rate", "clogs"):
        (m, se), (mr, ser) = _mean_se([o[key] for o in obs]), _mean_se([o[key] for o in ref])
        e = abs(m / mr - 1) if mr else math.nan
        se_e = math.hypot(_nz(se) / mr, _nz(ser) * m / mr ** 2) if mr else math.nan
        out[key] = (e, se_e)
    for key in ("X_hf", "released_share"):
        (m, se), (mr, ser) = _mean_se([o[key] for o in obs]), _mean_se([o[key] for o in ref])
        out[key] = (abs(m - mr), math.hypot(_nz(se), _nz(ser)))
    p, pr = _profile(obs), _profile(ref)
    common = [h for h in pr if h in p and pr[h][0] > 0 and np.isfinite(p[h][0])]
    if common:
        errs = [abs(p[h][0] / pr[h][0] - 1) for h in common]
        ses = [math.hypot(_nz(p[h][1]) / pr[h][0], _nz(pr[h][1]) * p[h][0] / pr[h][0] ** 2)
               for h in common]
        out["W_profile"] = (float(np.mean(errs)), float(np.sqrt(np.sum(np.square(ses))))
                            / len(common))
    else:
        out["W_profile"] = (math.nan, math.nan)
    return out


def _nz(x):
    return 0.0 if not np.isfinite(x) else x


def _records_note(reference: list[Record]) -> str:
    """'3 dem_reference records of one scene (D = 12 mm, x_hf = 10 %, ...)'."""
    sc = reference[0].scene
    mu = sc.pair(sc.soft.name, sc.hard.name).friction
    eng = ", ".join(sorted({r.engine or "?" for r in reference}))
    return (f"{len(reference)} {eng} record(s) of one scene (D = {sc.silo.orifice * 1e3:g} mm, "
            f"x_hf = {sc.x_hf * 100:g} %, mu_hyd-hf = {mu:g}, {sc.silo.width * 100:g} cm, "
            f"{sc.grains} grains)")


def _reference_runs(reference: list[Record], full: Params):
    """How the levels are run against DEM-protocol records: (the full parameters under
    the records' clog protocol, the levels that apply, a function (scene, params, seed,
    j) -> the model's run on record j's span, a note); other references as they are.
    Records of the paper's protocol (flushed at the first empty check) leave no clog
    time to end by itself: the release law and the full level do not apply. Records
    of the experiment's (a flush wait w, as the relax campaign's) keep them: the full
    level runs with its release law and a flush at w plus half a check interval."""
    from .data import protocol_changes
    from .validate import record_params, span
    simulate = engine("clogmodel").simulate
    proto = protocol_changes(reference[0]) if reference else {}
    if not proto:
        return full, LEVELS, lambda scene, p, s, j: simulate(scene, p, s), ""
    full = full.with_changes(proto)

    on_span: dict = {}   # (level params, record) -> its params on the record's span

    def run(scene, p, s, j):
        k = j % len(reference)
        if (p, k) not in on_span:     # built once, outside the timed runs that follow
            on_span[p, k] = record_params(reference[k], p)
        return span(simulate(scene, on_span[p, k], s), reference[k])
    wait = full.release.flush_wait
    if full.release.enabled:
        return full, LEVELS, run, (
            f"; every level runs under the records' clog protocol (a stop flushed once it "
            f"has lasted {wait:g} s: the records' flush wait plus half a check interval; "
            "the full level's clogs may end by themselves before) over each record's span "
            "in turn")
    return full, LEVELS[:-1], run, ("; every level runs under the records' DEM clog protocol "
                                    "(no self-release, flushed 1.5 check intervals after the "
                                    "last exit) over each record's span in turn, so the full "
                                    "level is +arch and released_share is not compared")


def tradeoff(scene: Scene, reference: list[Record] | None = None, *, runs: int = 16,
             seed: int = 0, full: Params | None = None, progress: bool = True,
             engine_levels: dict | None = None) -> pd.DataFrame:
    """One row per level: wall time per discharge [s] and each observable's error
    (``err_*``) with its standard error (``se_*``) against the reference. Against
    records of the DEM's clog protocol (:func:`calibration.data.protocol_changes`)
    every level runs under that protocol over the records' spans (the paper's
    protocol: the full level, the release law, does not apply; a flush wait: it does,
    see :func:`_reference_runs`). ``engine_levels`` ({name: records}): an engine's own
    levels (:func:`engine_level`), rows after the model's."""
    from tqdm.auto import tqdm
    simulate = engine("clogmodel").simulate
    full = full or default_params()
    check_one_scene(reference)
    ref_seeds = derive_seeds(seed, runs)
    ref_note = _records_note(reference) if reference else ""
    if not reference:
        reference = [simulate(scene, full, s) for s in ref_seeds]
        ref_note = f"full reduced model, {runs} runs, seeds derive_seeds({seed}, {runs})"
    full, levels, run, note = _reference_runs(reference, full)
    ref_obs = [_observables(r) for r in reference]
    # checked (and refused) before the model's levels run
    engine_rows = [engine_level(name, recs, reference, ref_obs)
                   for name, recs in (engine_levels or {}).items()]
    rows = []
    run_seeds = derive_seeds(seed + 1, runs)
    time_seeds = derive_seeds(seed + 1, max(runs, MIN_TIMED))   # begins with run_seeds
    simulate(scene, full, 0)  # compile before timing
    for level in tqdm(levels, desc="levels", disable=not progress):
        params = level_params(level, scene, reference, full)
        walls, obs = [], []
        for j, s in enumerate(run_seeds):
            t = time.perf_counter()
            r = run(scene, params, s, j)
            walls.append(time.perf_counter() - t)
            obs.append(_observables(r))
        for j, s in enumerate(time_seeds[len(walls):], len(walls)):   # timed only
            t = time.perf_counter()
            run(scene, params, s, j)
            walls.append(time.perf_counter() - t)
        row = {"level": level, "wall_per_discharge_s": float(np.median(walls)), "runs": runs,
               "timed_runs": len(walls), "kind": "model"}
        for k, (e, se) in _errors(obs, ref_obs).items():
            if "full" not in levels and k == "released_share":
                e = se = math.nan    # no level has self-release under the protocol
            row[f"err_{k}"] = e
            row[f"se_{k}"] = se
        rows.append(row)
    rows += engine_rows
    df = pd.DataFrame(rows)
    if len(reference) == 1:
        note += ("; one reference record: its own spread is unknown, and the standard "
                 "errors hold the levels' spread only")
    df.attrs["reference"] = ref_note + note
    df.attrs["seeds"] = f"derive_seeds({seed + 1}, {runs})"
    return df


def _scene_but_law(r: Record) -> dict:
    d = r.scene.to_dict()
    for sp in d.get("species", {}).values():
        for k in CONTACT_LAW_KEYS:
            sp.pop(k, None)
    return d


def _settings_note(records: list[Record]) -> str:
    """'relaxing (tau 2 s, phi 0.4), multirate x8, dt 1.09e-05 s' of an engine's records."""
    sc = records[0].scene
    law = (f"relaxing (tau {sc.soft.relax_time:g} s, phi {sc.soft.relaxed_fraction:g})"
           if sc.soft.relaxes else "elastic")
    dem = records[0].meta.get("params", {}).get("dem") or {}
    parts = [law]
    if "substeps" in dem:
        k = int(dem["substeps"])
        parts.append("single rate" if k <= 1 else f"multirate x{k}")
    if dem.get("dt"):
        parts.append(f"dt {float(dem['dt']):.3g} s")
    return ", ".join(parts)


def engine_level(name: str, records: list[Record], reference: list[Record],
                 ref_obs: list | None = None) -> dict:
    """One row of an engine's own level, given as its records (the DEM at a cheaper
    setting): wall time per discharge [s] the median of the records' ``wall_time``
    (the discharge; the fill is not counted), each observable's error against the
    reference as the model levels' (:func:`_errors`). The records must be of the
    reference's scene but for the hydrogel's contact law (``CONTACT_LAW_KEYS``), and
    of its clog protocol: refused otherwise, naming the difference (DataError).
    ``ref_obs``: the reference's observables, when the caller has them already."""
    from .data import DataError
    if name in LEVELS:
        raise DataError(f"--level {name}: the name of a model level; choose another")
    if not records or not reference:
        raise DataError(f"--level {name}: needs records, and reference records to "
                        "compare them with")
    want = _scene_but_law(reference[0])
    proto = reference[0].meta.get("params", {}).get("protocol")
    for i, r in enumerate(records, 1):
        got = _scene_but_law(r)
        if got != want:
            diff = [f"{sec}.{k}: {got.get(sec, {}).get(k)!r} vs {want[sec].get(k)!r}"
                    for sec in sorted(want) if isinstance(want[sec], dict)
                    for k in sorted(set(want[sec]) | set(got.get(sec, {})))
                    if got.get(sec, {}).get(k) != want[sec].get(k)]
            raise DataError(f"--level {name}: record {i} is not of the reference's scene "
                            f"({'; '.join(diff[:3]) or 'scene differs'}); a level may "
                            "change only the hydrogel's contact law")
        if r.meta.get("params", {}).get("protocol") != proto:
            raise DataError(f"--level {name}: record {i} has another clog protocol than "
                            "the reference's (its meta params.protocol)")
        w = r.meta.get("wall_time")
        if not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
            raise DataError(f"--level {name}: record {i} has no wall_time in its meta")
    row = {"level": name, "wall_per_discharge_s": float(np.median(
        [float(r.meta["wall_time"]) for r in records])), "runs": len(records),
        "timed_runs": len(records), "kind": f"engine: {_settings_note(records)}"}
    if ref_obs is None:
        ref_obs = [_observables(r) for r in reference]
    for k, (e, se) in _errors([_observables(r) for r in records], ref_obs).items():
        row[f"err_{k}"] = e
        row[f"se_{k}"] = se
    return row


def upper_bound(err: float, se: float) -> float:
    """The upper 95 % confidence bound err + 1.96 se of an error (nan when the error
    or its se is unknown: a level whose error is not resolved is not within)."""
    return err + UCB_Z * se if np.isfinite(err) and np.isfinite(se) else math.nan


def pick_level(table: pd.DataFrame, tolerance: dict) -> tuple[str | None, str]:
    """The cheapest level whose errors are within ``tolerance`` ({observable: max error})
    for the named observables, judged by each error's upper confidence bound err +
    1.96 se (:func:`upper_bound`), with the reason."""
    for k in tolerance:
        if k not in OBSERVABLES:
            raise ValueError(f"--tolerance {k}: unknown observable ({', '.join(OBSERVABLES)})")
    for row in table.sort_values("wall_per_discharge_s").itertuples():
        ub = {k: upper_bound(getattr(row, f"err_{k}"), getattr(row, f"se_{k}"))
              for k in tolerance}
        bad = [k for k, tol in tolerance.items() if not ub[k] <= tol]
        if not bad:
            within = ", ".join(f"{k} {getattr(row, f'err_{k}'):.3g} + {UCB_Z:g} x "
                               f"{getattr(row, f'se_{k}'):.2g} = {ub[k]:.3g} <= {tol:g}"
                               for k, tol in tolerance.items())
            return row.level, (f"cheapest level whose upper 95 % bounds are within tolerance "
                               f"({within}) at {row.wall_per_discharge_s * 1e3:.2f} ms per "
                               "discharge")
    return None, "no level's upper 95 % bounds (err + 1.96 se) meet the tolerance"


def check_one_scene(reference) -> None:
    """Reference records must share one scene: a level is run on that scene, so records
    of several scenes cannot be its reference (refused, naming the difference)."""
    from .data import DataError
    if not reference:
        return
    first = reference[0].meta.get("scene")
    for i, r in enumerate(reference[1:], 1):
        if r.meta.get("scene") != first:
            a, b = reference[0].scene.to_dict(), r.scene.to_dict()
            diff = []
            for sec in sorted(set(a) | set(b)):
                x, y = a.get(sec), b.get(sec)
                if isinstance(x, dict) and isinstance(y, dict):
                    diff += [f"{sec}.{k}: {x.get(k)!r} vs {y.get(k)!r}"
                             for k in sorted(set(x) | set(y)) if x.get(k) != y.get(k)]
                elif x != y:
                    diff.append(f"{sec}: {x!r} vs {y!r}")
            raise DataError(f"reference records of different scenes (record 1 and record "
                            f"{i + 1}: {'; '.join(diff[:3]) or 'scene differs'}); a trade-off "
                            "is made on one scene: give records of one scene")


def write_table(df: pd.DataFrame, path: Path, command: str) -> Path:
    """Markdown table of the trade with the command and the statistics stated."""
    model = df[df["kind"] == "model"] if "kind" in df else df
    lines = [f"# Speed/accuracy trade of the reduced model", "",
             f"Made by `{command}`.", "",
             f"Reference: {df.attrs.get('reference', '')}. Model parameters: "
             f"{df.attrs.get('params', 'as given')} (each level switches its ingredients "
             f"off from them). Each model level: {int(model.runs.iloc[0])} "
             f"runs, seeds {df.attrs.get('seeds', '')}. Errors are against the reference means; "
             "+- is one standard error from the spread over runs. Wall time: the median of "
             f"{int(model.timed_runs.min()) if 'timed_runs' in df else int(model.runs.iloc[0])} "
             "timed runs per model level (compilation excluded). `--tolerance OBS=MAX` picks the cheapest "
             f"level whose upper 95 % bound, err + {UCB_Z:g} se, is within MAX for every "
             "named observable.", "",
             "| level | ms per discharge | " + " | ".join(OBSERVABLES) + " |",
             "|---|---|" + "---|" * len(OBSERVABLES)]
    for r in df.itertuples():
        cells = [f"{getattr(r, f'err_{k}'):.3g} ± {getattr(r, f'se_{k}'):.2g}"
                 if np.isfinite(getattr(r, f"err_{k}")) else "not modelled" for k in OBSERVABLES]
        lines.append(f"| {r.level} | {r.wall_per_discharge_s * 1e3:.2f} | " + " | ".join(cells)
                     + " |")
    if "kind" in df and (df["kind"] != "model").any():
        lines += ["", "Engine levels (their records' own wall time per discharge, the fill "
                  "not counted; errors against the same reference):", ""]
        lines += [f"- {r.level}: {r.kind.removeprefix('engine: ')}, {int(r.runs)} record(s)"
                  for r in df.itertuples() if r.kind != "model"]
    lines += ["", "Observables:", ""] + [f"- `{k}`: {v}" for k, v in OBSERVABLES.items()]
    path.write_text("\n".join(lines) + "\n")
    return path
