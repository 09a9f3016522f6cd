"""Kaplan-Meier survival of stop durations with censoring (clogmodel.analysis), checked
against the obvious: without censoring it is the empirical survival function, and a
small censored sample computed by hand."""
import numpy as np
import pytest

from clogmodel import analysis


def test_without_censoring_it_is_the_empirical_survival():
    d = np.random.default_rng(3).exponential(2.0, 200)
    km = analysis.kaplan_meier(d, np.ones_like(d, bool))
    emp = analysis.survival(d)
    assert np.allclose(km["tau"], emp["tau"]) and np.allclose(km["P"], emp["P"])


def test_a_censored_sample_by_hand():
    d = [1.0, 2.0, 2.0, 3.0, 4.0, 5.0]
    e = [True, True, False, True, False, True]
    km = analysis.kaplan_meier(d, e)
    # at risk 6, 5, 3, 1; one end each: 5/6, 5/6 * 4/5, * 2/3, * 0
    assert km["tau"].tolist() == [1.0, 2.0, 3.0, 5.0]
    assert np.allclose(km["P"], [5 / 6, 2 / 3, 4 / 9, 0.0])
    assert analysis.km_median(d, e) == 3.0
    assert np.isnan(analysis.km_median([1.0, 8.0, 8.0], [True, False, False]))   # never below 1/2
    with pytest.raises(ValueError, match="shape"):
        analysis.kaplan_meier([1.0], [True, False])


def test_exponential_median_with_censoring_at_a_flush():
    """Censoring at a flush wait (8 s, as the DEM's protocol) leaves the median of an
    exponential law of mean 3 s (ln 2 * 3 = 2.08 s) unbiased within its noise."""
    rng = np.random.default_rng(7)
    d = rng.exponential(3.0, 4000)
    e = d < 8.0
    m = analysis.km_median(np.minimum(d, 8.0), e)
    assert abs(m - 3.0 * np.log(2)) < 0.15          # se of the median ~ 0.05 s here
