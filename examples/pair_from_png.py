"""From two silhouettes to a morph: a ring into a five-pointed star with a hole, both PNGs.

The script paints the two silhouettes itself with numpy, into the alpha channel of two RGBA
PNGs (anti-aliased by supersampling) written to ``--outlines`` (default: next to the output):
a ring, and a star with a round hole. ``gpumorph.shapes.compatible_pair`` traces each
silhouette (marching squares on alpha = 1/2, the largest region, its enclosed background as
holes), matches the two holes, resamples both outlines with the best matching start and
builds compatible triangulations; ``render_animation`` renders the morph, triangles coloured
by their rotation angle.

The same from the command line:

    gpumorph pair ring.png star.png -o pair.npz
    gpumorph check pair.npz
    gpumorph render pair.npz -o morph.mp4 --count 48

    python examples/pair_from_png.py -o ring_to_star.mp4
    python examples/pair_from_png.py --pixels 1024 --triangles 200000 --size 1080x1080 -o ring_to_star.mp4
"""
from __future__ import annotations

import os
import pathlib
import sys

import numpy as np

SUPERSAMPLE = 4


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser

    parser = script_parser(__doc__, output="ring_to_star.mp4", triangles=4000,
                           output_help="out.mp4, out.gif or frames/ring_####.png (default ring_to_star.mp4)")
    parser.add_argument("--outlines", default=None, help="folder for the two PNG files (default: the output's)")
    parser.add_argument("--pixels", type=int, default=256, help="side of the square silhouettes (default 256)")
    add_script_arguments(parser, size="480x480", count=24, fps=24.0, samples=False, wireframe=True)
    return parse_script_args(parser, argv)


def paint(inside, pixels: int) -> np.ndarray:
    """(pixels, pixels, 4) uint8 RGBA, alpha the fraction of each pixel where inside(x, y)
    holds (x, y in [-1, 1], y up), from SUPERSAMPLE^2 samples a pixel."""
    k = pixels * SUPERSAMPLE
    c = (np.arange(k) + 0.5) / k * 2 - 1
    x, y = np.meshgrid(c, -c)
    alpha = inside(x, y).reshape(pixels, SUPERSAMPLE, pixels, SUPERSAMPLE).mean(axis=(1, 3))
    image = np.zeros((pixels, pixels, 4), dtype=np.uint8)
    image[..., :3] = (40, 110, 200)
    image[..., 3] = np.round(alpha * 255).astype(np.uint8)
    return image


def ring(x, y):
    r = np.hypot(x, y)
    return (r < 0.8) & (r > 0.35)


def star(x, y, points: int = 5):
    r, angle = np.hypot(x, y), np.arctan2(y, x) - np.pi / 2
    # A star's radius at each angle: between the tips (0.9) and the notches (0.45).
    phase = np.abs(((angle * points / (2 * np.pi)) % 1.0) - 0.5) * 2
    edge = 0.45 + 0.45 * phase**1.5
    return (r < edge) & (r > 0.22)


def main(argv=None) -> int:
    args = parse_args(argv)
    import imageio.v3 as iio
    from gpumorph.cli.scripts import morph_and_render
    from gpumorph.shapes import compatible_pair

    output = pathlib.Path(args.output)
    folder = pathlib.Path(args.outlines) if args.outlines else (output.parent if output.suffix else output)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for name, inside in (("ring", ring), ("star", star)):
        path = folder / f"{name}.png"
        iio.imwrite(path, paint(inside, args.pixels))
        files.append(path)
    pair = compatible_pair(*files, triangles=args.triangles)
    print(f"{pair.notes[-1]}; silhouettes in {os.fspath(folder)}")
    return morph_and_render(pair, args)


if __name__ == "__main__":
    sys.exit(main())
