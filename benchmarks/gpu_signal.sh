#!/usr/bin/env bash
# A render on --device cuda:0 stopped by SIGTERM, on a machine with a CUDA GPU and gpumorph
# installed:  bash benchmarks/gpu_signal.sh OUTDIR   (DEVICE=cpu tries it without a GPU)
# For each delay (6, 9 and 12 s after the start) it prints the exit status (143 is right), how
# many lines the command wrote to stderr (one is right), that line, and how many temporary files
# were left in the output folder (none is right).
set -uo pipefail
out=${1:?usage: gpu_signal.sh OUTDIR}
mkdir -p "$out"
log="$out/signal.txt"
for delay in 6 9 12; do
  work=$(mktemp -d)
  (cd "$work" && exec python3 -m gpumorph render --example vortex --example-size 100000 -o f/f_####.png \
      --count 400 --size 1080p --device "${DEVICE:-cuda:0}" 2> err.txt) &
  pid=$!
  sleep "$delay"
  kill -TERM "$pid"
  wait "$pid"
  rc=$?
  frames=$(ls "$work/f" 2>/dev/null | grep -c '^f_[0-9]*\.png$')
  temporary=$(ls -A "$work/f" 2>/dev/null | grep -vc '^f_[0-9]*\.png$')
  echo "SIGTERM after ${delay} s: exit $rc, $(wc -l < "$work/err.txt") line(s) on stderr," \
       "$frames frames, $temporary other file(s): $(tail -1 "$work/err.txt")" | tee -a "$log"
  rm -rf "$work"
done
