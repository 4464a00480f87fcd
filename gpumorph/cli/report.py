"""``gpumorph report PAIR [--plot FILE.png] [--samples N]``: the coherent-angle morph against the
naive-angle one over sampled frames: a short table on stdout, and the curves as a picture."""
from __future__ import annotations

import argparse
import os
import sys

from gpumorph.cli.arguments import add_pair_arguments, add_verbose_argument, check_root, load_pair
from gpumorph.cli.plots import add_plot_arguments, check_plot_output, plot_size, write_png
from gpumorph.cli.values import MAX_SAMPLED_FRAMES, SAMPLED_FRAMES_WHY, bounded_int, positive_float, positive_int
from gpumorph.errors import UsageError
from gpumorph.morph import ANGLE_MODES, WEIGHT_MODES
from gpumorph.plots import DEFAULT_SAMPLES
from gpumorph.solve import SOLVERS

__all__ = ["add_report_command", "cmd_report"]


def add_report_command(sub) -> None:
    """The ``report`` subcommand."""
    report = sub.add_parser("report", help="compare coherent and naive angles over sampled frames: smallest "
                            "triangle area ratio and largest rotation, as a table and (--plot) curves")
    add_pair_arguments(report)
    samples = bounded_int(2, MAX_SAMPLED_FRAMES, " frames (t = 0 and t = 1)", SAMPLED_FRAMES_WHY)
    report.add_argument("--samples", type=samples, default=DEFAULT_SAMPLES, metavar="N",
                        help=f"frames t = k/(N-1), k = 0..N-1, of each morph (default {DEFAULT_SAMPLES}, 2 to "
                             f"{MAX_SAMPLED_FRAMES:,})")
    report.add_argument("--device", default="auto",
                        help="Warp device: cpu, cuda:0, ... or auto (CUDA when present; default)")
    report.add_argument("--root", type=int, default=0, help="BFS root triangle (default 0)")
    report.add_argument("--weights", choices=WEIGHT_MODES, default="uniform",
                        help="per-triangle energy weights (default: uniform)")
    report.add_argument("--anchor", default="centroid", help="translation: centroid (default) or vertex:K")
    report.add_argument("--solver", choices=SOLVERS, default="auto",
                        help="auto (default): direct on cpu, amg on CUDA; cg; amg")
    report.add_argument("--tol", type=positive_float, default=None, metavar="X",
                        help="relative residual of the iterative solvers (cg, amg)")
    report.add_argument("--max-iter", type=positive_int, default=None, metavar="N",
                        help="at most N iterations a solve, for the iterative solvers (cg, amg)")
    add_plot_arguments(report, "1400x560", "the curves of both angle modes over t")
    report.add_argument("--overwrite", action="store_true",
                        help="replace the --plot file if it exists (default: refuse, exit 2)")
    add_verbose_argument(report)
    report.set_defaults(run=cmd_report)


def cmd_report(args) -> int:
    from gpumorph.cli.commands import build_morph
    from gpumorph.plots import morph_curves, report_plot, report_table

    check_plot_output(args)  # before any work
    pair = load_pair(args)
    check_root(args.root, pair)
    curves, solver = {}, None
    for mode in ANGLE_MODES:
        morph = build_morph(argparse.Namespace(**{**vars(args), "angles": mode}), pair)
        solver = morph.solver.name
        try:
            curves[mode] = morph_curves(morph, args.samples)
        except ValueError as error:
            raise UsageError(str(error)) from None
    name = args.example or " ".join(os.path.basename(path) for path in args.pair)
    print(f"{name}: {pair.n_triangles} triangles, {args.samples} sampled frames (t = k/{args.samples - 1}), "
          f"{args.weights} weights, {solver} solver")
    print("\n".join(report_table(curves)))
    if args.plot:
        image = report_plot(curves, plot_size(args),
                            title=f"{name}: coherent vs naive angles, {args.samples} sampled frames")
        write_png(args.plot, image)
        print(f"wrote {args.plot}: the curves of {len(curves)} morphs over {args.samples} frames", file=sys.stderr)
    return 0
