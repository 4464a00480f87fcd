"""Coherent against naive rotation angles: the seed paper's Figures 2 and 3 in one image.

A straight bar rolls up into a spiral of a few turns (``gallery.spiral``): along the bar the
rotation angle grows far past 2*pi. Both rows morph the same pair as rigidly as possible, at the
same times t = 0 ... 1:

* top row (green band on the left): **coherent** angles, assigned by breadth-first search so
  that neighbouring triangles differ by less than pi (Choi & Szymczak, Algorithm 1). The bar
  unrolls smoothly into the spiral and no triangle degenerates.
* bottom row (red band): **naive** angles, each triangle's own angle in (-pi, pi]. Wherever the
  angle wraps, neighbours turn opposite ways: the bar kinks into loops and triangles fold over.

Each column shares one view, so the rows compare at the same scale. Triangles with signed area
<= 0 are drawn in the renderer's highlight colour (black); they are thin slivers, so each one is
also circled in that colour. The script prints, for each row, the number of degenerate
triangle-frames (folded triangles summed over the strip's frames, and over a finer sampling).

    python examples/coherent_vs_naive.py -o coherent_vs_naive.png
    python examples/coherent_vs_naive.py --triangles 20000 --turns 4 --tile 480x480 --device cuda:0
"""
from __future__ import annotations

import os
import sys

import numpy as np

ROWS = ("coherent", "naive")
# Row labels as colour bands (no fonts needed): green for coherent, red for naive.
BAND_COLORS = {"coherent": (46, 158, 91), "naive": (208, 69, 58)}
BAND_WIDTH = 8
GAP_COLOR = (215, 215, 215)


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser
    from gpumorph.cli.values import size_argument

    parser = script_parser(__doc__, output="coherent_vs_naive.png", triangles=2000,
                           output_help="the PNG to write")
    parser.add_argument("--turns", type=float, default=3.0, help="turns of the spiral (default 3)")
    parser.add_argument("--count", type=int, default=6, help="snapshots per row, t from 0 to 1 (default 6)")
    parser.add_argument("--tile", default="320x320", type=size_argument,
                        help="size of one snapshot, WIDTHxHEIGHT (default 320x320)")
    parser.add_argument("--check-count", type=int, default=101,
                        help="frames sampled for the finer count of degenerate triangles (default 101)")
    add_script_arguments(parser, size=None, count=None, fps=None, samples=True, wireframe=False)
    args = parse_script_args(parser, argv)
    if args.count < 2:
        parser.error("--count must be at least 2 (t = 0 and t = 1)")
    if args.check_count < 1 or args.triangles < 1:
        parser.error("--check-count and --triangles must be at least 1")
    return args


def world_to_pixel(points, view, size):
    """(k, 2) world points -> (k, 2) pixel (column, row) in an image of size (w, h), row 0 the top."""
    x0, x1, y0, y1 = view
    width, height = size
    col = (points[:, 0] - x0) / (x1 - x0) * width
    row = (y1 - points[:, 1]) / (y1 - y0) * height
    return np.stack([col, row], axis=1)


def draw_rings(image, centers, radius, thickness, color):
    """Circle each (column, row) centre in ``image`` (h, w, 3) uint8, in place."""
    height, width = image.shape[:2]
    reach = int(np.ceil(radius + thickness))
    for cx, cy in centers:
        c0, c1 = max(0, int(cx) - reach), min(width, int(cx) + reach + 2)
        r0, r1 = max(0, int(cy) - reach), min(height, int(cy) + reach + 2)
        if c0 >= c1 or r0 >= r1:
            continue
        rows, cols = np.mgrid[r0:r1, c0:c1]
        distance = np.hypot(cols + 0.5 - cx, rows + 0.5 - cy)
        image[r0:r1, c0:c1][np.abs(distance - radius) <= thickness / 2.0] = color


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph import Morph, gallery
    from gpumorph.export import write_png
    from gpumorph.render import DEFAULT_HIGHLIGHT_COLOR, Renderer, create_context, fit_view

    tile = args.tile
    pair = gallery.spiral(triangles=args.triangles, turns=args.turns)
    times = np.linspace(0.0, 1.0, args.count)
    morphs = {mode: Morph(pair, angles=mode, device=args.device) for mode in ROWS}
    frames = {mode: [morphs[mode].vertices(t) for t in times] for mode in ROWS}

    # One view per column, holding both rows' frames: the rows compare at the same scale.
    views = []
    for k in range(len(times)):
        points = np.concatenate([frames[mode][k] for mode in ROWS])
        lo, hi = points.min(axis=0), points.max(axis=0)
        views.append(fit_view((lo[0], hi[0], lo[1], hi[1]), tile))

    highlight = tuple(int(round(255 * c)) for c in DEFAULT_HIGHLIGHT_COLOR)
    radius = max(5.0, min(tile) / 32.0)
    ctx = create_context(args.gl_backend)
    rows = []
    try:
        for mode in ROWS:
            morph = morphs[mode]
            strip_folds = 0
            tiles = []
            with Renderer(ctx, pair.triangles, morph.angles, size=tile, samples=args.samples) as renderer:
                for t, V, view in zip(times, frames[mode], views):
                    renderer.view = view
                    image = renderer.render(V, t)
                    folded = np.flatnonzero(morph.signed_areas(V) <= 0.0)
                    strip_folds += len(folded)
                    centroids = V[pair.triangles[folded]].mean(axis=1)
                    draw_rings(image, world_to_pixel(centroids, view, tile), radius, 2.0, highlight)
                    tiles.append(image)
            fine_folds = sum(
                int((morph.signed_areas(morph.vertices(t)) <= 0.0).sum())
                for t in np.linspace(0.0, 1.0, args.check_count)
            )
            print(
                f"{mode:>8}: {strip_folds} degenerate triangle-frames in the {len(times)} snapshots, "
                f"{fine_folds} in {args.check_count} frames; "
                f"angles {morph.angles.min():.2f} .. {morph.angles.max():.2f} rad, "
                f"{morph.report['violations']} dual edges differ by pi or more"
            )
            rows.append(compose_row(tiles, BAND_COLORS[mode]))
    finally:
        ctx.release()

    gap = np.empty((2, rows[0].shape[1], 3), dtype=np.uint8)
    gap[:] = GAP_COLOR
    image = np.concatenate([rows[0], gap, rows[1]], axis=0)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    write_png(args.output, image)
    print(f"wrote {args.output} ({image.shape[1]}x{image.shape[0]}; {pair.n_triangles} triangles, "
          f"{args.turns:g} turns; top: coherent, bottom: naive)")
    return 0


def compose_row(tiles, band_color):
    """Tiles side by side with 1-pixel gaps, behind a colour band that labels the row."""
    height = tiles[0].shape[0]
    band = np.empty((height, BAND_WIDTH, 3), dtype=np.uint8)
    band[:] = band_color
    gap = np.empty((height, 1, 3), dtype=np.uint8)
    gap[:] = GAP_COLOR
    parts = [band]
    for tile in tiles:
        parts += [gap, tile]
    return np.concatenate(parts, axis=1)


if __name__ == "__main__":
    sys.exit(main())
