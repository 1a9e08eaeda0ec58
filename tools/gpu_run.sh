# Sourced by the gpu_*.sh sets: a run folder $W under $OUT packed into $OUT/run.tgz at exit,
# `el NAME` to log a step's elapsed seconds, and the card's name in $W/card.txt.
t0=$(date +%s); W=$OUT/run; mkdir -p $W
el(){ echo "== $1 at $(( $(date +%s) - t0 )) s" | tee -a $W/steps.log; }
pack(){ tar -czf $OUT/run.tgz -C $OUT run; }
trap pack EXIT
nvidia-smi --query-gpu=name,memory.total,compute_cap --format=csv > $W/card.txt; cat $W/card.txt
