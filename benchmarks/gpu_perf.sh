#!/usr/bin/env bash
# The issue-4 measurements, deadline-bounded, on a machine with a CUDA GPU and gpumorph
# installed:  bash benchmarks/gpu_perf.sh OUTDIR [SECONDS] [PARTS]
# PARTS (default all, in this order of importance), comma-separated:
#   morph    per-frame at 1M triangles: one frame warm-started, one frame from zero, blocks of
#            8 from zero and from key frames, per-kernel times, and the CPU reference when
#            Warp's CPU compiler is there
#   render   end to end at 1M triangles and 4K: 120 frames, x264 medium and three faster presets
#   sweeps   the 1M rows again with two multigrid smoothing sweeps
#   tests    the CUDA and EGL tests of the morph and the renderer
#   scaling  per-frame from 10k to 4M triangles
#   polar    the morph part's rows on the built-in example's graded (polar) vortex mesh
#   cli      `gpumorph render` of the built-in vortex at 1M triangles, 120 frames at 4K, timed
#            from the command line (mesh, setup and export: what a user waits for)
#   encode   issue 16: bench_encode.py at 1M triangles, 4K, 120 frames (encoder-alone ceiling
#            against the whole export for PNG and four x264 presets; chunked medium with
#            --encode-jobs 1-16), then tests/test_chunked_encode.py
#   setup    issue 16: the device-built multigrid hierarchy's tests on CUDA, then bench_setup.py
#            (set-up pieces, export frame, iterations, device memory; host- and device-built
#            hierarchies) at 1M triangles, grid and polar, and at 4M, grid
#   scale16  issue 16: bench_setup.py at 16M triangles, the grid, device-built hierarchy only
#   coarse   issue 16: the polar part's rows with a coarsest level of up to 2,500 rows (two
#            levels fewer at 1M), then the default's per-kernel times
#   profile  issue 16: where the set-up goes at 1M triangles on CUDA, grid and polar
#            (profile_setup.py: cProfile of Morph and of the key frames), then what its solves
#            cost first and warm (bench_endpoints.py: the endpoint check, blocks of 2 and 8)
#   presets  issue 16: bench_encode.py's ceiling and export rows for x264 fast, veryfast and
#            ultrafast at 1M triangles and 4K (the eighth session measured medium only)
#   gallery  issue 16: bench_morph.py's rows at 1M triangles for the other gallery pairs (ring,
#            spiral, curl, rigid; the vortex's two layouts are parts morph and polar)
#   png      issue 16: bench_encode.py's PNG rows at 1M triangles, 4K, 120 frames (the ceiling,
#            the export of a set-up Morph, and that of a Morph just built, which solves its key
#            frames in the export), then bench_render.py there: the stages of a frame and the
#            whole export
#   pngmain  issue 16: bench_encode.py's PNG rows at 1M triangles, 4K, 120 frames, best of 2, with
#            the export's main thread timed (submit, collect, write): the frames copied to the host
#            by moderngl (which holds the GIL) and by ctypes (which does not), then moderngl's
#            with 14 encoder threads instead of 15, and with 16 frames waiting beyond the threads' instead of 2
#   pngroute issue 16: bench_encode.py's PNG rows at 1M triangles, 4K, 120 frames, best of 2, each
#            also without encoding (what the export's thread reaches alone): moderngl's copy, the
#            persistent buffers lent to the encoders, those with the context held through the
#            loop, and with a pipeline of 3 frames; then ctypes and moderngl with the context held
# Each part writes OUTDIR/<name>.txt and a line in OUTDIR/perf.txt. A machine taken back
# mid-run returns nothing: where that happens, run the parts in separate calls.
set -uo pipefail
out=${1:?usage: gpu_perf.sh OUTDIR [SECONDS] [PARTS]}
deadline=${2:-560}
parts=",${3:-morph,render,sweeps,tests,scaling,polar,cli,encode,setup},"
here=$(cd "$(dirname "$0")" && pwd)
tests=$(cd "$here/../tests" && pwd)
mkdir -p "$out"
left() { echo $((deadline - SECONDS)); }
clip() { local want=$1 have; have=$(left); echo $((want < have ? want : have)); }
want() { [[ $parts == *",$1,"* ]]; }
nvidia-smi -L | tee -a "$out/perf.txt"
python3 -c "import warp as wp; wp.init(); import warp._src.context as c; \
print('warp', wp.__version__, 'CPU compiler:', 'yes' if c.runtime.llvm else 'no')" 2>&1 | tail -1 | tee -a "$out/perf.txt"
reference=1100000
grep -q "CPU compiler: yes" "$out/perf.txt" || reference=0  # no CPU kernels: no reference rows
if want morph; then
  timeout "$(clip 170)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
      --batches 8 --cold --kernel-timing --reference-max "$reference" > "$out/bench_morph_1m.txt" 2>&1
  echo "bench_morph 1M: exit $?" | tee -a "$out/perf.txt"
fi
if want render; then
  timeout "$(clip 200)" python3 "$here/bench_render.py" --triangles 1000000 --size 4k --samples 4 --frames 120 \
      --no-reference --presets veryfast,superfast,ultrafast 2>&1 | grep -v WARNING > "$out/bench_render.txt"
  echo "bench_render: exit $?" | tee -a "$out/perf.txt"
fi
if want sweeps; then
  timeout "$(clip 60)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
      --batches 8 --sweeps 2 --reference-max 0 > "$out/bench_morph_1m_sweeps2.txt" 2>&1
  echo "bench_morph 1M, two smoothing sweeps: exit $?" | tee -a "$out/perf.txt"
fi
if want tests; then
  (cd /tmp && timeout "$(clip 70)" python3 -m pytest "$tests/test_morph.py" "$tests/test_render.py" -q \
      -p no:cacheprovider -k "cuda or egl" -rf 2>&1 | tail -6) > "$out/pytest_gpu.txt"
  echo "pytest (CUDA, EGL): $(tail -1 "$out/pytest_gpu.txt")" | tee -a "$out/perf.txt"
fi
if want scaling; then
  timeout "$(left)" python3 "$here/bench_morph.py" --sizes 10000,100000,1000000,4000000 --frames 40 \
      --devices cuda:0 --solvers amg --batches 8 --reference-max "$((reference ? 110000 : 0))" \
      > "$out/bench_morph_scaling.txt" 2>&1
  echo "bench_morph scaling: exit $?" | tee -a "$out/perf.txt"
fi
if want polar; then
  timeout "$(clip 150)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
      --batches 8 --layout polar --reference-max "$reference" > "$out/bench_morph_1m_polar.txt" 2>&1
  echo "bench_morph 1M polar: exit $?" | tee -a "$out/perf.txt"
fi
if want cli; then
  work=$(mktemp -d)
  for output in "f_####.png" "v.mp4" "vf.mp4 --preset veryfast"; do
    start=$EPOCHREALTIME
    (cd "$work" && timeout "$(clip 60)" python3 -m gpumorph render --example vortex --example-size 1000000 \
        --size 4k --count 120 --device cuda:0 -o $output 2>&1 | tail -1) >> "$out/cli.txt"
    echo "  $output: $(python3 -c "print(round($EPOCHREALTIME - $start, 2))") s from the command line" >> "$out/cli.txt"
  done
  cp "$work/f_0060.png" "$out/vortex_1m_4k_0060.png" 2>/dev/null
  rm -rf "$work"
  echo "cli: $(grep -c rendered "$out/cli.txt") of 3 exports" | tee -a "$out/perf.txt"
fi
if want encode; then
  timeout "$(clip 300)" python3 "$here/bench_encode.py" --size 4k --frames 120 --triangles 1000000 --samples 4 \
      --device cuda:0 2>&1 | grep -v WARNING > "$out/bench_encode.txt"
  echo "bench_encode: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
  (cd /tmp && timeout "$(clip 60)" python3 -m pytest "$tests/test_chunked_encode.py" -q -p no:cacheprovider -rfs \
      2>&1 | tail -6) > "$out/pytest_encode.txt"
  echo "pytest (chunked encode): $(tail -1 "$out/pytest_encode.txt")" | tee -a "$out/perf.txt"
fi
if want setup; then
  (cd /tmp && timeout "$(clip 150)" python3 -m pytest "$tests/test_device_hierarchy.py" -q -p no:cacheprovider \
      -k "not cpu" -rfs 2>&1 | tail -8) > "$out/pytest_hierarchy.txt"
  echo "pytest (device hierarchy, CUDA): $(tail -1 "$out/pytest_hierarchy.txt")" | tee -a "$out/perf.txt"
  timeout "$(clip 200)" python3 "$here/bench_setup.py" --sizes 1000000 --layouts grid,polar --device cuda:0 \
      > "$out/bench_setup_1m.txt" 2>&1
  echo "bench_setup 1M: exit $?" | tee -a "$out/perf.txt"
  timeout "$(clip 200)" python3 "$here/bench_setup.py" --sizes 4000000 --layouts grid --device cuda:0 \
      --hierarchies device,host > "$out/bench_setup_4m.txt" 2>&1
  echo "bench_setup 4M: exit $?" | tee -a "$out/perf.txt"
fi
if want coarse; then
  timeout "$(clip 150)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
      --batches 8 --layout polar --max-coarse 2500 --reference-max 0 > "$out/bench_morph_1m_polar_coarse.txt" 2>&1
  echo "bench_morph 1M polar, max_coarse 2500: exit $?" | tee -a "$out/perf.txt"
  timeout "$(clip 150)" python3 "$here/bench_morph.py" --sizes 1000000 --frames 40 --devices cuda:0 --solvers amg \
      --batches 8 --layout polar --kernel-timing --reference-max 0 > "$out/bench_morph_1m_polar_kernels.txt" 2>&1
  echo "bench_morph 1M polar, per-kernel times: exit $?" | tee -a "$out/perf.txt"
fi
if want profile; then
  for layout in grid polar; do
    timeout "$(clip 90)" python3 "$here/profile_setup.py" --triangles 1000000 --layout $layout --device cuda:0 \
        --top 60 > "$out/profile_setup_1m_$layout.txt" 2>&1
    echo "profile_setup 1M $layout: exit $? ($(head -1 "$out/profile_setup_1m_$layout.txt"))" | tee -a "$out/perf.txt"
  done
  timeout "$(clip 120)" python3 "$here/bench_endpoints.py" --triangles 1000000 --layouts grid,polar --device cuda:0 \
      > "$out/bench_endpoints_1m.txt" 2>&1
  echo "bench_endpoints 1M: exit $?" | tee -a "$out/perf.txt"
fi
if want presets; then
  timeout "$(clip 150)" python3 "$here/bench_encode.py" --size 4k --frames 120 --triangles 1000000 --samples 4 \
      --device cuda:0 --presets fast,veryfast,ultrafast --jobs 1 --no-png 2>&1 | grep -v WARNING > "$out/bench_encode_presets.txt"
  echo "bench_encode presets: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
fi
if want png; then
  timeout "$(clip 120)" python3 "$here/bench_encode.py" --size 4k --frames 120 --triangles 1000000 --samples 4 \
      --device cuda:0 --presets "" --jobs "" --cold-png 2>&1 | grep -v WARNING > "$out/bench_encode_png.txt"
  echo "bench_encode PNG (warm and cold Morph): exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
  timeout "$(clip 200)" python3 "$here/bench_render.py" --triangles 1000000 --size 4k --samples 4 --frames 120 \
      --device cuda:0 --no-reference 2>&1 | grep -v WARNING > "$out/bench_render_png.txt"
  echo "bench_render PNG: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
fi
if want pngmain; then
  for copy in moderngl ctypes; do
    timeout "$(clip 100)" python3 "$here/bench_encode.py" --size 4k --frames 120 --triangles 1000000 --samples 4 \
        --device cuda:0 --presets "" --jobs "" --repeat 2 --host-copy $copy 2>&1 | grep -v WARNING \
        > "$out/bench_encode_png_$copy.txt"
    echo "bench_encode PNG, host copy $copy: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
  done
  GPUMORPH_PNG_WORKERS=14 timeout "$(clip 100)" python3 "$here/bench_encode.py" --size 4k --frames 120 \
      --triangles 1000000 --samples 4 --device cuda:0 --presets "" --jobs "" --repeat 2 --host-copy moderngl 2>&1 \
      | grep -v WARNING > "$out/bench_encode_png_14workers.txt"
  echo "bench_encode PNG, 14 encoder threads: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
  timeout "$(clip 100)" python3 "$here/bench_encode.py" --size 4k --frames 120 --triangles 1000000 --samples 4 \
      --device cuda:0 --presets "" --jobs "" --repeat 2 --host-copy moderngl --pending-extra 16 2>&1 \
      | grep -v WARNING > "$out/bench_encode_png_pending16.txt"
  echo "bench_encode PNG, 16 frames pending beyond the threads: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
fi
if want pngroute; then
  for variant in "moderngl" "persistent" "persistent --hold-context" "persistent --hold-context --pipeline-depth 3" \
                 "ctypes --hold-context" "moderngl --hold-context"; do
    name=$(echo "$variant" | tr -d '-' | tr ' ' '_')
    timeout "$(clip 80)" python3 "$here/bench_encode.py" --size 4k --frames 120 --triangles 1000000 --samples 4 \
        --device cuda:0 --presets "" --jobs "" --repeat 2 --null-png --host-copy $variant 2>&1 | grep -v WARNING \
        > "$out/bench_encode_png_$name.txt"
    echo "bench_encode PNG, $variant: exit ${PIPESTATUS[0]}" | tee -a "$out/perf.txt"
  done
fi
if want gallery; then
  for example in ring spiral curl rigid; do
    timeout "$(clip 60)" python3 "$here/bench_morph.py" --example $example --sizes 1000000 --frames 40 \
        --devices cuda:0 --solvers amg --batches 8 --reference-max 0 > "$out/bench_morph_1m_$example.txt" 2>&1
    echo "bench_morph 1M $example: exit $?" | tee -a "$out/perf.txt"
  done
fi
if want scale16; then
  timeout "$(left)" python3 "$here/bench_setup.py" --sizes 16000000 --layouts grid --device cuda:0 \
      --hierarchies device > "$out/bench_setup_16m.txt" 2>&1
  echo "bench_setup 16M: exit $?" | tee -a "$out/perf.txt"
fi
