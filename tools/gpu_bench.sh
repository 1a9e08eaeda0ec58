#!/usr/bin/env bash
# On a CUDA host: the GPU benchmark set (`hyvol bench gpu`), building the engine first unless
# a working CUDA build is already installed. CSVs and the log go to $OUT, packed as gpu_bench.tgz
# (the results folder holds more files than a copy back may carry). BUDGET caps the set.
set -o pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1 HYVOL_DATA=${HYVOL_DATA:-$PWD/gpu-data}
OUT=${OUT:-$PWD/gpu-out}; mkdir -p "$OUT/results"
if ! (cd /tmp && python3 -c "import sys; from hyvol.rendering import cuda_status; sys.exit(not cuda_status()[0])") 2>/dev/null; then
  bash tools/gpu_build.sh "$OUT/build.log" || exit 1
fi
python3 -m hyvol bench gpu --data "$HYVOL_DATA" --results "$OUT/results" --budget "${BUDGET:-470}" ${ONLY:+--only "$ONLY"} 2>&1 \
  | tee "$OUT/bench_gpu.log"
rc=$?
(cd "$OUT" && tar czf gpu_bench.tgz results && rm -rf results)
exit $rc
