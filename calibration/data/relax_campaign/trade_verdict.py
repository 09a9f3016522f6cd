"""The trade of PLAN.md addendum 4, judged by its rule: writes trade.md and trade.csv
beside the plan, and the command for the fills the rule asks for.

    python calibration/data/relax_campaign/trade_verdict.py [--runs 64] [--params dem]

The analysis is :mod:`calibration.campaign.relax_trade`.
"""
import sys

from calibration.campaign.relax_trade import main

if __name__ == "__main__":
    sys.exit(main())
