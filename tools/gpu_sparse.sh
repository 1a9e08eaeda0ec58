#!/usr/bin/env bash
# On a CUDA host, in one call of at most ten minutes: the engine built for this card, the two
# probes (texture-unit atlas coordinates, image copy by host memory), the GPU tests,
# `bench bricks` at nbody 1024^3 and 2048^3 and `bench pixels`. Logs and CSVs go to $OUT/run,
# packed into $OUT/run.tgz; needs gpu-data/ (tools/stage_gpu_data.sh).
. "$(dirname "$0")/gpu_run.sh"
bash tools/gpu_build.sh $W/build.log || exit 1; el build
nvcc -O2 -arch=native -o /tmp/probe bench/probes/hw_atlas_coords.cu > $W/probe_build.log 2>&1 && timeout 30 /tmp/probe > $W/hw_atlas_coords.log 2>&1; tail -4 $W/hw_atlas_coords.log; el probe
nvcc -O2 -o /tmp/image_copy bench/probes/image_copy.cu && timeout 30 /tmp/image_copy > $W/image_copy.csv; el copy_probe
export HYVOL_DATA=$PWD/gpu-data
timeout 200 python3 -m pytest -q -x tests/gpu/test_render_cuda_sparse.py -p no:cacheprovider > $W/sparse_tests.log 2>&1; tail -12 $W/sparse_tests.log; el sparse_tests
timeout 150 python3 -m hyvol bench bricks --datasets nbody-1024 --repeat 5 --results $W --no-plot > $W/bench_bricks.log 2>&1; tail -9 $W/bench_bricks.log; el bricks1024
timeout 90 python3 -m hyvol bench pixels --datasets nbody-1024 --repeat 20 --results $W > $W/bench_pixels.log 2>&1; tail -3 $W/bench_pixels.log; el pixels
timeout 200 python3 -m hyvol bench bricks --datasets nbody-2048 --repeat 5 --results $W/b2048 --no-plot > $W/bench_bricks2048.log 2>&1; tail -9 $W/bench_bricks2048.log; el bricks2048
left=$(( 585 - ($(date +%s) - t0) ))
[ $left -gt 40 ] && timeout $left python3 -m pytest -q tests/gpu -p no:cacheprovider --ignore=tests/gpu/test_render_cuda_sparse.py > $W/cuda_tests.log 2>&1; tail -8 $W/cuda_tests.log; el cuda_tests
