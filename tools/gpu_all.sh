#!/usr/bin/env bash
# On a CUDA host, in one call of at most TOTAL_S seconds (default 570): build the engine for
# its card, the GPU tests, the index build at the host's cores (`hyvol bench build`), then the
# render benchmark with whatever time is left (TEST_RESERVE and BUILD_RESERVE: seconds kept
# back from the tests and the index build for the parts after them). Everything lands in $OUT as gpu_all.tgz plus
# the logs. Volumes come from $HYVOL_DATA (default gpu-data/, see tools/stage_gpu_data.sh).
set -o pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1 HYVOL_DATA=${HYVOL_DATA:-$PWD/gpu-data}
OUT=${OUT:-$PWD/gpu-out}; R="$OUT/results"; mkdir -p "$R"
t0=$(date +%s); total=${TOTAL_S:-570}
left() { echo $(( total - ($(date +%s) - t0) )); }
# cap MAX RESERVE: MAX seconds, or fewer so that RESERVE seconds stay for what follows (at least 1).
cap() { local l; l=$(( $(left) - ${2:-0} )); (( l < 1 )) && l=1; (( l < $1 )) && echo "$l" || echo "$1"; }
nvidia-smi --query-gpu=name,driver_version,memory.total,compute_cap --format=csv,noheader | tee "$R/card.txt"
card=$(head -1 "$R/card.txt" | tr 'A-Z' 'a-z' | grep -o 'h[0-9]00' || echo gpu)
bash tools/gpu_build.sh "$R/build.log" || exit 1
(cd /tmp && timeout "$(cap "${TEST_S:-120}" "${TEST_RESERVE:-200}")" python3 -m pytest -q -p no:cacheprovider -rsP --durations=8 \
  "$OLDPWD/tests/gpu" 2>&1 | tee "$R/gpu_tests_$card.log" | tail -40)
echo "== tests done at $(( $(date +%s) - t0 )) s"
# NO_BENCH_BUILD=1 leaves the index build out (it does not change with the kernels).
[[ -n $NO_BENCH_BUILD ]] || timeout "$(cap "${BUILD_S:-110}" "${BUILD_RESERVE:-90}")" python3 -m hyvol bench build \
  --sizes 256,512,1024,2048 --repeat 2 --no-study --results "$R" --data "$HYVOL_DATA" 2>&1 | tee "$R/bench_build.log" | tail -25
echo "== bench build done at $(( $(date +%s) - t0 )) s"
timeout "$(cap 600 15)" python3 -m hyvol bench render --data "$HYVOL_DATA" --results "$R" --repeat 2 \
  --datasets "${DS:-aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024,nbody-2048}" 2>&1 \
  | tee "$R/bench_render.log" | tail -60
echo "== render done at $(( $(date +%s) - t0 )) s"
(cd "$OUT" && tar czf gpu_all.tgz results && cp results/*.log . 2>/dev/null; rm -rf results)
