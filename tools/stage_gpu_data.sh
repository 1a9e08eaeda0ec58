#!/usr/bin/env bash
# Copy the test volumes into gpu-data/ for a CUDA host that has neither the shared data folder
# nor OpenVDB: the two raw files as they are, smoke.vdb as an .npy of its voxels, and the
# NanoVDB peer's sources (gpu-data/nanovdb-peer, built there by tools/gpu_peers.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
src=${1:-../shared/data}
mkdir -p gpu-data
cp -f "$src"/aneurism_256x256x256_uint8.raw "$src"/bonsai_256x256x256_uint8.raw gpu-data/
${STAGE_PY:-.venv/bin/python} -c "import sys, numpy as np, hyvol; np.save('gpu-data/smoke.npy', np.asarray(hyvol.load(sys.argv[1]).data))" "$src/smoke.vdb"
peer=${2:-$src/../peers/nanovdb}
[ -d "$peer" ] && { rm -rf gpu-data/nanovdb-peer; cp -r "$peer" gpu-data/nanovdb-peer; }
du -sh gpu-data
