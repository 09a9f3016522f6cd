"""The relax campaign's held-out scenes against a set by the plan's verdict rules
(PLAN.md): writes holdout_validation.md beside this script.

    python calibration/data/relax_campaign/holdout_validation.py [--params dem] [--seeds 20]

The rules and their statistics are :mod:`calibration.campaign.relax_holdout`'s.
"""
import sys

from calibration.campaign.relax_holdout import main

if __name__ == "__main__":
    sys.exit(main())
