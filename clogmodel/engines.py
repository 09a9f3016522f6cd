"""Engines and ``clog`` subcommands register through entry points; nothing here names
a package above the vocabulary.

Two entry-point groups (declared in pyproject.toml, read with importlib.metadata, as
pytest and dask find their plugins):

``clogsim.engines``
    ``NAME = "module"``: an engine module. Every engine has
    ``simulate(scene, params=None, seed=0, **options) -> Record`` (SI units: the
    scene in [m], [kg], [Pa]; the record's times in [s]). An engine whose runs take
    long also has ``simulate_resumable(scene, seed, duration, work_dir,
    checkpoint_every, *, flush_wait=None) -> Record``: it keeps its state in
    ``work_dir`` so that a run killed at any point continues there, bit for bit, when
    called again; and ``discard(work_dir)`` removes that state once the caller has
    saved the record. ``flush_wait`` [s] (both calls; a sweep passes it when it sets
    ``release.flush_wait``): the experiment's protocol, a stop flushed once it has
    lasted that long.
    Built in: ``clogmodel`` (the reduced model), ``dem_reference`` (the DEM).

``clogsim.commands``
    ``NAME = "module:register"``: ``register(subparsers)`` adds subcommands to
    ``clog`` (the DEM's ``clog dem``, calibration's ``clog calibrate``/``validate``/
    ``tradeoff``, ``clog paper``).

So the layers stay one way: the vocabulary (Scene, Record, statistics, laws) at the
bottom imports nothing of ours; engines import only it; calibration reads records and
asks this registry for an engine by name when it must run one (validation, the
speed/accuracy trade); the face (``clog``, sweeps, the paper) sits on top.
"""
from __future__ import annotations

from importlib import metadata

__all__ = ["ENGINE_GROUP", "COMMAND_GROUP", "engine", "engine_names", "command_registrars"]

ENGINE_GROUP = "clogsim.engines"
COMMAND_GROUP = "clogsim.commands"


class EngineError(LookupError):
    """An engine name that no installed package registers."""


def _entries(group: str) -> dict:
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def engine_names() -> tuple[str, ...]:
    """Names of the installed engines, sorted."""
    return tuple(sorted(_entries(ENGINE_GROUP)))


def engine(name: str):
    """The engine module registered as ``name`` (see the module docstring)."""
    eps = _entries(ENGINE_GROUP)
    if name not in eps:
        known = ", ".join(sorted(eps)) or "none: is the package installed (pip install -e .)?"
        raise EngineError(f"engine {name!r} is not installed (engines: {known})")
    return eps[name].load()


def command_registrars() -> list:
    """``register(subparsers)`` functions of every installed command group, in the
    order the entry points declare them. A group whose package is missing (an
    optional dependency not installed) is left out."""
    out = []
    for ep in _entries(COMMAND_GROUP).values():
        try:
            out.append(ep.load())
        except ModuleNotFoundError as e:
            if e.name and ep.value.split(":")[0].startswith(e.name):
                continue
            raise
    return out
