"""dem_reference: a numba Hertz-Mindlin DEM of the quasi-2D silo (see issue: DEM physics)."""
