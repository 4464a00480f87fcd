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


@wp.kernel
def combine4(
    c: wp.vec4d,
    x0: wp.array(dtype=Any), x1: wp.array(dtype=Any), x2: wp.array(dtype=Any), x3: wp.array(dtype=Any),
    f: int, batch: int, out: wp.array(dtype=wp.vec2d),
):
    """out[row * batch + f] = c0 x0 + c1 x1 + c2 x2 + c3 x3: an initial guess interpolated from
    key frames (float32) or extrapolated from earlier frames (float64), in float64."""
    i = wp.tid()
    out[i * batch + f] = c[0] * wp.vec2d(x0[i]) + c[1] * wp.vec2d(x1[i]) + c[2] * wp.vec2d(x2[i]) + c[3] * wp.vec2d(x3[i])


@wp.kernel
def extract_key(
    x: wp.array(dtype=wp.vec2d), f: int, batch: int, labels: wp.array(dtype=wp.int32),
    shifts: wp.array(dtype=wp.vec2d), out: wp.array(dtype=wp.vec2f),
):
    """extract_frame into float32: a key frame, kept only as a starting guess."""
    row = wp.tid()
    out[row] = wp.vec2f(x[row * batch + f] + shifts[labels[row]])



# combine4's overloads in use: float32 key frames, float64 earlier frames (declared, so that
# the module compiles both ahead of time)
for _v in (wp.vec2f, wp.vec2d):
    wp.overload(combine4, {name: wp.array(dtype=_v) for name in ("x0", "x1", "x2", "x3")})
