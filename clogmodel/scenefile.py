"""Scene files (TOML) and command-line overrides.

A scene file may hold the scene sections (silo, fill, mixture, species, pairs,
walls) and any model-parameter sections (pressure, flow, blocking, reservoir, arch,
release, run, analysis); see ``examples/scene.toml``. Whatever it leaves out keeps
the built-in default.
"""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Iterable, Mapping

from .params import PARAM_SECTIONS, Params, default_params, params_from_dict
from .scene import SCENE_SECTIONS, Scene, SceneError, scene_from_dict

__all__ = ["load_scene_file", "split_sections", "apply_overrides", "parse_override",
           "build"]


def split_sections(d: Mapping) -> tuple[dict, dict]:
    """Split a TOML dict into (scene part, params part); unknown sections raise."""
    scene_d, params_d = {}, {}
    for k, v in d.items():
        if k in SCENE_SECTIONS:
            scene_d[k] = v
        elif k in PARAM_SECTIONS:
            params_d[k] = v
        else:
            raise SceneError(f"{k}: unknown section (scene: {', '.join(SCENE_SECTIONS)}; "
                             f"model: {', '.join(PARAM_SECTIONS)})")
    return scene_d, params_d


def _read_toml(path) -> dict:
    p = Path(path)
    try:
        with open(p, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise SceneError(f"{p}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{p}: not valid TOML ({e})") from None


def parse_override(text: str) -> tuple[list[str], object]:
    """'section.key=value' -> (['section', 'key'], value); the value is read as a
    TOML value (numbers, true/false, inf, [lists], "strings") or else as a bare string."""
    if "=" not in text:
        raise SceneError(f"--set {text!r}: expected section.key=value")
    key, raw = text.split("=", 1)
    parts = [p.strip() for p in key.strip().split(".")]
    if len(parts) < 2 or not all(parts):
        raise SceneError(f"--set {text!r}: the key must be section.key (e.g. silo.orifice)")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return parts, value


def apply_overrides(d: dict, overrides: Iterable[str]) -> dict:
    """Apply 'a.b.c=value' overrides to a nested dict (a copy is returned)."""
    import copy
    out = copy.deepcopy(dict(d))
    for text in overrides:
        parts, value = parse_override(text)
        node = out
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise SceneError(f"--set {text!r}: {p} is a value, not a section")
            node = nxt
        node[parts[-1]] = value
    return out


def build(d: Mapping, base_params: Params | None = None) -> tuple[Scene, Params]:
    """Nested dict (scene + model sections) -> (Scene, Params)."""
    scene_d, params_d = split_sections(d)
    return scene_from_dict(scene_d), params_from_dict(params_d, base=base_params)


def load_scene_file(path=None, overrides: Iterable[str] = (), params_file=None
                    ) -> tuple[Scene, Params]:
    """Read a scene TOML (None: the built-in default scene), apply overrides and an
    optional parameter file (e.g. from ``clog calibrate``); returns (Scene, Params).
    Precedence: built-in defaults < params_file < scene file < overrides."""
    base = default_params()
    if params_file is not None:
        pd_ = _read_toml(params_file)
        _, only_params = split_sections({k: v for k, v in pd_.items() if k != "meta"})
        base = params_from_dict(only_params, base=base)
    d = _read_toml(path) if path is not None else {}
    d = apply_overrides(d, overrides)
    return build(d, base)
