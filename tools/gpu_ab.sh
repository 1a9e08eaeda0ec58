#!/usr/bin/env bash
# On a CUDA host: time kernel variants against each other in one call. Each variant is native/
# with patches applied (names of PATCHES/NAME.patch joined by '+'; "base" is native/ as it is),
# built into its own folder and benchmarked (`hyvol bench render`, hw filter) in its own
# process; a name listed twice is benchmarked twice, which shows the run-to-run spread.
#   VARIANTS="base bits bits+lb12 base" DS=nbody-1024 bash tools/gpu_ab.sh
# FILTERS (default hw) and METHODS (default every method) pick what `bench render` times;
# GPU_TESTS (test paths) runs those tests on the build TESTED (default base) before the timings.
# One log line per variant, method and dataset, prefixed [variant]; the CSVs packed as $OUT/ab.tgz
# (a copy back carries few files).
set -o pipefail
cd "$(dirname "$0")/.."
export HYVOL_DATA=${HYVOL_DATA:-$PWD/gpu-data} PYTHONUNBUFFERED=1
OUT=${OUT:-$PWD/gpu-out}; mkdir -p "$OUT/ab"
PATCHES=$(realpath "${PATCHES:-bench/variants}")
arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader | head -1 | tr -d .)
variants=${VARIANTS:-base bits base}
unique=$(tr ' ' '\n' <<< "$variants" | awk 'NF && !seen[$0]++')
build() {  # build variant $1 into /tmp/hyvol-ab/$1/site
  local v=$1 d=/tmp/hyvol-ab/$1
  rm -rf "$d" && mkdir -p "$d" && cp -r native "$d/" && rm -rf "$d/native/build"
  if [[ $v != base ]]; then
    for p in ${v//+/ }; do (cd "$d" && patch -s -p1 < "$PATCHES/$p.patch") || { echo "[$v] $p.patch does not apply"; return 1; }; done
  fi
  CMAKE_ARGS="-DCMAKE_CUDA_ARCHITECTURES=${arch:-90}" CMAKE_BUILD_PARALLEL_LEVEL=4 \
    python3 -m pip install -q --no-build-isolation --no-deps --target "$d/site" "$d/native" > "$OUT/ab/build_$v.log" 2>&1 \
    || { echo "[$v] build failed:"; tail -5 "$OUT/ab/build_$v.log"; return 1; }
}
t0=$(date +%s)
for v in $unique; do build "$v" & done; wait
echo "== built $(wc -w <<< "$unique") variants in $(( $(date +%s) - t0 )) s"
if [[ -n $GPU_TESTS ]]; then   # before the timings: the tests of one build (TESTED, default base)
  PYTHONPATH=/tmp/hyvol-ab/${TESTED:-base}/site timeout "${TESTS_S:-200}" python3 -m pytest -q $GPU_TESTS -p no:cacheprovider \
    > "$OUT/ab/tests_${TESTED:-base}.log" 2>&1; tail -3 "$OUT/ab/tests_${TESTED:-base}.log" | sed "s/^/[${TESTED:-base} tests] /"
  echo "== tests at $(( $(date +%s) - t0 )) s"
fi
i=0
for v in $variants; do
  i=$((i + 1))
  [[ -d /tmp/hyvol-ab/$v/site/hyvol ]] || continue
  (cd /tmp && PYTHONPATH=/tmp/hyvol-ab/$v/site timeout "${EACH_S:-90}" python3 -m hyvol bench render --data "$HYVOL_DATA" \
    --results "$OUT/ab/$i-$v" --repeat "${REPEAT:-5}" --filters "${FILTERS:-hw}" ${METHODS:+--methods "$METHODS"} --datasets "${DS:-nbody-1024,nbody-2048,aneurism}" --no-plot 2>&1 \
    | grep -E " ms " | sed "s/^/[$v] /")
done
echo "== done at $(( $(date +%s) - t0 )) s"
(cd "$OUT" && tar czf ab.tgz ab && rm -rf ab)
