#!/bin/sh
# Every campaign the write-up reads, rerun on this checkout's code into runs/final/<name>/,
# one after another, the short ones first (analysis/README.md §Regenerating this write-up). Resumable: a campaign
# skips the runs whose logs are complete, so after an interruption the same command goes on.
# The real-time campaign and the bench go last: they time the wall clock, so run them on an idle
# machine (REALTIME=0 leaves both out). The plans from home (results/plans.csv) are remade too.
# Afterwards:
#     python analysis/render.py --from-runs runs/final && python analysis/render.py
out=${OUT:-runs/final}
status=0
jobs=${JOBS:-2}
mkdir -p "$out"
for c in fig5 stacks stacks_forces inertial projectile paths static sudden sudden_piqp projectile_piqp \
         slack_exact slack_soft slack_authors slack_soft_unscaled slippery latency_guard \
         latency_compensated latency_compensated_lag guards_off guards_off_projectile projectile_nodes \
         projectile_path projectile_authors projectile_authors_05mm robustness_engines \
         robustness_engines_mujoco inertial_mujoco fig5_mujoco fig5_piqp robustness; do
    start=$(date +%s)
    # a campaign with a failed run exits 1: note it and go on (a rerun of this script retries it)
    upright campaign "analysis/$c.yaml" --out "$out" -j "$jobs" || { status=1; echo "$c: some runs failed"; }
    echo "$c $(( $(date +%s) - start )) s" >> "$out/wall_times.txt"
done
python analysis/tools/plans.py || status=1
if [ "${REALTIME:-1}" != 0 ]; then
    start=$(date +%s)
    upright campaign analysis/realtime.yaml --out "$out" -j 1 || status=1
    echo "realtime $(( $(date +%s) - start )) s" >> "$out/wall_times.txt"
    python analysis/tools/bench.py || status=1   # results/bench.json, three rounds
fi
exit $status
