#!/usr/bin/env bash
# A render on --device cuda:0 stopped by SIGTERM while it writes frames, on a machine with a
# CUDA GPU and gpumorph installed:  bash benchmarks/gpu_signal.sh OUTDIR   (DEVICE=cpu tries it
# without a GPU). For each delay (0, 0.5 and 1.5 s after its first frame file appears) it prints
# the exit status (143 is right), how many lines the command wrote to stderr (one is right),
# that line, how many frames were written of the 3,000 asked for (fewer is right: the signal came
# mid-run) and how many temporary files were left in the output folder (none is right).
set -uo pipefail
out=${1:?usage: gpu_signal.sh OUTDIR}
mkdir -p "$out"
log="$out/signal.txt"
for delay in 0 0.5 1.5; do
  work=$(mktemp -d)
  (cd "$work" && exec python3 -m gpumorph render --example vortex --example-size 100000 -o f/f_####.png \
      --count 3000 --size 1080p --device "${DEVICE:-cuda:0}" 2> err.txt) &
  pid=$!
  for _ in $(seq 600); do  # up to 60 s for the set-up and the first frame
    ls "$work/f" 2>/dev/null | grep -q '^f_[0-9]*\.png$' && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  sleep "$delay"
  kill -TERM "$pid" 2>/dev/null
  wait "$pid"
  rc=$?
  frames=$(ls "$work/f" 2>/dev/null | grep -c '^f_[0-9]*\.png$')
  temporary=$(ls -A "$work/f" 2>/dev/null | grep -vc '^f_[0-9]*\.png$')
  echo "SIGTERM ${delay} s after the first frame: exit $rc, $(wc -l < "$work/err.txt") line(s) on stderr," \
       "$frames of 3000 frames, $temporary other file(s): $(tail -1 "$work/err.txt")" | tee -a "$log"
  rm -rf "$work"
done
