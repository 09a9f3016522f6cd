"""Fit the reduced model to the relax campaign's fit parts: the set ``dem`` on the
relaxing DEM (PLAN.md); refuses unfinished parts unless --partial with another --out.

    python calibration/data/relax_campaign/make_dem_set.py
    python calibration/data/relax_campaign/make_dem_set.py --partial --out /tmp/x.toml --fit-dir /tmp/fit

The fit is :mod:`calibration.campaign.relax_set`.
"""
import sys

from calibration.campaign.relax_set import main

if __name__ == "__main__":
    sys.exit(main())
