"""Textured morphs: the images, where each vertex samples them (UV), and the dissolve between a
source and a target image.

UV convention (OBJ's): ``u`` runs along the image's columns (0 its left edge, 1 its right edge),
``v`` up its rows (0 the bottom edge, 1 the top edge: row 0 of the image array is the top of
the picture), so a mesh drawn with y up shows the picture upright. UVs outside [0, 1] take the
colour of the nearest edge texel.

Images are (height, width) grey, (h, w, 2) grey and alpha, (h, w, 3) RGB or (h, w, 4) RGBA,
uint8, uint16 or floats in [0, 1], straight (not premultiplied) alpha; they are kept as
(h, w, 4) uint8 and premultiplied by their alpha when they go to the GPU (:func:`premultiply`).
"""
from __future__ import annotations

import os
import warnings

import numpy as np

from gpumorph.easing import Ease
from gpumorph.errors import UsageError
from gpumorph.mesh.arrays import column_bounds
from gpumorph.pictures import PictureError, read_picture

__all__ = ["DEFAULT_ANISOTROPY", "UV_FITS", "Texturing", "as_rgba8", "fit_uv", "load_image", "pixel_uv", "premultiply",
           "uv_for"]

# How positions become UVs without texture coordinates from a file: the bounding box onto the
# whole image ("fit"), or positions in pixels of the image with y up ("pixels": what
# ``gpumorph pair`` makes from PNG silhouettes, y = image height - row).
UV_FITS = ("fit", "pixels")
# Anisotropic filtering asked for by default (clamped to what the context offers).
DEFAULT_ANISOTROPY = 16.0


def as_rgba8(image, what: str = "the image") -> np.ndarray:
    """An image array (see the module) as a C-contiguous (h, w, 4) uint8 RGBA copy, straight alpha."""
    array = np.asarray(image)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] not in (1, 2, 3, 4) or array.shape[0] < 1 or array.shape[1] < 1:
        raise UsageError(f"{what} must be (height, width[, 1-4 channels]), got shape {array.shape}")
    if array.dtype == np.uint8:
        values = array
    elif array.dtype == np.uint16:
        values = ((array.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    elif np.issubdtype(array.dtype, np.floating) or array.dtype == np.bool_:
        floats = array.astype(np.float64)
        if not np.isfinite(floats).all():
            raise UsageError(f"{what} has values that are not finite")
        values = np.round(np.clip(floats, 0.0, 1.0) * 255.0).astype(np.uint8)
    else:
        raise UsageError(f"{what} must be uint8, uint16 or floats in [0, 1], got {array.dtype}")
    channels = values.shape[2]
    rgba = np.empty(values.shape[:2] + (4,), dtype=np.uint8)
    if channels <= 2:
        rgba[..., :3] = values[..., :1]
    else:
        rgba[..., :3] = values[..., :3]
    rgba[..., 3] = values[..., -1] if channels in (2, 4) else 255
    return rgba


def load_image(path) -> np.ndarray:
    """The picture in the file at ``path`` (PNG, JPEG, TIFF, ... as Pillow reads them, else as
    imageio does) as (h, w, 4) uint8 straight RGBA, upright as its EXIF orientation says, CMYK
    and other colour spaces converted to RGB; a one-line UsageError naming the file where it is
    missing or is no image that can be read."""
    import imageio.v3 as iio

    name = os.fspath(path)
    if not os.path.exists(name):
        raise UsageError(f"texture {name}: no such file")
    if os.path.isdir(name):
        raise UsageError(f"texture {name}: is a folder, not an image")
    try:
        image = read_picture(name)
        if image is None:
            with warnings.catch_warnings():  # imageio warns of its deprecated plugins as it tries them
                warnings.simplefilter("ignore")
                image = iio.imread(name)
    except PictureError as error:
        raise UsageError(f"texture {name}: {error}") from None
    except Exception as error:  # the readers raise many kinds for a file they cannot read
        text = " ".join(str(error).split())
        detail = "no image reader knows its format" if "Could not find a backend" in text else \
            (text[:120] or type(error).__name__)
        raise UsageError(f"texture {name}: cannot read it as an image ({detail})") from None
    if np.ndim(image) == 4:
        raise UsageError(f"texture {name}: holds {len(image)} frames; give a single image")
    return as_rgba8(image, f"texture {name}")


def premultiply(image) -> np.ndarray:
    """(h, w, 4) uint8 straight alpha -> colour multiplied by alpha, rounded (what the GPU
    filters: averaging premultiplied texels keeps transparent texels' colour from bleeding)."""
    rgba = as_rgba8(image)
    alpha = rgba[..., 3:4].astype(np.uint32)
    out = rgba.copy()
    out[..., :3] = ((rgba[..., :3].astype(np.uint32) * alpha + 127) // 255).astype(np.uint8)
    return out


def _points(points) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or not len(points):
        raise UsageError(f"positions must be a non-empty (n, 2) array, got shape {points.shape}")
    if not np.isfinite(points).all():
        raise UsageError("positions must be finite")
    return points


def fit_uv(points) -> np.ndarray:
    """UVs that map the bounding box of ``points`` (n, 2) onto the whole image (each axis on
    its own: a box of another aspect than the image's stretches the picture)."""
    points = _points(points)
    low, high = column_bounds(points)
    extent = high - low
    if not (extent > 0).all():
        raise UsageError("the positions span no area (zero width or height): no image rectangle to fit")
    return (points - low) / extent


def pixel_uv(points, image_size) -> np.ndarray:
    """UVs of positions in pixels of an image of ``image_size = (width, height)``, y up (x = 0
    its left edge, y = 0 its bottom edge, y = height its top): (x / width, y / height)."""
    points = _points(points)
    width, height = image_size
    return points / np.array([float(width), float(height)])


def uv_for(points, image, how: str) -> np.ndarray:
    """UVs of ``points`` on ``image`` (h, w, ...) by ``how``, one of :data:`UV_FITS`."""
    if how == "fit":
        return fit_uv(points)
    if how == "pixels":
        height, width = np.shape(image)[:2]
        return pixel_uv(points, (width, height))
    raise UsageError(f"UV fit {how!r} is not one of {', '.join(UV_FITS)}")


def _uv(uv, what: str, n: int | None = None) -> np.ndarray:
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2 or (n is not None and len(uv) != n):
        wanted = f"({n}, 2)" if n is not None else "(n, 2)"
        raise UsageError(f"{what} must be a {wanted} array (one (u, v) per vertex), got shape {uv.shape}")
    if not np.isfinite(uv).all():
        raise UsageError(f"{what}: texture coordinate of vertex {int(np.argmax(~np.isfinite(uv).all(1)))} "
                         "is not finite")
    return np.ascontiguousarray(uv)


class Texturing:
    """The images of a textured morph and their per-vertex UVs (see the module's convention).

    image, uv: the source picture and each vertex's (u, v) on it (n, 2), carried along the
    morph. target_image, target_uv: a second picture and each vertex's (u, v) on it, for a
    two-image morph: frame t shows ``(1 - w) * source + w * target`` (premultiplied colours),
    ``w = dissolve(t)``. dissolve: an ease of :mod:`gpumorph.easing` (a name, ``cubic:...``, a
    callable; default linear). tint in [0, 1]: how much of the rotation-angle colour (the
    renderer's colormap) is mixed into the picture (0: none). anisotropy: the most texels of
    anisotropic filtering along a stretched footprint, clamped to the context's maximum (1:
    trilinear mipmapping only; Mesa llvmpipe's anisotropic filter also softens unstretched
    footprints a little, hardware ones do not).
    """

    def __init__(self, image, uv, *, target_image=None, target_uv=None, tint: float = 0.0,
                 dissolve="linear", anisotropy: float = DEFAULT_ANISOTROPY):
        self.image = as_rgba8(image, "the texture")
        self.uv = _uv(uv, "uv")
        if (target_image is None) != (target_uv is None):
            raise UsageError("a target image needs its target_uv, and target_uv its target image")
        self.target_image = None if target_image is None else as_rgba8(target_image, "the target texture")
        self.target_uv = None if target_uv is None else _uv(target_uv, "target_uv", len(self.uv))
        try:
            tint = float(tint)
        except (TypeError, ValueError):
            raise UsageError(f"tint {tint!r} must be a number in [0, 1]") from None
        if not 0.0 <= tint <= 1.0:
            raise UsageError(f"tint {tint:g} must be in [0, 1]")
        self.tint = tint
        try:
            anisotropy = float(anisotropy)
        except (TypeError, ValueError):
            raise UsageError(f"anisotropy {anisotropy!r} must be a number >= 1") from None
        if not anisotropy >= 1.0 or not np.isfinite(anisotropy):
            raise UsageError(f"anisotropy {anisotropy:g} must be a finite number >= 1 (1: off)")
        self.anisotropy = anisotropy
        self.dissolve = dissolve if isinstance(dissolve, Ease) else Ease(dissolve)

    @property
    def n_vertices(self) -> int:
        return len(self.uv)

    @property
    def two_images(self) -> bool:
        return self.target_image is not None

    def weight(self, t: float) -> float:
        """The target image's share w of frame t: 0 with one image, else dissolve(t) for t in
        [0, 1] (clamped there), itself clamped to [0, 1]."""
        if not self.two_images:
            return 0.0
        return float(np.clip(self.dissolve(float(np.clip(t, 0.0, 1.0))), 0.0, 1.0))

    def __repr__(self) -> str:
        target = "" if not self.two_images else f", target {self.target_image.shape[1]}x{self.target_image.shape[0]}"
        return (f"Texturing({self.image.shape[1]}x{self.image.shape[0]}{target}, {self.n_vertices} vertices, "
                f"tint={self.tint:g}, dissolve={self.dissolve.spec!r})")
