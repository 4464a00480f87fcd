"""Framing: the checked size, view and colour values, fitting a view to a mesh, and the test for
triangles that may be drawn as back faces at a given view and size.

The command line's text forms of these values are parsed in gpumorph.cli.values.
"""
from __future__ import annotations

import math

import numpy as np

from gpumorph.errors import UsageError
from gpumorph.morph.sequence import vertex_bounds

__all__ = [
    "SNAP_PIXELS",
    "VIEW_ASPECT_TOLERANCE",
    "as_color",
    "as_size",
    "as_triangles_and_angles",
    "as_view",
    "as_wireframe_color",
    "back_face_margin",
    "check_view",
    "fit_view",
    "may_have_back_faces",
    "vertex_bounds",
    "check_drawable",
    "DRAWABLE_EXTENT",
]

# How far, relative, an explicit view's aspect ratio may be from the image's: whole-pixel sizes
# rarely match a view's aspect exactly (2001x1000 for a 2:1 view).
VIEW_ASPECT_TOLERANCE = 1e-3


def as_size(size) -> tuple[int, int]:
    """A (width, height) pair of whole numbers, each at least 1 -> (width, height)."""
    if isinstance(size, str) or not hasattr(size, "__len__") or len(size) != 2:
        raise UsageError(f"size {size!r} must be (width, height)")
    width, height = size
    # int() would take True as 1 and cut 10.5 to 10: neither is a size anyone meant.
    if any(isinstance(part, (bool, np.bool_)) or (isinstance(part, float) and not part.is_integer())
           for part in (width, height)):
        raise UsageError(f"size {size!r} must be two whole numbers")
    try:
        width, height = int(width), int(height)
    except (TypeError, ValueError, OverflowError):
        raise UsageError(f"size {size!r} must be two whole numbers") from None
    if width < 1 or height < 1:
        raise UsageError(f"size {width}x{height} must be at least 1x1 pixels")
    return width, height


def as_view(view) -> tuple[float, float, float, float]:
    """A world rectangle (x0, x1, y0, y1) of finite numbers with x0 < x1 and y0 < y1."""
    try:
        values = tuple(float(part) for part in view)
    except (TypeError, ValueError):
        raise UsageError(f"view {view!r} must be four numbers x0,x1,y0,y1") from None
    if len(values) != 4:
        raise UsageError(f"view {view!r} must be four numbers x0,x1,y0,y1 (got {len(values)})")
    x0, x1, y0, y1 = values
    if not all(math.isfinite(value) for value in values):
        raise UsageError(f"view {view!r} must be finite numbers")
    if not (x0 < x1 and y0 < y1):
        raise UsageError(f"view {view!r} needs x0 < x1 and y0 < y1 (a mirrored view is not supported)")
    return values


def as_color(color):
    """An (r, g, b) sequence of numbers in [0, 1] -> a tuple of floats; None stays None (transparent)."""
    if color is None:
        return None
    try:
        values = tuple(float(v) for v in color)
    except (TypeError, ValueError):
        raise UsageError(f"colour {color!r} must be three numbers in [0, 1]") from None
    if len(values) != 3 or not all(0.0 <= v <= 1.0 for v in values):
        raise UsageError(f"colour {color!r} must be three numbers in [0, 1]")
    return values


# The widest and narrowest views float32 vertex buffers draw without underflow or overflow:
# vertices go to the GPU relative to the view's centre, so offsets do not matter, only scale.
DRAWABLE_EXTENT = (1e-30, 1e30)


def as_triangles_and_angles(triangles, angles) -> tuple[np.ndarray, np.ndarray]:
    """A renderer's triangles ((m, 3) int64, indices below 2**32 - 1) and their angles ((m,)
    finite float64), checked (UsageError)."""
    triangles = np.asarray(triangles)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or not np.issubdtype(triangles.dtype, np.integer):
        raise UsageError(f"triangles must be an (m, 3) integer array, got {triangles.dtype} {triangles.shape}")
    if len(triangles) and (triangles.min() < 0 or triangles.max() >= 2**32 - 1):
        raise UsageError("triangle vertex indices must be in [0, 2**32 - 1)")
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape != (len(triangles),):
        raise UsageError(f"angles must have shape ({len(triangles)},) (one per triangle), got {angles.shape}")
    if not np.all(np.isfinite(angles)):
        raise UsageError(f"angle of triangle {int(np.flatnonzero(~np.isfinite(angles))[0])} is not finite")
    return triangles.astype(np.int64), angles


def as_wireframe_color(color) -> tuple[float, float, float, float]:
    """(r, g, b[, alpha]) in [0, 1] -> (r, g, b, alpha) (alpha 1 where left out); else UsageError."""
    rgba = tuple(float(v) for v in color)
    if len(rgba) == 3:
        rgba = (*rgba, 1.0)
    if len(rgba) != 4 or not all(0.0 <= v <= 1.0 for v in rgba):
        raise UsageError(f"wireframe colour {color!r} must be (r, g, b[, alpha]) in [0, 1]")
    return rgba


def check_drawable(view) -> tuple[float, float, float, float]:
    """A view whose width and height float32 rendering can draw (UsageError otherwise)."""
    x0, x1, y0, y1 = view
    low, high = DRAWABLE_EXTENT
    for extent in (x1 - x0, y1 - y0):
        if not low <= extent <= high:
            raise UsageError(f"the view is {extent:.3g} world units across: float32 rendering draws views "
                             f"{low:g} to {high:g} across; scale the pair's coordinates into that range")
    return view


def fit_view(bounds, size, margin: float = 0.05) -> tuple[float, float, float, float]:
    """World rectangle holding ``bounds = (x0, x1, y0, y1)`` with the image's aspect ratio.

    The bounds grow by ``margin`` times their larger extent on every side, then the shorter
    side grows symmetrically until width / height equals the image's.
    """
    width, height = as_size(size)
    x0, x1, y0, y1 = (float(v) for v in bounds)
    if not all(math.isfinite(v) for v in (x0, x1, y0, y1)) or x1 < x0 or y1 < y0:
        raise UsageError(f"bounds {bounds!r} must be finite with x0 <= x1 and y0 <= y1")
    extent = max(x1 - x0, y1 - y0)
    if extent <= 0.0:  # a single point: a unit window around it
        extent = 1.0
    pad = margin * extent
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    aspect = width / height
    view_width, view_height = max(x1 - x0, 1e-300), max(y1 - y0, 1e-300)
    if view_width / view_height < aspect:
        grow = (view_height * aspect - view_width) / 2.0
        x0, x1 = x0 - grow, x1 + grow
    else:
        grow = (view_width / aspect - view_height) / 2.0
        y0, y1 = y0 - grow, y1 + grow
    return check_drawable((x0, x1, y0, y1))


def check_view(view, size) -> tuple[float, float, float, float]:
    """An explicit view must have the image's aspect ratio (within 1e-3 relative): it maps exactly."""
    x0, x1, y0, y1 = as_view(view)
    width, height = as_size(size)
    view_aspect = (x1 - x0) / (y1 - y0)
    image_aspect = width / height
    if abs(view_aspect - image_aspect) > VIEW_ASPECT_TOLERANCE * image_aspect:
        raise UsageError(
            f"view {x0:g},{x1:g},{y0:g},{y1:g} has aspect {view_aspect:.4g} (width/height) but the "
            f"image {width}x{height} has {image_aspect:.4g}; give a view of the image's aspect, "
            "or none to fit the mesh"
        )
    return check_drawable((x0, x1, y0, y1))


# How far the rasterizer may move a vertex, in pixels: snapping to its subpixel grid (1/256
# pixel or finer) and float32 rounding together stay within this.
SNAP_PIXELS = 1.0 / 256.0


def back_face_margin(view, size) -> tuple[float, float]:
    """(linear, constant): a triangle with edges e1, e2 from its first corner (world units)
    and e1 x e2 > linear (|e1| + |e2|) + constant cannot be drawn as a back face, whatever
    the rasterizer's rounding (each corner moved by at most SNAP_PIXELS changes the cross
    product by less than 2 d (|e1| + |e2|) + 4 d^2, d the move in world units)."""
    d = SNAP_PIXELS * (view[1] - view[0]) / size[0]
    return 2.0 * d, 4.0 * d * d


def may_have_back_faces(V_wp, triangles_wp, view, size, flag) -> bool:
    """Whether some triangle may be drawn as a back face (flipped, or too thin to tell), by
    kernels/interop.py's flag_maybe_back_facing on V_wp's Warp device: V_wp vec2d (n,),
    triangles_wp vec3i (m,), flag an int32 (1,) scratch array there; one 4-byte read back."""
    import warp as wp

    from gpumorph.kernels import interop

    linear, constant = back_face_margin(view, size)
    flag.zero_()
    wp.launch(interop.flag_maybe_back_facing, dim=len(triangles_wp),
              inputs=[V_wp, triangles_wp, wp.float64(linear), wp.float64(constant)], outputs=[flag],
              device=V_wp.device)
    return bool(flag.numpy()[0])
