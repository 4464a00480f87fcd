"""The texture options of ``gpumorph render``: --texture, --target-texture, --dissolve, --uv,
--tint, --anisotropy, and the :class:`~gpumorph.render.Texturing` they mean for a pair; and
--target-fill, a dissolve of one colour (--fill) into another, drawn as two one-texel images."""
from __future__ import annotations

import argparse
import math
import os
import warnings

import numpy as np

from gpumorph.cli.fill import fill_colour
from gpumorph.cli.values import ease_argument, unit_float
from gpumorph.errors import UsageError
from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES, MeshError, load_obj_uv
from gpumorph.render import DEFAULT_ANISOTROPY, Texturing, load_image, uv_for

__all__ = ["UV_MODES", "TextureWarning", "add_texture_arguments", "texturing_from"]

UV_MODES = ("auto", "fit", "pixels", "obj")


class TextureWarning(UserWarning):
    """Texture coordinates in a file that cannot be used (auto fits the image instead)."""


def _anisotropy(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 1.0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 1 (1: off)")
    return value


def add_texture_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the texture options of ``gpumorph render`` to ``parser``."""
    group = parser.add_argument_group("textured and image morphs")
    group.add_argument("--texture", metavar="SRC.png",
                       help="map this image onto the source mesh and carry it along the morph (where each "
                            "vertex samples it: --uv)")
    group.add_argument("--target-texture", metavar="DST.png",
                       help="a second image, mapped onto the target mesh and cross-dissolved into along the "
                            "morph (a two-image morph; needs --texture)")
    group.add_argument("--target-fill", default=None, metavar="COLOUR",
                       help="cross-dissolve --fill's colour into this one along the morph (--dissolve sets "
                            "how; one process, a pair)")
    group.add_argument("--dissolve", type=ease_argument, default=None, metavar="EASE",
                       help="the target image's (or --target-fill's) share of frame t is EASE(t): linear "
                            "(default), smoothstep, ease-in, ease-out, ease-in-out or cubic:x1,y1,x2,y2 (needs "
                            "--target-texture or --target-fill)")
    group.add_argument("--uv", choices=UV_MODES, default=None,
                       help="where each vertex samples the images: fit: the source mesh's bounding box onto "
                            "the whole --texture (and the target mesh's onto --target-texture); pixels: the "
                            "positions are pixels of the image with y up (x / width, y / height), as `gpumorph "
                            "pair` makes them from PNG silhouettes; obj: the vt of the PAIR's OBJ files, one "
                            "per vertex; auto (default): obj for an OBJ file with vt, else fit")
    group.add_argument("--tint", type=unit_float, default=None, metavar="X",
                       help="mix X (0..1) of the rotation-angle colour (--colormap) into the image (default 0)")
    group.add_argument("--anisotropy", type=_anisotropy, default=None, metavar="N",
                       help=f"anisotropic filtering of the images, up to N texels (default {DEFAULT_ANISOTROPY:g}, "
                            "clamped to the GPU's maximum; 1: off, trilinear mipmaps only)")


def texturing_from(args, pair) -> Texturing | None:
    """The Texturing of the parsed texture options for ``pair`` (None without --texture);
    images and OBJ texture coordinates are read here, so a bad one is a UsageError or a
    MeshError (exit 2) before any work."""
    texture = getattr(args, "texture", None)
    target = getattr(args, "target_texture", None)
    if getattr(args, "target_fill", None) is not None:
        return _fill_dissolve(args, texture, pair)
    if texture is None:
        given = [flag for flag, value in (("--target-texture", target), ("--dissolve", args.dissolve),
                                          ("--uv", args.uv), ("--tint", args.tint),
                                          ("--anisotropy", args.anisotropy)) if value is not None]
        if given == ["--dissolve"]:
            raise UsageError("--dissolve sets how one image or colour dissolves into another: give --texture "
                             "SRC.png --target-texture DST.png, or --fill A --target-fill B")
        if given:
            raise UsageError(f"{given[0]} applies to a textured morph: give --texture SRC.png too")
        return None
    if args.dissolve is not None and target is None:
        raise UsageError("--dissolve sets how the source image dissolves into the target image: give "
                         "--target-texture DST.png too")
    paths = [] if getattr(args, "example", None) else list(getattr(args, "pair", []))
    files = (paths[0], paths[1]) if len(paths) == 2 else (None, None)
    limit = getattr(args, "max_input", DEFAULT_MAX_INPUT_BYTES)
    mode = args.uv or "auto"
    image = load_image(texture)
    uv = _uv(mode, pair.source, image, files[0], "--texture", "source", limit)
    options = {"tint": args.tint or 0.0, "dissolve": args.dissolve or "linear",
               "anisotropy": args.anisotropy or DEFAULT_ANISOTROPY}
    if target is None:
        return Texturing(image, uv, **options)
    target_image = load_image(target)
    target_uv = _uv(mode, pair.target, target_image, files[1], "--target-texture", "target", limit)
    return Texturing(image, uv, target_image=target_image, target_uv=target_uv, **options)


def _fill_dissolve(args, texture, pair) -> Texturing:
    """--fill A --target-fill B: every triangle in A at t = 0, B at t = 1, dissolved by --dissolve
    (one texel of each colour, every vertex sampling it)."""
    if getattr(args, "fill", None) is None:
        raise UsageError("--target-fill dissolves --fill's colour into another: give --fill COLOUR too")
    if texture is not None:
        raise UsageError("--target-fill colours the shape, --texture pictures it: give one")
    given = [flag for flag, value in (("--uv", args.uv), ("--tint", args.tint), ("--anisotropy", args.anisotropy))
             if value is not None]
    if given:
        raise UsageError(f"{given[0]} applies to a textured morph (--texture), not to --target-fill")
    colours = [np.full((1, 1, 3), np.round(np.array(fill_colour(flag, text)) * 255.0), dtype=np.uint8)
               for flag, text in (("--fill", args.fill), ("--target-fill", args.target_fill))]
    uv = np.full((len(pair.source), 2), 0.5)  # the middle of the one texel
    return Texturing(colours[0], uv, target_image=colours[1], target_uv=uv, dissolve=args.dissolve or "linear")


def _uv(mode: str, points, image, path, flag: str, which: str, limit: int):
    """The UVs of the ``which`` mesh (its ``points``, read from ``path`` or None) on ``image``."""
    if mode in ("obj", "auto"):
        is_obj = path is not None and os.fspath(path).lower().endswith(".obj")
        if not is_obj:
            if mode == "obj":
                raise UsageError(f"--uv obj reads the vt of OBJ files: the {which} mesh is not one; "
                                 "give the pair as SRC.obj DST.obj, or --uv fit or pixels")
        else:
            try:
                uv = load_obj_uv(path, limit)
            except MeshError as error:
                if mode == "obj":
                    raise
                warnings.warn(f"{error}; --uv auto fits the {which} mesh to {flag} instead (--uv fit: no "
                              "warning)", TextureWarning, stacklevel=2)
                uv = None
            if uv is not None:
                return uv
            if mode == "obj":
                raise UsageError(f"--uv obj: {path} has no texture coordinates (vt) on its faces")
    return uv_for(points, image, "pixels" if mode == "pixels" else "fit")
