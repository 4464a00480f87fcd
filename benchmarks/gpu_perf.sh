#!/usr/bin/env bash
# The issue-4 measurements in one deadline-bounded run, on a machine with a CUDA GPU and
# gpumorph installed:  bash benchmarks/gpu_perf.sh OUTDIR [SECONDS]
# In order: the per-frame benchmark at 1M triangles (one frame warm-started, one frame from
# zero, blocks of 8 from zero and from key frames, per-kernel times, the CPU reference
# when Warp's CPU compiler is there), the end-to-end benchmark at 1M triangles and 4K (120
# frames, three x264 presets), the 1M rows again with two multigrid smoothing sweeps, the
# CUDA and EGL tests of the morph and the renderer, and the scaling run from 10k to 4M
# triangles. Each writes OUTDIR/<name>.txt.
set -uo pipefail
out=${1:?usage: gpu_perf.sh OUTDIR [SECONDS]}
deadline=${2:-560}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
left() { echo $((deadline - SECONDS)); }
clip() { local want=$1 have; have=$(left); echo $((want < have ? want : have)); }
nvidia-smi -L | tee "$out/perf.txt"
python3 -c "import warp as wp; wp.init(); import warp._src.context as c; \
print('warp', wp.__version__, 'CPU compiler:', 'yes' if c.runtime.llvm else 'no')" 2>&1 | tail -1 | tee -a "$out/perf.txt"
timeout "$(clip 170)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
    --batches 8 --cold --kernel-timing --reference-max 1100000 > "$out/bench_morph_1m.txt" 2>&1
echo "bench_morph 1M: exit $?" | tee -a "$out/perf.txt"
timeout "$(clip 200)" python3 "$here/bench_render.py" --triangles 1000000 --size 4k --samples 4 --frames 120 \
    --no-reference --presets veryfast,superfast,ultrafast 2>&1 | grep -v WARNING > "$out/bench_render.txt"
echo "bench_render: exit $?" | tee -a "$out/perf.txt"
timeout "$(clip 60)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
    --batches 8 --sweeps 2 --reference-max 0 > "$out/bench_morph_1m_sweeps2.txt" 2>&1
echo "bench_morph 1M, two smoothing sweeps: exit $?" | tee -a "$out/perf.txt"
tests=$(cd "$here/../tests" && pwd)
(cd /tmp && timeout "$(clip 70)" python3 -m pytest "$tests/test_morph.py" "$tests/test_render.py" -q -p no:cacheprovider \
    -k "cuda or egl" -rf 2>&1 | tail -6) > "$out/pytest_gpu.txt"
echo "pytest (CUDA, EGL): $(tail -1 "$out/pytest_gpu.txt")" | tee -a "$out/perf.txt"
timeout "$(left)" python3 "$here/bench_morph.py" --sizes 10000,100000,1000000,4000000 --frames 40 --devices cuda:0 \
    --solvers amg --batches 8 --reference-max 110000 > "$out/bench_morph_scaling.txt" 2>&1
echo "bench_morph scaling: exit $?" | tee -a "$out/perf.txt"
