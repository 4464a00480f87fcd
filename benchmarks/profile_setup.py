"""Where the set-up of a Morph goes: cProfile of Morph(pair, device, solver) and of the first
sequence's key frames, the top functions by cumulative time, after Morph.setup_seconds (the
host clock's time of each piece; beside the set-up's second thread cProfile's are unreliable).

    python benchmarks/profile_setup.py --triangles 1000000 --layout polar --device cuda:0
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--triangles", type=int, default=200000)
    parser.add_argument("--layout", default="grid", help="the vortex's layout: grid or polar (default grid)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--solver", default="auto")
    parser.add_argument("--top", type=int, default=30, help="functions listed (default 30)")
    args = parser.parse_args()
    init_quiet()
    pair = gallery.vortex(args.triangles, layout=args.layout)
    Morph(gallery.vortex(2000, layout=args.layout), device=args.device, solver=args.solver)  # kernels compiled
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    morph = Morph(pair, device=args.device, solver=args.solver)
    built = time.perf_counter()
    keys = morph.key_frames_for(120, 8 if args.device.startswith("cuda") else 1)
    profile.disable()
    done = time.perf_counter()
    print(f"{pair.n_triangles} triangles, {args.layout}, {args.device}, {morph.solver.name}: Morph {built - start:.2f} s, "
          f"key frames {done - built:.2f} s ({0 if keys is None else len(keys.ts)} keys)")
    # every piece by the host clock: beside the set-up's second thread (dual graph, angles,
    # report), cProfile's times are not to be trusted (L at 0.00 s on the GPU host's Python 3.12)
    print("setup_seconds: " + ", ".join(f"{k} {v:.3f} s" for k, v in morph.setup_seconds.items()))
    pstats.Stats(profile).sort_stats("cumulative").print_stats(args.top)


if __name__ == "__main__":
    main()
