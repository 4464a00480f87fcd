"""Compatible pairs from shapes: how long `compatible_pair` takes, phase by phase, against the
setup of a Morph of the same pair (the next step of any job) measured in the same run.

    python benchmarks/bench_shapes.py
    python benchmarks/bench_shapes.py --sizes 1000,10000,100000,1000000 --shapes blobs,character,spiral
    python benchmarks/bench_shapes.py --shapes blobs --sizes 2000,100000 --points 400,2000 --no-morph

One row per (shape pair, size): triangles made, seconds for the whole pair and per phase
(correspond, chords, refine, subdivide, verify, reorder, meshpair = MeshPair's own validation),
the subdivision levels, the outline points (--points: each given count, else the default),
Morph(pair, device="cpu") setup seconds and the ratio pair / morph, and the smallest angle in
each shape. "self" is the same shape paired with itself: what the mesher gives for the source
alone, the reference for the pair's source angle.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

import numpy as np

PHASES = ("correspond", "chords", "refine", "subdivide", "verify", "reorder", "meshpair")


def blob(n, seed, stretch=1.0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 1 + sum(rng.normal() * 0.3 / k * np.sin(k * t + rng.uniform(0, 2 * np.pi)) for k in range(1, 6))
    return np.stack([stretch * r * np.cos(t), r * np.sin(t)], axis=1)


def bar_and_spiral(n=120, turns=1.5):
    t = np.linspace(0.0, 2 * np.pi * turns, n)
    r = 2.0 + 1.5 * t / (2 * np.pi)
    centre = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    d = np.gradient(centre, axis=0)
    d /= np.hypot(*d.T)[:, None]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
    spiral = np.concatenate([centre - normal / 2, (centre + normal / 2)[::-1]])
    length = float(np.hypot(*np.diff(centre, axis=0).T).sum())
    x = np.linspace(0.0, length, n)
    bar = np.concatenate([np.stack([x, np.full(n, -0.5)], axis=1), np.stack([x[::-1], np.full(n, 0.5)], axis=1)])
    corners = [[0, 0], [n - 1, n - 1], [n, n], [2 * n - 1, 2 * n - 1]]
    return bar, spiral, corners


def character():
    """The two poses of examples/pair_from_svg.py, as point arrays, with their landmarks."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "pair_from_svg.py"
    spec = importlib.util.spec_from_file_location("pair_from_svg", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    (a, ta), (b, tb) = (module.outline(limbs) for limbs in module.POSES.values())
    return a, b, list(zip(ta, tb))


def cases(names):
    out = {}
    if "blobs" in names:
        out["blobs"] = (blob(300, 3), blob(300, 4, stretch=1.5), None)
    if "character" in names:
        out["character"] = character()
    if "spiral" in names:
        out["spiral"] = bar_and_spiral()
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="1000,10000,100000,1000000", help="triangle counts asked for")
    parser.add_argument("--shapes", default="blobs,character,spiral", help="blobs, character, spiral")
    parser.add_argument("--points", default="", help="outline point counts to ask for, e.g. 400,2000 "
                                                      "(default: the count compatible_pair picks)")
    parser.add_argument("--repeat", type=int, default=1, help="best of this many pair builds (default 1)")
    parser.add_argument("--no-morph", action="store_true", help="skip the Morph setup column")
    parser.add_argument("--self", action="store_true", help="also pair the source with itself (mesher reference)")
    args = parser.parse_args(argv)

    import warp as wp

    from gpumorph import Morph
    from gpumorph.devices import init_quiet
    from gpumorph.shapes import compatible_pair

    init_quiet()
    sizes = [int(s) for s in args.sizes.split(",") if s]
    print(f"# bench_shapes {datetime.datetime.now():%Y-%m-%d %H:%M}  {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, numpy {np.__version__}, warp {wp.config.version}")
    point_counts = [int(p) for p in args.points.split(",") if p] or [None]
    head = ["case", "points", "asked", "triangles", "levels", "pair s"] + [f"{p} s" for p in PHASES] + ["morph s", "pair/morph",
                                                                                  "min src", "min dst"]
    print("  ".join(head))
    compatible_pair(*blob(40, 1)[None].repeat(2, axis=0), triangles=100)  # warm imports
    for name, (src, dst, match) in cases(args.shapes.split(",")).items():
        pairs = [(name, src, dst, match)] + ([(name + " self", src, src, None)] if args.self else [])
        for label, a, b, landmarks in pairs:
            for points, size in ((points, size) for points in point_counts for size in sizes):
                best = None
                for _ in range(args.repeat):
                    start = time.perf_counter()
                    pair = compatible_pair(a, b, points=points, triangles=size, match=landmarks)
                    seconds = time.perf_counter() - start
                    if best is None or seconds < best[0]:
                        best = (seconds, pair)
                seconds, pair = best
                p = pair.provenance
                morph_s = float("nan")
                if not args.no_morph:
                    start = time.perf_counter()
                    Morph(pair, device="cpu")
                    morph_s = time.perf_counter() - start
                phases = [f"{p['phase_seconds'].get(k, 0.0):.3f}" for k in PHASES]
                row = [label, str(p["outline_points"][0]), str(size), str(pair.n_triangles),
                       str(p["subdivision_levels"]), f"{seconds:.3f}", *phases, f"{morph_s:.3f}",
                       f"{seconds / morph_s:.2f}", f"{p['min_angle_source']:.1f}", f"{p['min_angle_target']:.1f}"]
                print("  ".join(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
