"""The reduced model's laws on a Scene: each takes the Scene and the relevant parameter
section and returns SI values; the model tabulates them over the fill so that the
kernel never evaluates them. The laws themselves (Beverloo, Janssen, Eq. 1, Eq. 2)
have their one home in :mod:`clogmodel.laws`; this module applies them.
"""
from __future__ import annotations

import math

import numpy as np
from .laws import beverloo_rate, emptying_factor, eq1_hard_fraction, eq2_ratio, \
    friction_factor, janssen_pressure, mixture_screening_length, opening_factor, \
    restart_factor, saturated_friction, soft_pressure_factor, stretched_orifice_length, \
    weighted_share, width_flow_factor, width_screening
from .params import ArchParams, BlockingParams, FlowParams, PressureParams
from .scene import Scene

__all__ = ["fill_height", "orifice_pressure", "beverloo_c", "flow_rate", "mixture_friction",
           "mean_passing_time", "opening_factors", "restart_factors", "emptying_factors",
           "orifice_length", "p_soft", "p_hard",
           "eq1_hard_fraction", "eq2_ratio", "arch_size_weights", "site_ratio",
           "reservoir_size", "screening_length", "local_friction_factors",
           "site_pressure_factors"]


def fill_height(scene: Scene, grains_left) -> np.ndarray:
    """Fill height [m] of ``grains_left`` grains spread over the silo width."""
    return np.asarray(grains_left, float) * scene.height_per_grain


def screening_length(scene: Scene, pp: PressureParams) -> float:
    """Janssen screening length L [m] of the mixture, in the scene's cell width
    (pressure.reference_width: :func:`clogmodel.laws.width_screening`)."""
    return width_screening(mixture_screening_length(scene.x_hf, pp.screening_length_soft,
                                                    pp.screening_length_hard),
                           scene.silo.width, pp.reference_width)


def orifice_pressure(scene: Scene, pp: PressureParams, h) -> np.ndarray:
    """Pressure at the orifice [Pa] under a fill of height h [m]:
    0, hydrostatic rho0*phi*g*h, or Janssen rho0*phi*g*L*(1 - exp(-h/L))."""
    h = np.asarray(h, float)
    rho_g = scene.areal_density / scene.silo.gap * scene.silo.gravity  # rho0*phi*g [Pa/m]
    if pp.model == "none":
        return np.zeros_like(h)
    if pp.model == "hydrostatic":
        return rho_g * h
    return janssen_pressure(rho_g, screening_length(scene, pp), h)


def mixture_friction(scene: Scene, mu_sat: float = math.inf) -> float:
    """x_hf mu_eff [-]: the hard fraction times the soft-hard friction, the measure of
    how much the soft grains rub on hard ones (0 for a pure fill); mu_eff is mu_hyd-hf
    saturated at mu_sat (:func:`clogmodel.laws.saturated_friction`; inf: mu_hyd-hf)."""
    soft, hard = scene.soft, scene.hard
    if scene.x_hf <= 0:
        return 0.0
    return scene.x_hf * float(saturated_friction(scene.pair(soft.name, hard.name).friction,
                                                 mu_sat))


def _friction_factor(scene: Scene, gain: float, mu_sat: float = math.inf) -> float:
    """exp(gain x_hf mu_eff) [-]; exactly 1 when the ingredient is off (gain 0)."""
    return float(friction_factor(gain, mixture_friction(scene, mu_sat), 1.0))


LOCAL_CAP = 1e12   # the local factor's cap [-]: above it every grain blocks anyway


def local_friction_factors(scene: Scene, bp: BlockingParams, reservoir: int) -> np.ndarray:
    """Blocking factors [-] by the hard grains n = 0..R near the orifice (R =
    ``reservoir`` grains), of both species alike, the product of two ingredients:
    - the friction acting locally (blocking.friction_local): the friction's gain and
      its stretch of the orifice length at the hard share s = x_hf + w (n/R - x_hf)
      (w = blocking.local_weight; s = n/R at w = 1), exp(friction_gain mu_eff s)
      exp(-(D - D_ref)/l(s)), over the same at the fill's x_hf, which :func:`p_soft`
      and :func:`p_hard` already hold (l as :func:`orifice_length` at that share);
    - hard grains crowding the orifice (blocking.near_hard_gain g):
      exp(g (n/R - x_hf)), 1 at the fill's share.
    Empty when both are off (not local, or neither gain nor stretch, or no soft-hard
    pair in the fill; and g = 0), without a reservoir, or without hard grains."""
    mu_x = mixture_friction(scene, bp.friction_saturation)
    friction = bool(bp.friction_local and (bp.friction_gain or bp.orifice_length_friction)
                    and mu_x > 0)
    if not ((friction or bp.near_hard_gain) and reservoir > 0 and scene.x_hf > 0):
        return np.zeros(0)
    raw = np.arange(reservoir + 1, dtype=float) / reservoir
    # on the log scale (no inf * 0 at extreme gains), capped where it would overflow:
    # p times the cap is 1 or more, the grain blocks anyway
    log_f = np.zeros(reservoir + 1)
    if friction:
        mu_eff = mu_x / scene.x_hf
        share = weighted_share(scene.x_hf, raw, bp.local_weight)   # w = 1: its bits
        # the log of laws.friction_factor at the local share over the fill's
        log_f = bp.friction_gain * (share - scene.x_hf) * mu_eff
        if bp.orifice_length_friction:
            dD = scene.silo.orifice - bp.reference_orifice
            ln = stretched_orifice_length(bp.orifice_length, bp.orifice_length_friction,
                                          share * mu_eff)
            log_f = log_f - dD / ln + dD / orifice_length(scene, bp)
    if bp.near_hard_gain:
        log_f = log_f + bp.near_hard_gain * (raw - scene.x_hf)
    return np.exp(np.minimum(log_f, math.log(LOCAL_CAP)))


def beverloo_c(scene: Scene, fp: FlowParams, pressure) -> np.ndarray:
    """Beverloo constant C [-] at orifice pressure P [Pa]: C (1 + G e^{-x_hf/s} P/P_0)^a,
    the soft-grain gain with pressure suppressed by hard grains, and soft-hard friction
    slowing the mixture (C exp(-friction_slowdown x_hf mu_hyd-hf)), and the cell's
    width (C (1 + width_gain (reference_width / W - 1)), :func:`clogmodel.laws.
    width_flow_factor`; 1 when off)."""
    P = np.asarray(pressure, float)
    gain = fp.softness_gain * math.exp(-scene.x_hf / fp.hard_suppression)
    rise = 1.0 + gain * P / fp.softness_pressure
    c = fp.beverloo_c * (rise if fp.softness_exponent == 1.0 else rise ** fp.softness_exponent)
    if fp.width_gain:
        c = c * width_flow_factor(fp.width_gain, scene.silo.width, fp.reference_width)
    return c * _friction_factor(scene, -fp.friction_slowdown) if fp.friction_slowdown else c


def flow_rate(scene: Scene, fp: FlowParams, pressure) -> np.ndarray:
    """2D Beverloo mass flow rate W = C rho0 phi gap sqrt(g) (D - k d)^1.5 [kg/s];
    zero when D <= k d."""
    s = scene.silo
    return beverloo_rate(beverloo_c(scene, fp, pressure), scene.areal_density, s.gravity,
                         s.orifice, fp.beverloo_k * scene.diameter)


OPENING_CUTOFF = 1e-6   # the opening's boost is tabulated until it falls below this


def opening_factors(fp: FlowParams, n_grains: int) -> np.ndarray:
    """Passing-time factors [-] of the first grains out after the orifice opens,
    1 / (1 + opening_boost exp(-n/opening_grains)) for the n-th grain (n = 0, 1, ...),
    until the boost falls below OPENING_CUTOFF (at most n_grains); empty when off."""
    A, n0 = fp.opening_boost, fp.opening_grains
    if A <= OPENING_CUTOFF:
        return np.zeros(0)
    n = int(min(math.ceil(n0 * math.log(A / OPENING_CUTOFF)), n_grains))
    return opening_factor(np.arange(n), A, n0)


RESTART_CUTOFF = 1e-9   # the restart's excess is tabulated until it falls below this


def restart_factors(bp: BlockingParams, n_grains: int) -> np.ndarray:
    """Blocking factors [-] of the grains arriving when n = 0, 1, ... grains have left
    since the flow restarted after a stop, 1 + restart_gain exp(-n/restart_grains)
    (:func:`clogmodel.laws.restart_factor`), until the excess falls below RESTART_CUTOFF
    (at most n_grains + 1 entries); empty when off (restart_gain 0), so that the
    model's tables keep their bits."""
    r, n0 = bp.restart_gain, bp.restart_grains
    if r <= RESTART_CUTOFF:
        return np.zeros(0)
    n = int(min(math.ceil(n0 * math.log(r / RESTART_CUTOFF)), n_grains + 1))
    return restart_factor(np.arange(n), r, n0)


def emptying_factors(fp: FlowParams, h) -> np.ndarray | None:
    """Passing-time factors [-] at fill heights h [m] as the silo empties,
    1 + emptying_boost (1 + (h - emptying_end)/(a emptying_height))^(-a) above
    emptying_end, the height at which the discharge ends, a = emptying_exponent (the
    exponential at a = inf: :func:`clogmodel.laws.emptying_factor`), 1 +
    emptying_boost below it; None when off (emptying_boost 0), so that the model's
    tables keep their bits. The model takes it at each fill-table bin's height: one
    grain a bin up to 65536 grains (model.MAX_TABLE_BINS); above, a bin spans several
    grains and a slowdown over a few grains is resolved only as well as the bins are."""
    if not fp.emptying_boost:
        return None
    above = np.maximum(np.asarray(h, float) - fp.emptying_end, 0.0)
    return emptying_factor(above, fp.emptying_boost, fp.emptying_height,
                           fp.emptying_exponent)


def mean_passing_time(scene: Scene, fp: FlowParams, pressure) -> np.ndarray:
    """Mean time between two grains leaving [s]: grain mass / W (inf without flow)."""
    w = flow_rate(scene, fp, pressure)
    with np.errstate(divide="ignore"):
        return np.where(w > 0, scene.grain_mass / np.where(w > 0, w, 1.0), np.inf)


def orifice_length(scene: Scene, bp: BlockingParams) -> float:
    """The e-folding orifice length of blocking at the scene's mixture [m]:
    orifice_length (1 + orifice_length_friction x_hf mu_eff), mu_eff the soft-hard
    friction saturated at friction_saturation; orifice_length itself when that is 0."""
    if not bp.orifice_length_friction:
        return bp.orifice_length
    return float(stretched_orifice_length(bp.orifice_length, bp.orifice_length_friction,
                                          mixture_friction(scene, bp.friction_saturation)))


def _orifice_factor(scene: Scene, bp: BlockingParams) -> float:
    return math.exp(-(scene.silo.orifice - bp.reference_orifice) / orifice_length(scene, bp))


def p_soft(scene: Scene, bp: BlockingParams, pressure) -> np.ndarray:
    """Probability that a soft grain completes a blocking arch [-], in [0, 1]:
    p_hyd_ref * exp(-(D - D_ref)/l) exp(friction_gain x_hf mu_eff) / (1 + (P/P_c)^n),
    l the mixture's orifice length (:func:`orifice_length`). Under no
    pressure the soft grain behaves like a slippery hard one; pressure lets it squeeze
    through."""
    P = np.asarray(pressure, float)
    f = bp.p_hyd_ref * _orifice_factor(scene, bp) * _friction_factor(
        scene, bp.friction_gain, bp.friction_saturation)
    if bp.pressure_dependence:
        with np.errstate(over="ignore"):
            return np.minimum(f / soft_pressure_factor(P, bp.pressure_scale,
                                                       bp.pressure_exponent), 1.0)
    return np.full_like(P, min(f, 1.0))


def p_hard(scene: Scene, bp: BlockingParams) -> float:
    """Probability that a hard grain completes a blocking arch [-] (no pressure law):
    p_hf_ref exp(-(D - D_ref)/l) exp(friction_gain x_hf mu_eff), mu_eff the soft-hard
    friction saturated at friction_saturation, l the mixture's orifice length
    (:func:`orifice_length`)."""
    return min(bp.p_hf_ref * _orifice_factor(scene, bp)
               * _friction_factor(scene, bp.friction_gain, bp.friction_saturation), 1.0)


def site_ratio(scene: Scene, ap: ArchParams, bp: BlockingParams) -> float:
    """p_hf/p_hyd of an arch's sites besides the completing grain at the scene's orifice
    [-]: site_ratio exp((D - D_ref)/site_ratio_length), D_ref the blocking law's
    reference orifice; 0 (the completing grain's ratio) when site_ratio is 0."""
    if ap.site_ratio == 0 or math.isinf(ap.site_ratio_length):
        return ap.site_ratio
    e = (scene.silo.orifice - bp.reference_orifice) / ap.site_ratio_length
    # capped (at params' bound 1e6): a very wide orifice must not make inf/inf in Eq. 1
    return min(ap.site_ratio * math.exp(min(e, 50.0)), 1e6)


def site_pressure_factors(ap: ArchParams, bp: BlockingParams, pressure) -> np.ndarray:
    """The rise [-] of the arch sites' ratio with the orifice pressure P [Pa] where the
    soft sites follow the soft blocking law's pressure (arch.site_pressure): (1 +
    (P/P_c)^n)^w, the factor by which pressure lowers soft blocking to the power w =
    arch.site_pressure_exponent; empty when off (no site_pressure, w = 0, no pressure
    law, or site_ratio 0, which takes p_hf/p_soft(P) with its pressure already)."""
    w = ap.site_pressure_exponent
    if not (ap.site_pressure and w > 0 and bp.pressure_dependence and ap.site_ratio > 0):
        return np.zeros(0)
    with np.errstate(over="ignore"):
        f = soft_pressure_factor(pressure, bp.pressure_scale, bp.pressure_exponent)
        return np.minimum(f if w == 1 else f ** w, 1e12)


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
