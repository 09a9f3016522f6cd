"""The paper's laws as pure functions of numbers: each has its one home here, and the
reduced model, calibration and the paper import them. Imports nothing of ours.

SI units: lengths [m], pressures [Pa], areal densities [kg/m^2], gravity [m/s^2],
mass flow rates [kg/s]. Every function takes scalars or numpy arrays.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["beverloo_rate", "janssen_pressure", "mixture_screening_length", "saturated_friction",
           "opening_factor", "emptying_factor", "half_disc_fraction", "weighted_share", "stretched_orifice_length", "eq1_hard_fraction", "eq2_ratio",
           "eq2_ratio_scalar", "friction_factor", "soft_pressure_factor", "width_screening",
           "width_flow_factor"]


def beverloo_rate(C, areal_density, gravity, orifice, k_d):
    """2D Beverloo mass flow rate W = C rho0 phi gap sqrt(g) (D - k d)^{3/2} [kg/s].

    C: Beverloo constant [-]; areal_density: rho0 phi gap [kg/m^2]; gravity [m/s^2];
    orifice: D [m]; k_d: the empty annulus k d [m]. Zero where D <= k d."""
    open_w = np.maximum(np.asarray(orifice, float) - k_d, 0.0)
    return C * areal_density * np.sqrt(gravity) * open_w ** 1.5


def janssen_pressure(rho_g, L, h):
    """Janssen pressure at the bottom of a column of height h [m]:
    P = rho0 phi g L (1 - exp(-h/L)) [Pa], with rho_g = rho0 phi g [Pa/m] and
    the screening length L [m] (P -> rho_g h for L -> inf)."""
    return rho_g * L * -np.expm1(-np.asarray(h, float) / L)


def mixture_screening_length(x_hf, L_soft, L_hard):
    """Screening length of a mixture with hard fraction x_hf [-]:
    1/L = (1 - x)/L_soft + x/L_hard [m]."""
    return 1.0 / ((1.0 - x_hf) / L_soft + x_hf / L_hard)


def width_screening(L, width, reference_width):
    """Janssen's width: a screening length L [m] that holds in a cell of width
    ``reference_width`` [m], in a cell of ``width`` [m], L (width / reference_width)
    (the walls that carry the weight farther apart); L itself for reference_width =
    inf (the law off)."""
    return L if math.isinf(reference_width) else L * (width / reference_width)


def width_flow_factor(gain, width, reference_width):
    """Beverloo's wall term in a finite cell, 1 + b (W_ref / W - 1) [-]: b = ``gain``
    [-], W = ``width`` [m], W_ref = ``reference_width`` [m] where the factor is 1;
    exactly 1 when b = 0 (the law off)."""
    return 1.0 + gain * (reference_width / width - 1.0) if gain else 1.0


def saturated_friction(mu, mu_sat):
    """The friction coefficient an arch feels, mu_eff = mu* (1 - exp(-mu/mu*)) [-]:
    mu for mu << mu*, at most mu* (its contacts stop sliding); mu itself for mu* = inf."""
    if math.isinf(mu_sat):
        return np.asarray(mu, float) if np.ndim(mu) else float(mu)
    return mu_sat * -np.expm1(-np.asarray(mu, float) / mu_sat)


def stretched_orifice_length(length, beta, x_mu_eff):
    """The e-folding orifice length of blocking in a frictional mixture,
    length (1 + beta x_hf mu_eff) [m]: length [m] the pure fill's, beta [-], x_mu_eff
    the hard fraction times the effective soft-hard friction [-]."""
    return length * (1.0 + beta * np.asarray(x_mu_eff, float)) if beta else length


def friction_factor(gain, x, mu_eff):
    """The soft-hard friction's steadying of arches, exp(gain x mu_eff) [-]: gain [-],
    x the hard fraction it acts on [-] (the fill's x_hf, or the hard share of the grains
    near the orifice), mu_eff the effective soft-hard friction [-]; exactly 1 when
    gain = 0 (the ingredient off)."""
    if not gain:
        return np.ones(np.shape(x)) if np.ndim(x) else 1.0
    if np.ndim(x) == 0 and np.ndim(mu_eff) == 0:
        # math.exp for a scalar: np.exp may differ from it in the last bit, and the
        # model's bits must not depend on which
        return math.exp(gain * float(x) * float(mu_eff))
    return np.exp(gain * np.asarray(x, float) * mu_eff)


def soft_pressure_factor(P, pc, n):
    """The factor by which the orifice pressure P [Pa] lowers a soft grain's share in an
    arch, 1 + (P/P_c)^n [-] (P_c [Pa], n [-]): pressure lets soft grains squeeze
    through."""
    return 1.0 + (np.asarray(P, float) / pc) ** n


def opening_factor(n, boost, n0):
    """Passing-time factor of the n-th grain out after the orifice opens,
    1 / (1 + boost exp(-n/n0)) [-]: a packing at rest leaves faster than it flows, the
    boost [-] decaying over n0 grains [-]."""
    return 1.0 / (1.0 + boost * np.exp(-np.asarray(n, float) / n0))


def restart_factor(n, gain, grains):
    """Blocking factor of the grain arriving when n grains [-] have left since the flow
    restarted after a stop, 1 + gain exp(-n/grains) [-]: a bed that has just started
    to move again clogs more readily than a flowing one, the excess gain [-] decaying
    over ``grains`` [-] grains."""
    return 1.0 + gain * np.exp(-np.asarray(n, float) / grains)


def emptying_factor(h, boost, height, exponent=math.inf):
    """Passing-time factor at fill height h [m] as the silo empties,
    1 + boost (1 + h/(exponent height))^(-exponent) [-], and 1 + boost exp(-h/height)
    for exponent = inf (its limit, the default): the last grains do not fall through a
    bed but run down the slopes of the heap left on the floor, slower the thinner it is
    (boost [-], the factor's rise at an empty bed; height [m], the fill height over
    which it first falls by e; exponent [-], the power with which its excess falls far
    above, a slower tail than the exponential's)."""
    x = np.asarray(h, float) / height
    if math.isinf(exponent):
        return 1.0 + boost * np.exp(-x)
    return 1.0 + boost * (1.0 + x / exponent) ** -exponent


def half_disc_fraction(h, radius):
    """The share [-] of a half disc of radius R [m] standing on the floor (centred on
    the orifice) that lies below the height h [m]: (h sqrt(R^2 - h^2) + R^2 asin(h/R))
    / (pi R^2 / 2) for 0 <= h <= R, 0 below the floor, 1 above R. A bed thinner than
    the half circle of the grains counted near the orifice fills only that share."""
    y = np.clip(np.asarray(h, float) / radius, 0.0, 1.0)
    return (y * np.sqrt(1.0 - y * y) + np.arcsin(y)) / (0.5 * math.pi)


def weighted_share(x_fill, x_local, w):
    """The hard share [-] the soft-hard friction acts on, x_fill + w (x_local - x_fill):
    the fill's x_hf at w = 0, the local share near the orifice at w = 1 (returned as
    it is, bit for bit), between them for 0 < w < 1."""
    if w == 1.0:
        return x_local
    return np.asarray(x_fill, float) + w * (np.asarray(x_local, float) - x_fill)


def eq1_hard_fraction(x_hf, p_hf, p_hyd):
    """Eq. 1: share of hard grains among arch-completing grains,
    X = x p_hf / (x p_hf + (1 - x) p_hyd) [-] (x where the denominator vanishes)."""
    x = np.asarray(x_hf, float)
    num = x * p_hf
    den = num + (1 - x) * np.asarray(p_hyd, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), x)


@njit(cache=True, nogil=True)
def eq2_ratio_scalar(X_hf, x_hf):
    """Eq. 2: p_hf/p_hyd = X (1 - x) / (x (1 - X)) [-]; nan where undefined (x outside
    (0, 1), X = 1, or nan). Floats; callable inside jitted code (the law's one home)."""
    if 0.0 < x_hf < 1.0 and X_hf < 1.0:
        return X_hf * (1.0 - x_hf) / (x_hf * (1.0 - X_hf))
    return math.nan


@njit(cache=True, nogil=True)
def _eq2_ratio_flat(X, x, out):
    for i in range(X.size):
        out[i] = eq2_ratio_scalar(X[i], x[i])


def eq2_ratio(X_hf, x_hf):
    """Eq. 2 on scalars or arrays (broadcast): :func:`eq2_ratio_scalar` elementwise [-].

    A plain function rather than a numba ufunc: an eagerly built ufunc cost 0.1 s of
    every ``import clogmodel``; this loads its cached kernel on first use."""
    X, x = np.broadcast_arrays(np.asarray(X_hf, float), np.asarray(x_hf, float))
    out = np.empty(X.shape)
    _eq2_ratio_flat(np.ascontiguousarray(X).ravel(), np.ascontiguousarray(x).ravel(),
                    out.reshape(-1))
    return out[()] if out.ndim == 0 else out
