"""The picture options: ``check --plot``, ``render --contact-sheet``, and the PNG writing they
share (atomic; an existing file is replaced only with --overwrite)."""
from __future__ import annotations

import argparse
import os
import sys

from gpumorph.cli.arguments import check_new_file
from gpumorph.cli.output import emit_json
from gpumorph.cli.values import parse_size
from gpumorph.errors import RenderError, UsageError
from gpumorph.export import frame_template, output_kind, replaced_atomically
from gpumorph.export.contact_sheet import ContactSheet
from gpumorph.export.frames import frame_index

__all__ = ["MAX_PLOT_SIDE", "add_check_plot_arguments", "add_contact_sheet_argument", "add_plot_arguments",
           "check_contact_sheet", "check_plot_output", "contact_sheet_of", "plot_size", "write_check_plot",
           "write_contact_sheet", "write_png"]


# The largest side of a --plot picture, the largest texture llvmpipe renders: a check plot of
# 16384x16384 peaks at 3.5 GiB (about 13 bytes a pixel) and takes 27 s on 2 CPU cores.
MAX_PLOT_SIDE = 16384


def add_plot_arguments(parser: argparse.ArgumentParser, size: str, what: str) -> None:
    """--plot FILE.png and --plot-size WIDTHxHEIGHT."""
    parser.add_argument("--plot", metavar="FILE.png", default=None, help=f"draw {what} to this PNG")
    parser.add_argument("--plot-size", default=size, metavar="WxH",
                        help=f"size of the --plot picture (default {size}; from 400x300 to "
                             f"{MAX_PLOT_SIDE}x{MAX_PLOT_SIDE})")


def add_check_plot_arguments(parser: argparse.ArgumentParser) -> None:
    """``check``'s --plot, --plot-size and --overwrite."""
    add_plot_arguments(parser, "1400x760", "source and target side by side, the violating dual loop and the "
                       "inverted target triangles highlighted, the winding numbers written")
    parser.add_argument("--overwrite", action="store_true", help="replace the --plot file if it exists "
                        "(default: refuse, exit 2)")


def add_contact_sheet_argument(parser: argparse.ArgumentParser) -> None:
    """``render``'s --contact-sheet."""
    parser.add_argument("--contact-sheet", metavar="FILE.png", default=None,
                        help="after the render, write a grid of up to 4x4 of the frames asked for (chosen evenly, "
                             "downscaled, labelled with frame and t; PNG frames that were there are read from their "
                             "files) to this PNG; --overwrite replaces it")


def plot_size(args) -> tuple[int, int]:
    width, height = parse_size(args.plot_size)
    if width < 400 or height < 300:
        raise UsageError(f"--plot-size {args.plot_size}: at least 400x300")
    if width > MAX_PLOT_SIDE or height > MAX_PLOT_SIDE:
        raise UsageError(f"--plot-size {args.plot_size}: at most {MAX_PLOT_SIDE}x{MAX_PLOT_SIDE} (a picture of "
                         f"that size takes about 3.5 GiB to draw)")
    return width, height


def _check_png(option: str, path: str, overwrite: bool, touch: bool = True, make_folders: bool = False) -> None:
    if not path.lower().endswith(".png"):
        raise UsageError(f"{option} {path!r}: the picture is written as a .png file")
    check_new_file(path, overwrite, touch=touch, make_folders=make_folders)


def check_plot_output(args) -> None:
    """--plot names a .png that can be written (before any work)."""
    if getattr(args, "plot", None):
        plot_size(args)
        _check_png("--plot", args.plot, args.overwrite)


def write_png(path: str, image) -> None:
    """``image`` to ``path`` atomically; a failure to write is a RenderError naming it."""
    import imageio.v3 as iio

    try:
        with replaced_atomically(path, "png") as temporary:
            iio.imwrite(temporary, image, extension=".png")
    except OSError as error:
        raise RenderError(f"writing {path}: {error.strerror or error}") from None


def write_check_plot(args, pair, report: dict) -> None:
    """``check --plot``: draw the report, write it, say so on stderr."""
    if not getattr(args, "plot", None):
        return
    from gpumorph.plots import check_plot

    name = args.example or os.path.basename(args.pair[0])
    picture = check_plot(pair, report, plot_size(args), title=f"{name}, {report['angles']} angles")
    write_png(args.plot, picture.image)
    what = f"dual loop of {len(picture.loop)} triangles drawn" if picture.loop else "no dual loop drawn"
    print(f"wrote {args.plot}: {pair.n_triangles} triangles, {what}, {len(picture.violations)} triangle(s) of "
          f"violating dual edges and {len(picture.inverted)} inverted target triangle(s) highlighted",
          file=sys.stderr)


def check_contact_sheet(args) -> None:
    """--contact-sheet names a .png that can be written (its folder made, as -o's are), that is
    none of the frames of -o, and the render runs in this process."""
    path = getattr(args, "contact_sheet", None)
    if not path:
        return
    if getattr(args, "workers", None) or getattr(args, "scheduler", None):
        raise UsageError("--contact-sheet is made by a render in one process, not with --workers or --scheduler")
    if output_kind(args.output) == "png":
        frame = frame_index(frame_template(args.output, args.count), path, args.count)
        if frame is not None:
            raise UsageError(f"--contact-sheet {path}: that is the path of frame {frame} of -o {args.output}, "
                             "which the sheet would replace: give the sheet another name")
    _check_png("--contact-sheet", path, args.overwrite, touch=not getattr(args, "dry_run", False), make_folders=True)


def contact_sheet_of(args) -> ContactSheet | None:
    path = getattr(args, "contact_sheet", None)
    return ContactSheet(path) if path else None


def write_contact_sheet(sheet: ContactSheet | None, log_format: str = "human") -> None:
    """Write the sheet after the render and say what it holds (on stderr; with the json log
    format as ``{"event": "contact_sheet", "path", "tiles", "requested", "rendered", "read"}``)."""
    if sheet is None:
        return
    try:
        written = sheet.write()
    except OSError as error:
        raise RenderError(f"writing {sheet.path}: {error.strerror or error}") from None
    if log_format == "json":
        emit_json({"event": "contact_sheet", "path": sheet.path if written else None, "tiles": len(sheet.tiles),
                   "requested": sheet.requested, "rendered": sheet.rendered, "read": sheet.read})
    elif written:
        where = f"{len(sheet.tiles) - sheet.read} from frames rendered in this run"
        if sheet.read:
            where += f", {sheet.read} read from the frame files there"
        print(f"wrote {sheet.path}: contact sheet, {len(sheet.tiles)} tile(s) of the {sheet.requested} frame(s) "
              f"requested ({where})", file=sys.stderr)
    else:
        print(f"gpumorph: no frame was rendered or found for the contact sheet: {sheet.path} was not written",
              file=sys.stderr)
