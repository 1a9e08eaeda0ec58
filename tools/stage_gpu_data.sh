#!/usr/bin/env bash
# Copy the test volumes into gpu-data/ for a CUDA host that has neither the shared data folder
# nor OpenVDB: the two raw files as they are, smoke.vdb as an .npy of its voxels.
set -euo pipefail
cd "$(dirname "$0")/.."
src=${1:-../shared/data}
mkdir -p gpu-data
cp -f "$src"/aneurism_256x256x256_uint8.raw "$src"/bonsai_256x256x256_uint8.raw gpu-data/
.venv/bin/python -c "import sys, numpy as np, hyvol; np.save('gpu-data/smoke.npy', np.asarray(hyvol.load(sys.argv[1]).data))" "$src/smoke.vdb"
du -sh gpu-data
