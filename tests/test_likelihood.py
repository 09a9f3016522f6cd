"""calibration.likelihood, the fits' shared pieces, against slow, obvious code and
analytic truths (seeded data)."""
import math

import numpy as np
import pytest
from scipy import optimize, special, stats

from calibration.likelihood import binom_ll, logit_offset, mle, site_logistic


def test_binom_ll_is_the_binomial_log_pmf_less_its_coefficients():
    rng = np.random.default_rng(7)
    m = rng.integers(1, 40, 50)
    p = rng.uniform(0.01, 0.99, 50)
    k = rng.binomial(m, p)
    naive = sum(stats.binom.logpmf(ki, mi, pi) - math.log(special.comb(mi, ki))
                for ki, mi, pi in zip(k, m, p))
    assert binom_ll(k, m, p) == pytest.approx(naive, rel=1e-12)
    # p at 0 or 1 with no contrary trial is certain, not a nan
    assert binom_ll(np.array([0, 3]), np.array([2, 3]), np.array([0.0, 1.0])) == \
        pytest.approx(0.0, abs=1e-10)


def test_mle_finds_a_gaussian_s_mean_and_covariance():
    """nll = (x - mu)' A (x - mu) / 2: the optimum is mu, its covariance A^-1."""
    mu = np.array([0.3, -1.2, 2.0])
    A = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, -0.5], [0.0, -0.5, 2.0]])
    x, cov, f = mle(lambda z: 0.5 * (z - mu) @ A @ (z - mu), np.zeros(3))
    assert np.allclose(x, mu, atol=1e-5)
    assert np.allclose(cov, np.linalg.inv(A), rtol=1e-4)
    assert f == pytest.approx(0.0, abs=1e-9)


def test_logit_offset_clips_shares_of_zero_and_one():
    got = logit_offset(np.array([0.0, 0.5, 0.2, 1.0]))
    assert got[1] == 0.0 and got[2] == pytest.approx(math.log(0.25))
    assert np.all(np.isfinite(got)) and got[0] == pytest.approx(-got[3])


def _naive_site_nll(th, h, n, off, z):
    q = special.expit(th[0] + z @ th[1:] + off)
    return -float(np.sum(h * np.log(q) + (n - h) * np.log1p(-q)))


def test_site_logistic_agrees_with_a_general_minimiser():
    """Sites hard with q = sigmoid(a + b z + off), drawn with known a and b: Newton's
    optimum, its log-likelihood and its covariance against scipy's minimiser on the
    same likelihood and the inverse of its numerical Hessian."""
    rng = np.random.default_rng(11)
    N = 400
    n = rng.integers(1, 6, N).astype(float)
    x = rng.uniform(0.05, 0.4, N)
    z = rng.normal(0.0, 1.0, (N, 2))
    off = logit_offset(x)
    truth = np.array([0.4, 0.6, -0.3])
    h = rng.binomial(n.astype(int), special.expit(truth[0] + z @ truth[1:] + off))
    th, cov, ll = site_logistic(h, n, off, z)
    ref = optimize.minimize(_naive_site_nll, np.zeros(3), args=(h, n, off, z),
                            method="BFGS", options={"gtol": 1e-10})
    assert np.allclose(th, ref.x, atol=1e-5)
    assert ll == pytest.approx(-ref.fun, rel=1e-10)
    from statsmodels.tools.numdiff import approx_hess3
    hess = approx_hess3(th, lambda t: _naive_site_nll(t, h, n, off, z))
    assert np.allclose(cov, np.linalg.inv(hess), rtol=1e-3)
    # the truth within 3 standard errors of each estimate
    assert np.all(np.abs(th - truth) < 3 * np.sqrt(np.diag(cov)))


def test_site_logistic_without_covariates_and_without_contrast():
    n = np.array([3.0, 4.0, 2.0])
    off = np.zeros(3)
    th, cov, _ = site_logistic(np.array([1.0, 2.0, 1.0]), n, off)
    assert th.shape == (1,) and th[0] == pytest.approx(math.log(4 / 5))
    assert site_logistic(np.zeros(3), n, off) is None          # all soft
    assert site_logistic(n, n, off) is None                    # all hard
