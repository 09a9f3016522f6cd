"""What kind of agreement a claim row is, and the one verdict rule.

Every row of the claims table says where its value comes from:

* ``input``: the value is a model parameter, was set to the paper's number (the
  built-in parameters of ``clogmodel/data/paper-magnitudes.toml`` were chosen so that
  the statements checked in ``tests/test_paper_magnitudes.py`` hold), or follows from
  the model's form by construction. Its agreement shows the bookkeeping is right,
  nothing more.
* ``calibrated``: the parameters it depends on were fitted (``clog calibrate``) to
  records, named in the row, that already hold this statement's data.
* ``prediction``: nothing was tuned to it: the DEM's own physics with the paper's
  materials, or a reduced-model value that no parameter was set to (or one whose
  parameters were fitted to other records, e.g. the DEM's, than the statement's).

The verdict compares our uncertainty interval I = [value - 2 se, value + 2 se] (a
value without a standard error, a single DEM column, is a point) with the claim's
band B: "agrees" when I lies within B; "disagrees" when I misses B altogether;
"inconclusive" otherwise, and so always when I is wider than B (an interval that
merely reaches B never agrees); "no data" when there is no value.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from clogmodel.scene import HYDROGEL_RELAX_TIME, HYDROGEL_RELAXED_FRACTION

__all__ = ["KINDS", "Prov", "ParamSet", "verdict", "VERDICT_RULE", "TUNED", "DEM_PROV",
           "PEER_PROV"]

KINDS = ("prediction", "calibrated", "input")

VERDICT_RULE = (
    "Our interval is I = value ± 2 se (a value without a standard error, such as a "
    "single DEM column, is taken as a point). **agrees**: I lies within the claim's "
    "band. **disagrees**: I misses the band altogether. **inconclusive**: anything "
    "else, in particular whenever I is wider than the band (an interval that only "
    "reaches the band never agrees). **no data**: no value (the records it needs are "
    "missing; the row says which).")

# Built-in parameters (clogmodel/data/paper-magnitudes.toml) and the paper's statement
# each was set to; tests/test_paper_magnitudes.py checks those not marked "by hand".
TUNED = {
    "blocking.p_hyd_ref": "mean avalanches ~100 grains at 11 mm and ~1000 at 12 mm",
    "blocking.orifice_length": "the factor ~10 between avalanches at 11 and 12 mm",
    "blocking.p_hf_ref": "X_hf ~ 2 x_hf, p_hf/p_hyd ~ 2.2",
    "blocking.pressure_scale": "practically no clogs at 13 mm above 20-25 cm",
    "blocking.pressure_exponent": "practically no clogs at 13 mm above 20-25 cm",
    "flow.beverloo_c": "C ~ 3.5 for the 10 % mixture",
    "flow.beverloo_k": "k ~ 1.6",
    "flow.softness_gain": "pure hydrogel ~2.5x faster than the 10 % mixture at 40 cm",
    "flow.hard_suppression": "the height dependence gone at 10 %",
    "flow.crowding_threshold": "the drop with more than 3 hard grains within 5 d",
    "flow.crowding_min_height": "... only above h = 37.5 cm",
    "flow.crowding_slowdown": "the size of that drop",
    "arch.size_weights": "four-grain arches > 80 %, two-grain ones frequent at D <= 2d",
    "arch.lateral_weight": "hard grains at the lateral sites > 60 % (by hand)",
    "release.permanent_soft": "about half the clogs released by themselves (11 mm)",
    "release.permanent_per_hard": "about half the clogs released by themselves (11 mm)",
    "release.scale": "release delays of a second to several seconds (by hand)",
    "release.hard_factor": "longer clogs with hard grains near the orifice (Fig. 8)",
    "pressure.screening_length_soft": "a nearly hydrostatic pure hydrogel (by hand)",
}


@dataclass(frozen=True)
class Prov:
    """A row's provenance under the built-in parameters: ``kind`` (one of KINDS),
    ``basis`` (why, specifically) and ``deps`` (the parameters whose values make the
    row an input; empty for an input by construction or for a prediction)."""
    kind: str
    basis: str
    deps: tuple = ()
    engine: str = "reduced model"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} not in {KINDS}")


DEM_PROV = Prov("prediction", "DEM (dem_reference) with the paper's materials (Y, mu, e, "
                "d, protocol); nothing tuned to this statement", engine="DEM")
PEER_PROV = Prov("prediction", "LIGGGHTS 3.8, the paper's own DEM code, on our packing; "
                 "nothing tuned", engine="DEM")


@dataclass
class ParamSet:
    """The reduced model's parameter set a column of the table was made with: the
    built-in one, or a ``--params`` file (e.g. written by ``clog calibrate``, whose
    [meta] says what was fitted to which records)."""
    name: str = "built-in"
    path: str | None = None
    fitted: frozenset = frozenset()
    records: tuple = ()
    origin: str = "built-in"      # "built-in", "DEM", "records" (experiment or unknown)
    meta: dict = field(default_factory=dict)
    # the parameters fitted to a DEM whose own law was chosen for a statement of the
    # paper (INHERITED): {parameter: why}; a row that rests on one is calibrated
    inherited: dict = field(default_factory=dict)

    @classmethod
    def from_file(cls, spec) -> "ParamSet":
        """From a parameter file or a built-in set's name (``--params dem``)."""
        from clogmodel.params import param_set_file
        from clogmodel.scenefile import read_toml
        path = param_set_file(spec)
        d = read_toml(path, "parameter file")
        meta = d.get("meta", {}) if isinstance(d.get("meta", {}), dict) else {}
        fitted = frozenset(meta.get("fitted", ()))
        records = tuple(str(r) for r in meta.get("records", meta.get("sources", ())))
        name = Path(path).name if str(spec) != meta.get("name") else str(spec)
        origin = "DEM" if meta.get("records_engine") == "dem_reference" else _origin(records)
        inherited = {}
        if origin == "DEM" and _hydrogel_law(records, Path(path)) == RELAX_STUDY_LAW:
            inherited = {k: v for k, v in INHERITED.items() if k in fitted}
        return cls(name=name, path=str(path), fitted=fitted, records=records,
                   origin=origin, meta=meta, inherited=inherited)

    def provenance(self, p: Prov) -> Prov:
        """``p`` (the built-in provenance) for this parameter set."""
        if self.origin == "built-in" or p.engine != "reduced model":
            return p
        if p.kind == "input" and p.deps:
            got = [d for d in p.deps if d in self.fitted]
            if len(got) == len(p.deps):
                names = _names(self.records)
                why = [self.inherited[d] for d in got if d in self.inherited]
                if why:
                    return replace(p, kind="calibrated", basis=(
                        f"{', '.join(got)} fitted by clog calibrate to DEM records "
                        f"({names}) of the relaxing hydrogel law, whose "
                        + "; ".join(dict.fromkeys(why))))
                if self.origin == "DEM":
                    return replace(p, kind="prediction", basis=(
                        f"{', '.join(got)} fitted by clog calibrate to DEM records "
                        f"({names}), never to this experimental statement"))
                return replace(p, kind="calibrated", basis=(
                    f"{', '.join(got)} fitted to {names} ({self.name})"))
            left = [d for d in p.deps if d not in self.fitted]
            return replace(p, basis=p.basis + f"; {', '.join(left)} not fitted in "
                           f"{self.name}: the built-in value applies")
        return p


# The relax study's law (dem_reference/data/relax_study/PLAN.md): tau = 2 s set at the
# experiment's time scale of seconds, phi = 0.4 chosen for the experiment's share of
# clogs that end by themselves. A set fitted to DEM records of that law carries both
# choices into its release law: the rows that rest on these parameters are calibrated
# to the experiment (through the DEM), not predictions.
RELAX_STUDY_LAW = (HYDROGEL_RELAX_TIME, HYDROGEL_RELAXED_FRACTION)   # the DEM's default
_SHARE = ("phi = 0.4 was chosen for the experiment's share of clogs that end by "
          "themselves (dem_reference/data/relax_study/PLAN.md)")
INHERITED = {
    "release.permanent_soft": _SHARE,
    "release.permanent_per_hard": _SHARE,
    "release.scale": "tau = 2 s was set at the experiment's time scale of seconds",
}


def _hydrogel_law(records, set_path: Path):
    """(relax_time, relaxed_fraction) of the hydrogel in the first record a set names
    (a path relative to the working directory or to the repository of a built-in set),
    or None (no record readable, or the elastic law)."""
    from clogmodel.record import hydrogel_law, record_meta
    if not records:
        return None
    parents = set_path.resolve().parents
    places = [Path(records[0])] + ([parents[2] / records[0]] if len(parents) > 2 else [])
    for d in places:
        meta = record_meta(d)
        if meta:
            return hydrogel_law(meta)
    return None


def _names(records) -> str:
    if not records:
        return "records not named in [meta]"
    names = [Path(r).name or str(r) for r in records]
    return ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")


def _origin(records) -> str:
    """"DEM" when every record named is a DEM record on this machine, else "records"."""
    if not records:
        return "records"
    for r in records:
        p = Path(r) / "record.json"
        try:
            if json.loads(p.read_text()).get("engine") != "dem_reference":
                return "records"
        except (OSError, ValueError):
            return "records"
    return "DEM"


def verdict(value, se, band) -> str:
    """The verdict rule (module docstring, VERDICT_RULE)."""
    if value is None or not math.isfinite(value):
        return "no data"
    s = se if se is not None and math.isfinite(se) else 0.0
    lo, hi = value - 2 * s, value + 2 * s
    b0, b1 = band
    if hi < b0 or lo > b1:
        return "disagrees"
    if (hi - lo) > (b1 - b0):
        return "inconclusive"
    if b0 <= lo and hi <= b1:
        return "agrees"
    return "inconclusive"
