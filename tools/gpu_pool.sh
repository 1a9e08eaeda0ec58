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
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
variants=${VARIANTS:-base}
repo=$PWD
build() {  # variant $1 into /tmp/hyvol-pool/$1/site
  local v=$1 d=/tmp/hyvol-pool/$1
  rm -rf "$d" && mkdir -p "$d" && cp -r native "$d/" && rm -rf "$d/native/build"
  for p in ${v//+/ }; do
    [[ $p == base ]] || (cd "$d" && patch -s -p1 < "$repo/bench/variants/$p.patch") || { echo "[$v] $p.patch does not apply"; return 1; }
  done
  CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=8 \
    python3 -m pip install -q --no-build-isolation --no-deps --target "$d/site" "$d/native" > $W/build_$v.log 2>&1 \
    || { echo "[$v] build failed:"; tail -5 $W/build_$v.log; return 1; }
}
for v in $variants; do build $v & done; wait; el build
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
