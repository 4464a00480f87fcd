"""From two drawings to a morph: a character in two poses, drawn as SVG paths, morphed.

The script draws the two outlines itself: a star-like figure with a head, two arms and two
legs, arms down in the first pose and raised in the second. Each is one closed SVG path of
cubic Bezier segments (C), written to ``--outlines`` (default: next to the output). Then
``gpumorph.shapes.compatible_pair`` reads both files and builds compatible triangulations,
with the tips of the head, hands and feet pinned onto each other (landmarks, ``--match`` on
the command line), and ``render_animation`` renders the morph: triangles coloured by their
rotation angle, so the arms swinging up show as colour moving along them.

The same from the command line:

    gpumorph pair pose_a.svg pose_b.svg -o pair.npz --match 0:0,20:20,...
    gpumorph check pair.npz
    gpumorph render pair.npz -o morph.mp4 --count 48

    python examples/pair_from_svg.py -o character.mp4
    python examples/pair_from_svg.py --triangles 100000 --size 1080p --count 96 -o character.mp4
"""
from __future__ import annotations

import os
import pathlib
import sys

import numpy as np

# Limbs as bumps on a circle, (name, angle in degrees, length, half-width in radians), for the
# two poses; the outline's node k sits at angle 360 k / NODES.
NODES = 120
POSES = {
    "pose_a": [("head", 90, 0.9, 0.22), ("left hand", 215, 1.5, 0.10), ("right hand", 325, 1.5, 0.10),
               ("left foot", 250, 1.6, 0.13), ("right foot", 290, 1.6, 0.13)],
    "pose_b": [("head", 90, 0.9, 0.22), ("left hand", 150, 1.5, 0.10), ("right hand", 30, 1.5, 0.10),
               ("left foot", 240, 1.6, 0.13), ("right foot", 300, 1.6, 0.13)],
}  # fmt: skip


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser

    parser = script_parser(__doc__, output="character.mp4", triangles=4000,
                           output_help="out.mp4, out.gif or frames/character_####.png (default character.mp4)")
    parser.add_argument("--outlines", default=None, help="folder for the two SVG files (default: the output's)")
    add_script_arguments(parser, size="480x480", count=24, fps=24.0, samples=False, wireframe=True)
    return parse_script_args(parser, argv)


def outline(limbs, nodes: int = NODES) -> np.ndarray:
    """(nodes, 2) points of the figure: a unit circle with a bump per limb, and the node of
    each limb's tip (the bump is centred on a node, so the tip is exactly that node)."""
    angle = 2 * np.pi * np.arange(nodes) / nodes
    radius = np.ones(nodes)
    tips = []
    for _, degrees, length, width in limbs:
        tip = int(round(degrees / 360 * nodes)) % nodes
        centre = angle[tip]
        gap = np.angle(np.exp(1j * (angle - centre)))
        radius += length * np.exp(-((gap / width) ** 2))
        tips.append(tip)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1), tips


def svg_path(points: np.ndarray, scale: float = 100.0) -> str:
    """A closed path through the points: Catmull-Rom tangents as cubic Bezier controls; SVG
    y points down, so y is negated."""
    P = points * [scale, -scale] + [300.0, 300.0]
    tangent = (np.roll(P, -1, axis=0) - np.roll(P, 1, axis=0)) / 6.0
    parts = [f"M {P[0, 0]:.3f},{P[0, 1]:.3f}"]
    for k in range(len(P)):
        a, b = P[k], P[(k + 1) % len(P)]
        c1, c2 = a + tangent[k], b - tangent[(k + 1) % len(P)]
        parts.append(f"C {c1[0]:.3f},{c1[1]:.3f} {c2[0]:.3f},{c2[1]:.3f} {b[0]:.3f},{b[1]:.3f}")
    return " ".join(parts) + " Z"


def write_poses(folder: pathlib.Path) -> tuple[list, list]:
    """Write pose_a.svg and pose_b.svg; returns their paths and the landmark pairs."""
    folder.mkdir(parents=True, exist_ok=True)
    paths, tips = [], []
    for name, limbs in POSES.items():
        points, tip = outline(limbs)
        path = folder / f"{name}.svg"
        path.write_text(
            '<svg xmlns="http://www.w3.org/2000/svg" width="600" height="600">\n'
            f'  <path id="body" fill="#f0a030" stroke="black" d="{svg_path(points)}"/>\n</svg>\n'
        )
        paths.append(path)
        tips.append(tip)
    return paths, list(zip(tips[0], tips[1]))


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph.cli.scripts import morph_and_render
    from gpumorph.shapes import compatible_pair

    output = pathlib.Path(args.output)
    folder = pathlib.Path(args.outlines) if args.outlines else (output.parent if output.suffix else output)
    (a, b), landmarks = write_poses(folder)
    pair = compatible_pair(a, b, triangles=args.triangles, match=landmarks, path_id="body")
    print(f"{pair.notes[-1]}; outlines in {os.fspath(folder)}")
    return morph_and_render(pair, args)


if __name__ == "__main__":
    sys.exit(main())
