#!/usr/bin/env bash
# On a CUDA host, in one call: per variant (native/ with bench/variants patches, as in
# tools/gpu_pool.sh; "base" is native/ as it is) its build for this card, the lit-pixel probe
# (bench/probes/lit_pixels.py: whole frames against frames that set up only the rays that can
# meet the box, in turn) and the GPU tests (GPU_TESTS picks the files; TESTED the variants).
#   VARIANTS="base litdirty" bash tools/gpu_lit.sh
# Logs and CSVs go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/.
. "$(dirname "$0")/gpu_run.sh"
export HYVOL_DATA=$PWD/gpu-data PYTHONUNBUFFERED=1
variants=${VARIANTS:-base}
for v in $variants; do build_variant /tmp/hyvol-lit $v & done; wait; el build
for v in $variants; do
  [[ -d /tmp/hyvol-lit/$v/site/hyvol ]] || continue
  export PYTHONPATH=/tmp/hyvol-lit/$v/site
  mkdir -p $W/$v
  timeout ${PROBE_S:-200} python3 bench/probes/lit_pixels.py ${LIT_SCENES:-bonsai,aneurism,smoke,nbody-1024,nbody-2048} \
    2160 ${REPEAT:-9} $W/$v > $W/lit_pixels_$v.log 2>&1; grep -E " (hybrid-pc|naive) hw " $W/lit_pixels_$v.log | sed "s/^/[$v] /"; el probe_$v
done
for v in ${TESTED:-$variants}; do
  export PYTHONPATH=/tmp/hyvol-lit/$v/site
  timeout 150 python3 -m pytest -q -p no:cacheprovider ${GPU_TESTS:-tests/gpu} > $W/gpu_tests_$v.log 2>&1; tail -3 $W/gpu_tests_$v.log | sed "s/^/[$v] /"; el tests_$v
done
