#!/bin/bash
# The held-out parts of PLAN.md on two single-thread workers (the two cores),
# resumable: run it again after a stop and each sweep goes on from its checkpoints and
# finished records. Each worker walks the same list, longest part first, and skips a
# part the other holds (its lock refuses it at once), so the two share the list without
# a schedule. Output beside this plan (out/PART, kept in git at each stop); logs in
# out/held_{A,B}.log. The plan runs them only once the set fitted to the fit parts is
# written and committed: refused before (clogmodel/data/dem.toml's meta generator must be
# this campaign's make script, and the file committed as it is).
#   setsid nohup bash calibration/data/relax_campaign/run_held_parts.sh &
cd "$(dirname "$0")/../../.."
here=calibration/data/relax_campaign
clog=${CLOG:-.venv/bin/clog}
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
# one DEM for the whole campaign, bit for bit (dem_bits.py; PLAN.md addendum 5)
if [ -z "${ALLOW_OTHER_BITS:-}" ]; then
    "${PY:-$(dirname "$clog")/python}" $here/dem_bits.py --check || exit 1
fi
set_file=clogmodel/data/dem.toml
if ! grep -q '^generator = "calibration/data/relax_campaign' $set_file ||
   ! git diff --quiet HEAD -- $set_file; then
    echo "run_held_parts.sh: $set_file is not the committed set of this campaign;" \
         "fit it first (make_dem_set.py) and commit it (PLAN.md: held out, run only after)" >&2
    exit 1
fi
parts=${PARTS:-held_fills held_D held_width held_x}
worker() {
    for part in $parts; do
        $clog sweep $here/$part.toml --out $here/out/$part --workers 1 --quiet
    done
}
# WORKERS=1: one worker alone (the other core busy with the trade's runs); LOG names its log
worker >> $here/out/${LOG:-held_A}.log 2>&1 &
if [ "${WORKERS:-2}" -ge 2 ]; then
    sleep 20   # the first worker takes the first part's lock
    worker >> $here/out/held_B.log 2>&1 &
fi
wait
