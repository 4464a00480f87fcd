"""The `gpumorph` command: check, interpolate, render.

Exit codes: 0 ok, 1 failed work, 2 bad usage or bad input (one line, no traceback).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from gpumorph.errors import RenderError, UsageError
from gpumorph.cli.values import parse_times
from gpumorph.mesh import MeshError, MeshPair


class _Parser(argparse.ArgumentParser):
    """argparse exits 2 with a usage block; we want the same code with one line."""

    def error(self, message):
        raise UsageError(message)


def add_pair_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pair", nargs="*", metavar="PAIR",
                        help="a .npz pair, or two mesh files SRC DST (OBJ, OFF, PLY)")
    parser.add_argument("--example", metavar="NAME",
                        help="a built-in pair instead of PAIR: spiral, ring, curl, vortex, rigid")
    parser.add_argument("--example-size", type=int, metavar="TRIANGLES",
                        help="approximate triangle count of the --example pair")


def add_morph_arguments(parser: argparse.ArgumentParser, with_solver: bool = True) -> None:
    parser.add_argument("--angles", choices=["coherent", "naive"], default="coherent",
                        help="rotation angle assignment (default: coherent)")
    parser.add_argument("--device", default="auto",
                        help="Warp device: cpu, cuda:0, ... or auto (CUDA when present; default)")
    parser.add_argument("--root", type=int, default=0, help="BFS root triangle (default 0)")
    if with_solver:
        parser.add_argument("--weights", choices=["uniform", "area"], default="uniform",
                            help="per-triangle energy weights (default: uniform)")
        parser.add_argument("--anchor", default="centroid",
                            help="translation: centroid (default) or vertex:K")
        parser.add_argument("--solver", choices=["auto", "direct", "cg", "amg"], default="auto",
                            help="auto (default): direct on cpu, amg on CUDA; cg: Jacobi-PCG; amg: multigrid-PCG")


def load_pair(args) -> MeshPair:
    if args.example and args.pair:
        raise UsageError("give either PAIR or --example NAME, not both")
    if args.example:
        from gpumorph import gallery

        try:
            return gallery.example(args.example, args.example_size)
        except (KeyError, ValueError) as error:  # unknown name, or a bad --example-size
            raise UsageError(str(error.args[0]) if error.args else str(error)) from None
    if len(args.pair) == 1:
        return MeshPair.load(args.pair[0])
    if len(args.pair) == 2:
        return MeshPair.load(args.pair[0], args.pair[1])
    if not args.pair:
        raise UsageError("no input: give PAIR (a .npz pair or SRC DST mesh files) or --example NAME")
    raise UsageError(f"PAIR takes one .npz or two mesh files, got {len(args.pair)} paths")


def resolve_device(name: str) -> str:
    import warp as wp

    from gpumorph.devices import default_device, init_quiet

    init_quiet()
    if name == "auto":
        return default_device()
    try:
        return str(wp.get_device(name))
    except (RuntimeError, ValueError):
        found = ", ".join(str(d) for d in wp.get_devices())
        raise UsageError(f"device {name!r} is not available (Warp found: {found})") from None


def build_morph(args, pair: MeshPair):
    from gpumorph.morph import Morph

    if not 0 <= args.root < pair.n_triangles:
        raise UsageError(f"--root {args.root} is out of range: the pair has {pair.n_triangles} triangles")
    device = resolve_device(args.device)
    start = time.perf_counter()
    # big meshes take seconds to set up (factorization or multigrid hierarchy): say so on a terminal
    if sys.stderr.isatty() and pair.n_triangles >= 100_000:
        print(f"gpumorph: setting up the morph of {pair.n_triangles:,} triangles on {device} ...",
              file=sys.stderr, end="", flush=True)
    try:
        morph = Morph(pair, angles=args.angles, weights=args.weights, anchor=args.anchor,
                      device=device, solver=args.solver, root=args.root)
    except ValueError as error:
        raise UsageError(str(error)) from None
    if sys.stderr.isatty() and pair.n_triangles >= 100_000:
        print(f" {time.perf_counter() - start:.1f} s ({morph.solver.name} solver)", file=sys.stderr)
    return morph


def _format_check(report: dict) -> str:
    lines = [f"{report['vertices']} vertices, {report['triangles']} triangles, "
             f"{len(report['components'])} component(s)"]
    lo, hi = report["angle_range"]
    lines.append(f"angles ({report['angles']}): {lo:.4f} .. {hi:.4f} rad "
                 f"(spread {(hi - lo) / (2 * np.pi):.2f} turns)")
    if report["coherent"]:
        lines.append("every dual edge is coherent (|a(T) - a(T')| < pi): the morph keeps triangles from degenerating")
    else:
        lines.append(f"NOT coherent: {report['violations']} dual edge(s) with |a(T) - a(T')| >= pi")
        for loop in report["loops"][:3]:
            lines.append(
                f"  dual loop through edge {tuple(loop['edge'])} ({len(loop['triangles'])} triangles): "
                f"winding number {loop['winding_source']:g} in the source, {loop['winding_target']:g} in the target"
            )
        if report["angles"] == "coherent":
            lines.append("  the winding numbers differ: no morph without degenerate triangles exists for this pair")
    if report["inverted"]:
        lines.append(f"{len(report['inverted'])} target triangle(s) inverted relative to the source, "
                     f"e.g. {report['inverted'][:5]}")
    lines.extend(f"note: {note}" for note in report["notes"])
    return "\n".join(lines)


def cmd_check(args) -> int:
    from gpumorph.morph import check

    pair = load_pair(args)
    if not 0 <= args.root < pair.n_triangles:
        raise UsageError(f"--root {args.root} is out of range: the pair has {pair.n_triangles} triangles")
    report = check(pair, angles=args.angles, device=resolve_device(args.device), root=args.root)
    print(json.dumps(report, indent=1) if args.json else _format_check(report))
    return 1 if (args.strict and not report["coherent"]) else 0


def cmd_interpolate(args) -> int:
    times = parse_times(args.times)
    if not args.output.endswith(".npz"):
        raise UsageError(f"-o {args.output!r}: interpolate writes a .npz file")
    pair = load_pair(args)
    morph = build_morph(args, pair)
    V = morph.frames(times)
    folder = os.path.dirname(os.path.abspath(args.output))
    if not os.path.isdir(folder):
        raise UsageError(f"-o {args.output!r}: folder {folder} does not exist")
    np.savez(args.output, t=times, V=V, angles=morph.angles)
    print(f"wrote {args.output}: {len(times)} frame(s) of {pair.n_vertices} vertices", file=sys.stderr)
    return 0


def cmd_example(args) -> int:
    from gpumorph import gallery

    if args.list:
        for name, make in sorted(gallery.EXAMPLES.items()):
            doc = (make.__doc__ or "").strip().splitlines()[0] if make.__doc__ else ""
            print(f"{name:8} {doc}")
        return 0
    if not args.name:
        raise UsageError("name an example (spiral, ring, curl, vortex, rigid), or give --list")
    if not args.output:
        raise UsageError("-o is required: a .npz pair, or two mesh files SRC DST (.obj, .off, .ply)")
    try:
        pair = gallery.example(args.name, args.triangles)
    except (KeyError, ValueError) as error:
        raise UsageError(str(error.args[0]) if error.args else str(error)) from None
    outputs = args.output
    if len(outputs) == 1 and not outputs[0].endswith(".npz"):
        raise UsageError(f"-o {outputs[0]!r}: one output is a .npz pair; give two mesh files for SRC DST")
    if len(outputs) > 2:
        raise UsageError(f"-o takes one .npz or two mesh files, got {len(outputs)} paths")
    pair.save(*outputs)
    print(f"wrote {' and '.join(outputs)}: {pair.n_vertices} vertices, {pair.n_triangles} triangles",
          file=sys.stderr)
    return 0


def cmd_render(args) -> int:
    from gpumorph import export, farm

    pair = load_pair(args)  # a bad input is exit 2 before any work, in a dry run too
    on_farm = bool(args.workers or args.scheduler)
    if args.dry_run:
        return export.run_dry_run(args, farm.dry_run_chunks(args) if on_farm else None)
    if on_farm:
        return farm.run_farm(args, pair)

    def make_morph():
        morph = build_morph(args, pair)
        report = morph.report
        if not report["coherent"] and getattr(args, "log_format", "human") == "human":
            loop = report["loops"][0] if report["loops"] else None
            winding = (f" (a dual loop has winding number {abs(loop['winding_source']):g} in the source and "
                       f"{abs(loop['winding_target']):g} in the target)") if loop else ""
            print(f"gpumorph: warning: {report['violations']} dual edge(s) are not coherent{winding}: "
                  f"some triangles will degenerate; `gpumorph check` shows where", file=sys.stderr)
        return morph

    # The Morph is built only if some frame is not there yet: a re-run of a finished job is quick.
    return export.run_render(args, make_morph)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gpumorph", description="As-rigid-as-possible morphs of planar triangle meshes "
                     "with coherent rotation angles, on the GPU, rendered headless.")
    from gpumorph import __version__

    parser.add_argument("--version", action="version", version=f"gpumorph {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    check = sub.add_parser("check", help="validate a pair; report components, coherence and winding numbers")
    add_pair_arguments(check)
    add_morph_arguments(check, with_solver=False)
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.add_argument("--strict", action="store_true", help="exit 1 when the angles are not coherent")
    check.set_defaults(run=cmd_check)

    interp = sub.add_parser("interpolate", help="write the vertices at given times to a .npz")
    add_pair_arguments(interp)
    add_morph_arguments(interp)
    interp.add_argument("--times", default="0,0.5,1", help="comma-separated t values (default 0,0.5,1)")
    interp.add_argument("-o", "--output", required=True, help="output .npz: t (k,), V (k,n,2), angles (m,)")
    interp.set_defaults(run=cmd_interpolate)

    example = sub.add_parser("example", help="write a built-in pair to a .npz or two mesh files")
    example.add_argument("name", nargs="?", help="spiral, ring, curl, vortex or rigid")
    example.add_argument("--triangles", type=int, default=None, help="approximate triangle count")
    example.add_argument("-o", "--output", nargs="+", metavar="PATH", help="out.npz, or SRC DST mesh files")
    example.add_argument("--list", action="store_true", help="list the examples")
    example.set_defaults(run=cmd_example)

    try:
        from gpumorph import export
    except ImportError:  # the renderer's optional pieces are missing: render is unavailable
        export = None
    if export is not None and hasattr(export, "add_render_arguments"):
        render = sub.add_parser("render", help="render the morph to PNG frames, MP4 or GIF")
        add_pair_arguments(render)
        add_morph_arguments(render)
        export.add_render_arguments(render)
        from gpumorph import farm

        farm.add_farm_arguments(render)
        render.set_defaults(run=cmd_render)
    return parser


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.run(args) or 0)
    except (UsageError, MeshError) as error:
        print(f"gpumorph: error: {error}", file=sys.stderr)
        return 2
    except RenderError as error:
        print(f"gpumorph: failed: {error}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. `gpumorph check --json | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("gpumorph: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
