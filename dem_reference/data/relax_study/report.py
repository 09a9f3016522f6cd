"""The relaxing-contact study's report (PLAN.md's measures and verdict rules) from the
records in records/: writes REPORT.md and durations.png beside this file.

    python dem_reference/data/relax_study/report.py
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
EXPERIMENT_SHARE = 0.5      # the paper: "roughly every second congestion ... ends spontaneously"


def load_all() -> pd.DataFrame:
    """One row per record: scene (D [m], x_hf), fill, law and the record."""
    from clogmodel import load_record
    rows = []
    for d in sorted((HERE / "records").glob("*/record.json")):
        rec = load_record(d.parent)
        sc = rec.meta["scene"]
        h = sc["species"]["hyd"]
        law = ("elastic" if not h.get("relax_time", 0.0) else
               f"relax tau {h['relax_time']:g} s phi {h['relaxed_fraction']:g}")
        rows.append({"name": d.parent.name, "D": sc["silo"]["orifice"],
                     "x_hf": sc["mixture"]["x_hf"], "seed": rec.meta["seed"], "law": law,
                     "fills": "0-2" if rec.meta["seed"] <= 2 else "3-5", "record": rec})
    return pd.DataFrame(rows)


def stops(rec) -> pd.DataFrame:
    """The record's stops >= its threshold (the summary's definition), with an event flag
    (ended by itself) and the hard grains in the arch and the next shell."""
    from clogmodel import analysis
    c = analysis.significant_clogs(rec).copy()
    c["event"] = c["ended"] == "released"
    c["near2"] = c["arch_hard"].clip(lower=0) + c["shell_hard"].clip(lower=0)
    return c


def share_row(recs) -> dict:
    """Measure 1 pooled over records: stops, released, share and its Wilson 95 %."""
    from clogmodel import analysis
    c = pd.concat([stops(r) for r in recs], ignore_index=True)
    n, k = len(c), int(c["event"].sum())
    lo, hi = analysis.binomial_ci(k, n)
    return {"stops": n, "released": k, "share": k / n if n else math.nan, "lo": lo,
            "hi": hi, "stops_table": c}


def km_median(c: pd.DataFrame) -> tuple[float, float]:
    """Measure 2: Kaplan-Meier median duration [s] and P(T > 4 s) of the stops, the ones
    flushed or still blocked censored at their duration (nan if undefined)."""
    from clogmodel import analysis
    if len(c) == 0 or not c["event"].any():
        return math.nan, math.nan
    km = analysis.kaplan_meier(c["duration"], c["event"])
    t, s = km["tau"].to_numpy(), km["P"].to_numpy()
    p4 = float(s[t <= 4.0][-1]) if np.any(t <= 4.0) else 1.0
    return analysis.km_median(c["duration"], c["event"]), p4


def bed_motion(rec, hold=3.0, min_stop=4.0) -> float:
    """Measure 4 (Fig. 6b): mean fall of the fill height [m] over the first ``hold`` [s]
    of each stop of at least ``min_stop`` [s] (nan if none)."""
    from clogmodel import analysis
    v = analysis.bed_fall_after_stops(rec, hold, min_stop)
    return float(v.mean()) if v.size else math.nan


def restart_delay(rec, fall=1e-3) -> float:
    """Measure 5 (Fig. 6a): mean time [s] from the first exit after a stop that ended by
    itself to the first fall of the fill height by ``fall`` [m] (nan if none)."""
    from clogmodel import analysis
    v = analysis.restart_delays(rec, fall)
    return float(v.mean()) if v.size else math.nan


def two_prop_p(k1, n1, k2, n2) -> float:
    """One-sided p of share 1 > share 2 (pooled two-proportion z test)."""
    if min(n1, n2) == 0:
        return math.nan
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))
    if se == 0:
        return math.nan
    from statistics import NormalDist
    return 1.0 - NormalDist().cdf((k1 / n1 - k2 / n2) / se)


def verdicts(df: pd.DataFrame) -> list[str]:
    """R1 and R2 of PLAN.md on stage A (D = 11 mm, x_hf = 0.10)."""
    out = []
    a = df[(df["D"].round(4) == 0.011) & (df["x_hf"].round(3) == 0.10) & (df["seed"] <= 2)]
    first = "relax tau 2 s phi 0.7"          # PLAN.md's first point
    f0 = a[(a["law"] == first) & (a["seed"] == 0)]
    if len(f0):
        r = share_row(f0["record"])
        ok = r["released"] >= 2 and r["released"] >= 0.25 * r["stops"]
        out.append(f"- R1 (fill 0, relaxing law): {r['released']} of {r['stops']} stops >= 1 s "
                   f"ended by themselves: **{'holds' if ok else 'fails'}**")
    rel, el = a[a["law"] == first], a[a["law"] == "elastic"]
    if len(rel) and len(el):
        r, e = share_row(rel["record"]), share_row(el["record"])
        p = two_prop_p(r["released"], r["stops"], e["released"], e["stops"])
        nearer = abs(r["share"] - EXPERIMENT_SHARE) < abs(e["share"] - EXPERIMENT_SHARE)
        ok = p < 0.05 and nearer
        out.append(f"- R2 (fills {sorted(rel['seed'])}): relaxing {r['share']:.2f} against "
                   f"elastic {e['share']:.2f}, one-sided p = {p:.2g}, nearer 1/2: {nearer}: "
                   f"**{'holds' if ok else 'fails'}**")
    return out


STAGE_B_LAW = "relax tau 2 s phi 0.4"        # PLAN.md's addendum
ISSUE_COMMAND = HERE / "issue_command"       # B1's record (`clog dem run ... --out`)


def verdicts_b(df: pd.DataFrame) -> list[str]:
    """B1-B3 of PLAN.md's addendum (rules fixed before the stage-B runs)."""
    out = []
    if (ISSUE_COMMAND / "record.json").exists():
        from clogmodel import load_record
        r = share_row([load_record(ISSUE_COMMAND)])
        ok = r["released"] >= 2 and r["released"] >= 0.25 * r["stops"]
        out.append(f"- B1 (the issue's command, default materials): {r['released']} of "
                   f"{r['stops']} stops >= 1 s ended by themselves: "
                   f"**{'holds' if ok else 'fails'}**")
    a = df[(df["D"].round(4) == 0.011) & (df["x_hf"].round(3) == 0.10) & (df["seed"] >= 3)]
    rel, el = a[a["law"] == STAGE_B_LAW], a[a["law"] == "elastic"]
    if len(rel) and len(el):
        r, e = share_row(rel["record"]), share_row(el["record"])
        p = two_prop_p(r["released"], r["stops"], e["released"], e["stops"])
        inside = 0.25 <= r["share"] <= 0.75
        ok = inside and p < 0.05
        out.append(f"- B2 (new fills {sorted(rel['seed'])}, a prediction): relaxing "
                   f"{r['released']}/{r['stops']} = {r['share']:.2f} [{r['lo']:.2f}, "
                   f"{r['hi']:.2f}] (in [0.25, 0.75]: {inside}) against elastic "
                   f"{e['released']}/{e['stops']} = {e['share']:.2f}, one-sided p = {p:.2g}: "
                   f"**{'holds' if ok else 'fails'}**")
    b = df[(df["x_hf"].round(3) == 0.10) & (df["law"] == STAGE_B_LAW)
           & ((df["D"].round(4) == 0.012) | (df["seed"] >= 3))]
    if len(b):
        c = pd.concat([stops(r) for r in b["record"]], ignore_index=True)
        with_h, without = c[c["near2"] >= 1]["duration"], c[c["near2"] <= 0]["duration"]
        if len(with_h) and len(without):
            from scipy.stats import mannwhitneyu
            p = float(mannwhitneyu(with_h, without, alternative="greater").pvalue)
            out.append(f"- B3 (stage B's 10 % runs, {sorted(set(b['name']))}): stops with a "
                       f"hard grain in the arch or shell, median {with_h.median():.2f} s "
                       f"(n {len(with_h)}), without, {without.median():.2f} s "
                       f"(n {len(without)}); one-sided Mann-Whitney p = {p:.2g}: "
                       f"**{'holds' if p < 0.05 else 'fails'}**")
    return out


def _mean(values) -> float:
    """Mean of the finite values (nan if none)."""
    v = [x for x in values if math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def table(df: pd.DataFrame) -> list[str]:
    lines = ["| D [mm] | x_hf | law | fills | runs | stops >= 1 s | ended by themselves | share [95 %] "
             "| KM median [s] | P(T > 4 s) | bed fall in 3 s [mm] | restart delay [s] "
             "| wall time [min] |", "|" + "---|" * 13]
    for (D, x, law, fills), g in df.groupby(["D", "x_hf", "law", "fills"]):
        r = share_row(g["record"])
        med, p4 = km_median(r["stops_table"])
        fall = _mean([bed_motion(x_) for x_ in g["record"]])
        delay = _mean([restart_delay(x_) for x_ in g["record"]])
        wall = sum(x_.meta.get("wall_time", 0.0) for x_ in g["record"]) / 60
        lines.append(f"| {D * 1e3:g} | {x:g} | {law} | {fills} | {len(g)} | {r['stops']} "
                     f"| {r['released']} "
                     f"| {r['share']:.2f} [{r['lo']:.2f}, {r['hi']:.2f}] | {med:.3g} | {p4:.2f} "
                     f"| {fall * 1e3:.2f} | {delay:.2f} | {wall:.1f} |")
    return lines


def fig8a(df: pd.DataFrame) -> list[str]:
    """Measure 3: mean duration [s] of stops >= 1 s by hard grains in arch + shell."""
    lines = ["| D [mm] | x_hf | law | hard grains in arch + shell: 0 | 1 | 2+ |",
             "|---|---|---|---|---|---|"]
    for (D, x, law), g in df.groupby(["D", "x_hf", "law"]):
        c = pd.concat([stops(r) for r in g["record"]], ignore_index=True)
        cells = []
        for lo, hi in ((0, 0), (1, 1), (2, 99)):
            s = c[(c["near2"] >= lo) & (c["near2"] <= hi)]["duration"]
            cells.append(f"{s.mean():.2f} (n {len(s)})" if len(s) else "-")
        lines.append(f"| {D * 1e3:g} | {x:g} | {law} | " + " | ".join(cells) + " |")
    return lines


def plot(df: pd.DataFrame, path: Path) -> None:
    """Kaplan-Meier survival of the stop durations (log-log, Fig. 8b's axes), one line
    per law and scene; stops flushed after the wait or still blocked are censored."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for (D, x, law), g in df.groupby(["D", "x_hf", "law"]):
        c = pd.concat([stops(r) for r in g["record"]], ignore_index=True)
        if not len(c):
            continue
        from clogmodel import analysis
        km = analysis.kaplan_meier(c["duration"], c["event"])
        t = np.r_[1.0, km["tau"].to_numpy()]
        p = np.r_[1.0, km["P"].to_numpy()]
        ax.step(t, np.maximum(p, 1e-2), where="post",
                label=f"{law}, D {D * 1e3:g} mm, x_hf {x:g} ({c['event'].sum()}/{len(c)} "
                      "ended by themselves)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axvline(8.0, color="0.6", ls=":", lw=1)
    ax.text(8.1, 0.5, "flush wait", rotation=90, fontsize=7, color="0.4")
    ax.set_xlabel("stop duration T [s]")
    ax.set_ylabel("P(not ended by itself by T)")
    ax.set_title("Stops >= 1 s (Kaplan-Meier; flushed or blocked: censored)", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    df = load_all()
    if df.empty:
        print("no records yet: run study.py first", file=sys.stderr)
        return 1
    text = ["# Relaxing hydrogel contacts in the silo: report", "",
            "Made by `python dem_reference/data/relax_study/report.py` from records/ "
            "(PLAN.md: the law's parameters, the scenes, the rules, fixed before the runs).",
            "All rows are measurements of our DEM; the experiment's share is about 1/2.", "",
            "## Verdicts (PLAN.md)", "", *verdicts(df), *verdicts_b(df), "",
            "## Measures 1, 2, 4, 5", "", *table(df), "",
            "Censored: stops flushed after the 8 s wait or still blocked at the end.", "",
            "## Measure 3 (Fig. 8a): mean stop duration [s] by hard grains near", "",
            *fig8a(df), "", "![durations](durations.png)", ""]
    plot(df, HERE / "durations.png")
    (HERE / "REPORT.md").write_text("\n".join(text))
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
