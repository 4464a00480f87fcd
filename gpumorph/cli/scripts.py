"""What the example scripts share: their parser's common options and the rendering options
those parse to (``add_script_arguments`` itself is in cli/arguments.py)."""
from __future__ import annotations

import argparse

__all__ = ["morph_and_render", "parse_script_args", "print_render_summary", "script_parser", "script_render_options"]

_RENDER_KEYS = ("count", "size", "samples", "fps", "wireframe", "gl_backend")


def script_parser(doc: str, *, output: str, output_help: str, triangles: int) -> argparse.ArgumentParser:
    """A script's parser: its description (the first paragraph of ``doc``), ``-o/--output``
    (default ``output``) and ``--triangles`` (default ``triangles``)."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("-o", "--output", default=output, help=output_help)
    parser.add_argument("--triangles", type=int, default=triangles,
                        help=f"approximate triangle count (default {triangles})")
    return parser


def script_render_options(args) -> dict:
    """render_animation's keyword arguments among the parsed script options (count, size,
    samples, fps, wireframe, gl_backend: those the script has)."""
    return {key: getattr(args, key) for key in _RENDER_KEYS if hasattr(args, key)}


def parse_script_args(parser: argparse.ArgumentParser, argv=None) -> argparse.Namespace:
    """The parsed options, and Warp started quietly (it greets on stdout at start-up; a
    script's stdout is for its results)."""
    args = parser.parse_args(argv)
    from gpumorph.devices import init_quiet

    init_quiet()
    return args


def morph_and_render(pair, args, **render_options) -> int:
    """A script's last step: the Morph of ``pair`` on ``args.device``, a line of its report,
    the render to ``args.output`` (the parsed rendering options, and ``render_options``), and
    the summary line; 0."""
    from gpumorph.export import render_animation
    from gpumorph.morph import Morph

    morph = Morph(pair, device=args.device)
    print(f"{morph.report['violations']} incoherent dual edges, {len(morph.report['inverted'])} inverted triangles")
    summary = render_animation(morph, args.output, progress=False, **script_render_options(args), **render_options)
    print_render_summary(summary, args)
    return 0


def print_render_summary(summary: dict, args) -> None:
    """A script's render, as `gpumorph render` reports it: the summary line, and on stderr the
    note where the frames drew with fewer MSAA samples than ``args.samples`` asked."""
    import sys

    from gpumorph.cli.output import samples_note
    from gpumorph.export import summary_line

    print(summary_line(summary))
    if (note := samples_note(getattr(args, "samples", None), summary)) is not None:
        print(note, file=sys.stderr)
