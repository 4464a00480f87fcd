"""Sparse matrices built on a Warp device for the multigrid hierarchy (device_hierarchy.py):
CSR products and transposes, the lumping of weak entries and the Jacobi spectral radius, each
the device form of its host step (scipy's products, hierarchy.lump_weak_entries,
hierarchy.jacobi_spectral_radius), in the same arithmetic order where it can be: products are
expanded row by row, sorted stably by column within each row and summed in scipy's order.
Kernels: kernels/sparse_kernels.py."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import warp as wp

from gpumorph.kernels import sparse_kernels as K
from gpumorph.solve.hierarchy import largest_ritz_value, lanczos_start

# Products a_ik b_kj expanded at once by a sparse product; more rows are done in chunks.
PRODUCT_CHUNK = 1 << 25


class DeviceMatrix:
    """A CSR matrix on a Warp device: int32 offsets and columns (sorted within rows), float64
    values."""

    def __init__(self, offsets: wp.array, columns: wp.array, values: wp.array, shape: tuple[int, int]):
        self.offsets, self.columns, self.values = offsets, columns, values
        self.shape = (int(shape[0]), int(shape[1]))
        self.device = offsets.device

    @classmethod
    def from_scipy(cls, matrix: sp.csr_matrix, device) -> "DeviceMatrix":
        matrix = sp.csr_matrix(matrix, dtype=np.float64)
        matrix.sort_indices()
        return cls(wp.array(matrix.indptr.astype(np.int32), dtype=wp.int32, device=device),
                   wp.array(matrix.indices.astype(np.int32), dtype=wp.int32, device=device),
                   wp.array(matrix.data, dtype=wp.float64, device=device), matrix.shape)

    @property
    def nnz(self) -> int:
        return len(self.columns)

    @property
    def args(self):
        return [self.offsets, self.columns, self.values]

    def to_scipy(self) -> sp.csr_matrix:
        return sp.csr_matrix((self.values.numpy(), self.columns.numpy(), self.offsets.numpy()), shape=self.shape)


def offsets_of(counts: wp.array) -> tuple[wp.array, int]:
    """[0, cumulative counts...] (int32) and the total."""
    device = counts.device
    offsets = wp.zeros(len(counts) + 1, dtype=wp.int32, device=device)
    if len(counts):
        wp.utils.array_scan(counts, offsets[1:], inclusive=True)
    return offsets, int(offsets[len(counts):].numpy()[0])


def sort_within_rows(keys: wp.array, order: wp.array, starts: wp.array, count: int) -> None:
    """Sort keys[:count] (with order) stably within the rows starts[i]:starts[i + 1]: cub's
    segmented sort on CUDA; numpy on the CPU, where the arrays are host memory (Warp's CPU
    segmented sort takes seconds for a million entries)."""
    if not count:
        return
    rows = len(starts) - 1
    if keys.device.is_cuda:
        wp.utils.segmented_sort_pairs(keys, order, count, starts[:rows], starts[1:])
        return
    k, o = keys.numpy()[:count], order.numpy()[:count]
    row = np.repeat(np.arange(rows, dtype=np.int64), np.diff(starts.numpy()))
    permutation = np.lexsort((k, row))  # stable: equal keys keep their order
    k[:], o[:] = k[permutation], o[permutation]


def diagonal(A: DeviceMatrix) -> wp.array:
    out = wp.empty(A.shape[0], dtype=wp.float64, device=A.device)
    wp.launch(K.diagonal_of, dim=A.shape[0], inputs=[*A.args, out], device=A.device)
    return out


def multiply(A: DeviceMatrix, B: DeviceMatrix, chunk: int = PRODUCT_CHUNK) -> DeviceMatrix:
    """A B: each row's products expanded, sorted by column (stably, within the row) and summed
    in the order scipy sums them; explicit zeros kept. Rows in chunks of about `chunk` products."""
    d = A.device
    n = A.shape[0]
    counts = wp.empty(n, dtype=wp.int32, device=d)
    wp.launch(K.product_counts, dim=n, inputs=[A.offsets, A.columns, B.offsets, counts], device=d)
    cumulative = np.concatenate([[0], np.cumsum(counts.numpy(), dtype=np.int64)])
    row_counts = wp.empty(n, dtype=wp.int32, device=d)
    pieces = []
    row0 = 0
    while row0 < n:
        # the rows whose products fit the chunk (at least one row)
        row1 = int(np.searchsorted(cumulative, cumulative[row0] + chunk, side="right")) - 1
        row1 = min(n, max(row1, row0 + 1))
        rows, total = row1 - row0, int(cumulative[row1] - cumulative[row0])
        starts = wp.array((cumulative[row0:row1 + 1] - cumulative[row0]).astype(np.int32), dtype=wp.int32, device=d)
        keys = wp.empty(2 * max(total, 1), dtype=wp.int32, device=d)
        order = wp.empty(2 * max(total, 1), dtype=wp.int32, device=d)
        products = wp.empty(max(total, 1), dtype=wp.float64, device=d)
        wp.launch(K.product_expand, dim=rows, inputs=[*A.args, *B.args, row0, starts, keys, order, products], device=d)
        sort_within_rows(keys, order, starts, total)
        local = row_counts[row0:row1]
        wp.launch(K.product_unique, dim=rows, inputs=[starts, keys, local], device=d)
        offsets, size = offsets_of(local)
        columns = wp.empty(max(size, 1), dtype=wp.int32, device=d)
        values = wp.empty(max(size, 1), dtype=wp.float64, device=d)
        wp.launch(K.product_sum, dim=rows, inputs=[starts, keys, order, products, offsets, columns, values], device=d)
        pieces.append((columns, values, size))
        del keys, order, products
        row0 = row1
    offsets, nnz = offsets_of(row_counts)
    if len(pieces) == 1:
        columns, values, _ = pieces[0]
        return DeviceMatrix(offsets, columns[:nnz], values[:nnz], (n, B.shape[1]))
    columns = wp.empty(nnz, dtype=wp.int32, device=d)
    values = wp.empty(nnz, dtype=wp.float64, device=d)
    at = 0
    for c, v, size in pieces:
        if size:
            wp.copy(columns, c, at, 0, size)
            wp.copy(values, v, at, 0, size)
        at += size
    return DeviceMatrix(offsets, columns, values, (n, B.shape[1]))


def transpose(A: DeviceMatrix) -> DeviceMatrix:
    """A^T, its rows sorted (a row's entries come from distinct rows of A: the sort fixes the
    order the atomic placement left)."""
    d = A.device
    n, m = A.shape
    nnz = A.nnz
    counts = wp.zeros(m, dtype=wp.int32, device=d)
    rows = wp.empty(max(nnz, 1), dtype=wp.int32, device=d)
    wp.launch(K.row_of_entries, dim=n, inputs=[A.offsets, rows], device=d)
    wp.launch(K.count_columns, dim=nnz, inputs=[A.columns, counts], device=d)
    offsets, _ = offsets_of(counts)
    cursor = wp.zeros(m, dtype=wp.int32, device=d)
    keys = wp.empty(2 * max(nnz, 1), dtype=wp.int32, device=d)
    order = wp.empty(2 * max(nnz, 1), dtype=wp.int32, device=d)
    wp.launch(K.transpose_scatter, dim=nnz, inputs=[A.columns, rows, offsets, cursor, keys, order], device=d)
    sort_within_rows(keys, order, offsets, nnz)
    values = wp.empty(nnz, dtype=wp.float64, device=d)
    wp.launch(K.gather, dim=nnz, inputs=[A.values, order, values], device=d)
    columns = wp.empty(nnz, dtype=wp.int32, device=d)
    if nnz:
        wp.copy(columns, keys, 0, 0, nnz)
    return DeviceMatrix(offsets, columns, values, (m, n))


def lump_weak_entries(A: DeviceMatrix, diag: wp.array, drop: float) -> DeviceMatrix:
    """hierarchy.lump_weak_entries on the device: the same criterion, sums and guard."""
    if drop <= 0:
        return A
    d = A.device
    n = A.shape[0]
    kept = wp.empty(n, dtype=wp.int32, device=d)
    lumped = wp.empty(n, dtype=wp.float64, device=d)
    refused = wp.zeros(1, dtype=wp.int32, device=d)
    wp.launch(K.lump_count, dim=n, inputs=[*A.args, diag, float(drop), kept, lumped, refused], device=d)
    if int(refused.numpy()[0]):
        return A  # some row would lose a tenth of its diagonal: keep this level exact
    offsets, nnz = offsets_of(kept)
    if nnz == A.nnz:
        return A
    columns = wp.empty(nnz, dtype=wp.int32, device=d)
    values = wp.empty(nnz, dtype=wp.float64, device=d)
    wp.launch(K.lump_write, dim=n, inputs=[*A.args, diag, float(drop), lumped, offsets, columns, values], device=d)
    return DeviceMatrix(offsets, columns, values, A.shape)


def _dot(a: wp.array, b: wp.array, partial: wp.array, chunk: int, out: wp.array) -> float:
    d = a.device
    wp.launch(K.chunk_dots, dim=len(partial), inputs=[a, b, len(a), chunk, partial], device=d)
    wp.launch(K.ordered_sum, dim=1, inputs=[partial, len(partial), out], device=d)
    return float(out.numpy()[0])


def spectral_radius(A: DeviceMatrix, diag: wp.array, steps: int = 20) -> float:
    """hierarchy.jacobi_spectral_radius on the device: the same Lanczos from the same start."""
    d = A.device
    n = A.shape[0]
    scale = wp.array(1.0 / np.sqrt(diag.numpy()), dtype=wp.float64, device=d)
    steps = max(1, min(steps, n))
    q = wp.array(lanczos_start(n), dtype=wp.float64, device=d)
    previous = wp.zeros(n, dtype=wp.float64, device=d)
    w = wp.empty(n, dtype=wp.float64, device=d)
    chunk = max(256, -(-n // 4096))
    partial = wp.empty(-(-n // chunk), dtype=wp.float64, device=d)
    out = wp.empty(1, dtype=wp.float64, device=d)
    alpha, beta = [], []
    for _ in range(steps):
        wp.launch(K.scaled_matvec, dim=n, inputs=[*A.args, scale, q, w], device=d)
        alpha.append(_dot(q, w, partial, chunk, out))
        wp.launch(K.lanczos_step, dim=n, inputs=[w, q, previous, alpha[-1], beta[-1] if beta else 0.0], device=d)
        norm = float(np.sqrt(_dot(w, w, partial, chunk, out)))
        if norm <= 1e-12 * abs(alpha[-1]):
            break
        beta.append(norm)
        wp.launch(K.lanczos_next, dim=n, inputs=[w, norm, q, previous], device=d)
    return largest_ritz_value(alpha, beta)
