#!/usr/bin/env bash
# On a CUDA host, in one call: per variant (native/ with bench/variants patches, as in
# tools/gpu_ab.sh; "base" is native/ as it is) its build for this card, the GPU tests, and the
# pool probe (bench/probes/pool_profile.py: dense against pool frames per filter, in turn) at
# nbody 1024^3 and 2048^3; then, where Nsight Compute is installed, its warp-state and memory
# sections for the first variant's launches at 1024^3 (one frame each).
#   VARIANTS="base swrec" bash tools/gpu_pool.sh
# TESTED="base" runs the GPU tests for those variants only (default: all); GPU_TESTS picks the
# test files (default: tests/gpu).
# Logs go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/ (tools/stage_gpu_data.sh).
. "$(dirname "$0")/gpu_run.sh"
export HYVOL_DATA=$PWD/gpu-data
variants=${VARIANTS:-base}
for v in $variants; do build_variant /tmp/hyvol-pool $v & done; wait; el build
for v in $variants; do
  [[ -d /tmp/hyvol-pool/$v/site/hyvol ]] || continue
  export PYTHONPATH=/tmp/hyvol-pool/$v/site
  if [[ " ${TESTED:-$variants} " == *" $v "* ]]; then
    timeout 200 python3 -m pytest -q ${GPU_TESTS:-tests/gpu} -p no:cacheprovider > $W/gpu_tests_$v.log 2>&1; tail -2 $W/gpu_tests_$v.log | sed "s/^/[$v] /"; el tests_$v
  fi
  for s in ${POOL_SCENES:-nbody-1024 nbody-2048}; do
    POOL_CSV=$W/pool_profile.csv POOL_KERNELS=$v timeout 150 python3 bench/probes/pool_profile.py $s 2160 hybrid-pc ${REPEAT:-10} > $W/pool_${v}_$s.log 2>&1
    sed "s/^/[$v] /" $W/pool_${v}_$s.log; el ${v}_$s
  done
done
if which ncu > /dev/null 2>&1; then
  PYTHONPATH=/tmp/hyvol-pool/${variants%% *}/site timeout ${NCU_S:-150} ncu --section WarpStateStats --section SchedulerStats \
    --section Occupancy --section LaunchStats --section MemoryWorkloadAnalysis -k regex:march -c 10 \
    python3 bench/probes/pool_profile.py nbody-1024 2160 hybrid-pc 1 > $W/ncu.log 2>&1; tail -3 $W/ncu.log
else echo "no ncu on this host"; fi; el ncu
