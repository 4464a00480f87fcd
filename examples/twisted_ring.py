"""A twisted ring: an annulus whose inner rim turns 1.5 times while the outer rim stays put.

``gallery.ring`` twists the annulus 1/4 <= r <= 4 so that every ring of vertices turns by
``2*pi*turns*s(r)``, s = 1 on the inner rim and 0 on the outer one. The coherent rotation angles
span those 1.5 turns, from about -0.17 turn at the outer rim (its triangles are strongly
sheared, and shear tilts them) to about 1.33 at the inner one: far outside (-pi, pi], so naive
angles could not morph it. Each triangle is filled with its current angle ``t * a_T`` through the
cyclic colormap (once round the hue circle per full turn), so bands of colour pile up toward the
inner rim as it winds up; ``--wireframe`` draws the mesh edges, which show the twist itself.
No triangle folds. Mid-way the annulus bulges: the interpolated stretch ``(1 - t) I + t S`` of
a strongly sheared triangle has more area than either end.

The output is a looping GIF, an MP4, or a PNG sequence (``frames/ring_####.png``), by extension.

    python examples/twisted_ring.py -o twisted_ring.gif
    python examples/twisted_ring.py --turns 2.5 --triangles 50000 --size 1080x1080 -o ring.mp4
"""
from __future__ import annotations

import sys

import numpy as np


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser

    parser = script_parser(__doc__, output="twisted_ring.gif", triangles=3000,
                           output_help="out.gif, out.mp4 or frames/ring_####.png (default twisted_ring.gif)")
    parser.add_argument("--turns", type=float, default=1.5, help="turns of the inner rim (default 1.5)")
    add_script_arguments(parser, size="360x360", count=24, fps=12.0, samples=True, wireframe=True)
    return parse_script_args(parser, argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph import Morph, gallery
    from gpumorph.export import frame_times, render_animation
    from gpumorph.cli.scripts import print_render_summary
    from gpumorph.cli.scripts import script_render_options

    pair = gallery.ring(triangles=args.triangles, turns=args.turns)
    # The BFS takes its root's angle in (-pi, pi] and builds the rest from it: rooted on the inner
    # rim, which turns 1.5 times, the outer rim would spin a full turn backwards. gallery.ring
    # lists the outer rim's triangles first, so the default root, triangle 0, is on the rim that
    # stays put and its angles are near 0.
    morph = Morph(pair, angles="coherent", device=args.device)
    turns = morph.angles / (2.0 * np.pi)
    folded = sum(int((morph.signed_areas(morph.vertices(t)) <= 0.0).sum()) for t in frame_times(args.count))
    print(f"ring: {pair.n_triangles} triangles; rotation angles {turns.min():.2f} .. {turns.max():.2f} turns "
          f"(outer rim .. inner rim); {morph.report['violations']} incoherent dual edges; "
          f"{folded} degenerate triangle-frames in {args.count} frames")
    summary = render_animation(morph, args.output, progress=False, **script_render_options(args))
    print_render_summary(summary, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
