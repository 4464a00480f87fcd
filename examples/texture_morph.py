"""A picture carried by the vortex morph, and cross-dissolved into a second one.

``gallery.vortex`` twists the interior of the square ``[-1, 1]^2`` by 1.5 turns while its boundary
stays put. This example draws a picture of its own (a checkerboard over a colour gradient with a
letter F, whose top-left corner shows at once if the image were flipped or mirrored), maps it
onto the source square (its bounding box onto the whole picture) and renders the morph with the
picture carried along the as-rigid-as-possible paths: the checks wind into a whirl and unwind
nowhere else. With ``--target-image`` the frames also dissolve into a second picture (concentric
rings) mapped onto the target square, ``w = dissolve(t)``: the classic two-image morph, with ARAP
paths instead of straight ones. ``--tint`` mixes the rotation-angle colour in.

The output is PNG frames (``frames/texture_####.png``), an MP4 or a GIF, by extension.

    python examples/texture_morph.py -o frames/texture_####.png
    python examples/texture_morph.py --target-image --dissolve smoothstep -o morph.gif
"""
from __future__ import annotations

import sys

import numpy as np

# The letter F on a 5 x 7 grid of cells, row 0 at the top.
LETTER_F = ("#####", "#....", "#....", "####.", "#....", "#....", "#....")


def picture(size: int = 256) -> np.ndarray:
    """(size, size, 3) uint8: a checkerboard of 8 x 8 squares over a red-to-green (left to
    right) and blue (top to bottom) gradient, with a black letter F in the top-left quarter."""
    y, x = np.mgrid[:size, :size] / (size - 1.0)
    check = ((np.floor(x * 7.999) + np.floor(y * 7.999)) % 2).astype(bool)
    image = np.stack([1.0 - x, x, y], axis=-1) * np.where(check, 1.0, 0.55)[..., None]
    cell = size // 20
    for row, line in enumerate(LETTER_F):
        for col, mark in enumerate(line):
            if mark == "#":
                top, left = cell * (2 + row), cell * (2 + col)
                image[top : top + cell, left : left + cell] = 0.0
    return np.round(image * 255.0).astype(np.uint8)


def rings(size: int = 256) -> np.ndarray:
    """(size, size, 3) uint8: orange and purple rings around the centre, for the target."""
    y, x = np.mgrid[:size, :size] / (size - 1.0) * 2.0 - 1.0
    wave = 0.5 + 0.5 * np.cos(np.hypot(x, y) * 14.0)[..., None]
    image = wave * np.array([1.0, 0.55, 0.1]) + (1.0 - wave) * np.array([0.35, 0.1, 0.5])
    return np.round(image * 255.0).astype(np.uint8)


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser
    from gpumorph.cli.values import ease_argument, unit_float

    parser = script_parser(__doc__, output="frames/texture_####.png", triangles=6000,
                           output_help="frames/texture_####.png (default), out.mp4 or out.gif")
    parser.add_argument("--twist", type=float, default=1.5, help="turns of the vortex's centre (default 1.5)")
    parser.add_argument("--target-image", action="store_true",
                        help="dissolve into a second picture (rings) on the target square")
    parser.add_argument("--dissolve", type=ease_argument, default="linear", metavar="EASE",
                        help="the second picture's share of frame t (default linear)")
    parser.add_argument("--tint", type=unit_float, default=0.0, metavar="X",
                        help="mix X of the rotation-angle colour in (default 0)")
    add_script_arguments(parser, size="360x360", count=12, fps=12.0, samples=True, wireframe=True)
    return parse_script_args(parser, argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph import Morph, gallery
    from gpumorph.export import render_animation
    from gpumorph.cli.scripts import print_render_summary, script_render_options
    from gpumorph.render import Texturing, fit_uv

    pair = gallery.vortex(triangles=args.triangles, twist=2.0 * np.pi * args.twist)
    morph = Morph(pair, device=args.device)
    image = picture()
    if args.target_image:
        texture = Texturing(image, fit_uv(pair.source), target_image=rings(), target_uv=fit_uv(pair.target),
                            tint=args.tint, dissolve=args.dissolve)
    else:
        texture = Texturing(image, fit_uv(pair.source), tint=args.tint)
    what = f"dissolving into rings ({args.dissolve})" if args.target_image else "one picture"
    print(f"vortex: {pair.n_triangles} triangles, centre turned {args.twist:g} times; "
          f"a {image.shape[1]}x{image.shape[0]} picture, {what}")
    summary = render_animation(morph, args.output, texture=texture, progress=False, **script_render_options(args))
    print_render_summary(summary, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
