"""The claims table: the verdict rule, the provenance of each row, and each row's value
computed from tables whose answer is known (one test per statement)."""
import math

import numpy as np
import pandas as pd
import pytest

from paper import claims as C
from paper.provenance import ParamSet, Prov, verdict


# -- the verdict rule ------------------------------------------------------------------

@pytest.mark.parametrize("value, se, band, want", [
    (2.0, 0.1, (1.7, 2.3), "agrees"),              # I = [1.8, 2.2] inside
    (2.2, 0.1, (1.7, 2.3), "inconclusive"),        # I reaches past the edge
    (9.5, 0.8, (4, 8), "inconclusive"),            # 9.5 +- 0.8 ms vs 6 ms
    (8.5, 0.48, (4, 8), "inconclusive"),           # value outside, interval reaches in
    (2.0, 0.5, (1.7, 2.3), "inconclusive"),        # I wider than the band: never agrees
    (12.0, 0.5, (4, 8), "disagrees"),              # misses the band
    (3.0, 0.3, (1.7, 2.3), "disagrees"),           # wider than the band but misses it
    (0.5, 0.1, (0, math.inf), "agrees"),           # a direction, cleared by 2 se
    (0.1, 0.1, (0, math.inf), "inconclusive"),
    (-0.5, 0.1, (0, math.inf), "disagrees"),
    (0.9, math.nan, (0.85, 1.05), "agrees"),       # no se: a point
    (math.nan, 0.1, (0, 1), "no data"),
])
def test_verdict_rule(value, se, band, want):
    assert verdict(value, se, band) == want


# -- provenance ------------------------------------------------------------------------

def test_a_dem_fitted_set_turns_inputs_into_predictions(tmp_path):
    """With a parameter set whose [meta] says its parameters were fitted to DEM records,
    an experimental row whose every tuned parameter was fitted becomes a prediction; one
    with a parameter left at its built-in value stays an input; one fitted to other
    records is calibrated, naming them."""
    rec = tmp_path / "demrun"
    rec.mkdir()
    (rec / "record.json").write_text('{"engine": "dem_reference"}')
    f = tmp_path / "fitted.toml"
    f.write_text(f'[flow]\nbeverloo_c = 3.2\n[meta]\nfitted = ["flow.beverloo_c"]\n'
                 f'records = ["{rec}"]\n')
    ps = ParamSet.from_file(f)
    assert ps.origin == "DEM" and ps.fitted == {"flow.beverloo_c"}
    p = Prov("input", "set", ("flow.beverloo_c",))
    q = ps.provenance(p)
    assert q.kind == "prediction" and "demrun" in q.basis
    both = ps.provenance(Prov("input", "set", ("flow.beverloo_c", "flow.beverloo_k")))
    assert both.kind == "input" and "flow.beverloo_k" in both.basis
    assert ps.provenance(Prov("input", "by construction")).kind == "input"
    assert ps.provenance(C.DEM_PROV) == C.DEM_PROV
    g = tmp_path / "exp.toml"
    g.write_text('[flow]\nbeverloo_c = 3.2\n[meta]\nfitted = ["flow.beverloo_c"]\n'
                 'records = ["mass.csv"]\n')
    r = ParamSet.from_file(g).provenance(p)
    assert r.kind == "calibrated" and "mass.csv" in r.basis
    assert ParamSet().provenance(p) == p


def test_a_set_fitted_to_the_relax_studys_law_is_calibrated_on_the_release_rows(tmp_path):
    """A set fitted to DEM records of the relaxing hydrogel law whose phi was chosen for
    the experiment's share of self-ending clogs (and tau at its seconds): the rows that
    rest on the release law's permanence and scale are calibrated (through the DEM),
    not predictions; the hard factor (nothing of the DEM's law chosen for it) stays a
    prediction, and the same set on elastic records predicts all three."""
    fitted = '["release.permanent_soft", "release.scale", "release.hard_factor"]'
    sets = {}
    for law, hyd in (("relax", '{"soft": true, "relax_time": 2.0, "relaxed_fraction": 0.4}'),
                     ("elastic", '{"soft": true, "relax_time": 2.0, "relaxed_fraction": 1.0}')):
        rec = tmp_path / law / "run"
        rec.mkdir(parents=True)
        (rec / "record.json").write_text('{"engine": "dem_reference", "scene": '
                                         f'{{"species": {{"hyd": {hyd}}}}}}}')
        f = tmp_path / law / "set.toml"
        f.write_text(f'[meta]\nrecords_engine = "dem_reference"\nfitted = {fitted}\n'
                     f'records = ["{rec}"]\n')
        sets[law] = ParamSet.from_file(f)
    share = Prov("input", "set", ("release.permanent_soft",))
    scale = Prov("input", "set", ("release.scale",))
    hard = Prov("input", "set", ("release.hard_factor",))
    r = sets["relax"]
    assert r.provenance(share).kind == "calibrated" and "phi = 0.4" in r.provenance(share).basis
    assert r.provenance(scale).kind == "calibrated" and "tau = 2 s" in r.provenance(scale).basis
    assert r.provenance(hard).kind == "prediction"
    assert all(sets["elastic"].provenance(p).kind == "prediction" for p in (share, scale, hard))
    # the built-in set fitted to the relax campaign says so on its released share
    assert ParamSet.from_file("dem").provenance(share).kind == "calibrated"


# -- each row's value ------------------------------------------------------------------

def clogs(sizes, hard=None, lateral=None, x=0.1, D=0.011, runs=None, shell_hard=None):
    n = len(sizes)
    return pd.DataFrame({
        "arch_size": sizes, "arch_hard": hard if hard is not None else np.zeros(n, int),
        "arch_hard_lateral": lateral if lateral is not None else np.zeros(n, int),
        "shell_size": np.asarray(sizes) + 1,
        "shell_hard": shell_hard if shell_hard is not None else np.zeros(n, int),
        "x_hf": x, "D": D, "run": runs if runs is not None else np.arange(n) % 4})


def test_cluster_ratio_matches_the_pooled_ratio():
    r, se = C.cluster_ratio([1, 0, 1, 1, 0, 1, 0, 1], np.ones(8), [0, 0, 1, 1, 2, 2, 3, 3])
    assert r == 0.625 and 0 < se < 0.3
    assert math.isnan(C.cluster_ratio([1], [1], [0])[1])


def test_four_grain_share():
    c = clogs([4] * 8 + [2, 3])
    assert C.arch_share(c, [4])[0] == pytest.approx(0.8)


def test_two_grain_excess_over_the_larger_of_3_and_5():
    c = clogs([2] * 3 + [3] * 1 + [5] * 2 + [4] * 4)
    assert C.two_grain_excess(c)[0] == pytest.approx((3 - 2) / 10)


def test_more_than_five_grains():
    assert C.arch_share(clogs([6, 4, 4, 4]), [6])[0] == pytest.approx(0.25)


def test_enrichment_and_eq2():
    c = clogs([4] * 10, hard=[1] * 5 + [0] * 5, x=0.1)       # X = 5/40 = 0.125
    assert C.enrichment(c)[0] == pytest.approx(1.25)
    assert C.eq2_ratio(c, 0.1)[0] == pytest.approx(0.125 * 0.9 / (0.1 * 0.875))


def test_four_grain_arches_with_k_hard():
    c = clogs([4] * 10 + [2], hard=[0] * 5 + [1] * 3 + [2] * 2 + [2])
    assert C.hard_count_share(c, 1)[0] == pytest.approx(0.3)
    assert C.hard_count_share(c, 2)[0] == pytest.approx(0.2)


def test_lateral_share_of_hard_grains():
    c = clogs([4, 4, 4, 3], hard=[2, 1, 1, 1], lateral=[2, 0, 1, 1])
    assert C.lateral_share(c)[0] == pytest.approx(3 / 4)


def test_next_shell_enrichment():
    c = clogs([4] * 4, shell_hard=[1, 0, 1, 0], x=0.1)         # 2 of 20 shell grains
    assert C.shell_enrichment(c)[0] == pytest.approx(1.0)


def flow(W_of_h, runs=3, hs=np.arange(0.025, 0.7, 0.05), noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    return pd.concat([pd.DataFrame({"h": hs, "W": W_of_h(hs) * (1 + noise * rng.standard_normal(
        hs.size)), "grains": 100, "run": r}) for r in range(runs)], ignore_index=True)


def test_relative_slope_of_w_with_h():
    v, _ = C.rel_slope(flow(lambda h: 0.1 * (1 + 2 * h)))
    h = np.arange(0.025, 0.7, 0.05)
    h = h[(h > 0.05) & (h < 0.7)]
    assert v == pytest.approx(0.2 / (0.1 * (1 + 2 * h).mean()) * 0.1, rel=1e-9)
    assert C.rel_slope(flow(lambda h: 0.1 + 0 * h))[0] == pytest.approx(0, abs=1e-12)


def test_flow_ratio_in_a_band_and_the_approach_at_low_fill():
    a, b = flow(lambda h: 0.2 + h), flow(lambda h: 0.2 + 0 * h)
    r_hi, _ = C.flow_ratio(a, b, 0.40, 0.45)
    r_lo, _ = C.flow_ratio(a, b, 0.05, 0.15)
    assert r_hi == pytest.approx((0.2 + 0.425) / 0.2)
    assert r_lo == pytest.approx((0.2 + 0.1) / 0.2)      # bins 0.075 and 0.125
    assert r_lo < r_hi


def test_crowding_ratio():
    fn = pd.DataFrame({"hard_near": [0, 2, 3, 4, 5] * 2, "W": [1, 1, 1, 0.8, 0.8] * 2,
                       "grains": 100, "run": [0] * 5 + [1] * 5})
    assert C.crowding_ratio(fn)[0] == pytest.approx(0.8)


def test_duration_with_hard_grains_near():
    c = pd.DataFrame({"arch_hard": [0, 0, 0, 1, 0, 1], "shell_hard": [0, 0, 0, 0, 1, 1],
                      "duration": [1, 1.2, 0.8, 2, 2.2, 1.8]})
    assert C.duration_ratio_hard_near(c)[0] == pytest.approx(2.0)


def test_first_layer_slope_over_two_layers():
    rng = np.random.default_rng(1)
    a, s = rng.integers(0, 3, 400), rng.integers(0, 3, 400)
    c = pd.DataFrame({"arch_hard": a, "shell_hard": s,
                      "duration": np.exp(0.6 * a + 0.3 * s + 0.01 * rng.standard_normal(400))})
    r, e = C.layer_slope_ratio(c)
    assert r > 1.2 and e < 0.2        # the first layer weighs more
    c["duration"] = np.exp(0.4 * (a + s))
    assert C.layer_slope_ratio(c)[0] == pytest.approx(1.0, abs=0.05)


def test_run_quantile():
    c = pd.DataFrame({"duration": np.tile(np.arange(1, 101, dtype=float), 2),
                      "D": 0.012, "x_hf": 0.1, "run": np.repeat([0, 1], 100)})
    assert C.run_quantile(c, 0.95)[0] == pytest.approx(95.05)


def test_column_pressure_interpolates_between_columns():
    cm = pd.DataFrame({"h": [0.2, 0.6], "F": [1.0, 3.0], "width": 0.1, "FW": [1.0, 0.9],
                       "FW_se": [0.01, np.nan]})
    v, se = C.column_pressure(cm, 0.4, 0.005)
    assert v == pytest.approx(2.0 / (0.1 * 0.005))
    assert math.isnan(se)                      # one column of the two has one seed
    assert math.isnan(C.column_pressure(cm, 0.7, 0.005)[0])


def test_hertz_indentation_scales_as_two_thirds():
    assert C.hertz_indentation(1.0, 1e3, 8e3) == pytest.approx(4.0)


def test_largest_overlap_in_the_bottom_quarter():
    v, se = C.bottom_share([0.01, 0.02, 0.5, 0.03], [1, 1, 1, 1])
    assert v == pytest.approx(0.75) and se > 0


def test_bar_screening_of_a_hydrostatic_bar_is_one():
    t = np.arange(0, 4, 0.05)
    h = 0.2 - 0.02 * t
    ser = pd.DataFrame({"t": t, "fill_height": h, "pressure": 6000 * h, "run": "a"})
    v, se = C.bar_screening(ser, 6000.0)
    assert v == pytest.approx(1.0) and se == pytest.approx(0, abs=1e-12)


def test_h_of_m_sagitta():
    m = np.linspace(0, 1, 50)
    straight = pd.DataFrame({"m": m, "h": 0.2 * (1 - m)})
    assert C.hm_sagitta(straight, 1.0)[0] == pytest.approx(0, abs=1e-9)
    bent = pd.DataFrame({"m": m, "h": 0.2 * (1 - m) + 0.01 * m * (1 - m)})
    # quadratic departure 0.01 m(1-m): largest 0.0025 at the middle, height range 0.2
    assert C.hm_sagitta(bent, 1.0)[0] == pytest.approx(0.0025 / np.ptp(bent["h"]), rel=1e-6)


def test_motion_delay_after_a_stop():
    t = np.repeat(np.arange(0, 3, 0.05), 3)
    y = np.tile([0.01, 0.05, 0.10], 60)
    v = np.where(t < 1.6, 0.01, 1e-5)               # moving until 1.6 s
    strip = pd.DataFrame({"t": t, "y": y, "v": v})
    assert C.motion_delay(strip, 1.0, 2.5, 0.02) == pytest.approx(0.6, abs=1e-9)
    assert C.motion_delay(strip, 0.2, 1.2, 0.02) == pytest.approx(1.0)   # never at rest
    assert math.isnan(C.motion_delay(strip, 5.0, 6.0, 0.02))


def test_stops_per_grain():
    s = pd.DataFrame({"clogs_all": [2, 3], "grains_out": [100, 150]})
    assert C.stops_per_grain(s)[0] == pytest.approx(2.0)


# -- the rows in the table -------------------------------------------------------------

NEW_ROWS = {   # key: (provenance under the built-in set, figure)
    "arch_two_D11": ("input", "Fig. 10"), "arch_gt5": ("input", "Fig. 10"),
    "four_1hard_0.1": ("input", "Fig. 11"), "four_2hard_0.1": ("input", "Fig. 11"),
    "four_1hard_0.05": ("input", "Fig. 11"), "lateral": ("input", "Fig. 11"),
    "shell": ("input", "Fig. 11b"), "wh_pure": ("input", "Fig. 5a"),
    "wh_5": ("prediction", "Fig. 5a"), "wh_10": ("input", "Fig. 5a"),
    "approach": ("input", "Fig. 5a"), "small_D": ("prediction", "Fig. 5b"),
    "crowd_hi": ("input", "Fig. 6"), "crowd_lo": ("input", "Fig. 6"),
    "dur_hard": ("input", "Fig. 8"), "dur_layer": ("prediction", "Fig. 8a"),
    "delay": ("input", "Fig. 7"), "rho3": ("prediction", "Sec. 2"),
    "hm_curve": ("prediction", "Fig. 13"), "dem_xD": ("prediction", "Fig. 18"),
    "dem_xmu": ("prediction", "Fig. 18"), "dem_two_hh": ("prediction", "Fig. 18"),
    "dem_mu_best": ("prediction", "Fig. 18"), "regime_11_12": ("prediction", "Sec. 5.1"),
    "dem_four": ("prediction", "Fig. 10"), "dem_lateral": ("prediction", "Fig. 11"),
    "overlap_where": ("prediction", "Sec. 5.1"), "indent": ("prediction", "Sec. 2"),
    "p40_dem": ("prediction", "Sec. 4.1"), "mu_force": ("prediction", "Fig. 16"),
    "dem_delay": ("prediction", "Fig. 7"),
}


@pytest.fixture(scope="module")
def table(paper_data):
    from paper.data import Settings, produce
    t = produce(paper_data, Settings(seeds=2), progress=False)
    return t, C.claims_table(t)


def test_every_new_row_is_there_with_its_provenance(table):
    _, c = table
    c = c.set_index("key")
    for key, (kind, fig) in NEW_ROWS.items():
        assert key in c.index, key
        assert c.loc[key, "kind"] == kind, key
        assert c.loc[key, "figure"] == fig, key
        assert c.loc[key, "verdict"] == verdict(c.loc[key, "ours"], c.loc[key, "se"],
                                                (c.loc[key, "band_lo"], c.loc[key, "band_hi"]))
    # the inputs say which parameters; the model-law pressure is not evidence
    assert "arch.size_weights" in c.loc["arch_four", "basis"]
    assert c.loc["p40_fit", "verdict"] == "no data"
    assert "fitted parameter set" in c.loc["p40_fit", "source"]


def test_corrected_rows_test_what_the_paper_says(table):
    t, c = table
    c = c.set_index("key")
    # avalanche sizes of Fig. 4a: the 5 % mixture
    av = t["avalanches"]
    a = av[np.isclose(av["D"], 0.012) & np.isclose(av["x_hf"], 0.05)]
    assert c.loc["avalanche_12", "ours"] == pytest.approx(
        np.mean([g["size"].mean() for _, g in a.groupby("run")]))
    assert c.loc["avalanche_12", "where"].startswith("5 %")
    # the 40 cm pressure from the DEM's pure columns, not the model law
    from paper.figures_dem import column_means
    cm = column_means(t["dem_columns"])
    pc = cm[np.isclose(cm["x_hf"], 0)]
    assert c.loc["p40_dem", "ours"] == pytest.approx(
        C.column_pressure(pc, 0.40, 0.00612)[0] / 1e3)
    # the mu effect at the paper's values
    assert "mu 0.3 over mu 0.05" in c.loc["mu_force", "claim"]
    assert not c["claim"].str.contains("0.6").any()
    # indentation: between the column's screening and hydrostatic at 80 cm, in mm
    assert c.loc["indent", "unit"] == "mm" and 0.1 < c.loc["indent", "ours"] < 3


def test_headline_counts_per_provenance_predictions_first(table):
    _, c = table
    h = C.headline_counts(c)
    assert list(h.index) == ["prediction", "calibrated", "input"]
    assert h["rows"].sum() == len(c)
    line = C.headline(c, "x")
    assert line.startswith("x: predictions: ")
    n = int((c.kind == "prediction").sum())
    assert f"(of {n})" in line.split(";")[0]


@pytest.mark.parametrize("figures", [
    # the report's figures drawn as well: 15-20 s more on 2 cores
    pytest.param(True, marks=pytest.mark.slow),
    False,     # the figures are checked on the session's paper_run
])
def test_report_with_a_params_set_has_both_columns(tmp_path, paper_data, monkeypatch,
                                                   figures):
    """--params: the fitted set's values and the built-in set's side by side; the
    headline for both (the built-in set's tables at 2 seeds are the session's,
    paper_data, in DIR/data/builtin/ where the report keeps them)."""
    import shutil

    import paper.report
    from paper.data import Settings
    from paper.report import headline_lines, make_report
    shutil.copytree(paper_data / "data", tmp_path / "out" / "data" / "builtin" / "data")
    if not figures:
        monkeypatch.setattr(paper.report, "FIGURES", {})
    f = tmp_path / "p.toml"
    f.write_text('[flow]\nbeverloo_c = 3.0\n[meta]\nfitted = ["flow.beverloo_c"]\n'
                 'records = ["elsewhere/run1"]\n')
    s = Settings(seeds=2, params_file=str(f))
    path = make_report(tmp_path / "out", s, progress=False)
    claims = pd.read_csv(path.parent / "claims.csv")
    assert {"builtin_ours", "builtin_kind", "builtin_verdict"} <= set(claims.columns)
    row = claims.set_index("key").loc["bev_c10"]
    assert row.kind == "calibrated" and row.builtin_kind == "input"
    assert row.ours < row.builtin_ours            # C = 3.0 against the built-in 3.5
    text = path.read_text()
    assert "built-in: ours ± se" in text
    lines = headline_lines(claims, s)
    assert lines[0].startswith("--params p.toml: predictions:")
    assert lines[1].startswith("built-in parameters: predictions:")
