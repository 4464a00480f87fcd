"""Three pictures where one would rather look than read: the check plot, the report plot and a
contact sheet, the pictures of ``gpumorph check --plot``, ``gpumorph report --plot`` and
``gpumorph render --contact-sheet``.

* ``check.png``: ``gallery.curl`` (a band whose target curls once more than its source), source
  and target side by side, the dual loop that proves no morph keeps every triangle filled in
  orange with its path through the triangles' centroids, and its winding numbers written.
* ``report.png``: ``gallery.ring`` (a ring whose inside turns more than a full turn) morphed with
  coherent and with naive angles; over t, the smallest triangle area ratio (signed area at t over
  the source area; below 0 a triangle has flipped) and the largest measured rotation: the seed
  paper's Figures 2 and 3 as curves. The script prints the table ``report`` prints.
* ``sheet.png``: a contact sheet of the ring's coherent morph rendered to a GIF: up to 4 x 4 of its
  frames, chosen evenly, downscaled, labelled with frame number and t.

    python examples/plots.py -o pictures
    python examples/plots.py -o pictures --triangles 20000 --device cuda:0
"""
from __future__ import annotations

import os
import sys


def parse_args(argv):
    from gpumorph.cli.arguments import add_script_arguments
    from gpumorph.cli.scripts import parse_script_args, script_parser

    parser = script_parser(__doc__, output="pictures", triangles=2000,
                           output_help="the folder to write the pictures to")
    parser.add_argument("--report-samples", type=int, default=65, help="sampled frames of the report (default 65)")
    add_script_arguments(parser, size="480x360", count=16, fps=12.0, samples=True, wireframe=False)
    args = parse_script_args(parser, argv)
    if args.report_samples < 2:
        parser.error("--report-samples must be at least 2")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import imageio.v3 as iio

    from gpumorph import Morph, gallery
    from gpumorph.cli.scripts import print_render_summary
    from gpumorph.export import render_animation
    from gpumorph.export.contact_sheet import ContactSheet
    from gpumorph.morph import check
    from gpumorph.plots import check_plot, morph_curves, report_plot, report_table

    os.makedirs(args.output, exist_ok=True)
    curl = gallery.example("curl", args.triangles)
    picture = check_plot(curl, check(curl, device=args.device), title="curl, coherent angles")
    path = os.path.join(args.output, "check.png")
    iio.imwrite(path, picture.image)
    print(f"wrote {path}:")
    for line in picture.labels:
        print(f"  {line}")

    ring = gallery.example("ring", args.triangles)
    morphs = {mode: Morph(ring, angles=mode, device=args.device) for mode in ("coherent", "naive")}
    curves = {mode: morph_curves(morph, args.report_samples) for mode, morph in morphs.items()}
    path = os.path.join(args.output, "report.png")
    iio.imwrite(path, report_plot(curves, title=f"ring: coherent vs naive angles, {args.report_samples} "
                                                "sampled frames"))
    print(f"wrote {path}:")
    for line in report_table(curves):
        print(f"  {line}")

    sheet = ContactSheet(os.path.join(args.output, "sheet.png"))
    gif = os.path.join(args.output, "ring.gif")
    summary = render_animation(morphs["coherent"], gif, count=args.count, size=args.size, samples=args.samples,
                               fps=args.fps, gl_backend=args.gl_backend, overwrite=True, contact_sheet=sheet)
    sheet.write()
    print_render_summary(summary, args)
    print(f"wrote {gif} ({summary['frames']} frames) and {sheet.path}: {len(sheet.tiles)} tiles")
    return 0


if __name__ == "__main__":
    sys.exit(main())
