"""calibration: fit the reduced model to DEM or experimental records."""
