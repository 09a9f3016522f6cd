"""clogmodel: a stochastic reduced-order model of silo discharge and clogging for
mixtures of soft (hydrogel) and hard frictional grains, after Wang et al., "Silo
discharge of mixtures of soft and rigid grains".

The shared vocabulary of the project lives here too: :class:`Scene` (read by every
engine) and :class:`Record` (written by every engine, read by calibration and paper).
"""
__version__ = "0.1.0"

from .scene import Scene, Silo, Species, PairProps, WallProps, SceneError, pair_key  # noqa: E402
from .params import Params, default_params, params_from_dict  # noqa: E402
from .record import Record, load_record, RecordError  # noqa: E402
from .model import simulate, simulate_many, simulate_summary, derive_seeds  # noqa: E402
from .scenefile import load_scene_file, apply_overrides  # noqa: E402
from . import analysis  # noqa: E402

__all__ = ["Scene", "Silo", "Species", "PairProps", "WallProps", "SceneError", "pair_key",
           "Params", "default_params", "params_from_dict", "Record", "load_record",
           "RecordError", "simulate", "simulate_many", "simulate_summary", "derive_seeds", "load_scene_file",
           "apply_overrides", "analysis", "__version__"]
