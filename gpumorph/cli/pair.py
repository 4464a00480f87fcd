"""`gpumorph pair SRC DST -o pair.npz`: a compatible pair from two outlines.

SRC and DST are outline files: .csv/.txt/.xy point lists, .json, .svg (the first closed path,
or --path ID), .png (the alpha silhouette, or --threshold on luminance). The pair is written
with its provenance (a JSON string under the key "provenance", which MeshPair.load ignores).
"""
from __future__ import annotations

import argparse

from gpumorph.cli.arguments import add_verbose_argument, check_new_file
from gpumorph.cli.commands import writing
from gpumorph.cli.values import positive_float, positive_int, unit_float
from gpumorph.errors import UsageError


def add_pair_command(subparsers) -> argparse.ArgumentParser:
    """Add the `pair` subcommand to an argparse subparsers object; returns its parser."""
    parser = subparsers.add_parser(
        "pair", help="build a compatible pair from two outlines (point list, JSON, SVG or PNG)",
        description="Build compatible triangulations of two outlines, valid in both, and write them as a pair.")
    parser.add_argument("source", metavar="SRC", help="source outline: .csv/.txt/.xy, .json, .svg or .png")
    parser.add_argument("target", metavar="DST", help="target outline, any of the same kinds")
    parser.add_argument("-o", "--output", required=True, help="the pair file to write (.npz)")
    parser.add_argument("--points", type=positive_int, metavar="N",
                        help="points on each resampled outline (default: enough for even triangles, 12-256)")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--triangles", type=positive_int, metavar="M", help="approximate triangle count (default 2000)")
    size.add_argument("--max-area", type=positive_float, metavar="A",
                      help="largest triangle area in the source, in its units")
    parser.add_argument("--match", metavar="I:J,...",
                        help="landmarks: node I of SRC onto node J of DST (comma-separated), or a file of pairs")
    parser.add_argument("--path", metavar="ID", help="the id of the SVG <path> or <polygon> to read")
    parser.add_argument("--threshold", type=unit_float, metavar="X",
                        help="PNG: inside where luminance < X (default: alpha >= 0.5)")
    parser.add_argument("--overwrite", action="store_true", help="replace -o if it exists")
    add_verbose_argument(parser)
    parser.set_defaults(run=cmd_pair)
    return parser


def cmd_pair(args) -> int:
    from gpumorph.shapes import compatible_pair, save_pair

    output = args.output
    if not output.lower().endswith(".npz"):
        raise UsageError(f"-o {output!r}: `gpumorph pair` writes a .npz pair file")
    check_new_file(output, args.overwrite)  # before any work
    pair = compatible_pair(
        args.source,
        args.target,
        points=args.points,
        triangles=args.triangles,
        max_area=args.max_area,
        match=args.match,
        path_id=args.path,
        threshold=args.threshold,
    )
    with writing(output) as (temporary,):
        save_pair(pair, temporary)
    print(f"wrote {output}: {pair.notes[-1]}")
    return 0
