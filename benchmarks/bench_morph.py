"""Per-frame vertex update: setup, RHS, solve, iterations and accuracy, against the CPU
reference (scipy's prefactored direct solve on the CPU) measured in the same run.

    python benchmarks/bench_morph.py --sizes 10000,100000 --frames 20
    python benchmarks/bench_morph.py --sizes 1000000 --devices cuda:0 --solvers amg,cg --frames 60

Prints one row per (size, device, solver): the reference row first, ratios relative to it.
Solver labels: "amg" one frame at a time, warm-started; "amg cold" one frame alone from zero;
"amg b8" whole sequences in aligned blocks of 8 from zero; "amg b8k" the same blocks started
from the key frames (the export path for long sequences; the key solves are in "setup s").
"""
from __future__ import annotations

import argparse
import datetime
import json
import platform
import time

import numpy as np
import warp as wp

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet
from gpumorph.kernels import frame_kernels as FK
from gpumorph.morph import guesses as G
from gpumorph.solve import multigrid


def timed(fn, device):
    wp.synchronize_device(device)
    start = time.perf_counter()
    out = fn()
    wp.synchronize_device(device)
    return out, time.perf_counter() - start


def measure(pair, device, solver, times, reference=None, solver_options=None, batch=None, keys=False):
    """batch None: frames one at a time, warm-started from the frames before, each timed
    (median); "cold": each frame alone from a zero start (median); batch k: the whole
    sequence through Morph.frame_sequence(times, batch=k) (aligned blocks of k frames, what
    exports use), timed together (mean per frame), from a zero start, or with keys from the
    key frames (solved before the timing starts and counted in the setup column)."""
    morph, setup = timed(lambda: Morph(pair, device=device, solver=solver, solver_options=solver_options), device)
    morph.key_frames = keys
    morph.vertices(times[0])  # first call compiles/captures; not part of the per-frame cost
    rhs_s, frame_s, iterations, frames = [], [], [], []
    if batch == "cold":  # each frame alone from a zero start: the cost of one frame on its own
        for t in times:
            _, dt_rhs = timed(lambda: morph.rhs_device(t), device)
            Vs, dt = timed(lambda: morph.solve_block([t], cold=True), device)
            rhs_s.append(dt_rhs)
            frame_s.append(dt)
            iterations.append(morph.info["iterations"])
            frames.append(Vs[0].numpy().copy())
    elif batch is None:
        for t in times:
            _, dt_rhs = timed(lambda: morph.rhs_device(t), device)
            V, dt = timed(lambda: morph.vertices_device(t), device)
            rhs_s.append(dt_rhs)
            frame_s.append(dt)
            iterations.append(morph.info["iterations"])
            frames.append(V.numpy().copy())
    else:
        for _ in morph.frame_sequence(times[: 2 * batch], batch=batch):  # compile and capture this size
            pass
        if keys:
            if morph.key_frames_for(len(times), batch) is None:
                return None, None
            setup += morph.key_seconds
        for t in times:
            _, dt_rhs = timed(lambda: morph.rhs_device(t), device)
            rhs_s.append(dt_rhs)
        wp.synchronize_device(device)
        start = time.perf_counter()
        for _, V in morph.frame_sequence(times, batch=batch):
            iterations.append(morph.info["iterations"])
        wp.synchronize_device(device)
        frame_s = [(time.perf_counter() - start) / len(times)] * len(times)
        frames = [V.numpy().copy() for _, V in morph.frame_sequence(times, batch=batch)]
    frames = np.stack(frames)
    X = np.concatenate([pair.source, pair.target])
    diameter = float(np.linalg.norm(X.max(0) - X.min(0)))
    error = float("nan") if reference is None else float(np.abs(frames - reference).max() / diameter)
    return {
        "triangles": pair.n_triangles,
        "vertices": pair.n_vertices,
        "device": device,
        "solver": morph.solver.name + ("" if batch is None else " cold" if batch == "cold" else f" b{batch}")
                  + ("k" if keys else ""),
        "setup_s": setup,
        "rhs_ms": 1e3 * float(np.median(rhs_s)),
        "frame_ms": 1e3 * float(np.median(frame_s)),
        "solve_ms": 1e3 * float(np.median(np.array(frame_s) - np.array(rhs_s))),
        "iterations": float(np.mean(iterations)),
        "error_rel_diameter": error,
    }, frames


def plain_scipy(pair, angles, times, symmetric=False):
    """benchmarks/baseline.py's numpy + scipy implementation (flat arrays, `factorized`, or
    SuperLU in symmetric mode; assembly counted in its setup), timed frame by frame."""
    from baseline import PlainScipyMorph

    plain = PlainScipyMorph(pair.source, pair.target, pair.triangles, angles, symmetric=symmetric)
    frame_s, frames = [], []
    for t in times:
        start = time.perf_counter()
        frames.append(plain.vertices(t))
        frame_s.append(time.perf_counter() - start)
    return plain.setup_s, 1e3 * float(np.median(frame_s)), np.stack(frames)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="10000,100000", help="approximate triangle counts")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--devices", default=None, help="default: cpu and cuda:0 when present")
    parser.add_argument("--solvers", default="direct,cg,amg", help="solvers to run on each device")
    parser.add_argument("--twist", type=float, default=3 * np.pi)
    parser.add_argument("--example", choices=sorted(gallery.EXAMPLES), default="vortex",
                        help="the gallery pair (default vortex; --twist and --layout are the vortex's)")
    parser.add_argument("--layout", choices=("grid", "polar"), default="grid",
                        help="the vortex's mesh: the even grid (default) or the graded polar mesh of the "
                        "built-in example")
    parser.add_argument("--tol", type=float, default=None, help="iterative solvers' relative tolerance")
    parser.add_argument("--sweeps", type=int, default=None, help="multigrid smoothing sweeps each way (default 1)")
    parser.add_argument("--strength", default=None, metavar="NAME[:THETA]",
                        help="the multigrid's strength of connection, e.g. signed:0.1 (the default) or symmetric:0.1")
    parser.add_argument("--max-coarse", type=int, default=None, metavar="ROWS",
                        help="the multigrid's coarsest level: at most this many rows (default: "
                             "multigrid.default_max_coarse)")
    parser.add_argument("--dense-block", type=int, default=None, metavar="THREADS",
                        help="threads a block of the coarsest level's dense product "
                             "(default multigrid.DENSE_BLOCK)")
    parser.add_argument("--key-points", type=int, default=None, metavar="N",
                        help=f"the key frames each guess interpolates (default {G.KEY_POINTS}; at most {FK.MAX_KEYS})")
    parser.add_argument("--batches", default="", help="also time whole sequences solved this many frames "
                        "at a time, e.g. 4,8 (iterative solvers)")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    parser.add_argument("--reference-max", type=int, default=None, metavar="TRIANGLES",
                        help="skip the CPU reference above this size (no ratio or error column there)")
    parser.add_argument("--plain-scipy", action="store_true",
                        help="also time benchmarks/baseline.py, numpy + scipy (factorized, and splu in symmetric "
                             "mode), on the CPU")
    parser.add_argument("--cold", action="store_true",
                        help="also time each frame solved alone from a zero start (iterative solvers)")
    parser.add_argument("--kernel-timing", action="store_true",
                        help="on CUDA, also print per-kernel GPU time of one frame (no graph capture)")
    args = parser.parse_args(argv)
    init_quiet()
    devices = args.devices.split(",") if args.devices else ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
    solvers = args.solvers.split(",")
    strength = None
    if args.strength:
        name, _, theta = args.strength.partition(":")
        strength = (name, {"theta": float(theta)}) if theta else name
    options = {k: v for k, v in (("tol", args.tol), ("sweeps", args.sweeps), ("strength", strength),
                                 ("max_coarse", args.max_coarse)) if v} or None
    if (args.sweeps or strength or args.max_coarse) and "cg" in solvers:
        parser.error("--sweeps, --strength and --max-coarse are for the amg solver only")
    if args.dense_block is not None:
        if not 1 <= args.dense_block <= 1024:
            parser.error("--dense-block must be between 1 and 1024")
        multigrid.DENSE_BLOCK = args.dense_block
    if args.key_points is not None:
        if not 1 <= args.key_points <= FK.MAX_KEYS:
            parser.error(f"--key-points must be between 1 and {FK.MAX_KEYS}")
        G.KEY_POINTS = args.key_points
    times = np.linspace(0.0, 1.0, args.frames)
    rows = []
    print(f"# gpumorph bench_morph  {datetime.date.today()}  {platform.node()}  "
          f"{', '.join(wp.get_device(d).name for d in devices)}  "
          f"{'vortex layout: ' + args.layout if args.example == 'vortex' else 'example: ' + args.example}  "
          f"strength: {strength or 'default'}  key points: {G.KEY_POINTS}  max coarse: {args.max_coarse or 'default'}  "
          f"dense block: {multigrid.DENSE_BLOCK}")
    header = (f"{'triangles':>10} {'device':>7} {'solver':>7} {'setup s':>8} {'rhs ms':>8} {'solve ms':>9} "
              f"{'frame ms':>9} {'iters':>6} {'err/diam':>9} {'x ref':>7}")
    print(header)
    for size in (int(s) for s in args.sizes.split(",")):
        if args.example == "vortex":
            pair = gallery.vortex(size, twist=args.twist, layout=args.layout)
        else:
            pair = gallery.example(args.example, size)
        if args.reference_max is not None and pair.n_triangles > args.reference_max:
            ref, ref_frames = None, None
        else:
            ref, ref_frames = measure(pair, "cpu", "direct", times)
            ref["error_rel_diameter"] = 0.0
            ref["speedup"] = 1.0
            rows.append(ref)
            print(_row(ref, " (reference)"))
        if args.plain_scipy and ref is not None:
            angles = Morph(pair, device="cpu", solver="direct").angles
            X = np.concatenate([pair.source, pair.target])
            for symmetric, label in ((False, "scipy"), (True, "scipysym")):
                setup, frame_ms, frames = plain_scipy(pair, angles, times, symmetric)
                plain = {**ref, "solver": label, "setup_s": setup, "rhs_ms": float("nan"), "solve_ms": float("nan"),
                         "frame_ms": frame_ms, "speedup": ref["frame_ms"] / frame_ms,
                         "error_rel_diameter": float(np.abs(frames - ref_frames).max()
                                                     / np.linalg.norm(X.max(0) - X.min(0)))}
                rows.append(plain)
                print(_row(plain, " (benchmarks/baseline.py: numpy, scipy "
                                  + ("splu symmetric mode)" if symmetric else "factorized)")))
        for device in devices:
            for solver in solvers:
                if device == "cpu" and solver == "direct":
                    continue
                if device == "cpu" and solver != "direct" and pair.n_triangles > 200_000:
                    continue  # Warp's CPU kernels are single-threaded: too slow to be worth timing
                row, _ = measure(pair, device, solver, times, ref_frames, options)
                row["speedup"] = ref["frame_ms"] / row["frame_ms"] if ref else float("nan")
                rows.append(row)
                print(_row(row))
                if args.cold and solver != "direct":
                    row, _ = measure(pair, device, solver, times, ref_frames, options, batch="cold")
                    row["speedup"] = ref["frame_ms"] / row["frame_ms"] if ref else float("nan")
                    rows.append(row)
                    print(_row(row))
                for b in (int(x) for x in args.batches.split(",") if x) if solver != "direct" else ():
                    for keys in (False, True):
                        row, _ = measure(pair, device, solver, times, ref_frames, options, batch=b, keys=keys)
                        if row is None:
                            print(f"# b{b}k: no key frames for {len(times)} frames (too few)")
                            continue
                        row["speedup"] = ref["frame_ms"] / row["frame_ms"] if ref else float("nan")
                        rows.append(row)
                        print(_row(row))
                if args.kernel_timing and wp.get_device(device).is_cuda and solver != "direct":
                    _kernel_timing(pair, device, solver, options)
                    for b in (int(x) for x in args.batches.split(",") if x):
                        _kernel_timing(pair, device, solver, options, batch=b)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


def _kernel_timing(pair, device, solver, options, batch=None):
    """Per-kernel GPU time of one frame (warm-started from the frames before), or of one
    aligned block of `batch` frames solved together from zero (the export path)."""
    morph = Morph(pair, device=device, solver=solver, solver_options={**(options or {}), "graph": False})
    morph.vertices(0.0)
    morph.vertices(0.02)
    times = np.linspace(0.0, 1.0, 2 * batch) if batch else None
    if batch:
        for _ in morph.frame_sequence(times, batch=batch):  # compile this batch size
            pass
    wp.synchronize_device(device)
    wp.timing_begin(cuda_filter=wp.TIMING_ALL)
    if batch:
        for _ in morph.frame_sequence(times[batch:], batch=batch):
            pass
        iterations = morph.info["iterations"]
        what = f"one block of {batch} frames from zero"
    else:
        morph.vertices(0.04)
        iterations = morph.info["iterations"]
        what = "one frame"
    wp.synchronize_device(device)
    print(f"# per-kernel GPU time of {what} ({iterations} iterations, no graph):")
    wp.timing_print(wp.timing_end())


def _row(r, suffix=""):
    return (f"{r['triangles']:>10} {r['device']:>7} {r['solver']:>7} {r['setup_s']:>8.2f} {r['rhs_ms']:>8.3f} "
            f"{r['solve_ms']:>9.3f} {r['frame_ms']:>9.3f} {r['iterations']:>6.1f} {r['error_rel_diameter']:>9.1e} "
            f"{r['speedup']:>7.2f}{suffix}")


if __name__ == "__main__":
    main()
