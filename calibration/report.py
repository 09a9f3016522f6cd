"""Write the fitted parameters (TOML in the layout of clogmodel/data/paper-magnitudes.toml,
with intervals and provenance under [meta]), report.md and one PNG per fit.
Units: [m], [s], [Pa]; flow rates are shown in [g/s] in plots and tables.
Probabilities (and their bounds) are shown within [0, 1]: a bound above 1 is clipped
and says so; a value the data do not determine is shown as "-" with the reason on
the same line."""
from __future__ import annotations

import datetime as _dt
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel.laws import emptying_factor, janssen_pressure, mixture_screening_length, \
    opening_factor
from clogmodel.params import Params, params_from_dict

from .data import flowing_series, series_height
from .fits import FitResult

__all__ = ["fitted_params", "write_toml", "write_report", "toml_dumps", "present_estimate",
           "clip_note"]


def is_probability(name: str, e) -> bool:
    """Estimates that are probabilities per passage (p_hyd_ref, p_hf_ref, p ...)."""
    return (name == "p" or name.startswith("p_")) and getattr(e, "unit", "") in ("", "-")


_BOUND = re.compile(r"p < ([0-9][0-9.]*(?:e[+-]?[0-9]+)?)")


def clip_note(note: str) -> str:
    """'p < 4.79 (95 % upper bound)' -> 'p < 1 (95 % upper bound 4.79 clipped to 1)'."""
    def sub(m):
        v = float(m.group(1))
        return m.group(0) if v <= 1 else f"p < 1 (the 95 % upper bound {m.group(1)} " \
                                         "exceeds 1: clipped to 1)"
    return _BOUND.sub(sub, note or "")


def present_estimate(name: str, e) -> tuple[str, str, str]:
    """(value, '95 % CI lo .. hi' or '', remark) for printing one estimate: nan is
    shown as '-' with the reason in the remark, probabilities are kept in [0, 1]."""
    value, (lo, hi) = e.value, e.ci
    remark = clip_note(e.note) if (e.upper_bound is not None or not e.identified
                                   or not math.isfinite(value)) else ""
    if is_probability(name, e):
        clipped = [x for x in (value, lo, hi) if math.isfinite(x) and x > 1]
        value, lo, hi = (min(x, 1.0) if math.isfinite(x) else x for x in (value, lo, hi))
        if clipped and "clipped" not in remark:
            remark = (remark + " " if remark else "") + "(an upper bound above 1 clipped to 1)"
    if not math.isfinite(value):
        why = remark or "not determined by these data"
        return "-", "", f"not identified: {why}" if not why.startswith("not ") else why
    ci = "" if not (math.isfinite(lo) and math.isfinite(hi)) else f"{lo:.4g} .. {hi:.4g}"
    if not ci and math.isfinite(value):
        remark = (remark + " " if remark else "") + "(no interval: the standard error is " \
                                                    "not available)"
    return f"{value:.4g}", ci, remark.strip()


def _val(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if v is None:
        return '""'
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def toml_dumps(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for nested dicts of numbers, bools, strings and lists."""
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_val(v)}")
    out = "\n".join(lines)
    for k, v in tables:
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        body = toml_dumps(v, name)
        out += ("\n\n" if out else "") + f"[{name}]\n" + body
    return out


def _key(k: str) -> str:
    k = str(k)
    return k if k.replace("_", "").replace("-", "").isalnum() else _val(k)


def fitted_params(fits: dict, base: Params) -> tuple[Params, dict]:
    """(Params with every determined value applied to ``base``, {section: {key: value}}
    of the changes)."""
    from clogmodel.scene import SceneError
    changes: dict = {}
    params = base
    for fr in fits.values():
        by_sec: dict = {}
        for (sec, key), v in fr.params.items():
            by_sec.setdefault(sec, {})[key] = v
        for sec, kv in by_sec.items():
            # a fit's keys of one section together first: some only hold as a set
            # (arch.size_nodes and arch.size_weights, one row per node)
            try:
                params = params_from_dict({sec: kv}, base=params)
                changes.setdefault(sec, {}).update(kv)
                continue
            except SceneError:
                pass
            for key, v in kv.items():
                try:
                    params = params_from_dict({sec: {key: v}}, base=params)
                except SceneError as e:
                    fr.add_note(f"{sec}.{key} = {v!r} not applied ({e}).")
                    continue
                changes.setdefault(sec, {})[key] = v
    return params, changes


def source_commit() -> str:
    """The git commit of the code that made a file ("<hash>" or "<hash>-dirty"), or
    "unknown" outside a git checkout."""
    import subprocess
    here = Path(__file__).resolve().parent
    try:
        h = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                           text=True, timeout=10)
        if h.returncode != 0:
            return "unknown"
        d = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                           cwd=here, capture_output=True, text=True, timeout=10)
        return h.stdout.strip() + ("-dirty" if d.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def not_estimated(fits: dict, changes: dict) -> dict:
    """{"section.key": why} of the keys a fit set out to determine but could not."""
    out = {}
    for fr in fits.values():
        for (sec, key), why in getattr(fr, "kept", {}).items():
            if key not in changes.get(sec, {}):
                out.setdefault(f"{sec}.{key}", why)
    return out


def _meta(fits: dict, sources: list[str], changes: dict, skipped: dict | None = None,
          name: str = "") -> dict:
    from clogmodel import __version__ as version
    now = _dt.datetime.now(_dt.timezone.utc)
    m = {"name": name, "provenance": "fitted",
         "created": now.isoformat(timespec="seconds"), "date": now.date().isoformat(),
         "generator": "clog calibrate", "commit": source_commit(), "version": version,
         "records": sources, "sources": sources,
         "description": "fitted by clog calibrate to the records listed; 95 % intervals "
                        "under [meta.<fit>]",
         "fitted": sorted(f"{s}.{k}" for s, ks in changes.items() for k in ks),
         "note": "values not listed in 'fitted' are the base parameters'"}
    if skipped:
        m["not_estimated"] = skipped
    for name, fr in fits.items():
        t = {"n": fr.n}
        if fr.note:
            t["note"] = clip_note(fr.note)
        for en, e in fr.estimates.items():
            d = e.as_dict()
            if "note" in d:
                d["note"] = clip_note(d["note"])
            t[en.replace("=", "_").replace(",", "_").replace(".", "p")] = d
        m[name] = t
    return m


def write_toml(path, fits: dict, base: Params, sources: list[str], scenes=None,
               closure=None) -> Params:
    """Write the fitted parameter file; returns the Params it holds. ``scenes``: the
    fitted records' scenes, whose span is written as [meta.range]
    (:func:`clogmodel.validity.scene_span`: the commands warn on a scene outside it).
    ``closure``: (closed params, [meta] table) of :func:`calibration.closure.
    close_params`: its arch section replaces the fitted one, and the table is written
    as [meta.arch_sites_closure].
    A key that a fit
    set out to determine but could not (``FitResult.kept``) is not written as if it
    were an estimate: when the base holds the built-in value it is left out (the
    loader takes the built-in value) with a comment saying why; a base value that
    differs from the built-in one is written, with the same comment."""
    from clogmodel.params import default_params
    params, changes = fitted_params(fits, base)
    if closure is not None:
        params = params.with_changes({"arch": closure[0].to_dict()["arch"]})
    skipped = not_estimated(fits, changes)
    d = params.to_dict()
    builtin = default_params().to_dict()
    comments: dict = {}
    for sk, why in skipped.items():
        sec, key = sk.split(".", 1)
        v = d[sec][key]
        if v == builtin[sec][key]:
            del d[sec][key]
            comments.setdefault(sec, []).append(
                f"# {key}: not estimated ({why}); not written, the built-in {_val(v)} applies")
        else:
            comments.setdefault(sec, []).append(
                f"# {key}: not estimated ({why}); the base value {_val(v)} is written")
    d["meta"] = _meta(fits, sources, changes, skipped, name=Path(path).stem)
    if closure is not None:
        d["meta"]["arch_sites_closure"] = closure[1]
    if scenes:
        from clogmodel.validity import scene_span
        d["meta"]["range"] = scene_span(scenes)
    body = toml_dumps(d)
    for sec, lines in comments.items():
        body = body.replace(f"[{sec}]\n", f"[{sec}]\n" + "\n".join(lines) + "\n", 1)
    text = ("# Written by `clog calibrate`: model parameters in the layout of\n"
            "# clogmodel/data/paper-magnitudes.toml. SI units: [m], [s], [Pa].\n"
            "# [meta] holds the provenance (records, commit, date), the fits' values,\n"
            "# standard errors, 95 % intervals and notes; the model ignores it.\n"
            + ("# Not estimated from these records (see the comments in their sections): "
               + ", ".join(skipped) + ".\n" if skipped else "")
            + "\n" + body + "\n")
    Path(path).write_text(text)
    return params


# ------------------------------------------------------------------------- plots
def _plot_blocking(b, plt):
    """Binned blocking probability per passage [-] vs orifice pressure [Pa] per
    species, with the MLE law; None when there is nothing to plot."""
    if "events" not in b.data or "probs" not in b.data:
        return None
    e = b.data["events"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for hard, lab, col in ((0, "soft", "C0"), (1, "hard", "C3")):
        s = e[e["hard"] == hard]
        if len(s) < 20:
            continue
        q = np.quantile(s["pressure"], np.linspace(0, 1, 11))
        q = np.unique(q)
        idx = np.clip(np.searchsorted(q, s["pressure"], side="right") - 1, 0, max(len(q) - 2, 0))
        g = s.groupby(idx)
        Pm, pr, n = g["pressure"].mean(), g["blocked"].mean(), g.size()
        err = 1.96 * np.sqrt(np.maximum(pr * (1 - pr), 1e-12) / n)
        ax.errorbar(Pm, pr, err, fmt="o", color=col, label=f"{lab} (binned)")
    agg = b.data["agg"]
    p = b.data["probs"](b.data["theta"])
    for hard, col in ((0, "C0"), (1, "C3")):
        m = (agg["hard"] == hard).to_numpy()
        if m.any():
            o = np.argsort(agg["Pr"].to_numpy()[m])
            ax.plot(agg["Pr"].to_numpy()[m][o], p[m][o], "-", color=col)
    ax.set_xlabel("orifice pressure P [Pa]")
    ax.set_ylabel("blocking probability per passage")
    ax.legend(fontsize=8)
    return fig


def _plot_beverloo(bv, plt):
    """Flow-rate points W [g/s] vs orifice pressure [Pa] with the Beverloo fit; None
    when there is nothing to plot."""
    if "model" not in bv.data:
        return None
    pts = bv.data["points"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.errorbar(pts["P"], 1e3 * pts["W"], 1.96e3 * pts["se"], fmt=".", alpha=.6,
                label="data")
    ax.plot(pts["P"], 1e3 * bv.data["model"](None, *bv.data["theta"]), "k.", ms=3,
            label="fit")
    ax.set_xlabel("orifice pressure P [Pa]")
    ax.set_ylabel("flow rate W [g/s]")
    ax.legend(fontsize=8)
    return fig


def _plot_pressure(pr, plt):
    """Orifice pressure P [Pa] of the flowing bed vs fill height h [m] of up to 8
    records, with the fitted law; None when there is nothing to plot."""
    if not pr.data.get("records"):
        return None
    Ls = pr.params.get(("pressure", "screening_length_soft"))
    Lh = pr.params.get(("pressure", "screening_length_hard"), math.inf)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for r in pr.data["records"][:8]:
        s = flowing_series(r)       # the samples the law is fitted on
        h = series_height(r, s)
        if h.size == 0:
            continue
        pts = ax.plot(h, s["pressure"], ".", ms=2, label=f"x_hf={r.scene.x_hf:g}")
        if Ls is not None and pr.params.get(("pressure", "model")) == "janssen":
            sc = r.scene     # the fitted law at the record's mixture, as the model has it
            hh = np.linspace(0.0, float(h.max()), 100)
            rho_g = sc.areal_density / sc.silo.gap * sc.silo.gravity
            ax.plot(hh, janssen_pressure(rho_g, mixture_screening_length(sc.x_hf, Ls, Lh), hh),
                    "-", lw=0.8, color=pts[0].get_color())
    ax.set_xlabel("fill height of the grains left h [m]")
    ax.set_ylabel("orifice pressure P [Pa]")
    ax.legend(fontsize=7)
    return fig


def _plot_arch_sizes(a, plt):
    """Arch size distribution [grains] per D/d; None when there is nothing to
    plot."""
    if not a.data.get("table"):
        return None
    fig, ax = plt.subplots(figsize=(5, 3.5))
    tab = a.data["table"]
    wdt = 0.8 / len(tab)
    for i, (rho, cnt) in enumerate(sorted(tab.items())):
        ax.bar(np.arange(2, 7) + i * wdt, cnt / cnt.sum(), wdt, label=f"D/d={rho:g}")
    ax.set_xlabel("arch size [grains]")
    ax.set_ylabel("share")
    ax.legend(fontsize=8)
    return fig


def _plot_release(rl, plt):
    """Kaplan-Meier survival of clog durations [s] with the fitted mixture; None
    when there is nothing to plot."""
    if "km" not in rl.data:
        return None
    km = rl.data["km"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.step(km.surv_times, km.surv_prob, where="post", label="Kaplan-Meier")
    if "fit" in rl.data:
        ps, ph, sc, hf, al = rl.data["unpack"](rl.data["theta"])
        d = rl.data["durations"]
        tt = np.logspace(-3, math.log10(max(d["t"].max(), 1e-2)), 100)
        form = rl.data.get("form", {"dist": "lomax", "count": "shell"})
        stay = (1 - ps) * (1 - ph) ** d["arch_hard"].to_numpy()
        n = d["near" if form["count"] == "shell" else "arch_hard"].to_numpy()
        scale = sc * hf ** n
        S = [np.mean((1 - stay) + stay * (np.exp(-t / scale) if math.isinf(al)
                                          else (1 + t / scale) ** -al)) for t in tt]
        ax.plot(tt, S, "k--", label=f"fitted mixture ({form['dist']})")
    ax.set_xscale("log")
    ax.set_xlabel("clog duration [s]")
    ax.set_ylabel("P(T > t)")
    ax.legend(fontsize=8)
    return fig


def _plot_passing_sigma(ps_, plt):
    """Histogram of log passing-time residuals [-] with the fitted normal; None when
    there is nothing to plot."""
    if "residuals" not in ps_.data:
        return None
    r = ps_.data["residuals"]
    sig = ps_["passing_sigma"].value
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.hist(r, bins=60, density=True, alpha=.6, label="log dt - local mean")
    x = np.linspace(r.min(), r.max(), 200)
    ax.plot(x, np.exp(-x ** 2 / (2 * sig ** 2)) / (sig * math.sqrt(2 * math.pi)), "k-",
            label=f"normal, sigma={sig:.3g}")
    ax.set_xlabel("log passing time residual [-]")
    ax.legend(fontsize=8)
    return fig


def _binned(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> tuple[list, list, list]:
    """(mean x, mean y, 95 % half-width of mean y) in each bin [a, b) of ``edges`` with
    5 points or more."""
    mid, mean, err = [], [], []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (x >= a) & (x < b)
        if sel.sum() >= 5:
            mid.append(float(x[sel].mean()))
            mean.append(float(y[sel].mean()))
            err.append(1.96 * float(y[sel].std(ddof=1)) / math.sqrt(sel.sum()))
    return mid, mean, err


def _plot_opening(op, plt):
    """The early passing times over the law's [-] against the grains out, binned with
    95 % error bars, and the fitted 1/(1 + A e^{-n/n0}); None when there is nothing
    to plot."""
    if "theta" not in op.data:
        return None
    n, y = op.data["n"], op.data["ratio"]
    mid, mean, err = _binned(n, y, np.unique(np.round(np.geomspace(1, max(n.max(), 2) + 1,
                                                                   12))))
    la, ln0 = op.data["theta"]
    nn = np.linspace(1, n.max(), 200)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.errorbar(mid, mean, err, fmt="o", ms=3, label="records (binned)")
    ax.plot(nn, opening_factor(nn, math.exp(la), math.exp(ln0)), "k--",
            label=f"fit, A = {math.exp(la):.2g}, n0 = {math.exp(ln0):.2g}"
            + ("" if op.data.get("pval", 1) < 0.05 else " (not kept)"))
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("grains out since the opening n [-]")
    ax.set_ylabel("passing time / the law's [-]")
    ax.legend(fontsize=8)
    return fig


def _plot_emptying(em, plt):
    """The last grains' passing times over the law's [-] against the fill height [m],
    binned with 95 % error bars, and the fitted 1 + B (1 + h/(a h_e))^(-a) (the
    exponential where a = inf); None when there is nothing to plot."""
    if "theta" not in em.data:
        return None
    h, y = em.data["h"], em.data["ratio"]
    mid, mean, err = _binned(h, y, np.unique(np.geomspace(max(float(h.min()), 1e-6),
                                                          float(h.max()) * 1.001, 14)))
    th = em.data["theta"]
    B, he = math.exp(th[0]), math.exp(th[1])
    a = math.exp(th[2]) if len(th) > 2 else math.inf
    hh = np.geomspace(max(float(h.min()), 1e-6), float(h.max()), 200)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.errorbar(np.array(mid) * 1e3, mean, err, fmt="o", ms=3, label="records (binned)")
    ax.plot(hh * 1e3, emptying_factor(hh, B, he, a), "k--",
            label=f"fit, B = {B:.3g}, h_e = {1e3 * he:.2g} mm"
            + ("" if math.isinf(a) else f", a = {a:.3g}")
            + ("" if em.data.get("pval", 1) < 0.05 else " (not kept)"))
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("fill height above the discharge's end h [mm]")
    ax.set_ylabel("passing time / the law's [-]")
    ax.legend(fontsize=8)
    return fig


_PLOTS = (("blocking", _plot_blocking, "fit_blocking.png",
            "Blocking probability vs pressure (MLE)"),
           ("beverloo", _plot_beverloo, "fit_beverloo.png", "Flow rate (Beverloo)"),
           ("opening", _plot_opening, "fit_opening.png", "The opening transient"),
           ("emptying", _plot_emptying, "fit_emptying.png",
            "The emptying: the last grains' slowdown"),
           ("pressure", _plot_pressure, "fit_pressure.png", "Orifice pressure P(h)"),
           ("arch_sizes", _plot_arch_sizes, "fit_arch_sizes.png", "Arch size distribution"),
           ("release", _plot_release, "fit_release.png",
            "Clog durations (censored: flushed/blocked)"),
           ("passing_sigma", _plot_passing_sigma, "fit_passing_sigma.png",
            "Passing times (log-normal)"))


def _plots(fits: dict, out: Path) -> list[tuple[str, str]]:
    """One PNG (90 dpi) in ``out`` per fit with data to plot; returns [(title, file
    name)] in the order of _PLOTS."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    made = []
    for key, draw, name, title in _PLOTS:
        f = fits.get(key)
        if f is None:
            continue
        fig = draw(f, plt)
        if fig is None:
            continue
        p = out / name
        fig.tight_layout()
        fig.savefig(p, dpi=90)
        plt.close(fig)
        made.append((title, name))
    return made


CLOSURE_PNG = "fit_arch_sites_closure.png"


def _closure_lines(c: dict) -> list[str]:
    """The closure's section of report.md: the shift, the closed law, and per scene the
    DEM's share of hard sites (95 % Wilson) against the model's before and after."""
    from clogmodel.analysis import binomial_ci
    a, b = c["log_shift"], c["slope_shift"]
    r, L = c["site_ratio_at_reference"], c["site_ratio_length"]
    out = ["## arch_sites closed on the model's arches", "", clip_note(c["note"]) + ".", "",
           f"Shift a = {a['value']:+.3g} ± {a['se']:.2g}, b = {b['value']:+.3g} ± "
           f"{b['se']:.2g} per mm: site_ratio {r['value']:.4g} ({r['ci'][0]:.4g} .. "
           f"{r['ci'][1]:.4g}; {r['note']}), site_ratio_length {L['value']:.4g} m "
           f"({L['ci'][0]:.4g} .. {L['ci'][1]:.4g}; {L['note']}).", "",
           "| D [mm] | x_hf | mu_hyd-hf | DEM hard sites / sites | DEM share (95 % CI) | "
           "model before | model after |", "|---|---|---|---|---|---|---|"]
    sc = c["scenes"]
    for D, x, mu, h, n, q0, q1 in zip(sc["orifice"], sc["x_hf"], sc["mu_soft_hard"],
                                      sc["dem_hard_sites"], sc["dem_sites"],
                                      sc["model_share_before"], sc["model_share_after"]):
        lo, hi = binomial_ci(h, n)
        out.append(f"| {1e3 * D:.4g} | {x:g} | {mu:g} | {h} / {n} | {h / n:.3f} "
                   f"({lo:.3f} .. {hi:.3f}) | {q0:.3f} | {q1:.3f} |")
    return out + [""]


def _plot_closure(c: dict, path: Path) -> bool:
    """The DEM's share of hard arch sites per scene (95 % Wilson bars) against the
    model's before and after the closure, by orifice; False when nothing to plot."""
    from clogmodel.analysis import binomial_ci
    sc = c["scenes"]
    if not sc["orifice"]:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    D = 1e3 * np.asarray(sc["orifice"], float)
    x = D + 0.04 * (np.arange(D.size) % 5 - 2)          # scenes of one orifice side by side
    h, n = np.asarray(sc["dem_hard_sites"]), np.asarray(sc["dem_sites"])
    ci = np.array([binomial_ci(int(a), int(b)) for a, b in zip(h, n)])
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    ax.errorbar(x, h / n, yerr=[h / n - ci[:, 0], ci[:, 1] - h / n], fmt="ko", ms=4,
                capsize=2, label="DEM (fit records)")
    ax.plot(x, sc["model_share_before"], "s", mfc="none", color="tab:red",
            label="model, analytic law")
    ax.plot(x, sc["model_share_after"], "s", color="tab:blue", label="model, closed law")
    ax.set_xlabel("orifice D [mm]")
    ax.set_ylabel("hard share of the other arch sites")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def _fmt(x):
    if x is None:
        return "-"
    if isinstance(x, float) and math.isnan(x):
        return "-"
    return f"{x:.4g}"


def _forms_lines(fr) -> list[str]:
    """The table of the candidate forms a fit compared by AIC (the release law's
    ``data["forms"]``, the blocking law's ``data["blocking_forms"]``), the chosen one
    marked; none when the fit compared none."""
    for key, chosen in (("forms", "form"), ("blocking_forms", "blocking_form")):
        t = fr.data.get(key)
        if isinstance(t, pd.DataFrame) and len(t):
            break
    else:
        return []
    i = (int(np.flatnonzero(t["chosen"])[0]) if "chosen" in t and t["chosen"].any()
         else fr.data.get(chosen))
    cols = [c for c in t.columns if c not in ("loglik", "nll", "chosen")]
    ll = -t["nll"] if "nll" in t else t.get("loglik")
    out = [f"Forms compared ({len(t)}; the lowest AIC, the fewest parameters within 2):",
           "", "| " + " | ".join(cols + ["log-likelihood", "chosen"]) + " |",
           "|" + "---|" * (len(cols) + 2)]
    for j, r in t.sort_values("aic").iterrows():
        cells = [("on" if v else "-") if isinstance(v, (bool, np.bool_)) else
                 str(v) if isinstance(v, str) else _fmt(v) for v in (r[c] for c in cols)]
        out.append("| " + " | ".join(cells + [_fmt(ll[j]) if ll is not None else "-",
                                               "**yes**" if j == i else ""]) + " |")
    return out + [""]


def write_report(path, fits: dict, params_path: Path, sources: list[str], *,
                 plots: bool = True, closure: dict | None = None) -> Path:
    """report.md (tables of every estimate, notes) and PNGs next to it; ``closure``:
    the [meta] table of a closure of the arch sites' law
    (:func:`calibration.closure.closure_meta`), reported after the fits."""
    out = Path(path).parent
    lines = ["# Calibration report", "",
             f"Parameter file: `{params_path.name}`. Sources: "
             + ", ".join(f"`{s}`" for s in sources) + ".", "",
             "Intervals are 95 %. Units: [m], [s], [Pa]; flow rates [g/s]. Probabilities "
             "are per passage, within [0, 1] (a bound above 1 is clipped and says so); "
             "\"-\" marks what the data do not determine, with the reason in the note.", ""]
    for name, fr in fits.items():
        lines += [f"## {name}", "", f"n = {fr.n}" + (f". {clip_note(fr.note)}" if fr.note
                                                      else ""), ""]
        if fr.estimates:
            lines += ["| quantity | value | se | 95 % CI | n | note |", "|---|---|---|---|---|---|"]
            for en, e in fr.estimates.items():
                value, ci, remark = present_estimate(en, e)
                if e.unit == "kg/s" and value != "-":
                    value = f"{1e3 * e.value:.4g}"
                    ci = f"{1e3 * e.ci[0]:.4g} .. {1e3 * e.ci[1]:.4g}" if ci else ci
                unit = "g/s" if e.unit == "kg/s" else e.unit
                se = _fmt(e.se * (1e3 if e.unit == "kg/s" else 1.0)) if value != "-" else "-"
                note = remark or clip_note(e.note)
                lines.append(f"| {en} | {value} {unit} | {se} | {ci or '-'} | {e.n} "
                             f"| {note} |")
            lines.append("")
        lines += _forms_lines(fr)
        if fr.params:
            lines.append("Sets: " + ", ".join(f"`{s}.{k}`" for s, k in fr.params) + ".")
            lines.append("")
    if closure is not None:
        lines += _closure_lines(closure)
    if plots:
        made = _plots(fits, out)
        if closure is not None and _plot_closure(closure, out / CLOSURE_PNG):
            made.append(("The arch sites' law closed on the model's arches", CLOSURE_PNG))
        if made:
            lines += ["## Figures", ""] + [f"![{t}]({n})" for t, n in made] + [""]
    Path(path).write_text("\n".join(lines))
    return Path(path)
