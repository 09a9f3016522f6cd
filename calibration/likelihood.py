"""The likelihood pieces the fits share: the binomial log-likelihood, a minimiser with
its Hessian covariance, and the logistic model of arch sites (Newton). Pure functions
of arrays, no records and no parameter sets: the fits (:mod:`calibration.fits`) and the
campaign's scripts (``calibration/data/dem_campaign/term_tests.py``) build on them."""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import optimize

__all__ = ["binom_ll", "mle", "hessian_cov", "logit_offset", "site_logistic"]


def binom_ll(k, m, p) -> float:
    """The binomial log-likelihood [-] of ``k`` successes in ``m`` trials each with
    probability ``p`` (arrays, summed; without the binomial coefficients, which no
    parameter moves), p clipped off 0 and 1."""
    p = np.clip(p, 1e-300, 1 - 1e-12)
    return float(np.sum(k * np.log(p) + (m - k) * np.log1p(-p)))


def mle(nll, x0):
    """Minimise ``nll`` (a negative log-likelihood of a parameter vector) from ``x0``:
    Nelder-Mead, then BFGS from its end, the better kept. Returns (x, the covariance
    from the numerical Hessian at x or None, nll at x)."""
    best = None
    for method in ("Nelder-Mead", "BFGS"):
        with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore"):
            # BFGS's line search may step where the likelihood overflows; it backs off
            warnings.simplefilter("ignore", RuntimeWarning)
            r = optimize.minimize(nll, x0 if best is None else best.x, method=method,
                                  options={"maxiter": 20000, "xatol": 1e-9, "fatol": 1e-10}
                                  if method == "Nelder-Mead" else {"maxiter": 2000})
        if best is None or r.fun <= best.fun:
            best = r
    x = best.x
    return x, hessian_cov(nll, x), float(best.fun)


def hessian_cov(nll, x, fixed: int | None = None):
    """The covariance of the maximum-likelihood estimate ``x`` from the numerical
    Hessian of ``nll`` (None where it is not positive definite); with ``fixed`` (an
    index) that parameter is held at its value and its row and column are nan: the
    covariance of the others where that one ran to its bound (a flat direction)."""
    from statsmodels.tools.numdiff import approx_hess3
    keep = [i for i in range(x.size) if i != fixed]

    def sub(y):
        z = x.copy()
        z[keep] = y
        return nll(z)
    try:
        c = np.linalg.inv(approx_hess3(x[keep], sub))
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(c)) or np.any(np.diag(c) <= 0):
        return None
    cov = np.full((x.size, x.size), np.nan)
    cov[np.ix_(keep, keep)] = c
    return cov


def logit_offset(x: np.ndarray) -> np.ndarray:
    """logit x of hard shares [-] clipped to (0, 1): a share of 0 or 1 leaves the
    site's species to the ratio alone."""
    x = np.clip(np.asarray(x, float), 1e-3, 1 - 1e-3)
    return np.log(x / (1 - x))


def site_logistic(h, n, off, z=None):
    """Maximum likelihood of sites each hard with q = sigmoid(a + b z + off): ``h`` hard
    of ``n`` sites per clog (Newton; b only with covariate ``z``, one column or several:
    then b is a vector). Returns (theta,
    cov, log-likelihood) or None when the sites are all soft or all hard."""
    h, n = np.asarray(h, float), np.asarray(n, float)
    if h.sum() <= 0 or h.sum() >= n.sum():
        return None
    M = np.ones((h.size, 1)) if z is None else np.column_stack([np.ones(h.size), z])
    th = np.zeros(M.shape[1])
    th[0] = math.log(h.sum() / (n.sum() - h.sum())) - float(np.average(off, weights=n))
    for _ in range(100):
        q = 1 / (1 + np.exp(-(M @ th + off)))
        info = M.T @ (M * (n * q * (1 - q))[:, None])
        step = np.linalg.solve(info, M.T @ (h - n * q))
        th = th + step
        if np.max(np.abs(step)) < 1e-12:
            break
    q = np.clip(1 / (1 + np.exp(-(M @ th + off))), 1e-300, 1 - 1e-16)
    info = M.T @ (M * (n * q * (1 - q))[:, None])
    ll = float(np.sum(h * np.log(q) + (n - h) * np.log1p(-q)))
    return th, np.linalg.inv(info), ll
