"""How close the key-frame guesses start a solve: the relative residual ||b - A x0|| / ||b|| of
the interpolated guess x0, for each number of interpolated keys, with exact keys (direct solves
at t = j / K), on the gallery's vortex.

    python benchmarks/bench_guesses.py --triangles 200000 --layout polar

Per row: the keys each guess interpolates (Lagrange, the nearest; KEY_POINTS is the default),
and the largest and the median relative residual over the frames (t = (i + 0.5) / frames, the
worse coordinate). The solves themselves (iterations, time) are bench_morph.py's, with
`--key-points`.
"""
from __future__ import annotations

import argparse
import datetime
import json
import platform

import numpy as np
from scipy.sparse.linalg import factorized

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet
from gpumorph.kernels import frame_kernels as FK
from gpumorph.morph import guesses as G


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--triangles", type=int, default=200_000)
    parser.add_argument("--layout", choices=("grid", "polar"), default="polar")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--points", default="2,4,6,8", help=f"keys interpolated, each at most {FK.MAX_KEYS}")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    init_quiet()
    pair = gallery.vortex(args.triangles, layout=args.layout)
    morph = Morph(pair, device="cpu", solver="direct")
    A = morph.system.pinned_matrix()
    free = morph.system.free.astype(np.float64)[:, None]
    solve = factorized(A.tocsc())

    def rhs(t):
        return morph.rhs_device(t).numpy() * free

    def exact(t):
        b = rhs(t)
        return np.stack([solve(b[:, 0]), solve(b[:, 1])], axis=1)

    K = morph.key_intervals()
    ts = np.linspace(0.0, 1.0, K + 1)
    keys = [exact(t) for t in ts]
    frames = (np.arange(args.frames) + 0.5) / args.frames
    right = [rhs(t) for t in frames]
    print(f"# gpumorph bench_guesses  {datetime.date.today()}  {platform.node()}  vortex {args.layout}, "
          f"{pair.n_triangles} triangles, K = {K}, {args.frames} frames")
    print(f"{'keys':>5} {'max residual':>13} {'median':>10}")
    rows = []
    for points in (int(p) for p in args.points.split(",")):
        if not 1 <= points <= FK.MAX_KEYS:
            parser.error(f"--points: each between 1 and {FK.MAX_KEYS}")
        residuals = []
        for t, b in zip(frames, right):
            coefficients, first = G.key_weights(float(t), ts, points)
            x0 = sum(c * keys[first + q] for q, c in enumerate(coefficients))
            residuals.append(np.max(np.linalg.norm(b - A @ x0, axis=0) / np.linalg.norm(b, axis=0)))
        row = {"triangles": pair.n_triangles, "layout": args.layout, "K": K, "keys": min(points, K + 1),
               "max_residual": float(np.max(residuals)), "median_residual": float(np.median(residuals))}
        rows.append(row)
        print(f"{row['keys']:>5} {row['max_residual']:>13.2e} {row['median_residual']:>10.2e}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
