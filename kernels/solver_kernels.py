"""Warp kernels of the iterative solvers: CSR products with one scalar matrix and vec2
unknowns (x and y share the normal matrix, so one pass over the matrix serves both), the
vector updates of preconditioned CG, and per-component translation.

The CSR and smoothing kernels are generic (`Any`): float64 for CG itself, float32 for the
multigrid V-cycle, which moves half the bytes.
"""
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def csr_matvec(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    y: wp.array(dtype=Any),
):
    row = wp.tid()
    acc = type(y[row])()
    for k in range(offsets[row], offsets[row + 1]):
        acc += values[k] * x[columns[k]]
    y[row] = acc


@wp.kernel
def residual(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    b: wp.array(dtype=Any),
    r: wp.array(dtype=Any),
):
    row = wp.tid()
    acc = type(r[row])()
    for k in range(offsets[row], offsets[row + 1]):
        acc += values[k] * x[columns[k]]
    r[row] = b[row] - acc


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


# Reductions are deterministic (no floating-point atomics): the same inputs give the same
# bits on every run, so frames rendered on different workers are identical.
DOT_BLOCK = wp.constant(256)


@wp.kernel
def block_dot(a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=wp.vec2d), n: int, partial: wp.array(dtype=wp.vec2d)):
    """CUDA, launched as (blocks, DOT_BLOCK): partial[block] = this block's share of dot(a, b)."""
    block, lane = wp.tid()
    stride = partial.shape[0] * DOT_BLOCK
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    i = block * DOT_BLOCK + lane
    while i < n:
        acc += cw_mul(a[i], b[i])
        i += stride
    wp.tile_store(partial, wp.tile_sum(wp.tile(acc, preserve_type=True)), offset=block)


@wp.kernel
def sum_partials(partial: wp.array(dtype=wp.vec2d), out: wp.array(dtype=wp.vec2d)):
    """CUDA, launched as (1, DOT_BLOCK): out[0] = sum of partial."""
    _, lane = wp.tid()
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    i = lane
    while i < partial.shape[0]:
        acc += partial[i]
        i += DOT_BLOCK
    wp.tile_store(out, wp.tile_sum(wp.tile(acc, preserve_type=True)), offset=0)


@wp.kernel
def serial_dot(a: wp.array(dtype=wp.vec2d), b: wp.array(dtype=wp.vec2d), n: int, out: wp.array(dtype=wp.vec2d)):
    """CPU (Warp runs CPU kernels on one thread anyway): out[0] = dot(a, b), in order."""
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    for i in range(n):
        acc += cw_mul(a[i], b[i])
    out[0] = acc


@wp.kernel
def jacobi_apply(inv_diag: wp.array(dtype=wp.float64), r: wp.array(dtype=wp.vec2d), z: wp.array(dtype=wp.vec2d)):
    i = wp.tid()
    z[i] = inv_diag[i] * r[i]


@wp.kernel
def cg_step_x_r(
    rz: wp.array(dtype=wp.vec2d),
    p_ap: wp.array(dtype=wp.vec2d),
    p: wp.array(dtype=wp.vec2d),
    ap: wp.array(dtype=wp.vec2d),
    x: wp.array(dtype=wp.vec2d),
    r: wp.array(dtype=wp.vec2d),
):
    i = wp.tid()
    alpha = cw_div(rz[0], p_ap[0])
    x[i] = x[i] + cw_mul(alpha, p[i])
    r[i] = r[i] - cw_mul(alpha, ap[i])


@wp.kernel
def cg_step_p(
    rz_new: wp.array(dtype=wp.vec2d),
    rz_old: wp.array(dtype=wp.vec2d),
    z: wp.array(dtype=wp.vec2d),
    p: wp.array(dtype=wp.vec2d),
):
    i = wp.tid()
    beta = cw_div(rz_new[0], rz_old[0])
    p[i] = z[i] + cw_mul(beta, p[i])


@wp.kernel
def component_sums(
    x: wp.array(dtype=wp.vec2d), labels: wp.array(dtype=wp.int32), sums: wp.array(dtype=wp.vec2d)
):
    i = wp.tid()
    wp.atomic_add(sums, labels[i], x[i])


@wp.kernel
def shift_components(
    x: wp.array(dtype=wp.vec2d), labels: wp.array(dtype=wp.int32), shifts: wp.array(dtype=wp.vec2d)
):
    i = wp.tid()
    x[i] = x[i] + shifts[labels[i]]


@wp.kernel
def csr_matvec_add(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    x: wp.array(dtype=Any),
    y: wp.array(dtype=Any),
):
    """y += M x (the prolongation step of a V-cycle)."""
    row = wp.tid()
    acc = type(y[row])()
    for k in range(offsets[row], offsets[row + 1]):
        acc += values[k] * x[columns[k]]
    y[row] = y[row] + acc


@wp.kernel
def jacobi_from_zero(omega_inv_diag: wp.array(dtype=Any), b: wp.array(dtype=Any), x: wp.array(dtype=Any)):
    """One damped Jacobi sweep from x = 0: x = omega D^-1 b."""
    i = wp.tid()
    x[i] = omega_inv_diag[i] * b[i]


@wp.kernel
def jacobi_sweep(
    offsets: wp.array(dtype=wp.int32),
    columns: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    omega_inv_diag: wp.array(dtype=Any),
    x_in: wp.array(dtype=Any),
    b: wp.array(dtype=Any),
    x_out: wp.array(dtype=Any),
):
    """x_out = x_in + omega D^-1 (b - A x_in)."""
    row = wp.tid()
    acc = type(x_out[row])()
    for k in range(offsets[row], offsets[row + 1]):
        acc += values[k] * x_in[columns[k]]
    x_out[row] = x_in[row] + omega_inv_diag[row] * (b[row] - acc)


@wp.kernel
def dense_matvec(matrix: wp.array(dtype=Any, ndim=2), x: wp.array(dtype=Any), y: wp.array(dtype=Any)):
    """y = M x for the small dense inverse of the coarsest multigrid level."""
    row = wp.tid()
    acc = type(y[row])()
    for k in range(matrix.shape[1]):
        acc += matrix[row, k] * x[k]
    y[row] = acc


@wp.kernel
def combine3(
    c0: wp.float64, c1: wp.float64, c2: wp.float64,
    x0: wp.array(dtype=wp.vec2d), x1: wp.array(dtype=wp.vec2d), x2: wp.array(dtype=wp.vec2d),
    out: wp.array(dtype=wp.vec2d),
):
    """out = c0 x0 + c1 x1 + c2 x2 (the extrapolated initial guess from earlier frames)."""
    i = wp.tid()
    out[i] = c0 * x0[i] + c1 * x1[i] + c2 * x2[i]


@wp.kernel
def to_float32(x: wp.array(dtype=wp.vec2d), y: wp.array(dtype=wp.vec2f)):
    i = wp.tid()
    y[i] = wp.vec2f(wp.float32(x[i][0]), wp.float32(x[i][1]))


@wp.kernel
def to_float64(x: wp.array(dtype=wp.vec2f), y: wp.array(dtype=wp.vec2d)):
    i = wp.tid()
    y[i] = wp.vec2d(wp.float64(x[i][0]), wp.float64(x[i][1]))
