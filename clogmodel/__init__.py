"""clogmodel: a stochastic reduced-order model of silo discharge and clogging for
mixtures of soft (hydrogel) and hard frictional grains, after Wang et al., "Silo
discharge of mixtures of soft and rigid grains".

The shared vocabulary of the project lives here too: :class:`Scene` (read by every
engine) and :class:`Record` (written by every engine, read by calibration and paper).

The names below are imported on first use (PEP 562), so ``import clogmodel`` costs
little and a command pays only for what it touches (pandas with the first record,
numba's cache with the first kernel call).
"""
__version__ = "0.1.0"

import importlib

# name -> submodule that defines it
_LAZY = {
    "Scene": "scene", "Silo": "scene", "Species": "scene", "PairProps": "scene",
    "WallProps": "scene", "SceneError": "scene", "pair_key": "scene",
    "Params": "params", "default_params": "params", "params_from_dict": "params",
    "Record": "record", "load_record": "record", "RecordError": "record",
    "simulate": "model", "simulate_many": "model", "simulate_summary": "model",
    "derive_seeds": "model",
    "load_scene_file": "scenefile", "apply_overrides": "scenefile",
}

__all__ = ["Scene", "Silo", "Species", "PairProps", "WallProps", "SceneError", "pair_key",
           "Params", "default_params", "params_from_dict", "Record", "load_record",
           "RecordError", "simulate", "simulate_many", "simulate_summary", "derive_seeds", "load_scene_file",
           "apply_overrides", "analysis", "__version__"]


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is not None:
        value = getattr(importlib.import_module(f".{mod}", __name__), name)
    elif name == "analysis":
        value = importlib.import_module(".analysis", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
