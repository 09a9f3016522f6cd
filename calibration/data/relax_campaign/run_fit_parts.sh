#!/bin/bash
# The fit parts of PLAN.md on two single-thread workers (the two cores), resumable:
# run it again after a stop and each sweep continues from its checkpoints and
# finished records. Output beside this plan (out/PART, kept in git at each stop so
# that the campaign spans working blocks); logs in out/worker_{A,B}.log.
#   setsid nohup bash calibration/data/relax_campaign/run_fit_parts.sh &
cd "$(dirname "$0")/../../.."
here=calibration/data/relax_campaign
clog=${CLOG:-.venv/bin/clog}
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
# one DEM for the whole campaign, bit for bit (dem_bits.py; PLAN.md addendum 5)
if [ -z "${ALLOW_OTHER_BITS:-}" ]; then
    "${PY:-$(dirname "$clog")/python}" $here/dem_bits.py --check || exit 1
fi
# each worker goes on to fit_width when its own part is done (the records cost 1-55 min
# each, the 11 mm, 10 % ones the most); the second to get there finds it taken (its
# lock) and stops
( $clog sweep $here/fit.toml --out $here/out/fit --workers 1 --quiet &&
  $clog sweep $here/fit_width.toml --out $here/out/fit_width --workers 1 --quiet ) \
    >> $here/out/worker_A.log 2>&1 &
( $clog sweep $here/fit_friction.toml --out $here/out/fit_friction --workers 1 --quiet &&
  $clog sweep $here/fit_width.toml --out $here/out/fit_width --workers 1 --quiet ) \
    >> $here/out/worker_B.log 2>&1 &
wait
