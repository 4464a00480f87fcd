"""`gpumorph pair SRC DST -o pair.npz`: a compatible pair from two outlines.

SRC and DST are outline files: .csv/.txt/.xy point lists, .json, .svg (the first closed path or
polygon, else the first rect, circle or ellipse, or --path ID), .png or another picture (the
alpha silhouette, or --threshold on luminance). The pair is written with its provenance (a JSON
string under the key "provenance", which MeshPair.load ignores).
"""
from __future__ import annotations

import argparse

from gpumorph.cli.arguments import add_verbose_argument, check_new_file
from gpumorph.cli.commands import writing
from gpumorph.cli.memory import add_memory_argument
from gpumorph.cli.values import MAX_EXAMPLE_TRIANGLES, bounded_int, positive_float, triangle_count, unit_float
from gpumorph.errors import UsageError
from gpumorph.export.memory import MemoryEstimate, check_memory
from gpumorph.mesh.sizes import MAX_OUTLINE_POINTS, POINTS_WHY

# Building a pair peaks at about 400 bytes a triangle made (402 measured at 3.7M triangles),
# and subdivision makes up to 15% more than asked for: 500 bytes a triangle asked for.
PAIR_BYTES_PER_TRIANGLE = 500
# --points N makes a coarse mesh of at least 6 N triangles (8 to 107 N measured, N = 256 to
# 16,000), and at least that however many subdivision levels the build keeps.
COARSE_TRIANGLES_PER_POINT = 6
PYTHON_BYTES = 128 * 2**20  # the process with numpy and the readers: 115 MB measured


def add_pair_command(subparsers) -> argparse.ArgumentParser:
    """Add the `pair` subcommand to an argparse subparsers object; returns its parser."""
    parser = subparsers.add_parser(
        "pair", help="build a compatible pair from two outlines (point list, JSON, SVG or PNG)",
        description="Build compatible triangulations of two outlines, valid in both, and write them as a pair.")
    parser.add_argument("source", metavar="SRC",
                        help="source outline: .csv/.txt/.xy, .json, .svg, or a picture (.png, .jpg, ...)")
    parser.add_argument("target", metavar="DST", help="target outline, any of the same kinds")
    parser.add_argument("-o", "--output", required=True, help="the pair file to write (.npz)")
    parser.add_argument("--points", type=bounded_int(3, MAX_OUTLINE_POINTS, "", POINTS_WHY), metavar="N",
                        help=f"points on each resampled outline (default: enough for even triangles, 12-256; "
                             f"at most {MAX_OUTLINE_POINTS:,})")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--triangles", type=triangle_count("pair"), metavar="M",
                      help=f"approximate triangle count (default 2000, at most {MAX_EXAMPLE_TRIANGLES:,})")
    size.add_argument("--max-area", type=positive_float, metavar="A",
                      help=f"largest triangle area in the source, in its units (at least the source's area / "
                           f"{MAX_EXAMPLE_TRIANGLES:,})")
    parser.add_argument("--match", metavar="I:J,...",
                        help="landmarks: node I of SRC onto node J of DST (comma-separated), or a file of pairs")
    parser.add_argument("--path", metavar="ID",
                        help="the id of the SVG shape to read (<path>, <polygon>, <polyline>, <rect>, <circle> or "
                             "<ellipse>)")
    parser.add_argument("--threshold", type=unit_float, metavar="X",
                        help="pictures: inside where luminance < X (default: alpha >= 0.5; without alpha, or "
                             "where alpha is 0.5 or more everywhere, luminance < 0.5)")
    parser.add_argument("--fill-holes", action="store_true",
                        help="morph both shapes as if they had no holes (for drawings with different numbers of holes)")
    parser.add_argument("--overwrite", action="store_true", help="replace -o if it exists")
    add_memory_argument(parser)
    add_verbose_argument(parser)
    parser.set_defaults(run=cmd_pair)
    return parser


def cmd_pair(args) -> int:
    from gpumorph.shapes import compatible_pair, save_pair

    output = args.output
    if not output.lower().endswith(".npz"):
        raise UsageError(f"-o {output!r}: `gpumorph pair` writes a .npz pair file")
    check_new_file(output, args.overwrite)  # before any work
    source = _check_size(args)
    pair = compatible_pair(
        source,
        args.target,
        points=args.points,
        triangles=args.triangles,
        max_area=args.max_area,
        match=args.match,
        path_id=args.path,
        threshold=args.threshold,
        fill_holes=args.fill_holes,
    )
    with writing(output) as (temporary,):
        save_pair(pair, temporary)
    print(f"wrote {output}: {pair.notes[-1]}")
    return 0


def _check_size(args):
    """The pair asked for is at most MAX_EXAMPLE_TRIANGLES triangles (for --max-area: the
    source's area over it), and its build fits in memory (--max-memory); UsageError otherwise.
    Returns the source to build from: its Outline where --max-area read it, else its path."""
    from gpumorph.shapes import read_outline
    from gpumorph.shapes.build import DEFAULT_TRIANGLES, check_max_area

    wanted, source = args.triangles or DEFAULT_TRIANGLES, args.source
    if args.max_area is not None:  # read once, here, and built from
        source = read_outline(args.source, path_id=args.path, threshold=args.threshold)
        from gpumorph.shapes.geometry import ring_area

        area = abs(ring_area(source.outer)) if args.fill_holes else abs(source.area)  # filled: the outer ring's
        wanted = check_max_area(args.max_area, area, "--max-area")
    least = max(wanted, COARSE_TRIANGLES_PER_POINT * (args.points or 0))
    estimate = MemoryEstimate()
    estimate.add("Python and the outline readers", "host", PYTHON_BYTES)
    estimate.add("building the pair", "host", PAIR_BYTES_PER_TRIANGLE * least)
    check_memory(estimate, "cpu", args.max_memory)
    return source
