"""A keyframe chain: a square whose centre winds up a full turn, then on to two full turns.

Three keyframes of one triangulation (``gallery.vortex``'s square, made for the final twist):
K0 the square, K1 its centre turned one turn (falling smoothly to none at radius 0.8, the
boundary fixed), K2 turned two turns. ``MorphChain`` morphs each pair of neighbouring keyframes
with an as-rigid-as-possible ``Morph`` and adds their rotation angles up: the second segment,
a turn of its own, starts where the first ended, so at K2 the centre's cumulative angle is two
turns (4*pi), and the cyclic colormap (one hue cycle per turn) shows two cycles there rather
than starting again at K1. ``FrameTimeline`` puts every keyframe on a frame, eases each segment
on its own (smoothstep: at rest at every keyframe, no jump in velocity), holds each keyframe
for ``--hold`` extra frames and can run back (``--pingpong``); ``--durations`` shares the time
between the two segments.

    python examples/chain.py -o frames/chain_####.png
    python examples/chain.py --durations 1,2 --hold 6 --pingpong --count 48 -o chain.gif
"""
from __future__ import annotations

import sys

import numpy as np


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser

    parser = script_parser(__doc__, output="frames/chain_####.png", triangles=3000,
                           output_help="frames/chain_####.png, out.gif or out.mp4 (default frames/chain_####.png)")
    parser.add_argument("--durations", default="1,1", help="time shares of the two segments (default 1,1)")
    parser.add_argument("--hold", type=int, default=0, help="extra frames at each keyframe (default 0)")
    parser.add_argument("--pingpong", action="store_true", help="run back to the first keyframe")
    parser.add_argument("--ease", default="smoothstep", help="ease within each segment (default smoothstep)")
    add_script_arguments(parser, size="360x360", count=25, fps=12.0, samples=True, wireframe=True)
    return parse_script_args(parser, argv)


def keyframes(triangles: int):
    """(K0, K1, K2, triangles): the square, its centre turned one and two turns."""
    from gpumorph import gallery

    final = gallery.vortex(triangles, twist=4.0 * np.pi)  # fine enough for two turns
    P = final.source
    r = np.hypot(P[:, 0], P[:, 1])
    u = np.clip(r / 0.8, 0.0, 1.0)
    falloff = 1.0 - u * u * (3.0 - 2.0 * u)  # 1 at the centre, 0 from radius 0.8 on

    def turned(turns):
        angle = 2.0 * np.pi * turns * falloff
        c, s = np.cos(angle), np.sin(angle)
        return np.stack([c * P[:, 0] - s * P[:, 1], s * P[:, 0] + c * P[:, 1]], axis=1)

    return P, turned(1.0), turned(2.0), final.triangles


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph import MorphChain
    from gpumorph.cli.chain import parse_durations
    from gpumorph.export import FrameTimeline, render_animation
    from gpumorph.cli.scripts import print_render_summary

    K0, K1, K2, F = keyframes(args.triangles)
    chain = MorphChain([K0, K1, K2], F, durations=parse_durations(args.durations), device=args.device)
    timeline = FrameTimeline(args.count, chain.key_times, args.ease, hold=args.hold, pingpong=args.pingpong)
    turns = chain.keyframe_angles.max(axis=1) / (2.0 * np.pi)
    diameter = float(np.linalg.norm(K0.max(axis=0) - K0.min(axis=0)))
    error = max(float(np.abs(chain.vertices(t) - K).max()) for t, K in zip(chain.key_times, (K0, K1, K2)))
    folded = sum(int((chain.signed_areas(V) <= 0.0).sum()) for V in chain.frames(timeline[:]))
    print(f"chain: {len(F)} triangles, keyframes at t = {', '.join(f'{t:g}' for t in chain.key_times)}; "
          f"largest cumulative turn {', '.join(f'{x:.2f}' for x in turns)} turns at the keyframes; "
          f"keyframes passed within {error / diameter:.1e} of the diameter; "
          f"{folded} degenerate triangle-frames in {len(timeline)} frames")
    summary = render_animation(chain, args.output, times=timeline, size=args.size, samples=args.samples,
                               fps=args.fps, wireframe=args.wireframe, gl_backend=args.gl_backend, progress=False)
    print_render_summary(summary, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
