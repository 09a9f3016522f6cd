"""Fits that hold on thin or DEM-like data: intervals of positive constants never
cross zero, Eq. 2 pools per composition, the Beverloo fit is not starved by short
records, what was not estimated is not written as an estimate, and the release law
is not fitted to DEM clogs (which never dissolve by themselves)."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from clogmodel import Scene, Silo, default_params, load_record, simulate
from clogmodel.cli import main
from calibration.fits import MIN_CHUNK, calibrate, fit_beverloo, fit_eq2, fit_pressure, \
    fit_release

BASE = default_params()
ROOT = Path(__file__).parents[1]


def test_short_records_give_beverloo_points_and_positive_intervals():
    """600-grain records (the size of the shipped DEM data) with about 500 clean
    intervals each: the old fixed 500-interval chunks (at least 250) gave one point a
    record; adaptive chunks give several, and C's interval stays above zero."""
    recs = [simulate(Scene(grains=600, silo=Silo(orifice=D)), BASE, seed=s)
            for s, D in enumerate((0.011, 0.012, 0.013))]
    f = fit_beverloo(recs, BASE)
    pts = f.data["points"]
    assert len(pts) >= 3 * 5 and (pts["grains"] >= MIN_CHUNK).all()
    for key in ("beverloo_c", "beverloo_k"):
        e = f[key]
        assert 0 < e.ci[0] < e.value < e.ci[1], (key, e)
    assert f["beverloo_c"].covers(BASE.flow.beverloo_c)


def test_starved_fit_interval_never_crosses_zero():
    """Two tiny records at two orifices: few points, a poor fit; the log-scale
    interval of C and k is wide but positive (a linear one crossed zero)."""
    recs = [simulate(Scene(grains=150, silo=Silo(orifice=D)), BASE, seed=7)
            for D in (0.011, 0.013)]
    f = fit_beverloo(recs, BASE)
    for key, e in f.estimates.items():
        if math.isfinite(e.ci[0]):
            assert e.ci[0] > 0, (key, e)


def test_eq2_pools_per_composition_and_skips_pure():
    """Records at x_hf = 0, 0.05 and 0.1: the pure one is skipped (said), each mixture
    gives its ratio and the combined ratio is finite and between them."""
    recs = [simulate(Scene(x_hf=x), BASE, seed=s) for s, x in
            enumerate((0.0, 0.05, 0.05, 0.1, 0.1))]
    f = fit_eq2(recs)
    assert "1 record(s) at x_hf = 0 or 1 skipped" in f.note
    r05, r10, r = f["ratio_x=0.05"], f["ratio_x=0.1"], f["ratio"]
    assert all(math.isfinite(e.value) and e.ci[0] > 0 for e in (r05, r10, r))
    assert min(r05.value, r10.value) <= r.value <= max(r05.value, r10.value)
    assert r.ci[1] - r.ci[0] < min(r05.ci[1] - r05.ci[0], r10.ci[1] - r10.ci[0])
    assert "heterogeneity" in f.data


def test_screening_length_hard_written_only_when_estimated(tmp_path):
    """One mixture: screening_length_hard cannot be told from the soft length; the
    written file leaves it out with the reason (the built-in value applies), and
    [meta].not_estimated names it. Two mixtures: it is estimated and written."""
    d = tmp_path / "r"
    simulate(Scene(grains=3000), BASE, seed=1).save(d)
    out = tmp_path / "one" / "p.toml"
    assert main(["calibrate", str(d), "--out", str(out), "--no-plot"]) == 0
    text = out.read_text()
    t = tomllib.loads(text)
    assert "screening_length_hard" not in t["pressure"]
    assert "pressure.screening_length_hard" in t["meta"]["not_estimated"]
    assert "# screening_length_hard: not estimated" in text
    for key in ("commit", "created", "records"):
        assert t["meta"][key], key
    recs = [simulate(Scene(x_hf=x, grains=3000), BASE, seed=1) for x in (0.0, 0.1, 0.3)]
    f = fit_pressure(recs, BASE)
    assert ("pressure", "screening_length_hard") in f.params and not f.kept


def test_single_mixture_lengths_on_log_scale():
    recs = [simulate(Scene(x_hf=0.0, grains=2000), BASE, seed=s) for s in (1, 2)]
    e = fit_pressure(recs, BASE)["screening_length_soft"]
    assert e.ci[0] > 0 and e.ci[0] <= e.value <= e.ci[1]


def test_release_refuses_dem_records():
    """The shipped DEM record: its clogs never dissolve (Hertz-Mindlin has no
    viscoelastic relaxation); fit_release says so and fits nothing."""
    rec = load_record(ROOT / "dem_reference" / "data" / "ref3000")
    f = fit_release([rec], BASE)
    assert "viscoelastic relaxation" in f.note and "DEM" in f.note and "flush wait" in f.note
    assert not f.params and not f["scale"].identified
    from calibration.fits import RELEASE_KEYS
    assert set(f.kept) == {("release", k) for k in RELEASE_KEYS}
    mixed = fit_release([rec] + [simulate(Scene(), BASE, seed=s) for s in (1, 2)], BASE)
    assert "1 DEM record(s)" in mixed.note and mixed.params


def test_release_fits_the_relaxing_dem_with_a_flush_wait():
    """The relax study's records (relaxing hydrogel contacts, an 8 s flush wait): their
    clogs end by themselves, and fit_release fits them; the elastic ones beside them (the
    same fills, the same protocol) are left out, as is a record of the paper's protocol."""
    from calibration.fits.release import can_release
    d = ROOT / "dem_reference" / "data" / "relax_study" / "records"
    relax = [load_record(p) for p in sorted(d.glob("D11-x10-f[0-2]-relax-t2-p0.4"))]
    elastic = [load_record(p) for p in sorted(d.glob("D11-x10-f[0-2]-elastic"))]
    paper = load_record(ROOT / "dem_reference" / "data" / "ref3000")
    assert all(can_release(r) for r in relax)
    assert not any(can_release(r) for r in elastic + [paper])
    f = fit_release(relax + elastic, BASE)
    assert "3 DEM record(s)" in f.note                      # the elastic ones, left out
    assert f.n == sum(len(r.clogs) for r in relax)          # every relaxing clog is read
    n = sum(int((r.clogs["ended"] != "released").sum()) for r in relax)
    assert f["not_released_share"].value == n / f.n


def test_keys_that_hold_only_together_are_applied_together():
    """arch.size_nodes and arch.size_weights (one row per node) from one fit: a fit that
    adds a node changes both; applied one at a time each is refused against the other's
    old length, and the measured arch sizes were silently dropped."""
    from calibration.fits import FitResult
    from calibration.report import fitted_params
    fr = FitResult("arch_sizes")
    nodes = list(BASE.arch.size_nodes) + [2.9]
    nodes.sort()
    weights = [[0.0, 0.1, 0.8, 0.1, 0.0]] * len(nodes)
    fr.params[("arch", "size_nodes")] = nodes
    fr.params[("arch", "size_weights")] = weights
    p, changes = fitted_params({"arch_sizes": fr}, BASE)
    assert list(p.arch.size_nodes) == nodes and len(p.arch.size_weights) == len(nodes)
    assert set(changes["arch"]) == {"size_nodes", "size_weights"} and not fr.note
    # a bad value of one key still leaves the others applied, with a note
    fr2 = FitResult("mixed")
    fr2.params[("flow", "beverloo_c")] = 0.5
    fr2.params[("flow", "beverloo_k")] = -1.0
    p2, ch2 = fitted_params({"mixed": fr2}, BASE)
    assert p2.flow.beverloo_c == 0.5 and "beverloo_k" not in ch2["flow"]
    assert "beverloo_k" in fr2.note and "not applied" in fr2.note


def test_the_hessian_covariance_holds_a_flat_direction_at_its_bound():
    """calibration.likelihood.hessian_cov on Gaussian likelihoods: a correlated quadratic
    gives back its covariance; one with a flat direction (a parameter that ran to its
    bound, as the friction's stretch on the mixed local form) gives None, and with that
    parameter held gives the others' covariance exactly (its row nan)."""
    from calibration.likelihood import hessian_cov
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, -0.02], [0.0, -0.02, 0.25]])
    A = np.linalg.inv(cov)
    x = np.array([1.0, -2.0, 0.5])
    got = hessian_cov(lambda z: 0.5 * (z - x) @ A @ (z - x), x)
    assert np.allclose(got, cov, rtol=1e-5, atol=1e-9)

    def flat(z):            # z[1] does not enter: beta -> 0 of the stretch
        d = z[[0, 2]] - x[[0, 2]]
        return 0.5 * d @ np.linalg.inv(cov[np.ix_([0, 2], [0, 2])]) @ d
    assert hessian_cov(flat, x) is None
    held = hessian_cov(flat, x, fixed=1)
    assert np.allclose(held[np.ix_([0, 2], [0, 2])], cov[np.ix_([0, 2], [0, 2])], rtol=1e-5)
    assert np.isnan(held[1]).all() and np.isnan(held[:, 1]).all()
