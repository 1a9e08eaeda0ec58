#!/usr/bin/env bash
# On a CUDA host, in one call: per variant (native/ with bench/variants patches, as in
# tools/gpu_pool.sh; "base" is native/ as it is) its build for this card, then the walk probe
# (bench/probes/sub_cells.py: hybrid-pc's walks, kd-deep and naive) run per variant in turn,
# twice (ROUNDS), so the spread between runs of one build shows beside the difference between builds.
#   VARIANTS="base preskip" WALK_SCENES=bonsai,nbody-1024 bash tools/gpu_walks_ab.sh
# Logs and each run's CSV go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/.
. "$(dirname "$0")/gpu_run.sh"
export HYVOL_DATA=$PWD/gpu-data PYTHONUNBUFFERED=1
variants=${VARIANTS:-base}
for v in $variants; do build_variant /tmp/hyvol-walks $v & done; wait; el build
for round in $(seq ${ROUNDS:-2}); do
  for v in $variants; do
    [[ -d /tmp/hyvol-walks/$v/site/hyvol ]] || continue
    mkdir -p $W/$v-$round
    PYTHONPATH=/tmp/hyvol-walks/$v/site timeout ${EACH_S:-90} python3 bench/probes/sub_cells.py \
      ${WALK_SCENES:-bonsai,aneurism,nbody-1024} 2160 cuda ${REPEAT:-5} $W/$v-$round > $W/walks_$v-$round.log 2>&1
    grep -E " (hybrid-pc(-cells)?(-noskip)?|naive): " $W/walks_$v-$round.log | sed "s/^/[$v $round] /"; el $v-$round
  done
done
