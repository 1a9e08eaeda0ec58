#!/usr/bin/env bash
# Build and install the engine for this host's card (one architecture: a fast build).
# Usage: tools/gpu_build.sh LOG; on failure prints the log's tail and exits 1.
set -o pipefail
cd "$(dirname "$0")/.."
log=${1:-/tmp/hyvol-build.log}
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
t0=$(date +%s)
CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=$(nproc) \
  python3 -m pip install -q --no-build-isolation --no-deps ./native > "$log" 2>&1 \
  || { tail -40 "$log"; exit 1; }
echo "== built in $(( $(date +%s) - t0 )) s"
