"""`render --fill`: every triangle in one colour (a solid colormap), or ``auto``, the colours
that `gpumorph pair` recorded of the two drawings (cli/texture.py draws a --target-fill)."""
from __future__ import annotations

from gpumorph.cli.values import parse_color
from gpumorph.errors import UsageError
from gpumorph.render import solid_colormap

__all__ = ["fill_colormap", "fill_colour", "resolve_auto_fill"]


def fill_colour(flag: str, text: str) -> tuple[float, float, float]:
    """The colour of --fill or --target-fill (parse_color's forms); UsageError for none."""
    colour = parse_color(text)
    if colour is None:
        raise UsageError(f"{flag} {text}: give a colour (a transparent mesh draws nothing)")
    return colour


def resolve_auto_fill(args) -> None:
    """--fill auto: the colours `gpumorph pair` recorded for the drawings of a .npz PAIR (an SVG
    shape's fill, or its stroke where it has none; a picture's mean colour in its silhouette)
    become --fill, and --target-fill
    where the target's differs (unless given); UsageError where the pair records none."""
    if str(getattr(args, "fill", None)).strip().lower() != "auto":
        return
    paths = [] if getattr(args, "example", None) else list(getattr(args, "pair", []) or [])
    if len(paths) != 1 or not str(paths[0]).lower().endswith(".npz"):
        raise UsageError("--fill auto takes the colours `gpumorph pair` records in a .npz pair: give one, or "
                         "--fill COLOUR")
    from gpumorph.shapes import load_provenance

    try:
        colours = load_provenance(paths[0]).get("colours") or [None, None]
    except (OSError, ValueError) as error:
        raise UsageError(f"--fill auto: cannot read the provenance of {paths[0]} ({error})") from None
    if colours[0] is None:
        raise UsageError(f"--fill auto: {paths[0]} records no colour of its source drawing (`gpumorph pair` "
                         f"records one for a picture, or an SVG shape filled or stroked in a plain colour): give "
                         f"--fill COLOUR")
    hexes = ["#" + "".join(f"{round(255 * c):02x}" for c in colour) if colour else None for colour in colours]
    args.fill = hexes[0]
    if getattr(args, "target_fill", None) is None and hexes[1] not in (None, hexes[0]):
        if getattr(args, "workers", None) or getattr(args, "scheduler", None):
            raise UsageError(f"--fill auto: the drawings' colours differ ({hexes[0]}, {hexes[1]}), and their "
                             f"dissolve renders in one process: give --fill COLOUR for a farm")
        args.target_fill = hexes[1]


def fill_colormap(args):
    """--colormap's name, or the solid colormap of --fill (not both)."""
    if getattr(args, "fill", None) is None:
        return args.colormap
    if args.colormap != "cyclic":
        raise UsageError(f"--fill {args.fill} and --colormap {args.colormap}: give one, not both")
    if getattr(args, "texture", None) is not None and getattr(args, "tint", None) is None:
        raise UsageError(f"--fill {args.fill} with --texture colours only --tint's share of the picture: give "
                         f"--tint X too, or leave --fill out")
    return solid_colormap(fill_colour("--fill", args.fill))
