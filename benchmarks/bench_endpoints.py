"""What the set-up's solves cost: the endpoint check (two cold solves of one frame, t = 0 and 1)
and the key frames (cold blocks of 8), each the first time in a Morph and again once warm,
against one cold block of two frames and one of eight. Where the first time costs much more than
the warm repeat, that is allocation and CUDA graph capture, not iterations.

    python benchmarks/bench_endpoints.py --triangles 1000000 --layouts grid,polar --device cuda:0

Per row, seconds unless marked: the whole Morph set-up (endpoint check included), the endpoint
check again, one cold one-frame solve (with its iterations) and the read-back of its 16 bytes a
vertex, a cold block of two frames and of eight frames (first and warm, with iterations), and
the key frames of a 120-frame export (first, in the set-up, and solved again).
"""
from __future__ import annotations

import argparse
import datetime
import json
import platform
import time

import warp as wp

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet


def timed(device, work):
    """(seconds, result) of work(), the device waited for."""
    wp.synchronize_device(device)
    start = time.perf_counter()
    result = work()
    wp.synchronize_device(device)
    return time.perf_counter() - start, result


def run(pair, device: str) -> dict:
    row = {"triangles": pair.n_triangles}
    row["setup_s"], morph = timed(device, lambda: Morph(pair, device=device, solver="amg"))
    row["ends_again_s"], _ = timed(device, morph._check_endpoints)
    row["one_s"], _ = timed(device, lambda: morph.solve_block([0.0], cold=True))
    row["one_iterations"] = morph.info["iterations"]
    row["read_s"], _ = timed(device, lambda: morph.solve_block([0.0], cold=True)[0].numpy())
    row["read_s"] -= row["one_s"]
    for size in (2, 8):
        times = [0.0] + [1.0] * (size - 1)
        row[f"block{size}_first_s"], _ = timed(device, lambda: morph.solve_block(times, cold=True))
        row[f"block{size}_s"], _ = timed(device, lambda: morph.solve_block(times, cold=True))
        row[f"block{size}_iterations"] = morph.info["iterations"]
    row["keys_first_s"], keys = timed(device, lambda: morph.key_frames_for(120, 8))
    row["keys"] = 0 if keys is None else len(keys.ts)
    morph._keys.clear()
    row["keys_again_s"], _ = timed(device, lambda: morph.key_frames_for(120, 8))
    return row


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--triangles", type=int, default=200_000)
    parser.add_argument("--layouts", default="grid,polar", help="the vortex's layouts (default grid,polar)")
    parser.add_argument("--device", default=None, help="default cuda:0 where present, else cpu")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    init_quiet()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    print(f"# gpumorph bench_endpoints  {datetime.date.today()}  {platform.node()}  {wp.get_device(device).name}")
    print(f"{'layout':>6} {'triangles':>10} {'setup s':>8} {'ends again':>10} {'one cold ms':>12} {'its':>4} "
          f"{'read ms':>8} {'2 first ms':>11} {'2 ms':>7} {'its':>4} {'8 first ms':>11} {'8 ms':>7} {'its':>4} "
          f"{'keys':>5} {'keys s':>7} {'again s':>8}")
    rows = []
    for layout in args.layouts.split(","):
        # kernels compiled and the one-frame graphs captured at a small size first
        Morph(gallery.vortex(min(args.triangles, 20000), layout=layout), device=device,
              solver="amg").key_frames_for(120, 8)
        r = {"layout": layout, **run(gallery.vortex(args.triangles, layout=layout), device)}
        rows.append(r)
        print(f"{layout:>6} {r['triangles']:>10} {r['setup_s']:>8.2f} {r['ends_again_s']:>10.3f} "
              f"{1e3 * r['one_s']:>12.1f} {r['one_iterations']:>4} {1e3 * r['read_s']:>8.1f} "
              f"{1e3 * r['block2_first_s']:>11.1f} {1e3 * r['block2_s']:>7.1f} {r['block2_iterations']:>4} "
              f"{1e3 * r['block8_first_s']:>11.1f} {1e3 * r['block8_s']:>7.1f} {r['block8_iterations']:>4} "
              f"{r['keys']:>5} {r['keys_first_s']:>7.2f} {r['keys_again_s']:>8.2f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
