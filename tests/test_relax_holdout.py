"""The relax campaign's held-out verdict rules (calibration/campaign/relax_holdout.py,
PLAN.md's rules 1-5) on model-made records of a known law standing in for the DEM:
the truth passes, a wrong blocking law fails the stops, a wrong release law the
durations; the intervals are the stated ones. Seeds explicit."""
import math

import numpy as np
import pytest
from statsmodels.stats.proportion import proportion_confint

from clogmodel import default_params, simulate
from clogmodel.scenefile import load_scene_file
from clogmodel.analysis import binomial_ci
from calibration.campaign.relax_holdout import (dispersion, logrank_power, overall,
                                                 report, scene_verdicts)
from calibration.validate import model_runs

BASE = default_params().with_changes({"release": {"tail_exponent": math.inf}})   # exponential


def _records(params, n=6, seed=10):
    sc = load_scene_file(None, ["silo.orifice=0.0105", "mixture.x_hf=0.1",
                                "fill.grains=2500"])[0]
    return [simulate(sc, params, seed=seed + i) for i in range(n)]


def test_wilson_and_the_fills_dispersion():
    for k, n in ((0, 10), (3, 10), (17, 40), (40, 40)):
        assert binomial_ci(k, n) == pytest.approx(proportion_confint(k, n, 0.05, "wilson"))
    rng = np.random.default_rng(3)
    n = np.full(30, 5000.0)
    assert dispersion(rng.poisson(50, 30).astype(float), n) < 1.6      # Poisson: about 1
    assert dispersion(rng.poisson(rng.gamma(2.0, 25.0, 30)).astype(float), n) > 5
    assert dispersion(np.array([5.0]), np.array([100.0])) == 1.0
    # a share (X_hf of arch grains): binomial counts are not over-dispersed, and the
    # Poisson variance would hide a dispersion of 1 / (1 - share)
    m = np.full(200, 400.0)
    hard = rng.binomial(400, 0.5, 200).astype(float)
    assert 0.8 < dispersion(hard, m, binomial=True) < 1.25
    wide = rng.binomial(400, rng.beta(20, 20, 200)).astype(float)   # fills differ
    assert dispersion(wide, m, binomial=True) > 1.5 * max(1.0, dispersion(wide, m))


def test_the_truth_passes_and_a_wrong_law_fails():
    recs = _records(BASE)
    sims = model_runs(recs, BASE, n_seeds=12, seed=1)
    rows = scene_verdicts(recs, sims)
    assert [r["rule"] for r in rows] == [1, 2, 3, 4, 5]
    assert overall([rows]), rows
    assert all(r["verdict"] in (True, "unresolved") for r in rows), rows
    # rule 5 by hand: stops >= the threshold, released = the event, flushed or still
    # blocked censored
    import pandas as pd
    from statsmodels.duration.survfunc import survdiff
    from clogmodel import analysis

    def te(rs):
        c = pd.concat([analysis.significant_clogs(r, analysis.stop_threshold(r)) for r in rs])
        return c["duration"].to_numpy(float), (c["ended"] == "released").to_numpy(int)
    (t1, e1), (t2, e2) = te(recs), te([x for s_ in sims for x in s_])
    assert 0 < e1.sum() < e1.size                 # some censored, some ended by themselves
    p = survdiff(np.r_[t1, t2], np.r_[e1, e2], np.r_[np.zeros(t1.size), np.ones(t2.size)])[1]
    assert rows[4]["note"].startswith(f"p = {p:.3g}"), (rows[4], p)
    k = int(e1.sum())
    assert rows[3]["dem"].startswith(f"{k}/{e1.size} [{binomial_ci(k, e1.size)[0]:.3g}")
    wrong = BASE.with_changes({"blocking": {"p_hyd_ref": 3 * BASE.blocking.p_hyd_ref,
                                            "p_hf_ref": 3 * BASE.blocking.p_hf_ref}})
    bad = scene_verdicts(recs, model_runs(recs, wrong, n_seeds=12, seed=1))
    assert bad[1]["verdict"] is False and not overall([bad]), bad
    slow = BASE.with_changes({"release": {"scale": 8 * BASE.release.scale}})
    assert scene_verdicts(recs, model_runs(recs, slow, n_seeds=12, seed=1))[4][
        "verdict"] is False
    md = report([("D 10.5 mm, x_hf 0.1", "", rows), ("wrong", "silo.width = 0.2 m", bad)],
                "test", 12)
    assert md.rstrip().endswith("(10 resolved targets over 2 scenes).") or "FAILED" in md
    assert "**Verdict: FAILED**" in md and "Outside the set's range: silo.width" in md


def test_the_log_rank_power_is_measured_as_stated():
    """The power the report states (the share of trials of a law with a changed scale
    that the test rejects): at the set's own scale (the test's size) few trials reject,
    at 8 times the scale most do. Against twice the scale, the plan's alternative, it is
    weak on such scenes (measured 0-0.3: stops >= 1 s of a longer scale hold fewer
    permanent clogs, which partly cancels their lower release hazard), which is why
    the report states it."""
    recs = _records(BASE, n=6, seed=40)
    sims = model_runs(recs, BASE, n_seeds=10, seed=2)
    size = logrank_power(recs, BASE, sims, seed=3, trials=10, scale=1.0)
    power8 = logrank_power(recs, BASE, sims, seed=3, trials=10, scale=8.0)
    assert size <= 0.3 and power8 >= 0.7, (size, power8)
    assert 0.0 <= logrank_power(recs, BASE, sims, seed=3, trials=4) <= 1.0


def test_the_script_writes_the_report_with_its_verdict(tmp_path, monkeypatch, capsys):
    """holdout_validation.py's main on held-out records (model-made, one scene in two
    parts' folders): a table per scene named by its conditions, the power stated, one
    verdict line; no records: a one-line refusal."""
    from calibration.campaign import relax_holdout as mod
    monkeypatch.setattr(mod, "RELAX", tmp_path)
    assert mod.main(["--params", "paper-magnitudes"]) == 2
    assert "no held-out records" in capsys.readouterr().err
    recs = _records(BASE, n=2, seed=70)
    for i, r in enumerate(recs):
        r.save(tmp_path / "out" / ("held_fills" if i == 0 else "held_D") / "records" / f"{i}")
    out = tmp_path / "report.md"
    rc = mod.main(["--params", "paper-magnitudes", "--seeds", "3", "--out", str(out)])
    text = out.read_text()
    assert rc in (0, 1) and text.count("## D 10.5 mm, x_hf 0.1, mu 0.2, W 40 cm") == 1
    assert "power against twice the scale" in text or "fewer than 5" in text
    assert ("**Verdict: passed**" in text) == (rc == 0) and "**Verdict:" in text
    assert capsys.readouterr().out.startswith("holdout_validation: verdict: ")
