#!/usr/bin/env bash
# On a CUDA host: time the render benchmark (hw filter, the sparse sets) with the kernels
# launched in other thread-block shapes, each built from a scratch copy of native/ with only
# the launch shape changed. SHAPES: "X,Y ..." (default: the current 16,8 and three others).
# One log line per method and dataset, prefixed [X,Y]; CSVs in $OUT/bX,Y/.
set -o pipefail
cd "$(dirname "$0")/.."
export HYVOL_DATA=${HYVOL_DATA:-$PWD/gpu-data} PYTHONUNBUFFERED=1
OUT=${OUT:-$PWD/gpu-out}; mkdir -p "$OUT"
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
for shape in ${SHAPES:-16,8 8,8 8,16 32,4}; do
  rm -rf /tmp/hyvol-native && cp -r native /tmp/hyvol-native && rm -rf /tmp/hyvol-native/build
  sed -i "s/dim3 block(16, 8);/dim3 block(${shape/,/, });/" /tmp/hyvol-native/cuda/engine.cu
  grep -q "dim3 block(${shape/,/, });" /tmp/hyvol-native/cuda/engine.cu || { echo "[$shape] launch shape not found"; exit 1; }
  CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=$(nproc) \
    python3 -m pip install -q --no-build-isolation --no-deps /tmp/hyvol-native > "$OUT/build_$shape.log" 2>&1 \
    || { tail -5 "$OUT/build_$shape.log"; continue; }
  (cd /tmp && timeout 60 python3 -m hyvol bench render --data "$HYVOL_DATA" --results "$OUT/b$shape" --repeat 5 \
    --filters hw --datasets nbody-1024,nbody-2048,aneurism,bonsai --no-plot 2>&1 \
    | grep -E "(naive|grid|kd-deep|hybrid-pc) .* ms " | sed "s/^/[$shape] /")
done
echo "the installed engine is the last shape's: rebuild with tools/gpu_build.sh"
