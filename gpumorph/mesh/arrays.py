"""The caller's arrays in checked form: points (n, 2) float64 and triangles (m, 3) integer,
and the range of coordinates that every step works with."""
from __future__ import annotations

import numpy as np

from gpumorph.errors import MeshError

# Areas (a size squared) leave float64's normal numbers for meshes about 1e154 or 1e-154
# across (overflow to inf, underflow to 0, and the morph and its report fail); these bounds
# leave fifty decades for the products of lengths and areas that follow.
MAX_COORDINATE = 1e100
"""The largest coordinate magnitude of a mesh or an outline."""
MIN_EXTENT = 1e-100
"""The smallest size of a mesh or an outline, the larger side of its bounding box (points all
in one place have no size and pass: a target may collapse)."""
SCALE_RULE = (f"gpumorph works with coordinates between {-MAX_COORDINATE:g} and {MAX_COORDINATE:g}, "
              f"on shapes at least {MIN_EXTENT:g} across")
"""The range in words, for messages."""


def column_bounds(*arrays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the least and greatest entry of each column over the rows of all `arrays`
    (2-D, the same columns, at least one row in all), one contiguous pass a column. numpy's
    X.min(axis=0) on (n, 2) points walks them with a stride, 20-40 times slower (29 ms against
    under 1 ms at 500k points)."""
    arrays = [np.asarray(X) for X in arrays]
    columns = [[np.ascontiguousarray(X[:, c]) for X in arrays if len(X)] for c in range(arrays[0].shape[1])]
    return (np.array([min(x.min() for x in col) for col in columns]),
            np.array([max(x.max() for x in col) for col in columns]))


def as_points(X, which: str) -> np.ndarray:
    """``X`` as a new (n, 2) float64 C-contiguous array; ``which`` names it in errors."""
    try:
        X = np.asarray(X)
    except (ValueError, TypeError) as error:
        raise MeshError(f"{which} must be an (n, 2) array of numbers ({error})") from None
    if X.dtype.kind not in "iuf":
        raise MeshError(f"{which} must hold real numbers, got dtype {X.dtype}")
    if X.ndim != 2 or X.shape[1] != 2:
        raise MeshError(f"{which} must have shape (n, 2), got {X.shape}")
    # Always a copy: the pair must not change when the caller's array does.
    return np.array(X, dtype=np.float64, order="C")


def as_triangles(F) -> np.ndarray:
    """``F`` as an (m, 3) array of the caller's integer dtype (not copied, not range-checked)."""
    try:
        F = np.asarray(F)
    except (ValueError, TypeError) as error:
        raise MeshError(f"triangles must be an (m, 3) integer array ({error})") from None
    if F.size == 0:
        raise MeshError("the mesh has no triangles")
    if F.dtype.kind not in "iu":
        raise MeshError(f"triangles must have an integer dtype, got {F.dtype}")
    if F.ndim != 2 or F.shape[1] != 3:
        raise MeshError(f"triangles must have shape (m, 3), got {F.shape}")
    return F


def scale_problem(X: np.ndarray, what: str, item: str = "vertex") -> str | None:
    """None when the finite points X (n, 2) (n >= 1) are within MAX_COORDINATE and MIN_EXTENT,
    else what is out of range: "the source reaches the coordinate 3e+155 at vertex 17" (the
    largest magnitude) or "the source is only 1e-160 across (the larger side of its bounding
    box)"; ``what`` and ``item`` name the points and one of them. Points all equal pass: they
    have no size to overflow or underflow (a target may collapse; a source then has zero-area
    triangles, which validation names)."""
    lo, hi = column_bounds(X)
    if max(-float(lo.min()), float(hi.max())) > MAX_COORDINATE:
        v, c = divmod(int(np.argmax(np.abs(X))), 2)
        return f"{what} reaches the coordinate {float(X[v, c]):.3g} at {item} {v}"
    extent = float((hi - lo).max())
    if 0.0 < extent < MIN_EXTENT:
        return f"{what} is only {extent:.3g} across (the larger side of its bounding box)"
    return None
