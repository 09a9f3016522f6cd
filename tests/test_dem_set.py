"""The shipped parameter set ``dem``: fitted to the shipped DEM campaign, remade by its
script bit for bit in its values, its provenance and intervals in the file, and told
apart from wrong sets by validation on held-out DEM scenes."""
import math
import tomllib
from pathlib import Path

import pytest

from clogmodel.params import param_set_file, param_set_meta, param_set_names
from clogmodel.scenefile import load_scene_file

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "calibration" / "data" / "dem_campaign"


def _set():
    return tomllib.loads(param_set_file("dem-hertz").read_text())


def test_dem_is_a_fitted_set_with_its_records_and_intervals():
    assert "dem-hertz" in param_set_names() and "dem" in param_set_names()
    m = param_set_meta("dem-hertz")
    assert m["provenance"] == "fitted" and m["records_engine"] == "dem_reference"
    assert m["commit"] and m["date"] and "not from the DEM" in _set_text()
    recs = [ROOT / r for r in m["records"]]
    assert len(recs) >= 20 and all((r / "record.json").exists() for r in recs)
    held_out = _holdout_module().HELD_OUT
    assert "fills3" in held_out
    assert not any(p in r.parts for r in recs for p in held_out)
    d = _set()
    # every fitted value is written, inside its own 95 % interval
    for key in m["fitted"]:
        sec, name = key.split(".")
        assert name in d[sec], key
    checked = 0
    for fit, table in m.items():
        if not isinstance(table, dict):
            continue
        for name, e in table.items():
            if isinstance(e, dict) and "ci" in e and e.get("identified", True) is not False:
                lo, hi = e["ci"]
                v = e["value"]
                if all(map(math.isfinite, (v, lo))) and e.get("note", "").find("bound") < 0:
                    assert lo - 1e-12 <= v <= hi + 1e-12, (fit, name, v, lo, hi)
                    checked += 1
    assert checked >= 10
    # the DEM protocol and the release law's source are said and applied
    _, p = load_scene_file(None, (), "dem-hertz")
    assert p.release.flush_wait == pytest.approx(1.5) and p.analysis.stop_threshold == 1.0
    assert "paper-magnitudes" in m["release_source"]


def _set_text():
    return param_set_file("dem-hertz").read_text()


# The kind of machine (tests/test_mc_speed_bits.py's machine_kind) that made dem.toml:
# there make_dem_set.py remakes every value to 1e-6.
MADE_ON = "amd-epyc-avx2"
# The flow laws come through model runs (the hidden stops), whose bits differ across
# CPUs: FLOW_REMADE holds a kind's own remake where one was made on it. A kind without
# one compares them at CROSS_CPU_RTOL, ten times the spread measured between two kinds
# (1.3e-6 to 1.1e-5 relative, the first machine against an AMD EPYC, 2026-12-17, on the
# 47-record set); every other value there is dem.toml's to 1e-6 on any kind.
FLOW_REMADE: dict[str, dict[str, float]] = {}
CROSS_CPU_RTOL = 1e-4


def test_every_shipped_part_is_in_one_list_and_pending_ones_are_not_fitted():
    """parts.toml: each campaign part shipped (a sweep file beside a records/ folder) is
    fitted, held out, pending or a study, exactly one of them; a pending part's records
    are not among the set's."""
    parts = tomllib.loads((CAMPAIGN / "parts.toml").read_text())
    lists = [parts[k] for k in ("fit", "held_out", "pending", "study")]
    named = [p for li in lists for p in li]
    shipped = sorted(d.name for d in CAMPAIGN.iterdir()
                     if (d / "records").is_dir() and (CAMPAIGN / f"{d.name}.toml").exists())
    assert sorted(named) == shipped and len(set(named)) == len(named)
    recs = param_set_meta("dem-hertz")["records"]
    assert not any(f"/{p}/records/" in r for r in recs for p in parts.get("pending", []))


def _flow_tolerance():
    """(the machine's kind, FLOW_REMADE's flow values for it, the flow laws' rtol): a
    kind other than MADE_ON compares them to its own remake, else at CROSS_CPU_RTOL."""
    from script_loader import load_script
    bits = load_script(ROOT / "tests" / "test_mc_speed_bits.py", "bits")
    kind = bits.machine_kind()
    own = FLOW_REMADE.get(kind, {})
    return kind, own, 1e-6 if kind == MADE_ON or own else CROSS_CPU_RTOL


# Guards the whole of make_dem_set.py (the blocking likelihood, the Beverloo and emptying
# fits to convergence, the sites' closure): 5-25 minutes on 2 cores. The default tier
# remakes every other fit of the set (test_each_fit_without_a_long_search_is_remade_...).
@pytest.mark.slow
def test_dem_set_is_remade_from_the_shipped_records(tmp_path):
    """make_dem_set.py on the shipped records gives the shipped values (the meta's date
    and commit aside; floats to 1e-6)."""
    import numpy as np
    from calibration.campaign import dem_set as mod
    out = tmp_path / "dem.toml"
    assert mod.main(["--out", str(out), "--fit-dir", str(tmp_path / "fit")]) == 0
    new, old = tomllib.loads(out.read_text()), _set()
    # the flow laws on a kind of machine other than MADE_ON: its own remake, else
    # CROSS_CPU_RTOL
    kind, own, flow_rtol = _flow_tolerance()
    for sec in old:
        if sec != "meta":
            # the likelihood fits' optimiser stops within ~1e-8 of the optimum; where it
            # stops may differ in the last digits from one process to the next
            assert set(new[sec]) == set(old[sec]), sec
            for k, v in old[sec].items():
                if sec == "flow" and k in own:
                    v = own[k]
                if isinstance(v, (float, list)) and not isinstance(v, bool):
                    a = np.asarray(new[sec][k], float)
                    b = np.asarray(v, float)
                    rtol = flow_rtol if sec == "flow" else 1e-6
                    assert a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=0), \
                        (sec, k, kind)
                else:
                    assert new[sec][k] == v, (sec, k)
    assert new["meta"]["records"] == old["meta"]["records"]


def test_each_fit_without_a_long_search_is_remade_from_the_shipped_records():
    """The cheap part of the remake above (seconds, not minutes): on the shipped fit
    records, each fit of make_dem_set.py's calibrate whose inputs are the fits the set
    ships (not the blocking likelihood, the Beverloo/emptying iteration or the closure,
    which only the slow remake runs) gives the set's values and its [meta.<fit>]
    values and intervals, to 1e-6 as there; the records are the set's."""
    import numpy as np
    import calibration.fits as F
    from calibration.campaign import dem_set as mod
    from clogmodel.params import default_params
    old = _set()
    dirs = mod.records_dirs([])
    assert [str(d.relative_to(ROOT)) for d in dirs] == old["meta"]["records"]
    # the same records, read once per process for this and the holdout's tests
    recs = list(_holdout_module()._records(mod.FIT_DIRS))
    assert len(recs) == len(dirs)
    base = default_params().with_changes({"release": {"flush_wait": mod.FLUSH_WAIT},
                                          "analysis": {"stop_threshold": 1.0}})

    def shipped(sec, drop=()):           # the set's fitted values of a section
        return base.with_changes({sec: {k: v for k, v in old[sec].items() if k not in drop}})
    flow_fits = ("opening_boost", "opening_grains", "passing_sigma")
    empty = ("emptying_boost", "emptying_height", "emptying_exponent")
    with_p = shipped("pressure").with_changes({"reservoir": old["reservoir"]})
    fits = {"pressure": F.fit_pressure(recs, base), "reservoir": F.fit_reservoir(recs, base),
            "thomas_durian": F.fit_thomas_durian(recs), "eq2": F.fit_eq2(recs),
            "crowding": F.fit_crowding(recs, base),
            "arch_sizes": F.fit_arch_sizes(recs, base),
            "lateral_weight": F.fit_lateral_weight(recs, base),
            # on the set's own pressure, reservoir and blocking laws, as calibrate's order
            # gives them
            "arch_sites": F.fit_arch_sites(recs, with_p.with_changes(
                {"blocking": old["blocking"]}), law_pressure=True),
            # on the set's crowding, Beverloo and emptying laws
            "opening": F.fit_opening(recs, shipped("flow", flow_fits).with_changes(
                {"pressure": old["pressure"]})),
            "passing_sigma": F.fit_passing_sigma(recs, base=base.with_changes(
                {"flow": {k: old["flow"][k] for k in empty}}))}
    kind, own, flow_rtol = _flow_tolerance()

    def same(a, b, rtol, what):
        if isinstance(b, (float, list)) and not isinstance(b, bool):
            a, b = np.asarray(a, float), np.asarray(b, float)
            assert a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=0,
                                                      equal_nan=True), (what, kind)
        else:
            assert a == b, what
    checked = 0
    for name, fr in fits.items():
        assert fr.estimates, name
        for (sec, k), v in fr.params.items():
            if name != "arch_sites":     # the closure replaced the sites' law
                want = own.get(k, old[sec][k]) if sec == "flow" else old[sec][k]
                same(v, want, flow_rtol if sec == "flow" else 1e-6, (name, sec, k))
                checked += 1
        table = old["meta"][name]
        for en, e in fr.estimates.items():
            got = table[en.replace("=", "_").replace(",", "_").replace(".", "p")]
            rtol = flow_rtol if name in ("crowding", "opening", "passing_sigma") else 1e-6
            same(e.value, got["value"], rtol, (name, en))
            same(list(e.ci), got["ci"], rtol, (name, en, "ci"))
            checked += 1
    assert checked >= 40


def _holdout_module():
    from calibration.campaign import holdout as mod
    return mod


def test_holdout_verdicts_tell_a_miss_from_the_dem_noise():
    """A target met is met; a miss is 'unresolved' only where the DEM's own 95 %
    half-width reaches the tolerance, else a failure."""
    v = _holdout_module()._verdict
    assert v(0.04, 0.05, 0.10) is True and v(-0.05, 0.05, 0.0) is True
    assert v(0.07, 0.05, 0.06) == "unresolved"
    assert v(0.07, 0.05, 0.03) is False and v(-0.30, 0.10, 0.05) is False


def test_interval_verdicts_know_the_models_own_noise():
    """A clog or X_hf verdict is resolved only where the interval's nearest bound lies
    beyond 1.96 of the model's Monte Carlo standard errors, inside or outside alike;
    the replicate values' standard error is the plain one."""
    mod = _holdout_module()
    f = mod._in_interval
    assert f(25.0, 0.1, 22.5, 30.5) is True and f(21.0, 0.1, 22.5, 30.5) is False
    assert f(22.6, 0.17, 22.5, 30.5) == "unresolved"      # the 11 mm scene's edge
    assert f(22.4, 0.17, 22.5, 30.5) == "unresolved"
    assert f(22.4, 0.0, 22.5, 30.5) is False and f(30.4, 0.01, 22.5, 30.5) is True
    assert mod._mc_se([1.0, 2.0, 3.0]) == pytest.approx(1.0 / math.sqrt(3))
    assert math.isnan(mod._mc_se([1.0]))


def test_an_unresolved_model_verdict_gets_more_runs_of_the_same_streams():
    """resolved_runs: a scene whose clog or X_hf verdict the model's own noise leaves
    unresolved is rerun with RESOLVE times the runs, its first runs the very runs it
    had (seeded per record as model_runs seeds them); resolved verdicts, and flow or
    W(h) ones unresolved by the DEM's noise, keep the runs they had."""
    from calibration.validate import model_runs
    from clogmodel.scenefile import load_scene_file
    mod = _holdout_module()
    recs = list(mod._part_records("holdout"))[:2]
    _, p = load_scene_file(None, (), "dem-hertz")
    sims = model_runs(recs, p, n_seeds=2, seed=0)
    for obs in ("flow rate [g/s]", "W(h), worst 5 cm bin"):
        assert mod.resolved_runs(recs, [0, 1], p, [{"obs": obs, "ok": "unresolved"}], 2,
                                 sims) is sims
    assert mod.resolved_runs(recs, [0, 1], p, [{"obs": "X_hf in arches", "ok": False}], 2,
                             sims) is sims
    more = mod.resolved_runs(recs, [0, 1], p, [{"obs": "clogs per 1000 out",
                                                "ok": "unresolved"}], 2, sims)
    assert [len(m) for m in more] == [2 * mod.RESOLVE] * 2
    for old, new in zip(sims, more):
        for a, b in zip(old, new[:2]):
            assert a.exits.equals(b.exits)
        assert not new[0].exits.equals(new[2].exits)


def test_the_xhf_residuals_scene_by_scene():
    """xhf_residual: the DEM against itself gives z = 0; against other records the
    z of the two clustered ratio estimators by hand. residual_section: sum z^2 against
    chi2 on the scenes, the mean z and the count of scenes the model reads low."""
    import numpy as np
    from scipy import stats
    mod = _holdout_module()
    recs = list(mod._part_records("fills3"))
    a, b = recs[:4], recs[4:]
    x, sx, m, sm, z, zf = mod.xhf_residual(a, [[r] for r in a])
    assert x == m and sx == sm and z == 0.0 and math.isnan(zf)
    xa, sa = mod.arch_clusters(a)
    xb, sb = mod.arch_clusters(b)
    res = mod.xhf_residual(a, [[r] for r in b], s_fit=0.02)
    assert res == pytest.approx((xa, sa, xb, sb, (xa - xb) / math.hypot(sa, sb),
                                 (xa - xb) / math.sqrt(sa ** 2 + sb ** 2 + 0.02 ** 2)),
                                rel=1e-12)
    rows = [("one", (0.3, 0.02, 0.25, 0.01, 2.0, 1.5)),
            ("two", (0.2, 0.02, 0.21, 0.01, -1.0, math.nan))]
    text = "\n".join(mod.residual_section(rows, rows))
    assert f"sum z^2 = 5.0 (chi2 on 2, p = {stats.chi2.sf(5.0, 2):.2g}), mean z +0.50, " \
        "1 of 2 with the model below" in text
    # out of sample: no chi2 (the fit's error is shared), z_fit where known
    assert text.count("sum z^2 =") == 1
    assert "never fitted: 2 scenes, mean z +0.50, 1 of 2 with the model below the DEM; " \
        "z_fit +1.50, largest |z_fit| 1.50." in text
    assert "| one (never fitted) | 0.300 ± 0.020 | 0.250 ± 0.010 | +2.00 | +1.50 |" in text
    assert "| two (fitted) | 0.200 ± 0.020 | 0.210 ± 0.010 | -1.00 | - |" in text
    assert np.isfinite(z)


def test_the_completing_grains_residual_and_its_trend():
    """residual_trend: residuals exactly on a line give that line, with the slope's
    standard error of weighted least squares by hand; completing_residual: the DEM
    against itself gives z = 0, against a share by hand the binomial z;
    completing_section: sum z^2 against chi2 and the trend's residual at a
    never-fitted scene."""
    import numpy as np
    from scipy import stats
    mod = _holdout_module()
    x = np.array([11.0, 12.0, 13.0, 14.0])
    n = np.array([200, 100, 50, 25])
    p = np.array([0.2, 0.25, 0.3, 0.35])
    k = n * (p + 0.05 - 0.01 * (x - 11))          # the residual 0.16 - 0.01 x exactly
    b0, b1, s1 = mod.residual_trend(x, k, n, p)
    assert (b0, b1) == pytest.approx((0.16, -0.01), abs=1e-12)
    w = n / (p * (1 - p))
    xm = np.sum(w * x) / np.sum(w)
    assert s1 == pytest.approx(1 / math.sqrt(np.sum(w * (x - xm) ** 2)), rel=1e-12)
    recs = list(mod._part_records("fills3"))
    kk, nn = mod.completing_hard(recs)
    d, mu, k1, n1, p1, z = mod.completing_residual(recs, [[r] for r in recs])
    assert (k1, n1, p1, z) == (kk, nn, kk / nn, 0.0)
    assert d == recs[0].scene.silo.orifice and mu == 0.2
    ka, na = mod.completing_hard(recs[:4])
    kb, nb = mod.completing_hard(recs[4:])
    q = kb / nb
    assert mod.completing_residual(recs[:4], [[r] for r in recs[4:]])[2:] == pytest.approx(
        (ka, na, q, (ka - na * q) / math.sqrt(na * q * (1 - q))), rel=1e-12)
    rows = [(f"s{i}", (x[i] * 1e-3, 0.1 * (i + 1), k[i], n[i], p[i],
                       (k[i] - n[i] * p[i]) / math.sqrt(n[i] * p[i] * (1 - p[i]))))
            for i in range(4)]
    text = "\n".join(mod.completing_section(rows, [("out", 0.0125, 0.40, 0.30)]))
    c2 = sum(r[1][5] ** 2 for r in rows)
    assert f"4 scenes, sum z^2 = {c2:.1f} (chi2 on 4, p = {stats.chi2.sf(c2, 4):.2g})" in text
    assert "against the orifice: -0.010 ± " in text
    assert "never fitted, out: the orifice trend puts the residual at +0.035; it is " \
        "+0.100." in text


def test_arch_dispersion_against_the_obvious_sums():
    """arch_dispersion on one scene: each arch's Pearson term and each fill's, by
    hand about the scene's pooled share; a scene twice over doubles chi2 and df; the
    sentence carries the numbers."""
    import numpy as np
    from scipy import stats
    from clogmodel import analysis
    mod = _holdout_module()
    recs = list(mod._part_records("fills3"))
    cl = [analysis.significant_clogs(r) for r in recs]
    cl = [c[c["arch_size"] > 0] for c in cl]
    x = sum(c["arch_hard"].sum() for c in cl) / sum(c["arch_size"].sum() for c in cl)
    a2, adf = 0.0, -1
    for c in cl:
        for h, n in zip(c["arch_hard"], c["arch_size"]):
            a2 += (h - n * x) ** 2 / (n * x * (1 - x))
            adf += 1
    f2 = sum((c["arch_hard"].sum() - c["arch_size"].sum() * x) ** 2
             / (c["arch_size"].sum() * x * (1 - x)) for c in cl if c["arch_size"].sum())
    fdf = sum(1 for c in cl if c["arch_size"].sum()) - 1
    d = mod.arch_dispersion([recs])
    assert d["arch"][:2] == (pytest.approx(a2, rel=1e-12), adf)
    assert d["arch"][2] == pytest.approx(stats.chi2.sf(a2, adf)) and d["scenes"] == 1
    assert d["fill"][:2] == (pytest.approx(f2, rel=1e-12), fdf)
    d2 = mod.arch_dispersion([recs, recs])
    assert d2["arch"][:2] == (pytest.approx(2 * a2), 2 * adf) and d2["scenes"] == 2
    assert f"chi2 {f2:.1f} on {fdf} df" in mod._arch_scatter(d)
    assert np.isfinite(d["arch"][3])


def test_the_spread_near_the_orifice_as_grains_pass():
    """near_at_passages: the passed trials' hard counts over the half circle's grains,
    by hand from passage_events; near_spread_section: the variance ratio of each scene
    and their mean with its standard error over the scenes; spread_share: the Gaussian
    estimate by hand, shown only where the scene has NEAR_MIN_CLOGS clogs and the DEM's
    rise to a clog exceeds the model's."""
    import numpy as np
    from calibration.data import passage_events
    from calibration.fits import near_capacity
    mod = _holdout_module()
    recs = list(mod._part_records("fills3"))[:2]
    want = []
    for r in recs:
        e = passage_events(r)
        e = e[e["blocked"] == 0]
        cap = near_capacity(r, mod._dem_params().reservoir.radius, e["fill_height"])
        want += [min(k / c, 1.0) for k, c in zip(e["near"], cap) if k >= 0]
    got = mod.near_at_passages(recs)
    assert got.size == len(want) > 1000 and np.allclose(got, want, rtol=0, atol=1e-15)
    rows = [("a", 0.10, 0.044, 0.10, 0.040, 0.130, 0.110, 60),
            ("b", 0.07, 0.036, 0.071, 0.036, 0.09, 0.09, 10),
            ("c", 0.05, 0.030, 0.05, 0.033, 0.06, 0.07, 80)]
    text = "\n".join(mod.near_spread_section(rows))
    v = np.array([1.1 ** 2, 1.0, (30 / 33) ** 2])
    # a: the model's shift 0.01 at sd 0.040; at the DEM's sd 0.044 it would be 0.0121,
    # 0.0021 of the gap 0.03 - 0.01 = 0.02: 10.5 %
    assert mod.spread_share(0.10, 0.044, 0.10, 0.040, 0.130, 0.110) == pytest.approx(0.105)
    assert "| a | 0.1000 | 0.1000 | 0.0440 | 0.0400 | 1.21 | 0.130 / 0.110 | 10 % |" in text
    assert "| b | 0.0700 | 0.0710 | 0.0360 | 0.0360 | 1.00 | - | - |" in text   # 10 clogs
    assert "| c | 0.0500 | 0.0500 | 0.0300 | 0.0330 | 0.83 | 0.060 / 0.070 | - |" in text
    # a and c have 50 clogs or more: gaps +0.02 and 0.01 - 0.02 = -0.01
    assert ("the 2 scenes with 50 DEM clogs or more: the DEM's share rises from its "
            "passing mean to a clog's by more than the model's on 1 of 2 (by -0.0100 to "
            "+0.0200, mean +0.0050); their variance ratio 1.02 on average; the spread "
            "accounts for 10 % of the gap on average (10 to 10 %).") in text
    assert (f"3 scenes: the DEM's variance over the model's {v.mean():.2f} ± "
            f"{v.std(ddof=1) / np.sqrt(3):.2f}") in text
    assert "above 1 in 1 of 3" in text and "differ by -0.0003" in text


def test_the_arch_splits_into_its_completing_grain_and_other_sites():
    """Every arch grain of a significant clog is its completing grain or another site:
    hard completing grains plus the hard other sites (both halves of the bed) are the
    hard arch grains X_hf counts, one completing grain a clog; the row gives the DEM's
    share with its Wilson interval and the model's mean."""
    import pandas as pd
    mod = _holdout_module()
    from clogmodel import analysis
    recs = list(mod._part_records("fills3"))
    k, n = mod.completing_hard(recs)
    (h0, s0), (h1, s1) = mod.arch_sites_by_height(recs)
    cl = pd.concat([analysis.significant_clogs(r)
                    for r in recs])
    cl = cl[cl["arch_size"] > 0]
    assert n == len(cl) and k == int((cl["completing"] == "hf").sum())
    assert k + h0 + h1 == int(cl["arch_hard"].sum())
    assert n + s0 + s1 == int(cl["arch_size"].sum())
    row = mod._completing_row(recs, [[r] for r in recs])
    lo, hi = mod.binomial_ci(k, n)
    assert row["dem"] == f"{k / n:.3f} ({k}/{n})" and row["error"] == "+0.000"
    assert row["band"] == f"[{lo:.3f}, {hi:.3f}]" and row["ok"] is None


def test_dem_noise_is_the_fill_to_fill_spread():
    """dem_noise: the relative spread of one record's flow rate pooled by degrees of
    freedom, by hand, and none for copies of one record."""
    import numpy as np
    from calibration.validate import observables
    mod = _holdout_module()
    groups = mod._noise_groups()
    assert len(groups) >= 5 and all(len(g) >= 2 for g in groups)
    num = den = 0.0
    for g in groups:
        fr = np.array([observables(r)["flow_rate"] for r in g])
        num += (len(g) - 1) * (np.std(fr, ddof=1) / np.mean(fr)) ** 2
        den += len(g) - 1
    n = mod.dem_noise(groups)
    assert n["flow"] == pytest.approx(math.sqrt(num / den), rel=1e-12)
    assert 0.0 < n["W"] < 0.5 and n["fills"] == sum(map(len, groups))
    same = mod.dem_noise([[groups[0][0]] * 3])
    assert same["flow"] == 0.0 and same["W"] == 0.0
    assert len(mod._centre_groups()) == 2
    # the clog counts' dispersion: Pearson chi2 / df by hand, 1 for copies of a record
    c2 = df = 0.0
    for g in groups:
        k = np.array([observables(r)["clogs"] for r in g], float)
        m = np.array([observables(r)["grains_out"] for r in g], float)
        if k.sum() >= 5:
            e = k.sum() / m.sum() * m
            c2 += np.sum((k - e) ** 2 / e)
            df += len(g) - 1
    assert n["clogs"] == pytest.approx(max(1.0, c2 / df), rel=1e-12)
    assert n["clogs_test"][1] == df and same["clogs"] == 1.0


def test_the_clog_interval_over_a_dispersion():
    """poisson_ci: the Garwood interval (k = 0 and k = 10 against the chi2 tables:
    [0, 3.689] and [4.795, 18.39] per 1) and, over a dispersion phi, the Garwood
    interval of k / phi scaled by phi: wider, about the same centre, phi = 1 the same."""
    mod = _holdout_module()
    assert mod.poisson_ci(0, 1, per=1) == pytest.approx((0.0, 3.689), abs=1e-3)
    assert mod.poisson_ci(10, 1, per=1) == pytest.approx((4.795, 18.39), abs=1e-2)
    assert mod.poisson_ci(40, 1000, phi=1.0) == mod.poisson_ci(40, 1000)
    lo1, hi1 = mod.poisson_ci(40, 1000)
    lo2, hi2 = mod.poisson_ci(40, 1000, phi=1.6)
    assert lo2 < lo1 and hi2 > hi1
    assert (hi2 - lo2) / (hi1 - lo1) == pytest.approx(math.sqrt(1.6), rel=0.05)
    assert mod.poisson_ci(40, 1000, phi=2.0) == pytest.approx(
        tuple(2 * v for v in mod.poisson_ci(20, 1000)))


def test_holdout_knows_what_dem_was_fitted_on():
    """holdout_validation's fitted parts are make_dem_set's (a scene of them is a
    'fitted scene', not held out)."""
    from calibration.campaign import dem_set as mod
    h = _holdout_module()
    assert h.FIT_PARTS == mod.FIT_DIRS and not set(h.FIT_PARTS) & set(h.HELD_OUT)


def test_the_prediction_interval_holds_the_fit_and_the_dem_sampling():
    """arch_clusters: the pooled X_hf of the arch grains and the ratio estimator's se
    with the clog the unit, by hand, on the shipped 11 mm fills; _prediction_row: the
    model's X_hf +- 1.96 sqrt(s_fit^2 + s_DEM^2), the DEM's value judged against it."""
    import numpy as np
    from clogmodel import analysis
    mod = _holdout_module()
    recs = list(mod._part_records("fills3"))[:4]
    h, n = [], []
    for r in recs:
        c = analysis.significant_clogs(r)
        c = c[c["arch_size"] > 0]
        h += list(c["arch_hard"])
        n += list(c["arch_size"])
    h, n = np.array(h, float), np.array(n, float)
    x, se = mod.arch_clusters(recs)
    assert x == pytest.approx(h.sum() / n.sum(), rel=1e-12)
    N = h.size
    assert se == pytest.approx(math.sqrt(N / (N - 1) * np.sum((h - x * n) ** 2)) / n.sum(),
                               rel=1e-12)
    binomial = math.sqrt(x * (1 - x) / n.sum())
    assert 0.8 * binomial < se < 1.5 * binomial        # arches: near-binomial grains
    draws = np.array([0.20, 0.22, 0.24, 0.26])
    s_fit = float(np.std(draws, ddof=1))
    row = mod._prediction_row(recs, 0.23, draws)
    half = mod.Z95 * math.hypot(s_fit, se)
    assert row["band"] == f"[{0.23 - half:.3f}, {0.23 + half:.3f}]" and row["ok"] is None
    assert row["shown"] == ("yes" if abs(x - 0.23) <= half else "**no**")
    far = mod._prediction_row(recs, x + 3 * half, draws)
    assert far["shown"] == "**no**" and mod._cell(far) == "**no**"
    assert mod._prediction_row(recs, 0.23, np.array([0.2]))["band"] == "-"


# Guards a trial on the whole campaign (56 fit records, 40 closure runs each, 3 draws):
# 2-6 minutes on 2 cores. The default tier runs the same checks on a thinned trial
# (test_a_thinned_prediction_coverage_trial_...).
@pytest.mark.slow
def test_prediction_coverage_trials_are_seeded_and_see_the_wrong_scene():
    """prediction_coverage.trial: the same trial gives the same verdicts; the held-out
    records made with the site ratio x 1.5 hold more hard grains in their arches than
    those made by the truth, and the prediction sits near the truth's own."""
    from calibration.campaign import coverage as pc
    _, truth = load_scene_file(None, (), "dem-hertz")
    fit_recs = list(pc.hv._records(pc.hv.FIT_PARTS))
    held = pc._held_records()
    assert len(held) == 14
    a = pc.trial(1, truth, fit_recs, held, 3)
    assert a == pc.trial(1, truth, fit_recs, held, 3)
    assert a["wrong"]["x"] > a["truth"]["x"]
    assert abs(a["x_pred"] - a["truth"]["x"]) < 0.1 and a["s_fit"] > 0


def test_a_thinned_prediction_coverage_trial_is_seeded_and_sees_the_wrong_scene(monkeypatch):
    """The checks above on a cheap trial: every fourth fit record, 2 closure runs per
    record, 2 draws (the held-out scene's 14 records whole)."""
    from calibration.campaign import coverage as pc
    _, truth = load_scene_file(None, (), "dem-hertz")
    fit_recs = list(pc.hv._records(pc.hv.FIT_PARTS))[::4]
    held = pc._held_records()
    assert len(held) == 14 and len(fit_recs) >= 10
    monkeypatch.setattr(pc, "CLOSURE_SEEDS", 2)
    a = pc.trial(1, truth, fit_recs, held, 2)
    assert a == pc.trial(1, truth, fit_recs, held, 2)
    assert a["wrong"]["x"] > a["truth"]["x"]
    assert abs(a["x_pred"] - a["truth"]["x"]) < 0.1 and a["s_fit"] > 0


def test_the_term_tests_report_their_likelihood_ratios():
    """term_tests: LR = 2 (nll without - nll with) against chi2 on 1 df (a better fit
    without the term, by the optimiser's noise, reads LR 0), and the report names the
    terms kept: Holm-corrected p below 0.05 over the terms tested."""
    from scipy import stats

    from calibration.campaign import terms as mod
    r = mod.lr_row("t", "f", 0.2, 0.1, 10.0, 8.0)
    assert r["lr"] == 4.0 and r["p"] == pytest.approx(stats.chi2.sf(4.0, 1), rel=1e-12)
    assert mod.lr_row("t", "f", 0.0, 0.1, 10.0, 10.5)["lr"] == 0.0
    u = mod.lr_row("u", "g", 0.1, 0.1, 10.0, 9.9)
    text = "\n".join(mod.report([r, u], 47))
    # p 0.0455 and 0.65: Holm's 2 x 0.0455 = 0.091 keeps neither
    assert "Kept at 5 % after Holm over 2: none." in text
    assert f"| u | g | +0.1 ± 0.1 | 0.20 | {u['p']:.2g} | {u['p']:.2g} |" in text
    strong = mod.lr_row("s", "h", 0.5, 0.1, 10.0, 4.0)        # LR 12, p 5e-4
    text = "\n".join(mod.report([strong, r, u], 47))
    assert "Kept at 5 % after Holm over 3: s." in text
    assert mod.FIT_PARTS == tuple(mod.tomllib.loads(
        (CAMPAIGN / "parts.toml").read_text())["fit"])


def test_dem_is_the_elastic_set_until_the_relax_campaigns_is_made():
    """`dem` is the set fitted to the relax campaign once its make script has run
    (calibration/data/relax_campaign/make_dem_set.py): its records are exactly the plan's
    29 fit records (every one there, of the relaxing law with the 8 s flush wait, none of
    a held-out part) and its release law is fitted, not copied; until then it is the
    elastic set `dem-hertz` value for value (PLAN.md: the elastic set kept under its own
    name)."""
    dem = tomllib.loads(param_set_file("dem").read_text())
    if dem["meta"]["generator"].startswith("calibration/data/relax_campaign"):
        import json
        m = dem["meta"]
        assert m["name"] == "dem" and dem["release"]["flush_wait"] == 8.5
        relax = ROOT / "calibration" / "data" / "relax_campaign"
        fit = sorted(str(p.relative_to(ROOT)) for part in ("fit", "fit_friction", "fit_width")
                     for p in (relax / "out" / part / "records").glob("*")
                     if (p / "record.json").is_file())
        assert sorted(m["records"]) == fit and len(fit) == 29
        for r in fit:
            rec = json.loads((ROOT / r / "record.json").read_text())
            hyd = rec["scene"]["species"]["hyd"]
            assert (hyd["relax_time"], hyd["relaxed_fraction"]) == (2.0, 0.4), r
            assert rec["params"]["protocol"]["flush_wait"] == 8.0, r
        assert {"release.permanent_soft", "release.scale"} <= set(m["fitted"])
        assert m["release_source"].startswith("fitted to the DEM's stops")
        return
    hertz = _set()
    assert hertz["meta"]["name"] == "dem-hertz" and dem["meta"]["name"] == "dem"
    for sec in hertz:
        if sec != "meta":
            assert dem[sec] == hertz[sec], sec
    import json     # (nan == nan in the dumps, not in the dicts)
    assert json.dumps({k: v for k, v in dem["meta"].items() if k != "name"}, sort_keys=True) \
        == json.dumps({k: v for k, v in hertz["meta"].items() if k != "name"}, sort_keys=True)
