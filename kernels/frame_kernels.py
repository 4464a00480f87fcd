"""Warp kernels of the frames around a solve: each mesh component's translation (ordered,
deterministic sums over pieces of its vertices, no floating-point atomics), one frame taken
out of an interleaved batch and placed in the pair's coordinates, and the initial guesses
combined from key frames or earlier frames.

Batches are interleaved as in solver_kernels.py: entry ``row * batch + f`` is vertex ``row`` of
frame ``f``.
"""
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def piece_sums(
    x: wp.array(dtype=wp.vec2d), order: wp.array(dtype=wp.int32), piece_offsets: wp.array(dtype=wp.int32),
    batch: int, out: wp.array(dtype=wp.vec2d),
):
    """out[p * batch + f] = sum of x[order[j] * batch + f] over piece p of the vertices sorted
    by component (pieces never straddle two components): the first, ordered half of
    component sums without atomics."""
    tid = wp.tid()
    p = tid / batch
    f = tid - p * batch
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    for j in range(piece_offsets[p], piece_offsets[p + 1]):
        acc += x[order[j] * batch + f]
    out[tid] = acc


@wp.kernel
def component_totals(
    pieces: wp.array(dtype=wp.vec2d), component_pieces: wp.array(dtype=wp.int32), n_components: int,
    batch: int, sums: wp.array(dtype=wp.vec2d),
):
    """sums[f * n_components + c] = the ordered sum of component c's piece sums for frame f."""
    tid = wp.tid()
    c = tid / batch
    f = tid - c * batch
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    for p in range(component_pieces[c], component_pieces[c + 1]):
        acc += pieces[p * batch + f]
    sums[f * n_components + c] = acc


@wp.kernel
def extract_frame(
    x: wp.array(dtype=wp.vec2d), f: int, batch: int, labels: wp.array(dtype=wp.int32),
    shifts: wp.array(dtype=wp.vec2d), out: wp.array(dtype=wp.vec2d),
):
    """out[row] = x[row * batch + f] + shifts[labels[row]]: one frame of a batch, translated."""
    row = wp.tid()
    out[row] = x[row * batch + f] + shifts[labels[row]]


@wp.kernel
def place_frame(
    x: wp.array(dtype=wp.vec2d), f: int, batch: int, labels: wp.array(dtype=wp.int32),
    scale: wp.float64, shifts: wp.array(dtype=wp.vec2d), out: wp.array(dtype=wp.vec2d),
):
    """out[row] = scale * x[row * batch + f] + shifts[labels[row]]: one frame of a batch of
    unit-scale solutions, in the pair's own coordinates."""
    row = wp.tid()
    out[row] = scale * x[row * batch + f] + shifts[labels[row]]


# the coefficients of a guess combined from up to MAX_KEYS key frames or earlier solutions
MAX_KEYS = 8
vec8d = wp.types.vector(length=MAX_KEYS, dtype=wp.float64)


@wp.kernel
def combine_rows(
    rows: wp.array2d(dtype=Any), first: int, count: int, c: vec8d, f: int, batch: int,
    out: wp.array(dtype=wp.vec2d),
):
    """out[row * batch + f] = sum over q < count of c[q] rows[first + q, row], in that order and
    in float64: an initial guess interpolated from key frames (float32) or extrapolated from
    earlier solutions (float64)."""
    i = wp.tid()
    s = wp.vec2d()
    for q in range(count):
        s += c[q] * wp.vec2d(rows[first + q, i])
    out[i * batch + f] = s


# combine_rows's overloads in use: float32 key frames, float64 earlier solutions (declared, so
# that the module compiles both ahead of time)
for _v in (wp.vec2f, wp.vec2d):
    wp.overload(combine_rows, {"rows": wp.array2d(dtype=_v)})


@wp.kernel
def count_up(values: wp.array(dtype=wp.int32)):
    """values[i] = i (the payload of an index sort)."""
    i = wp.tid()
    values[i] = i


@wp.kernel
def extract_key(
    x: wp.array(dtype=wp.vec2d), f: int, batch: int, labels: wp.array(dtype=wp.int32),
    shifts: wp.array(dtype=wp.vec2d), out: wp.array(dtype=wp.vec2f),
):
    """extract_frame into float32: a key frame, kept only as a starting guess."""
    row = wp.tid()
    out[row] = wp.vec2f(x[row * batch + f] + shifts[labels[row]])
