"""Parameters of the reduced-order model, one frozen dataclass per ingredient.

Every ingredient can be switched off (``pressure.model = "none"``,
``blocking.pressure_dependence = false``, ``flow.passing_sigma = 0``,
``flow.crowding = false``, ``reservoir.enabled = false``, ``arch.enabled = false``,
``release.enabled = false``); an ingredient that is off costs nothing in the kernel.
The built-in values are the parameter set ``paper-magnitudes``
(``clogmodel/data/paper-magnitudes.toml``, placed by hand at the paper's experimental
magnitudes). Named sets are the files ``clogmodel/data/NAME.toml``; each carries its
provenance in a ``[meta]`` table (which the model ignores): see :func:`param_set_names`
and :func:`param_set_file`.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from typing import Mapping

from .scene import SceneError, check_value, did_you_mean

__all__ = ["Params", "PressureParams", "FlowParams", "BlockingParams", "ReservoirParams",
           "ArchParams", "ReleaseParams", "RunParams", "AnalysisParams", "default_params",
           "params_from_dict", "PARAM_SECTIONS", "DEFAULT_SET", "param_set_names",
           "param_set_file", "param_set_meta"]

INF = math.inf


def _num(obj, section: str, spec: Mapping[str, tuple]) -> None:
    """Validate numeric fields: spec maps name -> (lo, hi, unit, lo_open)."""
    for name, (lo, hi, unit, lo_open) in spec.items():
        v = check_value(f"{section}.{name}", getattr(obj, name), lo, hi, lo_open=lo_open, unit=unit)
        object.__setattr__(obj, name, v)


def _flag(obj, section: str, *names: str) -> None:
    for n in names:
        if not isinstance(getattr(obj, n), bool):
            raise SceneError(f"{section}.{n} = {getattr(obj, n)!r}: must be true or false")


@dataclass(frozen=True)
class PressureParams:
    """Orifice pressure P(h).

    model: "none" (P = 0), "hydrostatic" (P = rho0*phi*g*h) or "janssen".
    screening_length_soft: Janssen length of a pure soft fill [m].
    screening_length_hard: Janssen length of a pure hard fill [m];
        1/L = (1 - x_hf)/L_soft + x_hf/L_hard.
    reference_width: the cell width at which these lengths hold [m]: finite, they scale
        with the scene's width W as L (W / reference_width) (Janssen's width); inf, the
        default: no width dependence (no cost).
    """
    model: str
    screening_length_soft: float
    screening_length_hard: float
    reference_width: float = math.inf

    def __post_init__(self):
        if self.model not in ("none", "hydrostatic", "janssen"):
            raise SceneError(f"pressure.model = {self.model!r}: must be one of "
                             "'none', 'hydrostatic', 'janssen'")
        _num(self, "pressure", {"screening_length_soft": (0, INF, "m", True),
                                "screening_length_hard": (0, INF, "m", True),
                                "reference_width": (0, INF, "m", True)})


@dataclass(frozen=True)
class FlowParams:
    """Flow rate (2D Beverloo) and passing times.

    beverloo_c: C at zero orifice pressure [-].
    beverloo_k: k in (D - k d) [-].
    softness_gain: relative rise of C per softness_pressure [-].
    softness_pressure: pressure scale of the soft-grain gain [Pa].
    softness_exponent: C ~ (1 + gain P/softness_pressure)^softness_exponent [-] (1:
        linear in P; a DEM's soft grains rise as about the square root).
    hard_suppression: x_hf scale over which hard grains remove the gain [-].
    friction_slowdown: C falls as exp(-friction_slowdown x_hf mu_hyd-hf) [-] (0 off).
    passing_sigma: log-normal shape of the passing times [-] (0 = regular).
    crowding: slow the flow when many hard grains are near the orifice.
    crowding_threshold: hard grains in the reservoir above which it slows [-].
    crowding_slowdown: relative reduction of the flow rate then [-], in [0, 1).
    crowding_min_height: only above this fill height [m].
    opening_boost: A [-], the first grains after the orifice opens pass faster, their
        passing time divided by 1 + A exp(-n/opening_grains) for the n-th grain out
        (a packing at rest leaves denser than it flows; 0 off).
    opening_grains: n0, the grains over which the opening's boost decays [-].
    emptying_boost: B [-], the last grains pass slower, their passing time times
        1 + B (1 + h/(a h_e))^(-a) at fill height h, a = emptying_exponent (they run
        down the heap left on the floor; 0 off; clogmodel.laws.emptying_factor).
    emptying_height: h_e, the fill height over which the emptying's slowdown first
        falls by e [m].
    emptying_exponent: a [-], the power with which the slowdown's excess falls far
        above the end (its tail); inf: 1 + B exp(-h/h_e), the exponential.
    emptying_end: the fill height at which the discharge ends [m], from which the
        emptying's h is measured: 0 for the model's own discharge (it runs until the
        bed is empty); a DEM record's own end (the heap it left, its final jam) when the
        model is compared over that record's span (calibration.validate). Grains below
        it would pass at the full slowdown 1 + B.
    width_gain: b [-], the cell's width W: C times 1 + b (reference_width / W - 1)
        (Beverloo's wall term in a finite cell; 0 off, the default: no cost). A scene
        where that factor is not positive is refused.
    reference_width: W_ref [m], the width at which the width factor is 1.
    """
    beverloo_c: float
    beverloo_k: float
    softness_gain: float
    softness_pressure: float
    softness_exponent: float
    hard_suppression: float
    friction_slowdown: float
    passing_sigma: float
    crowding: bool
    crowding_threshold: float
    crowding_slowdown: float
    crowding_min_height: float
    opening_boost: float
    opening_grains: float
    emptying_boost: float
    emptying_height: float
    emptying_exponent: float
    emptying_end: float
    width_gain: float = 0.0
    reference_width: float = 0.15

    def __post_init__(self):
        _flag(self, "flow", "crowding")
        _num(self, "flow", {"beverloo_c": (0, 1e3, "", True), "beverloo_k": (0, 10, "", False),
                            "softness_gain": (0, 1e3, "", False),
                            "softness_pressure": (0, INF, "Pa", True),
                            "softness_exponent": (0, 10, "", True),
                            "hard_suppression": (0, INF, "", True),
                            "friction_slowdown": (-1e3, 1e3, "", False),
                            "passing_sigma": (0, 3, "", False),
                            "crowding_threshold": (0, 1e4, "", False),
                            "crowding_slowdown": (0, 0.99, "", False),
                            "crowding_min_height": (0, INF, "m", False),
                            "opening_boost": (0, 100, "", False),
                            "opening_grains": (0, 1e6, "", True),
                            "emptying_boost": (0, 1e4, "", False),
                            "emptying_height": (0, 10, "m", True),
                            "emptying_exponent": (0, INF, "", True),
                            "emptying_end": (0, 1e3, "m", False),
                            "width_gain": (-1e3, 1e3, "", False),
                            "reference_width": (0, 100, "m", True)})


@dataclass(frozen=True)
class BlockingParams:
    """Probability that a passing grain completes a blocking arch.

    p_hyd_ref: soft grains at the reference orifice and zero pressure [-], in [0, 1].
    p_hf_ref: hard grains at the reference orifice [-], in [0, 1].
    reference_orifice: D at which the p_ref hold [m].
    orifice_length: e-folding of p with the orifice width [m] (inf: no D dependence).
    pressure_dependence: soft p falls with the orifice pressure.
    pressure_scale: pressure P_c at which p_hyd has halved [Pa].
    pressure_exponent: steepness n of the fall, p_hyd ~ 1/(1 + (P/P_c)^n) [-].
    friction_gain: both p rise as exp(friction_gain x_hf mu_eff) [-] (0 off).
    friction_saturation: mu* of the friction's effect on arches, mu_eff = mu* (1 -
        exp(-mu_hyd-hf/mu*)) [-]: an arch's contacts stop sliding above about mu*, so
        more friction steadies it no further (inf: mu_eff = mu_hyd-hf, linear).
    orifice_length_friction: beta [-], the orifice length grows with the soft-hard
        friction, orifice_length (1 + beta x_hf mu_eff): a wider arch stands only
        where friction holds it, so blocking falls more slowly with D in a frictional
        mixture (0 off).
    friction_local: the friction's gain and its stretch of the orifice length act on
        the hard share n/R near the orifice as each grain arrives (n the reservoir's
        hard grains, the arriving one included, R the grains it holds) instead of the
        fill's x_hf: an arch is steadied by the hard grains that are there (needs
        reservoir.enabled; false: the fill's x_hf).
    local_weight: w [-] in [0, 1], with friction_local the share they act on is
        x_hf + w (n/R - x_hf): 1 the local share itself, 0 the fill's, between them a
        share pulled towards the fill's (the hard grains a little farther out count too).
    near_hard_gain: g [-], hard grains crowding the orifice: both p (soft and hard) are
        multiplied by exp(g (n/R - x_hf)), n/R the hard share near the orifice as the
        grain arrives (needs reservoir.enabled): with g > 0 an orifice richer in hard
        grains than the fill blocks more readily, whatever the friction (0 off, the
        default: no cost).
    restart_gain: r [-] >= 0, a flow that has just restarted clogs more readily: both p
        are multiplied by 1 + r exp(-n / restart_grains) for the grain arriving when n
        grains have left since the last stop (>= analysis.stop_threshold) ended; none
        before the first stop (the silo's opening has flow.opening_*) (0 off, the
        default: no cost).
    restart_grains: n_r [-] > 0, the grains over which that excess decays.
    """
    p_hyd_ref: float
    p_hf_ref: float
    reference_orifice: float
    orifice_length: float
    pressure_dependence: bool
    pressure_scale: float
    pressure_exponent: float
    friction_gain: float
    friction_saturation: float
    orifice_length_friction: float
    friction_local: bool
    local_weight: float
    near_hard_gain: float = 0.0
    restart_gain: float = 0.0
    restart_grains: float = 10.0

    def __post_init__(self):
        _flag(self, "blocking", "pressure_dependence", "friction_local")
        _num(self, "blocking", {"p_hyd_ref": (0, 1, "", False), "p_hf_ref": (0, 1, "", False),
                                "reference_orifice": (0, INF, "m", True),
                                "orifice_length": (0, INF, "m", True),
                                "pressure_scale": (0, INF, "Pa", True),
                                "pressure_exponent": (0, 20, "", True),
                                "friction_gain": (-1e3, 1e3, "", False),
                                "friction_saturation": (0, INF, "", True),
                                "orifice_length_friction": (0, 1e6, "", False),
                                "local_weight": (0, 1, "", False),
                                "near_hard_gain": (-50, 50, "", False),
                                "restart_gain": (0, 1e3, "", False),
                                "restart_grains": (0, 1e6, "", True)})


@dataclass(frozen=True)
class ReservoirParams:
    """Local reservoir of grains near the orifice.

    enabled: the grains within the half circle are state (else i.i.d. arrivals).
    radius: radius of the half circle above the orifice [m].
    """
    enabled: bool
    radius: float

    def __post_init__(self):
        _flag(self, "reservoir", "enabled")
        _num(self, "reservoir", {"radius": (0, 10, "m", True)})


@dataclass(frozen=True)
class ArchParams:
    """Size and composition of blocking arches.

    enabled: draw arch size, composition and sites (else only the completing grain).
    size_nodes: rho = D/d nodes of the size table [-], increasing.
    size_weights: weights of sizes 2..6 at each node (rows of 5, >= 0).
    lateral_weight: weight of a lateral site for a hard grain, central = 1 [-].
    site_ratio: p_hf/p_hyd of the arch's sites besides the completing grain [-]: each
        is hard with the weight x r / (x r + 1 - x) at the local hard fraction x (a
        DEM's arches: about 3, against the completing grain's 4.7); 0: the completing
        grain's own ratio p_hf/p_soft(P), as Eq. 1 has it. At blocking.reference_orifice.
    site_ratio_length: e-folding orifice length of the site ratio's rise with D [m]:
        r(D) = site_ratio exp((D - D_ref)/site_ratio_length) (wider arches stand only
        with more hard grains; inf: no D dependence).
    site_pressure: the site ratio rises with the orifice pressure as the soft blocking
        law's factor 1 + (P/P_c)^n (blocking.pressure_scale, pressure_exponent): the
        arch's other soft grains are squeezed through by pressure as the completing soft
        grain is (needs blocking.pressure_dependence; false: no pressure dependence).
    site_pressure_exponent: w of that factor, (1 + (P/P_c)^n)^w [-] (1: the soft law's
        own factor; a DEM's arches take a part of it).
    """
    enabled: bool
    size_nodes: tuple
    size_weights: tuple
    lateral_weight: float
    site_ratio: float
    site_ratio_length: float
    site_pressure: bool
    site_pressure_exponent: float

    def __post_init__(self):
        _flag(self, "arch", "enabled", "site_pressure")
        nodes = tuple(float(check_value(f"arch.size_nodes[{i}]", v, 0, 100))
                      for i, v in enumerate(self.size_nodes))
        if len(nodes) < 1 or any(b <= a for a, b in zip(nodes, nodes[1:])):
            raise SceneError(f"arch.size_nodes = {list(self.size_nodes)}: must be increasing")
        rows = []
        if len(self.size_weights) != len(nodes):
            raise SceneError(f"arch.size_weights: needs one row per node ({len(nodes)})")
        for i, row in enumerate(self.size_weights):
            if len(row) != 5:
                raise SceneError(f"arch.size_weights[{i}] = {list(row)}: needs 5 weights "
                                 "(sizes 2..6)")
            r = tuple(check_value(f"arch.size_weights[{i}][{j}]", w, 0, INF) for j, w in enumerate(row))
            if sum(r) <= 0:
                raise SceneError(f"arch.size_weights[{i}]: all zero")
            rows.append(r)
        object.__setattr__(self, "size_nodes", nodes)
        object.__setattr__(self, "size_weights", tuple(rows))
        _num(self, "arch", {"lateral_weight": (0, 1e6, "", True),
                            "site_ratio": (0, 1e6, "", False),
                            "site_ratio_length": (0, INF, "m", True),
                            "site_pressure_exponent": (0, 10, "", False)})


@dataclass(frozen=True)
class ReleaseParams:
    """Spontaneous release of clogs and the air flush.

    enabled: clogs may dissolve by themselves (else every clog is permanent).
    permanent_soft: probability that an arch without hard grains never releases [-].
    permanent_per_hard: added permanence per hard grain in the arch [-].
    scale: Lomax scale of the release time without hard grains near [s] (the mean of
        the exponential for tail_exponent = inf).
    hard_factor: scale multiplier per hard grain in the arch and next shell [-].
    shell_weight: how a hard grain of the next shell counts in that [-], in [0, 1]:
        1 (the arch and the shell alike), 0 (the arch alone).
    tail_exponent: Lomax tail exponent alpha, P(T > t) ~ t^-alpha [-]; inf: the
        exponential P(T > t) = exp(-t / scale), the Lomax law's limit.
    flush_wait: a permanent clog is flushed after this wait [s] (inf: never).
    """
    enabled: bool
    permanent_soft: float
    permanent_per_hard: float
    scale: float
    hard_factor: float
    tail_exponent: float
    flush_wait: float
    shell_weight: float

    def __post_init__(self):
        _flag(self, "release", "enabled")
        _num(self, "release", {"permanent_soft": (0, 1, "", False),
                               "permanent_per_hard": (0, 1, "", False),
                               "scale": (0, 1e9, "s", True), "hard_factor": (0, 1e3, "", True),
                               "shell_weight": (0, 1, "", False),
                               "tail_exponent": (0, INF, "", True),
                               "flush_wait": (0, INF, "s", True)})


@dataclass(frozen=True)
class RunParams:
    """max_time: stop at this simulated time [s] (inf: until empty or blocked for good)."""
    max_time: float

    def __post_init__(self):
        _num(self, "run", {"max_time": (0, INF, "s", True)})


@dataclass(frozen=True)
class AnalysisParams:
    """stop_threshold: a stop at least this long separates avalanches [s]."""
    stop_threshold: float

    def __post_init__(self):
        _num(self, "analysis", {"stop_threshold": (0, INF, "s", True)})


@dataclass(frozen=True)
class Params:
    """All reduced-model parameters, by ingredient."""
    pressure: PressureParams
    flow: FlowParams
    blocking: BlockingParams
    reservoir: ReservoirParams
    arch: ArchParams
    release: ReleaseParams
    run: RunParams
    analysis: AnalysisParams

    def to_dict(self) -> dict:
        """Nested plain dict in the TOML layout."""
        d = dataclasses.asdict(self)
        d["arch"]["size_nodes"] = list(d["arch"]["size_nodes"])
        d["arch"]["size_weights"] = [list(r) for r in d["arch"]["size_weights"]]
        return d

    def with_changes(self, changes: Mapping[str, Mapping]) -> "Params":
        """A copy with {section: {key: value}} applied (validated)."""
        return params_from_dict(changes, base=self)


_CLASSES = {"pressure": PressureParams, "flow": FlowParams, "blocking": BlockingParams,
            "reservoir": ReservoirParams, "arch": ArchParams, "release": ReleaseParams,
            "run": RunParams, "analysis": AnalysisParams}
PARAM_SECTIONS = tuple(_CLASSES)


def params_from_dict(d: Mapping, base: Params | None = None) -> Params:
    """{section: {key: value}} -> Params; missing keys come from ``base`` (default:
    the built-in parameters). Unknown sections or keys raise SceneError."""
    base = base or default_params()
    if not d:  # nothing to change (a sweep over scene keys only): the frozen base itself
        return base
    return _from_dict(d, _dict_of(base))


@functools.lru_cache(maxsize=64)
def _dict_of(p: Params) -> dict:
    """p.to_dict(), cached per (frozen, hashable) Params; callers only read it."""
    return p.to_dict()


def _from_dict(d: Mapping, base_d: Mapping) -> Params:
    out = {}
    for sec in d:
        if sec not in _CLASSES:
            raise SceneError(f"{sec}: unknown section{did_you_mean(sec, PARAM_SECTIONS)} "
                             f"(allowed: {', '.join(PARAM_SECTIONS)})")
    for sec, cls in _CLASSES.items():
        given = d.get(sec, {})
        if not isinstance(given, Mapping):
            raise SceneError(f"{sec} = {given!r}: must be a table")
        names = [f.name for f in dataclasses.fields(cls)]
        for k in given:
            if k not in names:
                raise SceneError(f"{sec}.{k}: unknown key{did_you_mean(k, names)} "
                                 f"(allowed: {', '.join(names)})")
        kw = dict(base_d.get(sec, {}))
        kw.update(given)
        missing = [n for n in names if n not in kw]
        if missing:
            raise SceneError(f"{sec}: missing {', '.join(missing)}")
        out[sec] = cls(**kw)
    return Params(**out)


DEFAULT_SET = "paper-magnitudes"
_DEFAULT: list = []


def _sets_dir():
    return resources.files("clogmodel").joinpath("data")


def param_set_names() -> tuple[str, ...]:
    """Names of the built-in parameter sets (``clogmodel/data/NAME.toml``), sorted."""
    return tuple(sorted(f.name[:-5] for f in _sets_dir().iterdir()
                        if f.name.endswith(".toml") and not f.name.startswith(".")))


def param_set_file(spec):
    """The file of ``--params SPEC``: a built-in set's file when SPEC is one of
    :func:`param_set_names` (a bare name: no path separator, no .toml), else SPEC
    itself as a path. A bare name that is neither a set nor an existing file raises
    SceneError naming the sets."""
    from pathlib import Path
    text = str(spec)
    bare = "/" not in text and "\\" not in text and not text.endswith(".toml")
    if bare and text in param_set_names():
        return Path(str(_sets_dir().joinpath(f"{text}.toml")))
    if bare and not Path(text).exists():
        names = param_set_names()
        raise SceneError(f"--params {text}: no such parameter set or file"
                         f"{did_you_mean(text, names)} (built-in sets: {', '.join(names)}; "
                         "or give a PARAMS.toml file)")
    return Path(text)


def param_set_meta(name: str) -> dict:
    """The [meta] table (provenance) of a built-in set."""
    return dict(tomllib.loads(param_set_file(name).read_text(encoding="utf-8")).get("meta", {}))


def default_params() -> Params:
    """The built-in parameters: the set ``paper-magnitudes``
    (``clogmodel/data/paper-magnitudes.toml``; its [meta] ignored)."""
    if not _DEFAULT:
        text = _sets_dir().joinpath(f"{DEFAULT_SET}.toml").read_text(encoding="utf-8")
        d = tomllib.loads(text)
        d.pop("meta", None)
        _DEFAULT.append(_from_dict(d, {}))
    return _DEFAULT[0]
