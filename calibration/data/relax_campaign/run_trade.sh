#!/bin/bash
# The trade's DEM runs of PLAN.md addendum 4 on two single-thread workers, resumable:
# run it again after a stop and each run continues from its checkpoint (finished runs
# are skipped). Records in out/trade/LEVEL/fillSEED (kept in git at each stop); logs
# in out/trade/worker_{0,1}.log. The rule's extra fills, for the levels that need them:
#   FILLS="35 36" LEVELS="reference_relaxing_single elastic_multirate" bash run_trade.sh
#   setsid nohup bash calibration/data/relax_campaign/run_trade.sh &
cd "$(dirname "$0")/../../.."
here=calibration/data/relax_campaign
out=$here/out/trade
clog=${CLOG:-.venv/bin/clog}
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
# one DEM for the whole campaign, bit for bit (dem_bits.py; PLAN.md addendum 5)
if [ -z "${ALLOW_OTHER_BITS:-}" ]; then
    "${PY:-$(dirname "$clog")/python}" $here/dem_bits.py --check || exit 1
fi
scene=(--set silo.orifice=0.012 --set mixture.x_hf=0.1 --set pairs.hyd-hf.friction=0.2
       --set walls.hyd.bottom_friction=0.2 --set silo.width=0.15 --set fill.grains=2250
       --set species.hyd.relax_time=2.0 --set release.flush_wait=8.0)
fills=${FILLS:-31 32 33 34}
levels=" ${LEVELS:-reference_relaxing_single elastic_multirate relaxing_multirate} "
jobs=()
for s in $fills; do
    [[ $levels == *" reference_relaxing_single "* ]] &&
        jobs+=("reference_relaxing_single $s --set species.hyd.relaxed_fraction=0.4 --substeps 1")
    [[ $levels == *" elastic_multirate "* ]] &&
        jobs+=("elastic_multirate $s --set species.hyd.relaxed_fraction=1")
    # the relaxing multirate level: the fit part's two records of this scene + 31, 32
    [[ $levels == *" relaxing_multirate "* ]] && [ "$s" != 33 ] && [ "$s" != 34 ] &&
        jobs+=("relaxing_multirate $s --set species.hyd.relaxed_fraction=0.4")
done
mkdir -p "$out"
worker() {
    local k=$1 i=0
    for job in "${jobs[@]}"; do
        if [ $((i % 2)) -eq "$k" ]; then
            set -- $job
            level=$1 seed=$2
            shift 2
            dir=$out/$level/fill$seed
            mkdir -p "$out/$level"
            if [ -f "$dir/record.json" ]; then
                :
            elif [ -f "$out/$level/.fill$seed.run/args.json" ]; then
                $clog dem run --resume "$dir" --threads 1 --no-progress
            else
                $clog dem run "${scene[@]}" "$@" --seed "$seed" --duration 600 \
                    --checkpoint-every 5 --threads 1 --no-progress --out "$dir"
            fi
        fi
        i=$((i + 1))
    done
}
# WORKERS="0" runs worker 0's half alone (the other core busy with another part)
for k in ${WORKERS:-0 1}; do
    ( worker $k ) >> "$out/worker_$k.log" 2>&1 &
done
wait
