"""Picture files read as a viewer shows them, for the textures of a morph and the silhouettes of
``gpumorph pair``: turned upright by a photo's EXIF orientation, and in grey or RGB(A) channels
whatever colour space the file holds (CMYK's four channels, read as they are, look like RGBA
with its K channel for alpha). One reader for both, so that a picture used for a pair and for
its texture (``--uv pixels``) lines up."""
from __future__ import annotations

import io
import os

import numpy as np

__all__ = ["PictureError", "read_picture"]

class PictureError(ValueError):
    """A picture gpumorph does not take: an animation or a stack of several frames, or floats
    beyond [0, 1] (clipped, a TIFF of 0-255 floats came out white)."""


# Pillow modes whose channels are not RGB(A); Pillow converts them
_TO_RGB = ("CMYK", "YCbCr", "LAB", "HSV")


def read_picture(source: str | os.PathLike | bytes) -> np.ndarray | None:
    """The picture in the file ``source`` (a path, or the file's bytes) as an (h, w) or
    (h, w, 2-4) array: uint8, uint16 for 16-bit grey, bool-free (1-bit becomes grey). None
    where Pillow does not know the format. PictureError for several frames or floats beyond
    [0, 1]; Pillow's
    own errors (OSError for a truncated file, ...) pass through."""
    from PIL import Image, ImageOps, UnidentifiedImageError

    try:
        picture = Image.open(io.BytesIO(source) if isinstance(source, bytes) else os.fspath(source))
    except UnidentifiedImageError:
        return None
    with picture:
        frames = getattr(picture, "n_frames", 1)
        if frames > 1:
            raise PictureError(f"holds {frames} frames; give a single image")
        upright = ImageOps.exif_transpose(picture)
        if upright.mode in _TO_RGB:
            upright = upright.convert("RGB")
        elif upright.mode in ("PA", "LA") or upright.mode in ("P", "L", "RGB") and "transparency" in upright.info:
            upright = upright.convert("RGBA")  # a palette or a colour key (PNG's tRNS) with transparent entries
        elif upright.mode == "P":
            upright = upright.convert("RGB")  # an opaque palette: no alpha channel to trace
        elif upright.mode == "1":
            upright = upright.convert("L")
        array = np.asarray(upright)
    if not array.dtype.isnative:  # big-endian 16-bit grey (TIFF's I;16B)
        array = array.astype(array.dtype.newbyteorder("="))
    if array.dtype.kind == "f" and array.size and np.nanmax(array) > 1.001:
        raise PictureError(f"its floating-point values reach {float(np.nanmax(array)):g}, and a float picture's "
                           f"lie in [0, 1]; save it with 8 or 16 bits a channel")
    if array.dtype.kind == "i" and array.size and 0 <= array.min() and array.max() <= 65535:
        array = array.astype(np.uint16)  # 16-bit grey, which Pillow may read as 32-bit mode I
    return array
