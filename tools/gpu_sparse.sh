#!/usr/bin/env bash
# On a CUDA host, in one call of at most ten minutes: the engine built for this card, the two
# probes (texture-unit atlas coordinates, image copy by host memory), the sparse-storage GPU
# tests, `bench bricks` at nbody 1024^3 and 2048^3, `bench pixels`, then the CUDA equality tests
# with the time left. Logs and CSVs go to $OUT; needs gpu-data/ (tools/stage_gpu_data.sh).
t0=$(date +%s); el(){ echo "== $1 at $(( $(date +%s) - t0 )) s" | tee -a $OUT/steps.log; }
nvidia-smi --query-gpu=name,memory.total,compute_cap --format=csv > $OUT/card.txt; cat $OUT/card.txt
bash tools/gpu_build.sh $OUT/build.log || exit 1; el build
nvcc -O2 -arch=native -o /tmp/probe bench/probes/hw_atlas_coords.cu > $OUT/probe_build.log 2>&1 && timeout 30 /tmp/probe > $OUT/hw_atlas_coords.log 2>&1; tail -15 $OUT/hw_atlas_coords.log; el probe
nvcc -O2 -o /tmp/image_copy bench/probes/image_copy.cu && timeout 30 /tmp/image_copy > $OUT/image_copy.csv; cat $OUT/image_copy.csv; el copy_probe
export HYVOL_DATA=$PWD/gpu-data
timeout 170 python3 -m pytest -q --maxfail=6 tests/gpu/test_render_cuda_sparse.py -p no:cacheprovider > $OUT/sparse_tests.log 2>&1; tail -30 $OUT/sparse_tests.log; el sparse_tests
if grep -q failed $OUT/sparse_tests.log; then
  HYVOL_HW_FRAC_ROUND=1 timeout 90 python3 -m pytest -q tests/gpu/test_render_cuda_sparse.py -k hw -p no:cacheprovider > $OUT/sparse_tests_round.log 2>&1; tail -8 $OUT/sparse_tests_round.log; el round
fi
timeout 150 python3 -m hyvol bench bricks --datasets nbody-1024 --repeat 5 --results $OUT --no-plot > $OUT/bench_bricks.log 2>&1; tail -8 $OUT/bench_bricks.log; el bricks1024
timeout 90 python3 -m hyvol bench pixels --datasets nbody-1024 --repeat 20 --results $OUT > $OUT/bench_pixels.log 2>&1; tail -6 $OUT/bench_pixels.log; el pixels
timeout 200 python3 -m hyvol bench bricks --datasets nbody-2048 --repeat 5 --results $OUT/b2048 --no-plot > $OUT/bench_bricks2048.log 2>&1; tail -8 $OUT/bench_bricks2048.log; el bricks2048
left=$(( 585 - ($(date +%s) - t0) ))
[ $left -gt 40 ] && timeout $left python3 -m pytest -q tests/gpu/test_render_cuda.py -k "equals_naive_on_cuda or saved_warp" -p no:cacheprovider > $OUT/cuda_tests.log 2>&1; tail -5 $OUT/cuda_tests.log; el cuda_tests
