"""Warp kernels of the iterative solvers: CSR products with one scalar matrix and vec2
unknowns (x and y share the normal matrix, so one pass over the matrix serves both), the
vector updates of preconditioned CG, and the deterministic reductions (the translation of
frames and their initial guesses are in frame_kernels.py).

Batches: `batch` frames are solved together, stored interleaved (entry `row * batch + f` is
vertex `row` of frame `f`), so one pass over a matrix row serves every frame of the batch and
neighbouring threads read neighbouring memory. batch = 1 is the single-frame case.

The CSR and smoothing kernels are generic (`Any`): float64 for CG itself, float32 for the
multigrid V-cycle, which moves half the bytes. Reductions are deterministic (no
floating-point atomics): the same inputs give the same bits on every run.
"""
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})

DOT_BLOCK = wp.constant(256)


@wp.func
def row_product(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    row: int,
    f: int,
    batch: int,
    zero: Any,
):
    """(M x)[row] for frame f of an interleaved batch."""
    acc = zero
    for k in range(offsets[row], offsets[row + 1]):
        acc += values[k] * x[columns[k] * batch + f]
    return acc


@wp.kernel
def csr_matvec(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    y: wp.array(dtype=Any),
    batch: int,
):
    """y = M x."""
    tid = wp.tid()
    row = tid / batch
    y[tid] = row_product(offsets, columns, values, x, row, tid - row * batch, batch, type(y[tid])())


@wp.kernel
def residual(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    b: wp.array(dtype=Any),
    r: wp.array(dtype=Any),
    batch: int,
):
    """r = b - M x."""
    tid = wp.tid()
    row = tid / batch
    r[tid] = b[tid] - row_product(offsets, columns, values, x, row, tid - row * batch, batch, type(r[tid])())


@wp.kernel
def csr_matvec_add(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    y: wp.array(dtype=Any),
    batch: int,
):
    """y += M x (the prolongation step of a V-cycle)."""
    tid = wp.tid()
    row = tid / batch
    y[tid] = y[tid] + row_product(offsets, columns, values, x, row, tid - row * batch, batch, type(y[tid])())


@wp.kernel
def jacobi_sweep(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    omega_inv_diag: wp.array(dtype=Any),
    x_in: wp.array(dtype=Any),
    b: wp.array(dtype=Any),
    x_out: wp.array(dtype=Any),
    batch: int,
):
    """x_out = x_in + omega D^-1 (b - A x_in)."""
    tid = wp.tid()
    row = tid / batch
    acc = row_product(offsets, columns, values, x_in, row, tid - row * batch, batch, type(x_out[tid])())
    x_out[tid] = x_in[tid] + omega_inv_diag[row] * (b[tid] - acc)


@wp.kernel
def presmooth_residual(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    omega_inv_diag: wp.array(dtype=Any),
    b: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    r: wp.array(dtype=Any),
    batch: int,
):
    """A V-cycle level's first damped Jacobi sweep from zero and its residual in one pass:
    x = omega D^-1 b and r = b - A x, with A x summed from b directly (the same float
    operations as scale_rows then residual, one launch and one vector pass fewer)."""
    tid = wp.tid()
    row = tid / batch
    f = tid - row * batch
    acc = type(r[tid])()
    for k in range(offsets[row], offsets[row + 1]):
        j = columns[k]
        acc += values[k] * (omega_inv_diag[j] * b[j * batch + f])
    x[tid] = omega_inv_diag[row] * b[tid]
    r[tid] = b[tid] - acc


# Modes of wide_rows, the block-per-row form of the CSR kernels above for matrices whose rows
# are long (the coarse levels of multigrid on anisotropic meshes: hundreds of entries a row,
# where one thread per row would walk them one after another).
WIDE_MATVEC = wp.constant(0)  # out = M x
WIDE_ADD = wp.constant(1)  # out = out + M x
WIDE_RESIDUAL = wp.constant(2)  # out = b - M x
WIDE_JACOBI = wp.constant(3)  # out = x + w[row] (b - M x)
WIDE_PRESMOOTH = wp.constant(4)  # out = w[row] x, out2 = x - M (w x): presmooth_residual with b = x


@wp.kernel
def wide_rows(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    weights: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    b: wp.array(dtype=Any),
    out: wp.array(dtype=Any),
    out2: wp.array(dtype=Any),
    batch: int,
    mode: int,
):
    """csr_matvec, csr_matvec_add, residual, jacobi_sweep or presmooth_residual (`mode`, see
    WIDE_*) with one block of threads per (row, frame), launched tiled: the lanes stride over
    the row's entries, then a tile sum (a fixed order for a given block size and device, so
    still deterministic). Arguments a mode does not read may be any array of their type."""
    i, lane = wp.tid()
    row = i / batch
    f = i - row * batch
    acc = type(out[i])()
    k = offsets[row] + lane
    end = offsets[row + 1]
    while k < end:
        j = columns[k]
        xj = x[j * batch + f]
        if mode == WIDE_PRESMOOTH:
            xj = weights[j] * xj
        acc += values[k] * xj
        k += wp.block_dim()
    s0 = wp.tile_sum(wp.tile(acc[0]))
    s1 = wp.tile_sum(wp.tile(acc[1]))
    if lane == 0:
        total = type(acc)(s0[0], s1[0])
        if mode == WIDE_MATVEC:
            out[i] = total
        elif mode == WIDE_ADD:
            out[i] = out[i] + total
        elif mode == WIDE_RESIDUAL:
            out[i] = b[i] - total
        elif mode == WIDE_JACOBI:
            out[i] = x[i] + weights[row] * (b[i] - total)
        else:
            out[i] = weights[row] * x[i]
            out2[i] = x[i] - total


@wp.func
def to_vec2f(v: wp.vec2d):
    return wp.vec2f(wp.float32(v[0]), wp.float32(v[1]))


@wp.func
def to_vec2d(v: wp.vec2f):
    return wp.vec2d(wp.float64(v[0]), wp.float64(v[1]))


@wp.kernel
def presmooth_residual_from64(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=wp.float32),
    omega_inv_diag: wp.array(dtype=wp.float32),
    r64: wp.array(dtype=wp.vec2d),
    b: wp.array(dtype=wp.vec2f),
    x: wp.array(dtype=wp.vec2f),
    r: wp.array(dtype=wp.vec2f),
    batch: int,
):
    """The finest level of a float32 V-cycle: b = float32(r64) (kept for the last sweep), then
    presmooth_residual, in one pass (the same float operations as to_float32 then
    presmooth_residual)."""
    tid = wp.tid()
    row = tid / batch
    f = tid - row * batch
    acc = wp.vec2f()
    for k in range(offsets[row], offsets[row + 1]):
        j = columns[k]
        acc += values[k] * (omega_inv_diag[j] * to_vec2f(r64[j * batch + f]))
    bi = to_vec2f(r64[tid])
    b[tid] = bi
    x[tid] = omega_inv_diag[row] * bi
    r[tid] = bi - acc


@wp.kernel
def jacobi_sweep_to64(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=wp.float32),
    omega_inv_diag: wp.array(dtype=wp.float32),
    x_in: wp.array(dtype=wp.vec2f),
    b: wp.array(dtype=wp.vec2f),
    z: wp.array(dtype=wp.vec2d),
    batch: int,
):
    """The last sweep of a float32 V-cycle, written as float64 (jacobi_sweep then to_float64)."""
    tid = wp.tid()
    row = tid / batch
    acc = row_product(offsets, columns, values, x_in, row, tid - row * batch, batch, wp.vec2f())
    z[tid] = to_vec2d(x_in[tid] + omega_inv_diag[row] * (b[tid] - acc))


@wp.kernel
def scale_rows(scale: wp.array(dtype=Any), x: wp.array(dtype=Any), y: wp.array(dtype=Any), batch: int):
    """y = diag(scale) x: Jacobi preconditioning, a damped Jacobi sweep from zero, masking."""
    tid = wp.tid()
    y[tid] = scale[tid / batch] * x[tid]


@wp.kernel
def dense_matvec(matrix: wp.array(dtype=Any, ndim=2), x: wp.array(dtype=Any), y: wp.array(dtype=Any), batch: int):
    """y = M x for the small dense inverse of the coarsest multigrid level, with one block of
    threads per (row, frame), launched tiled: the lanes stride over the row (neighbouring lanes
    read neighbouring entries), then a tile sum, in a fixed order for a given block size and
    device. With one thread a row, each thread waited on the row's loads in turn: 29 us a call
    for 110 rows at one frame on an H200."""
    i, lane = wp.tid()
    row = i / batch
    f = i - row * batch
    acc = type(y[i])()
    k = lane
    while k < matrix.shape[1]:
        acc += matrix[row, k] * x[k * batch + f]
        k += wp.block_dim()
    s0 = wp.tile_sum(wp.tile(acc[0]))
    s1 = wp.tile_sum(wp.tile(acc[1]))
    if lane == 0:
        y[i] = type(acc)(s0[0], s1[0])


@wp.func
def cw_mul(a: wp.vec2d, b: wp.vec2d) -> wp.vec2d:
    return wp.vec2d(a[0] * b[0], a[1] * b[1])


@wp.func
def cw_div(a: wp.vec2d, b: wp.vec2d) -> wp.vec2d:
    # a zero denominator means that channel has converged exactly: take no step
    x = wp.float64(0.0)
    y = wp.float64(0.0)
    if b[0] != wp.float64(0.0):
        x = a[0] / b[0]
    if b[1] != wp.float64(0.0):
        y = a[1] / b[1]
    return wp.vec2d(x, y)


@wp.func
def product(a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=wp.vec2d), i: int, f: int, batch: int):
    """Term i of frame f's per-channel dot(a, b) (b interleaved like a)."""
    return cw_mul(a[i * batch + f], b[i * batch + f])


@wp.func
def product(a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=wp.float64), i: int, f: int, batch: int):
    """Term i of frame f's weighted sum of a (b: one weight per row, e.g. a component's 0/1 mask)."""
    return b[i] * a[i * batch + f]


@wp.kernel
def block_reduce(
    a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=Any), rows: int, batch: int,
    partial: wp.array(dtype=wp.vec2d, ndim=2),
):
    """CUDA, launched as (batch, blocks, DOT_BLOCK): partial[f, block] = this block's share of
    frame f's sum of product(a, b)."""
    f, block, lane = wp.tid()
    stride = partial.shape[1] * DOT_BLOCK
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    i = block * DOT_BLOCK + lane
    while i < rows:
        acc += product(a, b, i, f, batch)
        i += stride
    wp.tile_store(partial[f], wp.tile_sum(wp.tile(acc, preserve_type=True)), offset=block)


@wp.kernel
def chunk_reduce(
    a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=Any), rows: int, batch: int, chunk_rows: int,
    partial: wp.array(dtype=wp.vec2d, ndim=2),
):
    """Batches of several frames, launched as (chunks * batch): thread (c, f) sums frame f over
    rows [c * chunk_rows, (c + 1) * chunk_rows) in order into partial[f, c]. Neighbouring
    threads take neighbouring frames of the same row, so a warp reads contiguous memory; in
    block_reduce each lane follows one frame, its reads `batch` entries apart."""
    tid = wp.tid()
    c = tid / batch
    f = tid - c * batch
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    start = c * chunk_rows
    for i in range(start, wp.min(start + chunk_rows, rows)):
        acc += product(a, b, i, f, batch)
    partial[f, c] = acc


@wp.kernel
def sum_partials(partial: wp.array(dtype=wp.vec2d, ndim=2), out: wp.array(dtype=wp.vec2d)):
    """CUDA, launched as (batch, DOT_BLOCK): out[f] = sum of partial[f]."""
    f, lane = wp.tid()
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    i = lane
    while i < partial.shape[1]:
        acc += partial[f, i]
        i += DOT_BLOCK
    wp.tile_store(out, wp.tile_sum(wp.tile(acc, preserve_type=True)), offset=f)


@wp.kernel
def serial_reduce(a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=Any), rows: int, batch: int,
                  out: wp.array(dtype=wp.vec2d)):
    """CPU (Warp runs CPU kernels on one thread anyway), one thread per frame, in order."""
    f = wp.tid()
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    for i in range(rows):
        acc += product(a, b, i, f, batch)
    out[f] = acc


@wp.kernel
def cg_step_x_r(
    rz: wp.array(dtype=wp.vec2d),
    p_ap: wp.array(dtype=wp.vec2d),
    p: wp.array(dtype=wp.vec2d),
    ap: wp.array(dtype=wp.vec2d),
    x: wp.array(dtype=wp.vec2d),
    r: wp.array(dtype=wp.vec2d),
    batch: int,
):
    i = wp.tid()
    f = i - (i / batch) * batch
    alpha = cw_div(rz[f], p_ap[f])
    x[i] = x[i] + cw_mul(alpha, p[i])
    r[i] = r[i] - cw_mul(alpha, ap[i])


@wp.kernel
def cg_step_p(
    rz_new: wp.array(dtype=wp.vec2d),
    rz_old: wp.array(dtype=wp.vec2d),
    z: wp.array(dtype=wp.vec2d),
    p: wp.array(dtype=wp.vec2d),
    batch: int,
):
    i = wp.tid()
    f = i - (i / batch) * batch
    beta = cw_div(rz_new[f], rz_old[f])
    p[i] = z[i] + cw_mul(beta, p[i])


@wp.kernel
def to_float32(x: wp.array(dtype=wp.vec2d), y: wp.array(dtype=wp.vec2f)):
    i = wp.tid()
    y[i] = to_vec2f(x[i])


@wp.kernel
def to_float64(x: wp.array(dtype=wp.vec2f), y: wp.array(dtype=wp.vec2d)):
    i = wp.tid()
    y[i] = to_vec2d(x[i])


# The overloads in use: float64 for CG, float32 for the multigrid cycle. Declared, so that each
# compiles with its module (and ahead of time, e.g. for CUDA on a machine without a GPU).
for _scalar, _vector in ((wp.float64, wp.vec2d), (wp.float32, wp.vec2f)):
    _s, _v = wp.array(dtype=_scalar), wp.array(dtype=_vector)
    for _kernel, _names in (
        (csr_matvec, ("x", "y")), (residual, ("x", "b", "r")), (csr_matvec_add, ("x", "y")),
        (jacobi_sweep, ("x_in", "b", "x_out")), (scale_rows, ("x", "y")), (presmooth_residual, ("b", "x", "r")),
    ):
        _smoothers = (jacobi_sweep, presmooth_residual)
        _scalars = ("scale",) if _kernel is scale_rows else ("values",) + (("omega_inv_diag",) if _kernel in _smoothers else ())
        wp.overload(_kernel, {**{name: _s for name in _scalars}, **{name: _v for name in _names}})
    wp.overload(dense_matvec, {"matrix": wp.array(dtype=_scalar, ndim=2), "x": _v, "y": _v})
    wp.overload(wide_rows, {"values": _s, "weights": _s, "x": _v, "b": _v, "out": _v, "out2": _v})
for _b in (wp.array(dtype=wp.vec2d), wp.array(dtype=wp.float64)):
    wp.overload(block_reduce, {"b": _b})
    wp.overload(chunk_reduce, {"b": _b})
    wp.overload(serial_reduce, {"b": _b})
