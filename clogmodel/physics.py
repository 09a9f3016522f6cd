"""The constitutive laws of the reduced model, as plain vectorised functions.

Each takes the Scene and the relevant parameter section and returns SI values; the
model tabulates them over the fill so that the kernel never evaluates them.
"""
from __future__ import annotations

import math

import numpy as np
from numba import vectorize

from .params import ArchParams, BlockingParams, FlowParams, PressureParams
from .scene import Scene

__all__ = ["fill_height", "orifice_pressure", "beverloo_c", "flow_rate",
           "mean_passing_time", "p_soft", "p_hard", "eq1_hard_fraction", "eq2_ratio",
           "arch_size_weights", "reservoir_size", "screening_length"]


def fill_height(scene: Scene, grains_left) -> np.ndarray:
    """Fill height [m] of ``grains_left`` grains spread over the silo width."""
    return np.asarray(grains_left, float) * scene.height_per_grain


def screening_length(scene: Scene, pp: PressureParams) -> float:
    """Janssen screening length L [m] of the mixture."""
    x = scene.x_hf
    return 1.0 / ((1.0 - x) / pp.screening_length_soft + x / pp.screening_length_hard)


def orifice_pressure(scene: Scene, pp: PressureParams, h) -> np.ndarray:
    """Pressure at the orifice [Pa] under a fill of height h [m]:
    0, hydrostatic rho0*phi*g*h, or Janssen rho0*phi*g*L*(1 - exp(-h/L))."""
    h = np.asarray(h, float)
    rho_g = scene.areal_density / scene.silo.gap * scene.silo.gravity  # rho0*phi*g [Pa/m]
    if pp.model == "none":
        return np.zeros_like(h)
    if pp.model == "hydrostatic":
        return rho_g * h
    L = screening_length(scene, pp)
    return rho_g * L * -np.expm1(-h / L)


def beverloo_c(scene: Scene, fp: FlowParams, pressure) -> np.ndarray:
    """Beverloo constant C [-] at orifice pressure P [Pa]; the soft-grain gain with
    pressure is suppressed by hard grains."""
    P = np.asarray(pressure, float)
    gain = fp.softness_gain * math.exp(-scene.x_hf / fp.hard_suppression)
    return fp.beverloo_c * (1.0 + gain * P / fp.softness_pressure)


def flow_rate(scene: Scene, fp: FlowParams, pressure) -> np.ndarray:
    """2D Beverloo mass flow rate W = C rho0 phi gap sqrt(g) (D - k d)^1.5 [kg/s];
    zero when D <= k d."""
    s = scene.silo
    open_w = max(s.orifice - fp.beverloo_k * scene.diameter, 0.0)
    return (beverloo_c(scene, fp, pressure) * scene.areal_density * math.sqrt(s.gravity)
            * open_w ** 1.5)


def mean_passing_time(scene: Scene, fp: FlowParams, pressure) -> np.ndarray:
    """Mean time between two grains leaving [s]: grain mass / W (inf without flow)."""
    w = flow_rate(scene, fp, pressure)
    with np.errstate(divide="ignore"):
        return np.where(w > 0, scene.grain_mass / np.where(w > 0, w, 1.0), np.inf)


def _orifice_factor(scene: Scene, bp: BlockingParams) -> float:
    return math.exp(-(scene.silo.orifice - bp.reference_orifice) / bp.orifice_length)


def p_soft(scene: Scene, bp: BlockingParams, pressure) -> np.ndarray:
    """Probability that a soft grain completes a blocking arch [-], in [0, 1]:
    p_hyd_ref * exp(-(D - D_ref)/orifice_length) / (1 + (P/P_c)^n). Under no
    pressure the soft grain behaves like a slippery hard one; pressure lets it squeeze
    through."""
    P = np.asarray(pressure, float)
    f = bp.p_hyd_ref * _orifice_factor(scene, bp)
    if bp.pressure_dependence:
        with np.errstate(over="ignore"):
            return np.minimum(f / (1.0 + (P / bp.pressure_scale) ** bp.pressure_exponent), 1.0)
    return np.full_like(P, min(f, 1.0))


def p_hard(scene: Scene, bp: BlockingParams) -> float:
    """Probability that a hard grain completes a blocking arch [-] (no pressure law)."""
    return min(bp.p_hf_ref * _orifice_factor(scene, bp), 1.0)


def eq1_hard_fraction(x_hf, p_hf, p_hyd):
    """Eq. 1: share of hard grains among arch-completing grains,
    X = x p_hf / (x p_hf + (1 - x) p_hyd)."""
    x = np.asarray(x_hf, float)
    num = x * p_hf
    den = num + (1 - x) * np.asarray(p_hyd, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), x)


@vectorize(["float64(float64, float64)"], cache=True)
def eq2_ratio(X_hf, x_hf):
    """Eq. 2: p_hf/p_hyd = X (1 - x) / (x (1 - X)); nan where undefined (x outside
    (0, 1), X = 1, or nan). A ufunc: scalars or arrays, also inside jitted code."""
    if 0.0 < x_hf < 1.0 and X_hf < 1.0:
        return X_hf * (1.0 - x_hf) / (x_hf * (1.0 - X_hf))
    return math.nan


def arch_size_weights(scene: Scene, ap: ArchParams) -> np.ndarray:
    """Probabilities of arch sizes 2..6 at rho = D/d (linear between the nodes)."""
    rho = scene.silo.orifice / scene.diameter
    nodes = np.asarray(ap.size_nodes)
    w = np.asarray(ap.size_weights, float)
    w = w / w.sum(axis=1, keepdims=True)
    out = np.array([np.interp(rho, nodes, w[:, j]) for j in range(5)])
    return out / out.sum()


def reservoir_size(scene: Scene, radius: float) -> int:
    """Grains within a half circle of ``radius`` [m] above the orifice, at the
    packing of the fill (at least 1)."""
    per_area = scene.areal_density / scene.grain_mass  # grains per m^2 of face
    return max(1, int(round(per_area * 0.5 * math.pi * radius ** 2)))
