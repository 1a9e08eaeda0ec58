#!/usr/bin/env bash
# On a CUDA host: the engine built for this card, then Nsight Compute's full section set for
# one frame per (method, filter) of a scene (default smoke, hybrid-pc and naive, hw and sw;
# NCU_SCENE, NCU_METHODS), launches in that order; GPU_TESTS (if set) run first.
# Logs go to $OUT/run, packed into $OUT/run.tgz; needs gpu-data/ (tools/stage_gpu_data.sh).
. "$(dirname "$0")/gpu_run.sh"
export HYVOL_DATA=$PWD/gpu-data
bash tools/gpu_build.sh $W/build.log || exit 1; el build
if [ -n "$GPU_TESTS" ]; then
  timeout 240 python3 -m pytest -q $GPU_TESTS -p no:cacheprovider > $W/gpu_tests.log 2>&1; tail -3 $W/gpu_tests.log; el tests
fi
cat > /tmp/ncu_frames.py <<'PY'
import sys, hyvol
from hyvol.bench import load_scene, scene_tf
vol = load_scene(sys.argv[1], None); tf = scene_tf(vol)
cam = hyvol.Camera.orbit(vol, width=2160, height=2160)
for m in sys.argv[2].split(","):
    idx = hyvol.build(vol, tf, m)
    for f in ("hw", "sw"):
        r = hyvol.Renderer(idx, tf, m, backend="cuda", filter=f)
        print(m, f, r.render(cam)[1]["render_ms"], flush=True)
PY
python3 /tmp/ncu_frames.py ${NCU_SCENE:-smoke} ${NCU_METHODS:-hybrid-pc,naive} > $W/frames.log 2>&1; cat $W/frames.log
timeout ${NCU_S:-300} ncu --set full --import-source no -k regex:march -c ${NCU_C:-4} \
  python3 /tmp/ncu_frames.py ${NCU_SCENE:-smoke} ${NCU_METHODS:-hybrid-pc,naive} > $W/ncu.log 2>&1; tail -3 $W/ncu.log; el ncu
