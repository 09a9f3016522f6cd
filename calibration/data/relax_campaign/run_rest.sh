#!/bin/bash
# What is left of the campaign after the fit parts, on the two cores, resumable: one
# worker runs the held-out parts and then the trade's second half, the other the
# trade's first half and then helps with the held-out parts (their sweeps' locks keep
# the two off the same part). Run it again after a stop; everything resumes.
#   CLOG=$PWD/.venv/bin/clog PYTHONPATH=$(realpath ../campaign) \
#       setsid nohup bash calibration/data/relax_campaign/run_rest.sh &
# (the pinned DEM of PLAN.md addendum 5; each script checks its fingerprint first)
cd "$(dirname "$0")"
( WORKERS=1 bash run_held_parts.sh; WORKERS=1 bash run_trade.sh ) &
sleep 30   # the held-out worker takes its first part's lock
( WORKERS=0 bash run_trade.sh; WORKERS=1 LOG=held_B bash run_held_parts.sh ) &
wait
