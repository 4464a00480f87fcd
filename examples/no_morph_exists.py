"""When no morph exists: a band whose target curls once more than its source.

``gallery.curl`` lays a circular band (turning number 1) along a limacon with an inner loop
(turning number 2), lengths kept, no target triangle inverted. Every triangle is fine on its own,
yet no continuous morph can keep all of them non-degenerate: a closed chain of neighbouring
triangles (a dual loop) turns once in the source and twice in the target, and the turning of a
chain of non-degenerate triangles cannot jump (Choi & Szymczak, CCCG 2003). ``check`` finds it
without building the morph: after the breadth-first angle assignment some neighbours still differ
by pi or more, and the dual loop through such a pair has different winding numbers.

The script prints the verdict and the winding numbers, and writes one PNG: the source (left) and
the target (right) in light grey, the violating dual loop drawn over them in the sequential
colormap (dark violet at its first triangle to yellow at its last, so its direction shows), and
the dual edge where the angles disagree circled in black.

    python examples/no_morph_exists.py -o no_morph_exists.png
    python examples/no_morph_exists.py --triangles 20000 --size 1920x960
"""
from __future__ import annotations

import os
import sys

import numpy as np

MESH_GREY = np.array([200, 200, 200], dtype=np.float32)
BACKGROUND = np.array([255, 255, 255], dtype=np.float32)
MARKER_COLOR = (0, 0, 0)
GAP_COLOR = (215, 215, 215)


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser

    parser = script_parser(__doc__, output="no_morph_exists.png", triangles=2000,
                           output_help="the PNG to write")
    add_script_arguments(parser, size="960x480", count=None, fps=None, samples=True, wireframe=False)
    args = parse_script_args(parser, argv)
    if args.size[0] < 3:
        parser.error("--size must be at least 3 pixels wide (two panels and a gap)")
    return args


def over(base, layer):
    """Straight-alpha ``layer`` (h, w, 4) uint8 over opaque ``base`` (h, w, 3) float32."""
    alpha = layer[..., 3:4].astype(np.float32) / 255.0
    return base * (1.0 - alpha) + layer[..., :3].astype(np.float32) * alpha


def draw_ring(image, center, radius, thickness, color):
    """Circle the (column, row) ``center`` in ``image`` (h, w, 3) uint8, in place."""
    rows, cols = np.mgrid[: image.shape[0], : image.shape[1]]
    distance = np.hypot(cols + 0.5 - center[0], rows + 0.5 - center[1])
    image[np.abs(distance - radius) <= thickness / 2.0] = color


def panel(ctx, pair, V, loop, violating_edge, size, samples):
    """One mesh (vertices V) in grey, the loop's triangles over it, the violating edge circled."""
    from gpumorph.render import Renderer, fit_view

    lo, hi = V.min(axis=0), V.max(axis=0)
    view = fit_view((lo[0], hi[0], lo[1], hi[1]), size)
    F = pair.triangles
    # Transparent renders: the mesh's coverage becomes a grey silhouette, the loop goes on top.
    with Renderer(ctx, F, np.zeros(len(F)), size=size, samples=samples, view=view, background=None) as renderer:
        mesh = renderer.render(V, 0.0)
    # The loop's triangles, valued by their place along it: the sequential map shows its direction.
    order = np.linspace(0.0, 1.0, len(loop))
    with Renderer(ctx, F[loop], order, size=size, samples=samples, view=view, colormap="sequential",
                  background=None) as renderer:
        chain = renderer.render(V, 1.0)
    coverage = mesh[..., 3:4].astype(np.float32) / 255.0
    image = BACKGROUND * (1.0 - coverage) + MESH_GREY * coverage
    image = np.clip(over(image, chain) + 0.5, 0, 255).astype(np.uint8)

    a, b = violating_edge
    shared = np.intersect1d(F[a], F[b])
    middle = V[shared].mean(axis=0)
    x0, x1, y0, y1 = view
    center = ((middle[0] - x0) / (x1 - x0) * size[0], (y1 - middle[1]) / (y1 - y0) * size[1])
    draw_ring(image, center, max(6.0, min(size) / 40.0), 2.0, MARKER_COLOR)
    return image


def main(argv=None) -> int:
    args = parse_args(argv)
    from gpumorph import gallery
    from gpumorph.export import write_png
    from gpumorph.morph import check
    from gpumorph.render import create_context

    width, height = args.size
    pair = gallery.curl(triangles=args.triangles)
    report = check(pair, device=args.device)
    print(f"curl: {report['triangles']} triangles, {len(report['components'])} component(s), "
          f"{report['violations']} dual edge(s) whose angles differ by pi or more")
    if report["coherent"]:
        print("the angles are coherent: nothing rules a morph out (unexpected for this pair)")
        return 1
    loop = report["loops"][0]
    source_turns, target_turns = loop["winding_source"], loop["winding_target"]
    print("no morph without degenerate triangles exists:")
    print(f"  the dual loop through triangles {loop['edge'][0]} and {loop['edge'][1]} "
          f"({len(loop['triangles'])} triangles) has winding number {source_turns:g} in the source "
          f"and {target_turns:g} in the target")

    panel_size = ((width - 1) // 2, height)
    ctx = create_context(args.gl_backend)
    try:
        left = panel(ctx, pair, pair.source, loop["triangles"], loop["edge"], panel_size, args.samples)
        right = panel(ctx, pair, pair.target, loop["triangles"], loop["edge"], panel_size, args.samples)
    finally:
        ctx.release()
    gap = np.empty((height, width - 2 * panel_size[0], 3), dtype=np.uint8)
    gap[:] = GAP_COLOR
    image = np.concatenate([left, gap, right], axis=1)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    write_png(args.output, image)
    print(f"wrote {args.output} ({width}x{height}; left: source, right: target, the loop in colour)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
