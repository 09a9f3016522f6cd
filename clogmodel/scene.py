"""The one description of a silo experiment, shared by every engine.

A :class:`Scene` holds the silo geometry, the fill, the mixture and the
materials. It is a tree of frozen dataclasses in SI units, validated on
construction: a bad value raises :class:`SceneError` naming the field, its
value and the allowed range. Pair properties (restitution, friction) are keyed
by the sorted pair of species names, ``("hf", "hyd")``; wall properties by
species name.

The defaults are the setup of Wang et al., "Silo discharge of mixtures of soft
and rigid grains": a 40 cm wide quasi-2D cell with a 6.12 mm gap, 6 mm grains
of density 1020 kg/m^3, 10 % hard grains, an 11 mm slit orifice.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

__all__ = [
    "SceneError", "Species", "PairProps", "WallProps", "Silo", "Scene",
    "pair_key", "did_you_mean", "check_feasible",
]


class SceneError(ValueError):
    """A scene or parameter value outside its allowed range (one line)."""


def check_value(name: str, value, lo=None, hi=None, *, lo_open=False, hi_open=False,
                unit: str = "") -> float:
    """Validate a real number in [lo, hi] (or open ends) and return it as float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{name} = {value!r}: must be a number{_unit(unit)}")
    v = float(value)
    if math.isnan(v):
        raise SceneError(f"{name} = nan: must be a number{_unit(unit)}")
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise SceneError(f"{name} = {value!r}: must be in {left}{lo_s}, {hi_s}{right}"
                         f"{_unit(unit)}")
    return v


def did_you_mean(word: str, choices) -> str:
    """' (did you mean 'x'?)' for a close match of a misspelled key, else ''."""
    import difflib
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def pair_key(a: str, b: str) -> tuple[str, str]:
    """The canonical key of a species pair: the two names sorted."""
    return (a, b) if a <= b else (b, a)


@dataclass(frozen=True)
class Species:
    """One grain species.

    name: short label used in keys and records ("hyd", "hf").
    diameter: grain diameter [m].
    density: material density [kg/m^3].
    youngs_modulus: Young's modulus Y [Pa].
    poisson_ratio: Poisson ratio nu [-], in [0, 0.5).
    soft: True for the viscoelastic, pressure-dependent species (hydrogel).
    relax_time: relaxation time tau of its contacts in the DEM [s]; 0 (this class's
        default): elastic Hertz-Mindlin. Only the soft species may relax (every contact
        of one of its grains: with its own kind, the hard grains and the walls). The
        paper scene's hydrogel relaxes (HYDROGEL_RELAX_TIME, HYDROGEL_RELAXED_FRACTION).
    relaxed_fraction: phi = Y*_inf / Y*, the share of the contact's instantaneous
        normal stiffness left after a long hold [-], in (0, 1] (1: no relaxation; an
        elastic species keeps relax_time = 0).
    shear_relaxed_fraction: the same for the tangential spring [-]; None: as
        relaxed_fraction.
    (The relaxing law: dem_reference.contact; it costs nothing while relax_time = 0.)
    """
    name: str
    diameter: float
    density: float
    youngs_modulus: float
    poisson_ratio: float
    soft: bool
    relax_time: float = 0.0
    relaxed_fraction: float = 1.0
    shear_relaxed_fraction: float | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise SceneError(f"species.name = {self.name!r}: must be a short identifier")
        p = f"species.{self.name}"
        _set(self, "diameter", check_value(f"{p}.diameter", self.diameter, 0, 1, lo_open=True, unit="m"))
        _set(self, "density", check_value(f"{p}.density", self.density, 0, 1e5, lo_open=True, unit="kg/m^3"))
        _set(self, "youngs_modulus", check_value(f"{p}.youngs_modulus", self.youngs_modulus, 0, 1e13,
                                            lo_open=True, unit="Pa"))
        _set(self, "poisson_ratio", check_value(f"{p}.poisson_ratio", self.poisson_ratio, 0, 0.5,
                                           hi_open=True))
        if not isinstance(self.soft, bool):
            raise SceneError(f"{p}.soft = {self.soft!r}: must be true or false")
        _set(self, "relax_time", check_value(f"{p}.relax_time", self.relax_time, 0, 1e6,
                                             unit="s"))
        _set(self, "relaxed_fraction", check_value(f"{p}.relaxed_fraction",
                                                   self.relaxed_fraction, 0, 1, lo_open=True))
        if self.shear_relaxed_fraction is not None:
            _set(self, "shear_relaxed_fraction", check_value(
                f"{p}.shear_relaxed_fraction", self.shear_relaxed_fraction, 0, 1,
                lo_open=True))
        if self.relax_time == 0.0 and self.relaxes:
            raise SceneError(f"{p}.relaxed_fraction = {self.relaxed_fraction:g} < 1 needs a "
                             f"relaxation time: give {p}.relax_time [s] (> 0), or "
                             f"{p}.relaxed_fraction = 1 for the elastic law")
        if not self.relaxes:       # one elastic species: relaxed_fraction = 1 says it all
            _set(self, "relax_time", 0.0)

    @property
    def relaxes(self) -> bool:
        """True if its DEM contacts relax (a relaxed fraction below 1)."""
        return self.relaxed_fraction < 1.0 or (self.shear_relaxed_fraction or 1.0) < 1.0

    @property
    def shear_fraction(self) -> float:
        """The tangential spring's relaxed fraction [-] (relaxed_fraction if not given)."""
        return (self.relaxed_fraction if self.shear_relaxed_fraction is None
                else self.shear_relaxed_fraction)

    @property
    def mass(self) -> float:
        """Mass of one grain [kg]."""
        return math.pi / 6.0 * self.diameter ** 3 * self.density

    @property
    def radius(self) -> float:
        """Grain radius [m]."""
        return 0.5 * self.diameter


@dataclass(frozen=True)
class PairProps:
    """Contact properties of a species pair (or a species and a wall).

    restitution: normal coefficient of restitution e [-], in (0, 1].
    friction: Coulomb friction coefficient mu [-], >= 0.
    """
    restitution: float
    friction: float

    def validate(self, where: str) -> "PairProps":
        check_value(f"{where}.restitution", self.restitution, 0, 1, lo_open=True)
        check_value(f"{where}.friction", self.friction, 0, 10)
        return self


@dataclass(frozen=True)
class WallProps:
    """Contact of one species with the container.

    friction: with the front/back plates and side walls [-].
    bottom_friction: with the bottom plate and the orifice edges [-].
    restitution: with every wall [-].
    """
    friction: float
    bottom_friction: float
    restitution: float

    def validate(self, where: str) -> "WallProps":
        check_value(f"{where}.friction", self.friction, 0, 10)
        check_value(f"{where}.bottom_friction", self.bottom_friction, 0, 10)
        check_value(f"{where}.restitution", self.restitution, 0, 1, lo_open=True)
        return self


@dataclass(frozen=True)
class Silo:
    """The quasi-2D container.

    width: inner width between the side walls [m].
    gap: depth of the cell between the front and back plates [m].
    height: height of the container [m].
    orifice: width D of the centred slit in the bottom plate [m].
    gravity: gravitational acceleration g [m/s^2].
    """
    width: float = 0.40
    gap: float = 6.12e-3
    height: float = 0.80
    orifice: float = 11e-3
    gravity: float = 9.81

    def __post_init__(self):
        _set(self, "width", check_value("silo.width", self.width, 0, 100, lo_open=True, unit="m"))
        _set(self, "gap", check_value("silo.gap", self.gap, 0, 1, lo_open=True, unit="m"))
        _set(self, "height", check_value("silo.height", self.height, 0, 1000, lo_open=True, unit="m"))
        _set(self, "orifice", check_value("silo.orifice", self.orifice, 0, self.width, lo_open=True,
                                     unit="m"))
        _set(self, "gravity", check_value("silo.gravity", self.gravity, 0, 1000, lo_open=True,
                                     unit="m/s^2"))


# The hydrogel's relaxing DEM contact (dem_reference.contact), the DEM's default since
# the relax study (dem_reference/data/relax_study/PLAN.md, REPORT.md): tau at the
# experiment's time scale of seconds (an input, the paper's Fig. 6), phi calibrated to the
# share of clogs that end by themselves (Fig. 7/8) and tested on fills that no choice saw.
# The elastic Hertz-Mindlin law (the paper's DEM, LIGGGHTS): species.hyd.relaxed_fraction = 1.
HYDROGEL_RELAX_TIME = 2.0          # tau [s]
HYDROGEL_RELAXED_FRACTION = 0.4    # phi = Y*_inf / Y* [-], normal and tangential


def _default_species() -> tuple[Species, Species]:
    return (Species("hyd", 6e-3, 1020.0, 1.0e5, 0.45, True,
                    relax_time=HYDROGEL_RELAX_TIME,
                    relaxed_fraction=HYDROGEL_RELAXED_FRACTION),
            Species("hf", 6e-3, 1020.0, 5.0e7, 0.40, False))


def _default_pairs() -> Mapping[tuple[str, str], PairProps]:
    return {pair_key("hyd", "hyd"): PairProps(0.5, 0.02),
            pair_key("hf", "hf"): PairProps(0.8, 0.6),
            pair_key("hyd", "hf"): PairProps(0.5, 0.2)}


def _default_walls() -> Mapping[str, WallProps]:
    # The paper: wall friction = the grain's own; hydrogel on the bottom plate = mu_hyd-hf.
    return {"hyd": WallProps(0.02, 0.2, 0.5), "hf": WallProps(0.6, 0.6, 0.8)}


@dataclass(frozen=True)
class Scene:
    """A silo, its fill and its materials (SI units throughout).

    silo: geometry (:class:`Silo`).
    species: exactly two species, (soft, hard); the soft one has ``soft=True``.
    x_hf: number fraction of hard grains in the fill [-], in [0, 1].
    grains: number of grains filled in (the fill); ``None`` fills the container to
        ``fill_height``.
    fill_height: initial fill height [m], used when ``grains`` is None.
    packing_fraction: mean solid fraction phi of the quasi-2D packing [-]; the
        areal density rho0*phi*gap converts grains to fill height.
    pairs: restitution and friction keyed by :func:`pair_key` of two species names.
    walls: friction and restitution of each species with the container.
    """
    silo: Silo = field(default_factory=Silo)
    species: tuple[Species, Species] = field(default_factory=_default_species)
    x_hf: float = 0.10
    grains: int | None = 10_000
    fill_height: float | None = None
    packing_fraction: float = 0.604
    pairs: Mapping[tuple[str, str], PairProps] = field(default_factory=_default_pairs)
    walls: Mapping[str, WallProps] = field(default_factory=_default_walls)

    def __post_init__(self):
        sp = tuple(self.species)
        if len(sp) != 2 or not all(isinstance(s, Species) for s in sp):
            raise SceneError(f"species = {self.species!r}: must be two Species (soft, hard)")
        if not sp[0].soft or sp[1].soft:
            raise SceneError("species: the first species must be soft (soft = true) and the "
                             "second hard (soft = false)")
        if sp[1].relaxes:
            raise SceneError(f"species.{sp[1].name}: only the soft species may relax "
                             "(relaxed_fraction, shear_relaxed_fraction must be 1 for the "
                             "hard one)")
        if sp[0].name == sp[1].name:
            raise SceneError(f"species: the two names must differ, both are {sp[0].name!r}")
        _set(self, "species", sp)
        _set(self, "x_hf", check_value("mixture.x_hf", self.x_hf, 0, 1))
        _set(self, "packing_fraction", check_value("mixture.packing_fraction", self.packing_fraction,
                                              0, 1, lo_open=True))
        if self.grains is None:
            if self.fill_height is None:
                raise SceneError("fill: give fill.grains or fill.height")
            h = check_value("fill.height", self.fill_height, 0, self.silo.height, lo_open=True, unit="m")
            _set(self, "fill_height", h)
            n = int(round(h / self.height_per_grain))
            if n < 1:
                raise SceneError(f"fill.height = {h!r}: holds no grain [m]")
            _set(self, "grains", n)
            _set(self, "fill_height", None)  # the fill is its grain count from here on
        else:
            g = self.grains
            if isinstance(g, bool) or not isinstance(g, int) or g < 1 or g > 10**12:
                raise SceneError(f"fill.grains = {g!r}: must be an integer in [1, 1e12]")
            if self.fill_height is not None:
                raise SceneError("fill: give fill.grains or fill.height, not both")
        names = [s.name for s in sp]
        pairs = {}
        for key, props in dict(self.pairs).items():
            k = pair_key(*key)
            if k[0] not in names or k[1] not in names:
                raise SceneError(f"pairs.{'-'.join(key)}: unknown species (have {names})")
            pairs[k] = props.validate(f"pairs.{k[0]}-{k[1]}")
        for a in names:
            for b in names:
                if pair_key(a, b) not in pairs:
                    raise SceneError(f"pairs.{'-'.join(pair_key(a, b))}: missing")
        _set(self, "pairs", MappingProxyType(pairs))
        walls = {}
        for name, props in dict(self.walls).items():
            if name not in names:
                raise SceneError(f"walls.{name}: unknown species (have {names})")
            walls[name] = props.validate(f"walls.{name}")
        for a in names:
            if a not in walls:
                raise SceneError(f"walls.{a}: missing")
        _set(self, "walls", MappingProxyType(walls))

    # -- derived quantities --------------------------------------------------
    @property
    def soft(self) -> Species:
        """The soft species (hydrogel)."""
        return self.species[0]

    @property
    def hard(self) -> Species:
        """The hard species (airsoft bullets)."""
        return self.species[1]

    @property
    def diameter(self) -> float:
        """Number-weighted mean grain diameter d [m]."""
        return (1 - self.x_hf) * self.soft.diameter + self.x_hf * self.hard.diameter

    @property
    def grain_mass(self) -> float:
        """Number-weighted mean grain mass [kg]."""
        return (1 - self.x_hf) * self.soft.mass + self.x_hf * self.hard.mass

    @property
    def areal_density(self) -> float:
        """rho0 * phi * gap: mass per unit area of the cell's face [kg/m^2]."""
        rho = (1 - self.x_hf) * self.soft.density + self.x_hf * self.hard.density
        return rho * self.packing_fraction * self.silo.gap

    @property
    def height_per_grain(self) -> float:
        """Fill height added by one grain [m]."""
        return self.grain_mass / (self.areal_density * self.silo.width)

    @property
    def initial_fill_height(self) -> float:
        """Fill height of the full silo [m]."""
        return self.grains * self.height_per_grain

    @property
    def n_hard(self) -> int:
        """Number of hard grains in the fill."""
        return int(round(self.x_hf * self.grains))

    def pair(self, a: str, b: str) -> PairProps:
        """Contact properties of species a with species b."""
        return self.pairs[pair_key(a, b)]

    # -- conversion ------------------------------------------------------------
    def to_dict(self) -> dict:
        """A plain, TOML/JSON-ready nested dict (the TOML layout)."""
        return scene_to_dict(self)

    def replace(self, **changes) -> "Scene":
        """A copy with top-level fields replaced (validated again)."""
        return dataclasses.replace(self, **changes)

    def elastic(self) -> "Scene":
        """The same scene with elastic Hertz-Mindlin contacts for every species (the
        paper's DEM and LIGGGHTS's law): the relaxing hydrogel contact switched off."""
        if not any(s.relaxes for s in self.species):
            return self
        return self.replace(species=tuple(dataclasses.replace(
            s, relax_time=0.0, relaxed_fraction=1.0, shear_relaxed_fraction=None)
            for s in self.species))


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


def check_feasible(scene: Scene) -> Scene:
    """Refuse a scene that cannot exist as a silo experiment (one-line SceneError):
    a grain wider than the cell's gap or its width, an orifice not wider than the
    smallest grain (no grain could ever leave), a fill taller than the silo (the fill
    height from the areal packing rho0 phi gap). Every value may be valid on its own;
    these are relations between them. Applied to scene files and --set (the Python
    API leaves such scenes to the caller: tests build plugged silos on purpose)."""
    silo = scene.silo
    for sp in scene.species:
        if sp.diameter > silo.gap:
            raise SceneError(f"species.{sp.name}.diameter = {sp.diameter:g} m does not fit in "
                             f"the cell: silo.gap = {silo.gap:g} m is narrower than the grain "
                             "(a quasi-2D silo holds one layer: diameter <= gap)")
        if sp.diameter >= silo.width:
            raise SceneError(f"species.{sp.name}.diameter = {sp.diameter:g} m does not fit in "
                             f"the silo: silo.width = {silo.width:g} m")
    d_min = min(sp.diameter for sp in scene.species)
    if silo.orifice <= d_min:
        raise SceneError(f"silo.orifice = {silo.orifice:g} m is not wider than the smallest "
                         f"grain (d = {d_min:g} m): no grain can leave the silo")
    h = scene.initial_fill_height
    if h > silo.height:
        raise SceneError(f"fill.grains = {scene.grains}: the fill is {h:.3g} m high (areal "
                         f"packing rho0*phi*gap = {scene.areal_density:.3g} kg/m^2 over "
                         f"silo.width = {silo.width:g} m) and does not fit in silo.height = "
                         f"{silo.height:g} m")
    return scene


# -- dict / TOML layout -------------------------------------------------------------

SCENE_SECTIONS = ("silo", "fill", "mixture", "species", "pairs", "walls")
# the relaxing contact's fields of a species: always written for the soft species (its
# default relaxes), left out for an elastic hard one; a stored scene (a record's, a
# packing's) written before the law has none of them, and was elastic (scene_from_stored)
RELAX_FIELDS = ("relax_time", "relaxed_fraction", "shear_relaxed_fraction")


def scene_to_dict(scene: Scene) -> dict:
    """Scene -> nested dict in the TOML layout (see examples/scene.toml)."""
    d = {
        "silo": dataclasses.asdict(scene.silo),
        "fill": {"grains": scene.grains},
        "mixture": {"x_hf": scene.x_hf, "packing_fraction": scene.packing_fraction},
        "species": {},
        "pairs": {},
        "walls": {},
    }
    for s in scene.species:
        sd = dataclasses.asdict(s)
        sd.pop("name")
        if not s.relaxes and not s.soft:     # the hard species: the layout of before
            for k in RELAX_FIELDS:
                sd.pop(k)
        elif s.shear_relaxed_fraction is None:
            sd.pop("shear_relaxed_fraction")
        d["species"][s.name] = sd
    for (a, b), p in scene.pairs.items():
        d["pairs"][f"{a}-{b}"] = dataclasses.asdict(p)
    for name, w in scene.walls.items():
        d["walls"][name] = dataclasses.asdict(w)
    return d


def _known(where: str, given: Mapping, allowed) -> None:
    for k in given:
        if k not in allowed:
            hint = did_you_mean(k, allowed)
            raise SceneError(f"{where}.{k}: unknown key{hint} (allowed: "
                             f"{', '.join(sorted(allowed))})" if where else
                             f"{k}: unknown section{hint} (allowed: "
                             f"{', '.join(sorted(allowed))})")


def _fields(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _build(cls, where: str, d: Mapping, base=None):
    if not isinstance(d, Mapping):
        raise SceneError(f"{where} = {d!r}: must be a table")
    names = _fields(cls)
    _known(where, d, names)
    kw = dataclasses.asdict(base) if base is not None else {}
    kw.update(d)
    missing = [n for n in names if n not in kw]
    if missing:
        raise SceneError(f"{where}: missing {', '.join(missing)}")
    return cls(**kw)


def scene_from_stored(d: Mapping) -> Scene:
    """A scene dict that we wrote (a record's, a packing's, a checkpoint's or a deck's
    scene.toml) -> Scene. One written before the relaxing hydrogel contact existed has no
    relax field for any species: its soft species was elastic, and stays so here (with
    scene_from_dict it would take today's relaxing default)."""
    sp = d.get("species", {})
    if isinstance(sp, Mapping) and sp and not any(
            isinstance(t, Mapping) and any(k in t for k in RELAX_FIELDS) for t in sp.values()):
        d = dict(d)
        d["species"] = {n: ({**t, "relax_time": 0.0, "relaxed_fraction": 1.0}
                            if isinstance(t, Mapping) and t.get("soft") else t)
                        for n, t in sp.items()}
    return scene_from_dict(d)


def scene_from_dict(d: Mapping, base: Scene | None = None) -> Scene:
    """Nested dict in the TOML layout -> Scene; missing entries come from ``base``
    (default: the paper's scene). Unknown keys raise SceneError."""
    base = base or Scene()
    _known("", d, SCENE_SECTIONS)
    silo = _build(Silo, "silo", d.get("silo", {}), base.silo)
    fill = d.get("fill", {})
    _known("fill", fill, ("grains", "height"))
    if "grains" in fill and "height" in fill:
        raise SceneError("fill: give fill.grains or fill.height, not both")
    if "height" in fill:
        grains, fill_height = None, fill["height"]
    else:
        grains, fill_height = fill.get("grains", base.grains), None
    mix = d.get("mixture", {})
    _known("mixture", mix, ("x_hf", "packing_fraction"))
    species_d = d.get("species", {})
    base_species = {s.name: s for s in base.species}
    if species_d:
        if not isinstance(species_d, Mapping):
            raise SceneError("species: must be a table of species tables")
        unknown = [n for n in species_d if n not in base_species]
        if unknown and len(species_d) != 2:
            raise SceneError(f"species.{unknown[0]}: unknown species; to rename species give "
                             "both [species.NAME] tables")
        species = []
        names = list(species_d) if unknown else [s.name for s in base.species]
        for n in names:
            sd = dict(species_d.get(n, {}))
            b = base_species.get(n)
            _known(f"species.{n}", sd, [f for f in _fields(Species) if f != "name"])
            kw = {k: v for k, v in dataclasses.asdict(b).items() if k != "name"} if b else {}
            kw.update(sd)
            missing = [f for f in _fields(Species)
                       if f not in ("name",) + RELAX_FIELDS and f not in kw]
            if missing:
                raise SceneError(f"species.{n}: missing {', '.join(missing)}")
            species.append(Species(name=n, **kw))
        species = sorted(species, key=lambda s: not s.soft)
    else:
        species = list(base.species)
    names = [s.name for s in species]
    pairs = dict(base.pairs) if names == [s.name for s in base.species] else {}
    for key, pd in d.get("pairs", {}).items():
        parts = key.split("-")
        if len(parts) != 2:
            raise SceneError(f"pairs.{key}: key must be 'A-B' with two species names")
        k = pair_key(*parts)
        if k[0] not in names or k[1] not in names:
            raise SceneError(f"pairs.{key}: unknown species (have {names})")
        pairs[k] = _build(PairProps, f"pairs.{key}", pd, pairs.get(k))
    walls = dict(base.walls) if names == [s.name for s in base.species] else {}
    for key, wd in d.get("walls", {}).items():
        if key not in names:
            raise SceneError(f"walls.{key}: unknown species (have {names})")
        walls[key] = _build(WallProps, f"walls.{key}", wd, walls.get(key))
    return Scene(silo=silo, species=tuple(species),
                 x_hf=mix.get("x_hf", base.x_hf),
                 grains=grains, fill_height=fill_height,
                 packing_fraction=mix.get("packing_fraction", base.packing_fraction),
                 pairs=pairs, walls=walls)
