#!/usr/bin/env bash
# On a CUDA host: build the engine for its card, run the GPU tests, then the render benchmark.
# Logs and CSVs go to $OUT (default ./gpu-out). Volumes come from $HYVOL_DATA (default gpu-data/,
# see tools/stage_gpu_data.sh). Time caps per part: TEST_S, BENCH_S; datasets: DS.
set -o pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1 HYVOL_DATA=${HYVOL_DATA:-$PWD/gpu-data}
OUT=${OUT:-$PWD/gpu-out}; mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/card.txt"
card=$(head -1 "$OUT/card.txt" | tr 'A-Z' 'a-z' | grep -o 'h[0-9]00' || echo gpu)
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
t0=$(date +%s)
CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=$(nproc) \
  python3 -m pip install -q --no-build-isolation --no-deps ./native > "$OUT/build.log" 2>&1 \
  || { tail -40 "$OUT/build.log"; exit 1; }
echo "build $(( $(date +%s) - t0 )) s"
(cd /tmp && timeout "${TEST_S:-200}" python3 -m pytest -q -p no:cacheprovider -rs "$OLDPWD/tests/gpu" 2>&1 \
  | tee "$OUT/gpu_tests_$card.log" | tail -30)
timeout "${BENCH_S:-240}" python3 -m hyvol bench render --data "$HYVOL_DATA" --results "$OUT" --tag "$card" \
  --datasets "${DS:-aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024}" 2>&1 | tee "$OUT/bench_render_$card.log" | tail -20
