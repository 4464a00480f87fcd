"""Frames of a morph in sequence order: the solved vertex sets, their bounding boxes, and the
cache that carries frames from an export's view-fitting pass to its render pass.

Everything here works on a Morph and on morph-like objects (``vertices(t)``, ``device``, and
optionally ``vertices_device(t)``, ``frame_sequence(times, indices)`` and ``info``): a frame
comes as ``(k, V, info)``, with V numpy on the host or a ``wp.array`` of vec2d on a CUDA device
(see :func:`renders_on_device`), and info the solve's ``morph.info`` (None where the morph has
none).
"""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph.errors import UsageError
from gpumorph.mesh.arrays import column_bounds

__all__ = [
    "FRAME_CACHE_BYTES",
    "copy_frame",
    "frame_bounds",
    "frame_cache_bytes",
    "frame_sequence",
    "frame_vertices",
    "renders_on_device",
    "solve_info",
    "solved_frames",
    "union_bounds",
    "vertex_bounds",
]

# Frames of all N vertex sets are kept between the bounds pass and the render pass up to this
# many bytes; beyond it they are computed a second time.
FRAME_CACHE_BYTES = 256 * 2**20


def renders_on_device(morph) -> bool:
    """True where frames go from the morph's CUDA arrays to OpenGL without a host copy."""
    return str(getattr(morph, "device", "cpu")).startswith("cuda") and hasattr(morph, "vertices_device")


def solve_info(morph) -> dict | None:
    """A copy of ``morph.info`` (the last solve: iterations, residual, tolerance, converged),
    or None for a morph-like object without one. Read it right after a frame is solved: the
    next solve replaces it."""
    info = getattr(morph, "info", None)
    return dict(info) if info is not None else None


def frame_vertices(morph, t: float, on_device: bool):
    """V(t), solved alone: a wp.array on the device, or (n, 2) numpy."""
    return morph.vertices_device(t) if on_device else morph.vertices(t)


def frame_sequence(morph, times, indices, on_device: bool):
    """Yield (k, V) for the frame indices `indices` (ascending) of the sequence `times`.

    A Morph solves aligned blocks of frames together (Morph.frame_sequence), so a frame's bits
    do not depend on which other frames a run renders; other morph-like objects are asked frame
    by frame. V is valid until the next item, and ``morph.info`` describes its solve until then.
    """
    if hasattr(morph, "frame_sequence"):
        for k, V in morph.frame_sequence(times, indices):
            yield k, (V if on_device else V.numpy())
        return
    for k in indices:
        yield k, frame_vertices(morph, float(times[k]), on_device)


def copy_frame(V, on_device: bool):
    """A copy of a frame's vertices that outlives the solver's reused buffers."""
    if on_device:
        return wp.clone(V)
    return np.array(V, copy=True)


def solved_frames(morph, frames, *, times=None, cache=None, on_device: bool = False):
    """Yield (k, V, info) for each (k, t) of ``frames`` (ascending k), in order.

    V is the frame's vertices, or the exception its solve raised (that frame fails; the later
    ones are solved anew); info is :func:`solve_info` of its solve. ``cache``: {k: (V, info)}
    of frames solved already (from :func:`frame_bounds`), used and dropped first-hand.
    ``times``: the whole sequence's t values, so that the frames are solved in the Morph's
    aligned blocks (without it, frame by frame). A UsageError is not a frame's failure: it
    propagates.
    """
    cache = {} if cache is None else cache
    frames = [(int(k), float(t)) for k, t in frames]
    if times is None:
        for k, t in frames:
            if k in cache:
                yield (k, *cache.pop(k))
                continue
            try:
                V = frame_vertices(morph, t, on_device)
            except UsageError:
                raise
            except Exception as error:
                yield k, error, None
                continue
            yield k, V, solve_info(morph)
        return
    needed = sorted(k for k, _ in frames if k not in cache)
    sequence = frame_sequence(morph, times, needed, on_device)
    for k, _ in frames:
        if k in cache:
            yield (k, *cache.pop(k))
            continue
        try:
            got, V = next(sequence)
        except UsageError:
            raise
        except Exception as error:  # a failed solve fails this frame; later ones start anew
            sequence = frame_sequence(morph, times, [j for j in needed if j > k], on_device)
            yield k, error, None
            continue
        if got != k:
            raise RuntimeError(f"frame order: expected {k}, solved {got}")
        yield k, V, solve_info(morph)


def vertex_bounds(V) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) of one frame's vertices: V (n, 2) numpy, or ``wp.array(dtype=wp.vec2d)``
    (n,) (bounded on its Warp device, 32 bytes read back); (inf, -inf, inf, -inf) when n = 0."""
    if isinstance(V, wp.array):
        from gpumorph.kernels import interop

        bounds = wp.array([np.inf, -np.inf, np.inf, -np.inf], dtype=wp.float64, device=V.device)
        if V.shape[0]:
            wp.launch(interop.vec2d_bounds, dim=V.shape[0], inputs=[V], outputs=[bounds], device=V.device)
        return tuple(float(v) for v in bounds.numpy())
    V = np.asarray(V)
    if len(V) == 0:
        return (np.inf, -np.inf, np.inf, -np.inf)
    lo, hi = column_bounds(V)
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def union_bounds(boxes) -> tuple[float, float, float, float]:
    """The smallest (x0, x1, y0, y1) holding every box; (inf, -inf, inf, -inf) for none."""
    box = [np.inf, -np.inf, np.inf, -np.inf]
    for x0, x1, y0, y1 in boxes:
        box = [min(box[0], x0), max(box[1], x1), min(box[2], y0), max(box[3], y1)]
    return tuple(box)


def frame_cache_bytes(morph) -> int:
    """How many bytes of solved frames an export may keep from its view-fitting pass: 256 MiB
    of host memory, or on a GPU a quarter of its free memory (at most 16 GiB), where a frame
    of a million triangles takes 8 MB and solving it again costs more than keeping it."""
    if renders_on_device(morph):
        free = int(getattr(wp.get_device(morph.device), "free_memory", 0) or 0)
        return max(FRAME_CACHE_BYTES, min(free // 4, 16 * 2**30))
    return FRAME_CACHE_BYTES


def frame_bounds(morph, times, keep=(), keep_bytes: int | None = None, indices=None):
    """(box, cache): the union of the boxes of the frames ``indices`` (default: all) of the
    sequence ``times``, and {k: (V, info)} for the frame indices in ``keep``, to render without
    a new solve (see :func:`solved_frames`): the earliest of them, as many as fit in
    ``keep_bytes`` (default :func:`frame_cache_bytes`; exports render in frame order, so those
    are needed first)."""
    on_device = renders_on_device(morph)
    keep = set(keep)
    budget = frame_cache_bytes(morph) if keep_bytes is None else keep_bytes
    indices = range(len(times)) if indices is None else sorted(indices)
    cache, boxes, used = {}, [], 0
    for k, V in frame_sequence(morph, times, indices, on_device):
        boxes.append(vertex_bounds(V))
        size = len(V) * 16
        if k in keep and used + size <= budget:
            cache[k] = (copy_frame(V, on_device), solve_info(morph))
            used += size
    return union_bounds(boxes), cache
