"""Set-up and scale of the multigrid morph, with the hierarchy built on the host (pyamg's parts,
the reference) and on the device, in the same run: where the set-up goes, what an export frame
costs, the iterations, the device memory, and how far apart the two hierarchies' frames are.

    python benchmarks/bench_setup.py --sizes 1000000,4000000 --layouts grid,polar --device cuda:0

Per row: the pair's construction (not set-up: the input), Morph's set-up split into its
pieces (`Morph.setup_seconds`, by the host clock; "dual" and "bfs" run in a second thread
beside "L" and "hier", and "wait" is how long the set-up then waited for them; cProfile, used
before, timed L at 0.00 s beside that thread on the GPU host's Python 3.12), the key frames of
a 120-frame export in blocks of 8, the set-up in all ("setup s": Morph and key frames,
everything before the first frame), the export path's frame time and iterations (`--frames`
frames in blocks of 8 from the key frames), the device memory, and the largest vertex
difference between the two hierarchies' frames over the mesh diameter. The ratio column is host-built over device-built
hierarchy time. "dev MB": the morph's share of the device memory pool while it exports;
"peak MB": the pool's high-water mark so far in the process (set-up temporaries included;
rows run in the order of --hierarchies).
"""
from __future__ import annotations

import argparse
import datetime
import gc
import json
import platform
import time

import numpy as np
import warp as wp

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet

# (column, key of Morph.setup_seconds): the set-up's pieces
PIECES = [("polar", "polar"), ("dual", "dual"), ("bfs", "angles"), ("wait", "topology_wait"), ("L", "L"),
          ("pinned", "pinned"), ("hier", "hier"), ("upload", "upload"), ("ends", "ends")]


def pool_bytes(device) -> tuple[int, int] | None:
    """The device memory pool's (current, high-water) bytes, or None (no pool: the CPU)."""
    if not wp.get_device(device).is_cuda or not wp.is_mempool_enabled(device):
        return None
    return wp.get_mempool_used_mem_current(device), wp.get_mempool_used_mem_high(device)


def run(pair, device: str, hierarchy: str, frames: int) -> tuple[dict, np.ndarray]:
    # the last row's Morph freed first: arrays held in its reference cycles would otherwise be
    # freed during this row, and its memory count come out short (once negative, at 1M polar)
    gc.collect()
    wp.synchronize_device(device)
    before = pool_bytes(device)
    start = time.perf_counter()
    options = {"hierarchy": "device", "aggregation": "device"} if hierarchy == "mis" else {"hierarchy": hierarchy}
    morph = Morph(pair, device=device, solver="amg", solver_options=options)
    built = time.perf_counter()
    morph.key_frames_for(120, 8)
    wp.synchronize_device(device)
    setup = time.perf_counter() - start
    keys = time.perf_counter() - built
    times = np.linspace(0.0, 1.0, frames)
    # the export path: blocks of 8 from key frames (the first block compiles and captures)
    for _ in morph.frame_sequence(times[:16], batch=8):
        pass
    if morph.key_frames_for(frames, 8) is None:
        raise SystemExit(f"--frames {frames}: too few for key frames")
    iterations = []
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in morph.frame_sequence(times, batch=8):
        iterations.append(morph.info["iterations"])
    wp.synchronize_device(device)
    frame_ms = 1e3 * (time.perf_counter() - t0) / frames
    last = np.stack([V.numpy().copy() for _, V in morph.frame_sequence(times[-8:], batch=8)])
    pre = morph.solver.preconditioner
    pieces = {column: morph.setup_seconds[key] for column, key in PIECES if key in morph.setup_seconds}
    after = pool_bytes(device)
    row = {"hierarchy": "mis" if hierarchy == "mis" else pre.hierarchy, "setup_s": setup, "keys_s": keys,
           "frame_ms": frame_ms,
           "iterations": float(np.mean(iterations)), "levels": pre.sizes, **pieces,
           # the morph's device memory while it exports, and the pool's peak so far in this process
           "device_bytes": None if after is None else after[0] - before[0],
           "peak_bytes": None if after is None else after[1]}
    del morph
    return row, last


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="200000", help="approximate triangle counts (default 200000)")
    parser.add_argument("--layouts", default="grid,polar", help="the vortex's layouts (default grid,polar)")
    parser.add_argument("--device", default=None, help="default cuda:0 where present, else cpu")
    parser.add_argument("--hierarchies", default="host,device",
                        help="host, device (pyamg's aggregation pass on the host) and mis (the device's "
                             "own independent-set aggregation); default host,device")
    parser.add_argument("--frames", type=int, default=40, help="export frames timed (default 40)")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    init_quiet()
    d = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    print(f"# gpumorph bench_setup  {datetime.date.today()}  {platform.node()}  {wp.get_device(d).name}")
    print(f"{'layout':>6} {'triangles':>10} {'hier':>6} {'pair s':>7} {'setup s':>8} {'keys s':>7} "
          + " ".join(f"{p:>6}" for p in ("polar", "dual", "bfs", "wait", "L", "pinned", "hier", "upload", "ends"))
          + f" {'frame ms':>9} {'iters':>6} {'dev MB':>7} {'peak MB':>8} {'diff':>8} {'x host':>7}  levels")
    table = []
    for layout in args.layouts.split(","):
        for size in (int(s) for s in args.sizes.split(",")):
            t0 = time.perf_counter()
            pair = gallery.vortex(size, layout=layout)
            pair_s = time.perf_counter() - t0
            X = np.concatenate([pair.source, pair.target])
            diameter = float(np.linalg.norm(X.max(0) - X.min(0)))
            small = gallery.vortex(min(size, 20000), layout=layout)
            for hierarchy in args.hierarchies.split(","):  # kernels compiled, graphs captured once
                run(small, d, hierarchy, args.frames)
            rows, frames = {}, {}
            # a Morph takes the half-edges that validation sorted (MeshPair.take_halfedges): hand
            # each row the same, or every row after the first pays for sorting them again
            halves = pair._halves
            for hierarchy in args.hierarchies.split(","):
                pair._halves = halves
                rows[hierarchy], frames[hierarchy] = run(pair, d, hierarchy, args.frames)
            first = next(iter(frames.values()))
            for hierarchy, row in rows.items():
                diff = float(np.abs(frames[hierarchy] - first).max() / diameter)
                ratio = rows["host"]["hier"] / row["hier"] if "host" in rows and row.get("hier") else float("nan")
                mb = [float("nan") if row[k] is None else row[k] / 1e6 for k in ("device_bytes", "peak_bytes")]
                table.append({"layout": layout, "triangles": pair.n_triangles, "pair_s": pair_s, **row,
                              "diff_rel_diameter": diff, "host_ratio": ratio})
                print(f"{layout:>6} {pair.n_triangles:>10} {row['hierarchy']:>6} {pair_s:>7.2f} {row['setup_s']:>8.2f} "
                      f"{row['keys_s']:>7.2f} "
                      + " ".join(f"{row.get(p, float('nan')):>6.2f}"
                                 for p in ("polar", "dual", "bfs", "wait", "L", "pinned", "hier", "upload", "ends"))
                      + f" {row['frame_ms']:>9.2f} {row['iterations']:>6.1f} "
                      f"{mb[0]:>7.0f} {mb[1]:>8.0f} {diff:>8.1e} "
                      f"{ratio:>7.2f}  {row['levels']}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=1)


if __name__ == "__main__":
    main()
