"""The product's main job through the Python API: a vortex twist morph, rendered to an MP4.

``gallery.vortex`` turns the interior of the square [-1, 1]^2 about its centre by up to
``twist`` (3*pi by default: one and a half turns at the centre, falling smoothly to none at
radius 0.8, the boundary fixed). ``Morph`` does the t-independent work once (polar
decompositions, coherent angles, the factored or preconditioned system) on the chosen Warp
device; ``render_animation`` then evaluates and draws each frame headless (moderngl) and
encodes the video (H.264). On a CUDA device the vertices go from the solver to OpenGL without a
host copy. Triangles are coloured by their rotation angle (cyclic colormap), so the vortex shows
as colour bands winding up toward the centre.

The defaults are small enough for a laptop CPU. The job the name refers to, 4K at a million
triangles on a GPU:

    python examples/vortex_4k.py -o vortex.mp4
    python examples/vortex_4k.py --triangles 1000000 --size 4k --count 120 --fps 30 --device cuda:0 -o vortex_4k.mp4
"""
from __future__ import annotations

import sys
import time

import numpy as np


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser
    from gpumorph.solve import SOLVERS

    parser = script_parser(__doc__, output="vortex.mp4", triangles=5000,
                           output_help="out.mp4, out.gif or frames/vortex_####.png (default vortex.mp4)")
    parser.add_argument("--twist", type=float, default=1.5, help="turns at the centre (default 1.5, i.e. 3*pi)")
    parser.add_argument("--ease", choices=("linear", "smoothstep"), default="smoothstep",
                        help="time easing (default smoothstep: start and end at rest)")
    parser.add_argument("--solver", choices=SOLVERS, default="auto", help="linear solver (default auto)")
    add_script_arguments(parser, size="640x360", count=24, fps=24.0, samples=True, wireframe=True)
    return parse_script_args(parser, argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph import Morph, gallery
    from gpumorph.export import render_animation
    from gpumorph.cli.scripts import print_render_summary

    start = time.perf_counter()
    pair = gallery.vortex(triangles=args.triangles, twist=2.0 * np.pi * args.twist)
    # The BFS takes its root's angle in (-pi, pi] and builds the rest from it: rooted at the
    # centre, turned by 3*pi, the fixed boundary would spin a full turn backwards. gallery.vortex
    # lists the outer rim's triangles first, so the default root, triangle 0, is on the boundary,
    # which stays put.
    morph = Morph(pair, device=args.device, solver=args.solver)
    setup = time.perf_counter() - start
    print(f"vortex: {pair.n_triangles} triangles, {pair.n_vertices} vertices, twist {args.twist:g} turns; "
          f"setup {setup:.2f} s on {morph.device} (solver {morph.solver.name}); "
          f"{morph.report['violations']} incoherent dual edges")
    # the cyclic colormap (the default): one turn of rotation is one cycle of hue
    options = {key: getattr(args, key)
               for key in ("count", "size", "samples", "fps", "ease", "wireframe", "gl_backend")}
    summary = render_animation(morph, args.output, progress=None, **options)
    print_render_summary(summary, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
