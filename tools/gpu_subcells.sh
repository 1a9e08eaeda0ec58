#!/usr/bin/env bash
# On a CUDA host, in one call of at most ten minutes: the engine built for this card, the GPU
# tests, the sub-cell probe (hybrid-pc with and without its 4^3 walk and its block walk, kd-deep) on the repository's
# scenes at 2160^2, and the pool profile (dense, pool, grouped atlas) at nbody 1024^3. Logs and
# CSVs go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/ (tools/stage_gpu_data.sh).
. "$(dirname "$0")/gpu_run.sh"
bash tools/gpu_build.sh $W/build.log || exit 1; el build
export HYVOL_DATA=$PWD/gpu-data PYTHONUNBUFFERED=1
timeout ${TESTS_S:-260} python3 -m pytest -q -x tests/gpu -p no:cacheprovider > $W/cuda_tests.log 2>&1; tail -15 $W/cuda_tests.log; el cuda_tests
timeout ${SUB_S:-170} python3 bench/probes/sub_cells.py ${SUB_SCENES:-aneurism,bonsai,smoke,nbody-1024,nbody-2048} 2160 cuda 7 $W > $W/sub_cells.log 2>&1; cat $W/sub_cells.log | tail -32; el sub_cells
left=$(( 585 - ($(date +%s) - t0) ))
[ $left -gt 30 ] && timeout $left python3 bench/probes/pool_profile.py nbody-1024 2160 hybrid-pc 10 > $W/pool_profile.log 2>&1; tail -12 $W/pool_profile.log; el pool_profile
