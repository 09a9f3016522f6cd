"""`clog validate`: the true parameters pass, wrong ones fail; the comparison runs
over the records' own span, includes the model's sampling noise, and never pools
records of different scenes. Size and power: tests/test_validate_power.py."""
import numpy as np
import pytest

from clogmodel import Scene, Silo, default_params, simulate
from clogmodel.cli import main
from calibration.validate import SPAN_TIME, group_by_scene, holm, model_runs, passed, span, \
    validate

BASE = default_params()


def test_true_params_pass_wrong_fail():
    recs = [simulate(Scene(), BASE, seed=s) for s in (31, 32)]
    rows = validate(recs, BASE, n_seeds=10, seed=5)
    assert [r[0] for r in rows] == ["flow rate", "soft clogs", "hard clogs", "X_hf in arches",
                                    "W(h)", "clog durations", "avalanche sizes", "P(h)"]
    assert all(r[3] for r in rows), rows
    wrong = BASE.with_changes({"blocking": {"p_hyd_ref": 0.1, "p_hf_ref": 0.2}})
    rows = {r[0]: r for r in validate(recs, wrong, n_seeds=10, seed=5)}
    assert rows["soft clogs"][3] is False and rows["hard clogs"][3] is False
    slow = BASE.with_changes({"flow": {"beverloo_c": 3.0}})
    rows = {r[0]: r for r in validate(recs, slow, n_seeds=10, seed=5)}
    assert rows["flow rate"][3] is False and rows["W(h)"][3] is False
    assert rows["P(h)"][3] is True
    janssen = BASE.with_changes({"pressure": {"screening_length_hard": 0.02}})
    rows = {r[0]: r for r in validate(recs, janssen, n_seeds=3, seed=5)}
    assert rows["P(h)"][3] is False


def test_the_records_span_not_a_run_to_empty():
    """Records stopped after 300 s (a DEM-like duration): the model covers the records'
    heights (cut at their grains out, given up to SPAN_TIME times their duration), so
    the true parameters pass; P(h) is compared only at the heights the records' series
    cover."""
    p = BASE.with_changes({"run": {"max_time": 300.0}})
    recs = [simulate(Scene(), p, seed=s) for s in (41, 42, 43)]
    assert all(r.n_out < r.n_grains for r in recs)
    sims = model_runs(recs, BASE, n_seeds=4, seed=2)
    slower = 0
    for r, ss in zip(recs, sims):
        for s in ss:
            assert s.t_end <= SPAN_TIME * r.t_end + 1e-9 and s.n_out == r.n_out
            slower += s.t_end > r.t_end
    assert slower > 0         # some runs took longer than the record to cover it
    rows = {r[0]: r for r in validate(recs, BASE, n_seeds=10, seed=2)}
    assert passed(rows.values()), rows
    h_min = min(r.series["fill_height"].min() for r in recs)
    assert "over" in rows["P(h)"][1] and h_min > 0.3


def test_span_cuts_at_grains_out():
    full = simulate(Scene(grains=2000), BASE, seed=3)
    short = simulate(Scene(grains=2000), BASE.with_changes({"run": {"max_time": 10.0}}), seed=4)
    cut = span(full, short)
    assert cut.n_out == short.n_out == len(cut.exits)
    assert (cut.clogs["n_out"] < short.n_out).all()


def test_scenes_are_not_pooled():
    recs = [simulate(Scene(grains=3000), BASE, seed=1),
            simulate(Scene(grains=3000, silo=Silo(orifice=0.012)), BASE, seed=2),
            simulate(Scene(grains=3000), BASE, seed=3)]
    assert group_by_scene(recs) == [[0, 2], [1]]
    rows = validate(recs, BASE, n_seeds=5, seed=1)
    # each scene named by its conditions (D, x_hf, mu, width, grains)
    a = "[D 11 mm, x_hf 0.1, mu 0.2, W 40 cm, 3000 grains: 2 record(s)] flow rate"
    b = "[D 12 mm, x_hf 0.1, mu 0.2, W 40 cm, 3000 grains: 1 record(s)] flow rate"
    assert any(r[0].startswith(a) for r in rows), [r[0] for r in rows]
    assert any(r[0].startswith(b) for r in rows)


def test_holm():
    assert holm([0.01, 0.04, 0.03]) == [0.03, 0.06, 0.06]
    assert holm([0.5]) == [0.5]


def test_cli_validate(tmp_path, capsys):
    d = tmp_path / "r"
    simulate(Scene(), BASE, seed=33).save(d)
    p = tmp_path / "wrong.toml"
    p.write_text("[blocking]\np_hyd_ref = 0.1\np_hf_ref = 0.2\n")
    assert main(["validate", str(p), str(d), "--seeds", "5", "--plots", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "Holm" in out
    last = out.strip().splitlines()[-1]      # one verdict line, the failed rows named
    assert last.startswith("clog validate: verdict: FAILED (") and "soft clogs" in last, last
    from calibration.validate import verdict_line
    rows = [("a", "", 0.5, True, ""), ("b", "", None, None, "no data"), ("c", "", 0.2, True, "")]
    assert verdict_line(rows, 2) == ("clog validate: verdict: passed (2 of 2 compared rows "
                                     "pass over 2 scene(s); 1 not comparable)")
    assert verdict_line(rows + [("d x", "", 0.01, False, "")], 2).endswith("): d x")
    assert (tmp_path / "validate_overlays.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["validate", str(p), str(tmp_path / "missing")]) == 2
    assert main(["validate", str(p), str(d), "--seeds", "2"]) == 2


def test_a_mean_is_tested_against_the_records_own_spread_where_it_is_wider():
    """The prediction t of a mean over the records: the replicates' spread where it is
    the wider (the data one more replicate, R - 1 dof), the records' own s/sqrt(n) where
    that is (n - 1 dof); fewer than 3 records: the replicates' alone. Checked against
    the t computed by hand, and a shift of 3 of the records' own standard errors still
    fails at 5 %."""
    import math
    from scipy import stats
    from calibration.validate import _pred_t
    rng = np.random.default_rng(11)
    reps = 10.0 + 0.05 * rng.standard_normal(40)          # the model: narrow
    vals = np.array([9.8, 10.7, 10.1, 10.6, 9.9, 10.4, 10.3])   # the records: wide, 2.6 % off
    own = vals.std(ddof=1) / math.sqrt(vals.size)
    d = float(vals.mean())
    t, p, dof = _pred_t(d, reps, vals)
    t_hand = (d - reps.mean()) / math.sqrt(own ** 2 + reps.std(ddof=1) ** 2 / reps.size)
    assert dof == vals.size - 1 and t == pytest.approx(t_hand)
    assert p == pytest.approx(2 * stats.t.sf(abs(t_hand), vals.size - 1))
    t0, p0, dof0 = _pred_t(d, reps)                      # the replicates' spread alone
    assert dof0 == reps.size - 1 and abs(t0) > 2 * abs(t) and p0 < 0.05 < p
    assert _pred_t(d + 3 * own, reps, vals)[1] < 0.05     # a real shift still fails
    # the replicates' spread wins where it is the wider; 2 records: it alone
    wide = 10.0 + 1.0 * rng.standard_normal(40)
    assert _pred_t(d, wide, vals) == pytest.approx(_pred_t(d, wide))
    assert _pred_t(d, reps, vals[:2]) == pytest.approx(_pred_t(d, reps))
