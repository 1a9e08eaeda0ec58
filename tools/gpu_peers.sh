#!/usr/bin/env bash
# On a CUDA host, in one call of at most ten minutes: the engine and the NanoVDB peer built for
# this card in parallel, `hyvol bench peers` on the repository's scenes (or $PEER_SCENES, with
# the Fig. 5 sweeps when PEER_FIG5=1), then `bench render` of the shallow-tree methods under both
# halting rules (or those in $RENDER_RULES; empty skips them). Logs and CSVs go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/
# (tools/stage_gpu_data.sh, which copies the peer's sources there too).
. "$(dirname "$0")/gpu_run.sh"
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
make -C gpu-data/nanovdb-peer BUILD=/tmp/nvdbpeer ARCH=sm_${arch:-90} > $W/nvdb_build.log 2>&1 & nv=$!
bash tools/gpu_build.sh $W/build.log || exit 1
wait $nv || { tail -20 $W/nvdb_build.log; exit 1; }; el builds
export HYVOL_DATA=$PWD/gpu-data HYVOL_NVDB_DVR=/tmp/nvdbpeer/nvdb_dvr
limit=$(( ${PEER_BUDGET:-400} - ($(date +%s) - t0) ))
timeout $limit python3 -m hyvol bench peers --datasets ${PEER_SCENES:-bonsai,aneurism,smoke,nbody-1024,nbody-2048} \
  ${PEER_FIG5:+--fig5} --work /tmp/peers --results $W > $W/bench_peers.log 2>&1; tail -40 $W/bench_peers.log; el peers
left=$(( 585 - ($(date +%s) - t0) ))
for rule in ${RENDER_RULES-children paper}; do
  [ $left -gt 40 ] && timeout $(( left / 2 )) python3 -m hyvol bench render --datasets ${RENDER_SCENES:-bonsai,aneurism,nbody-1024} \
    --methods kd-shallow,hybrid-mm,hybrid-pc --shallow $rule --repeat 5 --results $W/$rule --no-plot > $W/render_$rule.log 2>&1
  tail -12 $W/render_$rule.log; el render_$rule; left=$(( 585 - ($(date +%s) - t0) ))
done
