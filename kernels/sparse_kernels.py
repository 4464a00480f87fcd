"""Warp kernels of the device's sparse-matrix steps in building the multigrid hierarchy (see
gpumorph/solve/device_sparse.py): products (expand, sort within rows, sum), transposes, the
lumping of weak entries, and the scaled products and dot products of the spectral-radius
estimate.

Deterministic: integer atomics only count, every floating-point sum runs in one thread in a
fixed order, so the same matrix gives the same hierarchy, bit for bit, on every run.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def diagonal_of(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64)):
    i = wp.tid()
    d = wp.float64(0.0)
    for q in range(offsets[i], offsets[i + 1]):
        if columns[q] == i:
            d += values[q]
    diagonal[i] = d


@wp.kernel
def product_counts(a_offsets: wp.array(dtype=wp.int32), a_columns: wp.array(dtype=wp.int32),
                   b_offsets: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32)):
    """The products a_ik b_kj of each row of A B."""
    i = wp.tid()
    c = int(0)
    for p in range(a_offsets[i], a_offsets[i + 1]):
        k = a_columns[p]
        c += b_offsets[k + 1] - b_offsets[k]
    counts[i] = c


@wp.kernel
def product_expand(a_offsets: wp.array(dtype=wp.int32), a_columns: wp.array(dtype=wp.int32),
                   a_values: wp.array(dtype=wp.float64), b_offsets: wp.array(dtype=wp.int32),
                   b_columns: wp.array(dtype=wp.int32), b_values: wp.array(dtype=wp.float64), row0: int,
                   starts: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.int32),
                   order: wp.array(dtype=wp.int32), products: wp.array(dtype=wp.float64)):
    """Row row0 + i's products, in the order of A's row and then B's rows (scipy's order)."""
    i = wp.tid()
    r = row0 + i
    o = starts[i]
    for p in range(a_offsets[r], a_offsets[r + 1]):
        k = a_columns[p]
        a = a_values[p]
        for s in range(b_offsets[k], b_offsets[k + 1]):
            keys[o] = b_columns[s]
            order[o] = o
            products[o] = a * b_values[s]
            o += 1


@wp.kernel
def product_unique(starts: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.int32),
                   counts: wp.array(dtype=wp.int32)):
    """The distinct columns of each row, its products sorted by column (stable)."""
    i = wp.tid()
    c = int(0)
    previous = int(-1)
    for q in range(starts[i], starts[i + 1]):
        if keys[q] != previous:
            c += 1
            previous = keys[q]
    counts[i] = c


@wp.kernel
def product_sum(starts: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.int32),
                order: wp.array(dtype=wp.int32), products: wp.array(dtype=wp.float64),
                offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                values: wp.array(dtype=wp.float64)):
    """Each column's products summed in their expansion order; exact zeros kept."""
    i = wp.tid()
    o = offsets[i] - 1
    previous = int(-1)
    for q in range(starts[i], starts[i + 1]):
        v = products[order[q]]
        if keys[q] != previous:
            o += 1
            previous = keys[q]
            columns[o] = previous
            values[o] = v
        else:
            values[o] = values[o] + v


@wp.kernel
def row_of_entries(offsets: wp.array(dtype=wp.int32), rows: wp.array(dtype=wp.int32)):
    i = wp.tid()
    for q in range(offsets[i], offsets[i + 1]):
        rows[q] = i


@wp.kernel
def count_columns(columns: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32)):
    q = wp.tid()
    wp.atomic_add(counts, columns[q], 1)


@wp.kernel
def transpose_scatter(columns: wp.array(dtype=wp.int32), rows: wp.array(dtype=wp.int32),
                      offsets: wp.array(dtype=wp.int32), cursor: wp.array(dtype=wp.int32),
                      keys: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32)):
    """Entry q into its column's row of the transpose, at a place the sort then fixes."""
    q = wp.tid()
    c = columns[q]
    place = offsets[c] + wp.atomic_add(cursor, c, 1)
    keys[place] = rows[q]
    order[place] = q


@wp.kernel
def gather(source: wp.array(dtype=wp.float64), order: wp.array(dtype=wp.int32),
           out: wp.array(dtype=wp.float64)):
    q = wp.tid()
    out[q] = source[order[q]]


@wp.kernel
def lump_count(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
               values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64), drop: wp.float64,
               kept: wp.array(dtype=wp.int32), lumped: wp.array(dtype=wp.float64),
               refused: wp.array(dtype=wp.int32)):
    """Off-diagonal |a_ij| < drop sqrt(|a_ii a_jj|) are weak: their sum (in row order) moves
    onto the diagonal. refused: some row would lose a tenth of its diagonal."""
    i = wp.tid()
    d = diagonal[i]
    weak_sum = wp.float64(0.0)
    c = int(0)
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        if j != i and wp.abs(values[q]) < drop * wp.sqrt(wp.abs(d * diagonal[j])):
            weak_sum += values[q]
        else:
            c += 1
    total = d + weak_sum
    kept[i] = c
    lumped[i] = total
    if total < wp.float64(0.9) * d:
        wp.atomic_max(refused, 0, 1)


@wp.kernel
def lump_write(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
               values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64), drop: wp.float64,
               lumped: wp.array(dtype=wp.float64), new_offsets: wp.array(dtype=wp.int32),
               new_columns: wp.array(dtype=wp.int32), new_values: wp.array(dtype=wp.float64)):
    i = wp.tid()
    d = diagonal[i]
    o = new_offsets[i]
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        if j == i:
            new_columns[o] = j
            new_values[o] = lumped[i]
            o += 1
        elif wp.abs(values[q]) >= drop * wp.sqrt(wp.abs(d * diagonal[j])):
            new_columns[o] = j
            new_values[o] = values[q]
            o += 1


@wp.kernel
def scaled_matvec(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                  values: wp.array(dtype=wp.float64), scale: wp.array(dtype=wp.float64),
                  x: wp.array(dtype=wp.float64), y: wp.array(dtype=wp.float64)):
    """y = S A S x, S = diag(scale)."""
    i = wp.tid()
    acc = wp.float64(0.0)
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        acc += values[q] * (scale[j] * x[j])
    y[i] = scale[i] * acc


@wp.kernel
def chunk_dots(a: wp.array(dtype=wp.float64), b: wp.array(dtype=wp.float64), n: int, chunk: int,
               partial: wp.array(dtype=wp.float64)):
    c = wp.tid()
    s = wp.float64(0.0)
    for i in range(c * chunk, wp.min(n, (c + 1) * chunk)):
        s += a[i] * b[i]
    partial[c] = s


@wp.kernel
def ordered_sum(partial: wp.array(dtype=wp.float64), count: int, out: wp.array(dtype=wp.float64)):
    s = wp.float64(0.0)
    for c in range(count):
        s += partial[c]
    out[0] = s


@wp.kernel
def lanczos_step(w: wp.array(dtype=wp.float64), q: wp.array(dtype=wp.float64),
                 previous: wp.array(dtype=wp.float64), alpha: wp.float64, beta: wp.float64):
    """w -= alpha q + beta previous."""
    i = wp.tid()
    w[i] = (w[i] - alpha * q[i]) - beta * previous[i]


@wp.kernel
def lanczos_next(w: wp.array(dtype=wp.float64), norm: wp.float64, q: wp.array(dtype=wp.float64),
                 previous: wp.array(dtype=wp.float64)):
    """previous, q = q, w / norm."""
    i = wp.tid()
    previous[i] = q[i]
    q[i] = w[i] / norm


@wp.kernel
def jacobi_weights(diagonal: wp.array(dtype=wp.float64), factor: wp.float64, out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = factor / diagonal[i]


@wp.kernel
def narrow(source: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    out[i] = wp.float32(source[i])
