"""Memory of a morph job, measured against gpumorph.export.memory's estimate: the coefficients
of that estimate come from this script's runs (BENCHMARKS.md, "Memory").

    python benchmarks/bench_memory.py
    python benchmarks/bench_memory.py --sizes 100000,1000000 --devices cpu,cuda:0 --solvers auto

Each row runs in a fresh process: the built-in example (vortex, grid layout) of that size is
made, then a Morph on the device with the solver, then 16 frames in blocks of 8. Columns: the
host's peak resident memory above the loaded pair, the device's peak
(Warp's memory pool high-water mark, else the drop in free memory) and the estimate's values,
with measured / estimated (the estimate: Warp's fixed part and the morph's bytes per triangle).
"""
from __future__ import annotations

import argparse
import datetime
import json
import platform
import subprocess
import sys

PROBE = r"""
import json, resource, sys
import numpy as np
from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet
import warp as wp

init_quiet()
triangles, device, solver = int(sys.argv[1]), sys.argv[2], sys.argv[3]
peak = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
before_pair = peak()
pair = gallery.vortex(triangles, layout="grid")
after_pair = peak()
cuda = device.startswith("cuda")
if cuda:
    wp.synchronize_device(device)
    free_before = wp.get_device(device).free_memory
    pool = wp.is_mempool_enabled(device)
    used_before = wp.get_mempool_used_mem_current(device) if pool else 0
morph = Morph(pair, device=device, solver=solver)
for _ in morph.frame_sequence(np.linspace(0.0, 1.0, 16), batch=8 if cuda else 1):
    pass
record = {"triangles": pair.n_triangles, "vertices": pair.n_vertices, "solver": morph.solver.name,
          "pair_bytes": after_pair - before_pair, "host_bytes": peak() - after_pair}
if cuda:
    wp.synchronize_device(device)
    if pool:
        record["device_bytes"] = wp.get_mempool_used_mem_high(device) - used_before
    else:
        record["device_bytes"] = free_before - wp.get_device(device).free_memory
print(json.dumps(record))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="100000,400000", help="triangle counts (default 100000,400000)")
    parser.add_argument("--devices", default="cpu", help="Warp devices, comma-separated (default cpu)")
    parser.add_argument("--solvers", default="auto", help="solvers, comma-separated (default auto)")
    args = parser.parse_args()
    from gpumorph.export.memory import estimate_job

    print(f"# gpumorph bench_memory  {datetime.date.today()}  {platform.node()}  {platform.processor() or ''}")
    print(f"{'triangles':>10} {'device':>7} {'solver':>7} {'host MB':>8} {'est MB':>8} {'ratio':>6}"
          f" {'device MB':>10} {'est MB':>8} {'ratio':>6}")
    for device in args.devices.split(","):
        for solver in args.solvers.split(","):
            for size in (int(s) for s in args.sizes.split(",")):
                run = subprocess.run([sys.executable, "-c", PROBE, str(size), device, solver],
                                     capture_output=True, text=True)
                if run.returncode != 0:
                    print(f"{size:>10} {device:>7} {solver:>7} failed: {run.stderr.strip().splitlines()[-1:]}")
                    continue
                r = json.loads(run.stdout.strip().splitlines()[-1])
                m = r["triangles"]
                est = estimate_job(m, device=device, solver=solver, n_vertices=r["vertices"])
                line = (f"{m:>10} {device:>7} {r['solver']:>7} {r['host_bytes'] / 1e6:>8.0f} {est.host / 1e6:>8.0f}"
                        f" {r['host_bytes'] / est.host:>6.2f}")
                if "device_bytes" in r:
                    line += (f" {r['device_bytes'] / 1e6:>10.0f} {est.device / 1e6:>8.0f}"
                             f" {r['device_bytes'] / est.device:>6.2f}")
                print(line, flush=True)


if __name__ == "__main__":
    main()
