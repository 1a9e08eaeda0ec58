# Sourced by the gpu_*.sh sets: a run folder $W under $OUT packed into $OUT/run.tgz at exit,
# `el NAME` to log a step's elapsed seconds, the card's name in $W/card.txt, and
# `build_variant ROOT V`: native/ with V's bench/variants patches built for this card into ROOT/V/site.
t0=$(date +%s); W=$OUT/run; mkdir -p $W
el(){ echo "== $1 at $(( $(date +%s) - t0 )) s" | tee -a $W/steps.log; }
pack(){ tar -czf $OUT/run.tgz -C $OUT run; }
trap pack EXIT
nvidia-smi --query-gpu=name,memory.total,compute_cap --format=csv > $W/card.txt; cat $W/card.txt
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
build_variant() {  # ROOT VARIANT ("base" is native/ as it is; patches joined by '+')
  local v=$2 d=$1/$2 repo=$PWD
  rm -rf "$d" && mkdir -p "$d" && cp -r native "$d/" && rm -rf "$d/native/build"
  for p in ${v//+/ }; do
    [[ $p == base ]] || (cd "$d" && patch -s -p1 < "$repo/bench/variants/$p.patch") || { echo "[$v] $p.patch does not apply"; return 1; }
  done
  CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=8 \
    python3 -m pip install -q --no-build-isolation --no-deps --target "$d/site" "$d/native" > $W/build_$v.log 2>&1 \
    || { echo "[$v] build failed:"; tail -5 $W/build_$v.log; return 1; }
}
