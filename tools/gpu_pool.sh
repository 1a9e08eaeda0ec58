#!/usr/bin/env bash
# On a CUDA host, in one call: the engine built for this card, the GPU tests, the pool probe
# (bench/probes/pool_profile.py: dense against pool frames per filter, in turn) at nbody 1024^3
# and 2048^3, and, where Nsight Compute is installed, its warp-state and memory sections for
# the same launches at 1024^3 (one frame each). Logs go to $OUT/run, packed into $OUT/run.tgz;
# needs gpu-data/ (tools/stage_gpu_data.sh).
. "$(dirname "$0")/gpu_run.sh"
bash tools/gpu_build.sh $W/build.log || exit 1; el build
export HYVOL_DATA=$PWD/gpu-data
timeout 200 python3 -m pytest -q tests/gpu -p no:cacheprovider > $W/gpu_tests.log 2>&1; tail -4 $W/gpu_tests.log; el tests
for s in ${POOL_SCENES:-nbody-1024 nbody-2048}; do
  timeout 150 python3 bench/probes/pool_profile.py $s 2160 hybrid-pc ${REPEAT:-10} > $W/pool_$s.log 2>&1; cat $W/pool_$s.log; el $s
done
if which ncu > /dev/null 2>&1; then
  timeout ${NCU_S:-150} ncu --section WarpStateStats --section SchedulerStats --section Occupancy --section LaunchStats \
    --section MemoryWorkloadAnalysis -k regex:march -c 10 python3 bench/probes/pool_profile.py nbody-1024 2160 hybrid-pc 1 \
    > $W/ncu.log 2>&1; tail -3 $W/ncu.log
else echo "no ncu on this host"; fi; el ncu
