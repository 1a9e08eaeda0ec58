#!/usr/bin/env bash
# On a CUDA host, in one call: per variant (native/ with bench/variants patches, as in
# tools/gpu_pool.sh; "base" is native/ as it is) its build for this card, then the walk probe
# (bench/probes/sub_cells.py: hybrid-pc's walks, kd-deep and naive) run per variant in turn,
# twice (ROUNDS), so the spread between runs of one build shows beside the difference between builds.
#   VARIANTS="base preskip" WALK_SCENES=bonsai,nbody-1024 bash tools/gpu_walks_ab.sh
# Logs and each run's CSV go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/.
. "$(dirname "$0")/gpu_run.sh"
export HYVOL_DATA=$PWD/gpu-data PYTHONUNBUFFERED=1
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
variants=${VARIANTS:-base}
repo=$PWD
build() {  # variant $1 into /tmp/hyvol-walks/$1/site
  local v=$1 d=/tmp/hyvol-walks/$1
  rm -rf "$d" && mkdir -p "$d" && cp -r native "$d/" && rm -rf "$d/native/build"
  for p in ${v//+/ }; do
    [[ $p == base ]] || (cd "$d" && patch -s -p1 < "$repo/bench/variants/$p.patch") || { echo "[$v] $p.patch does not apply"; return 1; }
  done
  CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=8 \
    python3 -m pip install -q --no-build-isolation --no-deps --target "$d/site" "$d/native" > $W/build_$v.log 2>&1 \
    || { echo "[$v] build failed:"; tail -5 $W/build_$v.log; return 1; }
}
for v in $variants; do build $v & done; wait; el build
for round in $(seq ${ROUNDS:-2}); do
  for v in $variants; do
    [[ -d /tmp/hyvol-walks/$v/site/hyvol ]] || continue
    mkdir -p $W/$v-$round
    PYTHONPATH=/tmp/hyvol-walks/$v/site timeout ${EACH_S:-90} python3 bench/probes/sub_cells.py \
      ${WALK_SCENES:-bonsai,aneurism,nbody-1024} 2160 cuda ${REPEAT:-5} $W/$v-$round > $W/walks_$v-$round.log 2>&1
    grep -E " (hybrid-pc(-cells)?(-noskip)?|naive): " $W/walks_$v-$round.log | sed "s/^/[$v $round] /"; el $v-$round
  done
done
