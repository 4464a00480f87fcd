"""The per-call arguments of Morph and MorphChain (times, frame indices, batch sizes, root
triangles, vertex arrays), checked where they come in: a bad one is a TypeError or ValueError
that names it, before any kernel or solve sees it."""
from __future__ import annotations

import math
import numbers

import numpy as np
import warp as wp

from gpumorph.arguments import whole_number
from gpumorph.mesh import MeshPair

__all__ = ["checked_batch", "checked_indices", "checked_pair", "checked_root", "checked_time", "checked_times",
           "checked_vertices"]


def checked_time(t, name: str = "t") -> float:
    """``t`` as a float: a real, finite number (any value; outside [0, 1] a morph
    extrapolates). TypeError for a bool, a string or a non-number; ValueError for NaN or inf,
    which would give NaN vertices after a solve that "does not converge"."""
    if isinstance(t, (bool, np.bool_, str, bytes)) or not isinstance(t, (numbers.Real, np.ndarray)):
        raise TypeError(f"{name} must be a real number, got {t!r} ({type(t).__name__})")
    if isinstance(t, np.ndarray):
        if t.ndim != 0 or t.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be a real number, got an array of shape {t.shape} and dtype {t.dtype}")
        t = t[()]
    value = float(t)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value}")
    return value


def checked_times(times) -> np.ndarray:
    """``times`` (a number or a sequence of them; several dimensions are flattened) as (k,)
    float64, each finite; TypeError or ValueError naming the first bad one."""
    values = np.asarray(times)
    if values.dtype.kind not in "iuf":
        raise TypeError(f"times must be real numbers, got dtype {values.dtype}")
    values = values.astype(np.float64).ravel()
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"times[{k}] must be a finite number, got {values[k]}")
    return values


def checked_batch(batch) -> int | None:
    """None (the device's default) or a whole number of frames of at least 1."""
    return None if batch is None else whole_number(batch, "batch", 1)


def checked_indices(indices, count: int) -> list[int] | range:
    """The sorted frame indices ``indices`` (None: all of ``count``), each a whole number in
    0..count - 1 (a negative index does not count from the end)."""
    if indices is None:
        return range(count)
    indices = sorted(whole_number(k, "frame index") for k in indices)
    if indices and (indices[0] < 0 or indices[-1] >= count):
        bad = indices[0] if indices[0] < 0 else indices[-1]
        raise ValueError(f"frame index {bad} is out of range for {count} times (valid: 0 to {count - 1})")
    return indices


def checked_vertices(V, n: int, device: str):
    """Vertex positions for signed_areas: a wp.array (n,) vec2d on ``device``, or (n, 2) real
    numbers (converted to one); ValueError naming what came otherwise."""
    if isinstance(V, wp.array):
        if V.dtype != wp.vec2d or V.shape != (n,):
            raise ValueError(f"V must be a wp.array of shape ({n},) and dtype vec2d, got shape {V.shape} "
                             f"and dtype {wp.types.type_repr(V.dtype)}")
        if str(V.device) != device:
            raise ValueError(f"V is on device {V.device}, expected {device} (the morph's device)")
        return V
    X = np.asarray(V)
    if X.dtype.kind not in "iuf" or X.shape != (n, 2):
        raise ValueError(f"V must be (n, 2) real numbers with n = {n}, got shape {X.shape} and dtype {X.dtype}")
    return wp.array(np.ascontiguousarray(X, dtype=np.float64), dtype=wp.vec2d, device=device)


def checked_pair(pair) -> None:
    """TypeError unless ``pair`` is a MeshPair (the validated input of every morph)."""
    if not isinstance(pair, MeshPair):
        raise TypeError(f"pair must be a gpumorph.MeshPair, got {type(pair).__name__} "
                        "(MeshPair(source, target, triangles) makes one of arrays)")


def checked_root(root, n_triangles: int) -> int:
    """The BFS root triangle: a whole number in 0..n_triangles - 1."""
    root = whole_number(root, "root")
    if not 0 <= root < n_triangles:
        raise ValueError(f"root triangle {root} is out of range (0..{n_triangles - 1})")
    return root
