#!/bin/sh
# Every campaign the write-up reads, rerun on this checkout's code into runs/final/<name>/,
# one after another (analysis/README.md §Regenerating this write-up). Resumable: a campaign
# skips the runs whose logs are complete, so after an interruption the same command goes on.
# The real-time campaign goes last: it times the wall clock, so run it on an idle machine
# (REALTIME=0 leaves it out). Afterwards:
#     python analysis/render.py --from-runs runs/final && python analysis/render.py
set -e
out=${OUT:-runs/final}
jobs=${JOBS:-2}
mkdir -p "$out"
for c in fig5 stacks stacks_forces fig5_mujoco fig5_piqp inertial inertial_mujoco \
         robustness_engines robustness_engines_mujoco paths projectile projectile_piqp \
         projectile_nodes projectile_path projectile_authors projectile_authors_05mm static sudden \
         sudden_piqp guards_off guards_off_projectile slack_exact slack_soft slack_authors \
         slack_soft_unscaled slippery latency_guard latency_compensated latency_compensated_lag \
         robustness; do
    start=$(date +%s)
    upright campaign "analysis/$c.yaml" --out "$out" -j "$jobs"
    echo "$c $(( $(date +%s) - start )) s" >> "$out/wall_times.txt"
done
if [ "${REALTIME:-1}" != 0 ]; then
    start=$(date +%s)
    upright campaign analysis/realtime.yaml --out "$out" -j 1
    echo "realtime $(( $(date +%s) - start )) s" >> "$out/wall_times.txt"
fi
