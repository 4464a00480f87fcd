#!/usr/bin/env bash
# The GPU checks of issues 3, 5 and 15 in one go, on a machine with a CUDA GPU and gpumorph
# installed:  bash benchmarks/gpu_smoke.sh OUTDIR [SECONDS]
# In order (SECONDS, default 590, bounds the whole run): the CLI with --device cuda:0 (PNG at
# 4K, MP4 at 1080p, GIF), a farm job with one worker per GPU compared byte for byte with a
# one-process run, a CUDA render stopped by SIGTERM (gpu_signal.sh), and the tests that run on
# CUDA or on the GPU's EGL. The performance measurements of issue 4 are benchmarks/gpu_perf.sh.
set -uo pipefail
out=${1:?usage: gpu_smoke.sh OUTDIR [SECONDS]}
deadline=${2:-590}
here=$(cd "$(dirname "$0")" && pwd)
tests=$(cd "$here/../tests" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)
work=$(mktemp -d)
cd "$work" || exit 1  # not the repository root: the installed package is what is checked
log="$out/smoke.txt"
left() { echo $((deadline - SECONDS)); }
nvidia-smi -L | tee "$log"
g="python3 -m gpumorph"
timeout 40 $g check --example curl --device cuda:0 2>&1 | tail -2 | tee -a "$log"
timeout 60 $g render --example spiral -o s/frame_####.png --count 24 --size 4k --device cuda:0 2>&1 | tail -1 | tee -a "$log"
cp s/frame_0012.png "$out/spiral_4k_0012.png" 2>/dev/null
timeout 60 $g render --example ring --example-size 100000 -o ring.mp4 --count 24 --size 1080p --device cuda:0 2>&1 | tail -1 | tee -a "$log"
timeout 40 $g render --example vortex --example-size 100000 -o v.gif --count 12 --size 640x360 --device cuda:0 2>&1 | tail -1 | tee -a "$log"
timeout 30 python3 -c "
import imageio.v3 as iio
for p in ['ring.mp4', 'v.gif']:
    print(p, 'read back:', iio.imread(p, index=None).shape)" 2>&1 | tail -2 | tee -a "$log"
gpus=$(nvidia-smi -L | wc -l)
timeout 90 $g render --example ring --example-size 100000 -o farm/f_####.png --count 32 --size 1280x720 \
    --workers "$gpus" --log-format json 2> farm.log
echo "farm ($gpus workers) exit $?" | tee -a "$log"
timeout 60 $g render --example ring --example-size 100000 -o serial/f_####.png --count 32 --size 1280x720 \
    --device cuda:0 2>&1 | tail -1 | tee -a "$log"
timeout 20 python3 - <<'PY' 2>&1 | tee -a "$log"
import filecmp, os
names = sorted(os.listdir("serial"))
same = sum(filecmp.cmp(f"serial/{n}", f"farm/{n}", shallow=False) for n in names)
print(f"farm vs one process: {same} of {len(names)} PNGs byte-identical")
PY
# the sixth session's features on CUDA and NVIDIA EGL: textures, chains, a contact sheet of a
# YUV MP4, chunked parallel x264 at 4K
examples=$(cd "$here/../examples" && pwd)
timeout 60 python3 "$examples/texture_morph.py" -o tex/t_####.png --count 6 --size 1080p --target-image \
    --device cuda:0 2>&1 | tail -1 | tee -a "$log"
cp tex/t_0003.png "$out/texture_1080p_0003.png" 2>/dev/null
timeout 60 python3 "$examples/chain.py" -o chain/c_####.png --count 9 --hold 1 --size 720p --device cuda:0 2>&1 \
    | tail -2 | tee -a "$log"
cp chain/c_0005.png "$out/chain_720p_0005.png" 2>/dev/null
timeout 60 $g render --example ring --example-size 100000 -o sheet.mp4 --count 24 --size 1080p \
    --contact-sheet "$out/sheet.png" --device cuda:0 2>&1 | tail -2 | tee -a "$log"
timeout 90 $g render --example vortex --example-size 1000000 -o v4k.mp4 --count 120 --size 4k --encode-jobs 8 \
    --device cuda:0 2>&1 | tail -1 | tee -a "$log"
# a CUDA render stopped by SIGTERM: exit 143, one line, no temporary file (into signal.txt)
timeout 60 bash "$here/gpu_signal.sh" "$out" 2>&1 | tee -a "$log"
timeout "$(left)" python3 -m pytest "$tests" -q -p no:cacheprovider -k "cuda and not cpu" -rf 2>&1 | tail -8 | tee -a "$log"
timeout "$(left)" python3 -m pytest "$tests/test_texture.py" "$tests/test_chain.py" "$tests/test_plots.py" \
    "$tests/test_chunked_encode.py" -q -p no:cacheprovider -k "not cpu" -rf 2>&1 | tail -8 | tee -a "$log"
timeout "$(left)" python3 -m pytest "$tests/test_render.py" -q -p no:cacheprovider -k "not cpu" -rf 2>&1 | tail -8 | tee -a "$log"
rm -rf "$work"
