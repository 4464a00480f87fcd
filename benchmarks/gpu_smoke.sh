#!/usr/bin/env bash
# The GPU checks of issues 3, 4 and 5 in one go, on a machine with a CUDA GPU and gpumorph
# installed:  bash benchmarks/gpu_smoke.sh OUTDIR
# Renders with --device cuda:0 (PNG at 4K, MP4 at 1080p), a farm job with one worker per GPU
# compared byte for byte with a one-process run, and the per-frame and end-to-end benchmarks.
set -uo pipefail
out=${1:?usage: gpu_smoke.sh OUTDIR}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
work=$(mktemp -d)
cd "$work" || exit 1  # not the repository root: the installed package is what is checked
log="$out/smoke.txt"
nvidia-smi -L | tee "$log"
g="python3 -m gpumorph"
timeout 60 $g check --example curl --device cuda:0 2>&1 | tail -3 | tee -a "$log"
timeout 120 $g render --example spiral -o s/frame_####.png --count 24 --size 4k --device cuda:0 2>&1 | tail -1 | tee -a "$log"
cp s/frame_0012.png "$out/spiral_4k_0012.png" 2>/dev/null
timeout 120 $g render --example ring --example-size 100000 -o ring.mp4 --count 24 --size 1080p --device cuda:0 2>&1 | tail -1 | tee -a "$log"
gpus=$(nvidia-smi -L | wc -l)
timeout 300 $g render --example ring --example-size 100000 -o farm/f_####.png --count 32 --size 1280x720 \
    --workers "$gpus" --log-format json 2> farm.log
echo "farm ($gpus workers) exit $?" | tee -a "$log"
timeout 200 $g render --example ring --example-size 100000 -o serial/f_####.png --count 32 --size 1280x720 \
    --device cuda:0 2>&1 | tail -1 | tee -a "$log"
python3 - <<'PY' 2>&1 | tee -a "$log"
import filecmp, os
names = sorted(os.listdir("serial"))
same = sum(filecmp.cmp(f"serial/{n}", f"farm/{n}", shallow=False) for n in names)
print(f"farm vs one process: {same} of {len(names)} PNGs byte-identical")
PY
timeout 600 python3 "$here/bench_morph.py" --sizes 10000,100000,1000000,4000000 --frames 60 --devices cuda:0 \
    --solvers amg --batches 8 --reference-max 1100000 2>&1 | tee "$out/bench_morph.txt"
timeout 600 python3 "$here/bench_render.py" --triangles 1000000 --size 4k --samples 4 --frames 120 2>&1 \
    | tee "$out/bench_render.txt"
rm -rf "$work"
