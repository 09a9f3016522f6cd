"""dem_reference: a numba Hertz-Mindlin DEM of the quasi-2D silo (docs/dem.md).

SI units throughout: [m], [s], [kg], [Pa].

Layout:

- :mod:`dem_reference.contact`  pure pair laws (LIGGGHTS hertz / tangential history)
- :mod:`dem_reference.pergrain` the per-grain pieces the loops inline (walls, body force,
  a pair slot, kick and drift)
- :mod:`dem_reference.kernels`  the jitted loops: forces, velocity Verlet
- :mod:`dem_reference.multirate` the hard grains' stiff sub-steps
- :mod:`dem_reference.neighbors` the Verlet list
- :mod:`dem_reference.system`   :class:`System` (state + kernels), :class:`DEMSettings`,
  :func:`time_step_limit`, :class:`DEMError`
- :mod:`dem_reference.fill`     :func:`fill`, :class:`Packing` (re-exported by silo)
- :mod:`dem_reference.protocol` :class:`Protocol` (re-exported by silo)
- :mod:`dem_reference.silo`     :func:`discharge`: the paper's experiment and its
  :class:`clogmodel.Record`
- :mod:`dem_reference.arch`     arch over a blocked orifice
- :mod:`dem_reference.cli`      ``clog dem run``

Quick start::

    from clogmodel import Scene, Silo
    from dem_reference import discharge
    rec = discharge(Scene(silo=Silo(width=0.1, orifice=0.012), grains=600), seed=1,
                    duration=5.0)

Names are imported lazily so that ``clog`` starts without loading numba.
"""
_API = {
    "System": "system", "DEMSettings": "system", "DEMError": "system",
    "DEMSettingsError": "system", "time_step_limit": "system",
    "fill": "silo", "discharge": "silo", "simulate": "silo", "Packing": "silo",
    "Protocol": "silo", "fill_height": "silo", "find_arch": "arch",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_API[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
