"""Sparse matrices on a Warp device, in the CSR layout the solver kernels read."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import warp as wp

from gpumorph.kernels import sparse_kernels as SK

# Matrices with at least this many entries a row on average are multiplied, in single-frame
# multigrid cycles, by blocks of WIDE_BLOCK threads a row (kernel wide_rows): one thread
# walking a long row (coarse levels of anisotropic meshes) leaves the GPU idle.
WIDE_ROWS, WIDE_BLOCK = 32, 32


class DeviceCSR:
    """A scipy CSR matrix on a Warp device: int32 offsets/columns, float64 (or float32) values.
    `wide`: rows long enough for the block-per-row kernel."""

    def __init__(self, matrix: sp.csr_matrix, device, dtype=wp.float64):
        matrix = matrix.tocsr()
        matrix.sort_indices()
        self.shape = matrix.shape
        self.offsets = wp.array(matrix.indptr.astype(np.int32), dtype=wp.int32, device=device)
        self.columns = wp.array(matrix.indices.astype(np.int32), dtype=wp.int32, device=device)
        self.values = wp.array(matrix.data, dtype=dtype, device=device)
        self.wide = matrix.nnz >= WIDE_ROWS * max(matrix.shape[0], 1)

    @classmethod
    def from_device(cls, matrix, dtype=wp.float64) -> "DeviceCSR":
        """A device_sparse.DeviceMatrix in this layout: its arrays shared, its values narrowed
        to float32 where dtype says so."""
        out = cls.__new__(cls)
        out.shape = matrix.shape
        out.offsets, out.columns = matrix.offsets, matrix.columns
        out.values = matrix.values if dtype == wp.float64 else narrowed(matrix.values)
        out.wide = matrix.nnz >= WIDE_ROWS * max(matrix.shape[0], 1)
        return out

    @property
    def args(self):
        """The kernels' first three arguments: offsets, columns, values."""
        return [self.offsets, self.columns, self.values]


def narrowed(values: wp.array) -> wp.array:
    """A float32 copy of float64 device values."""
    out = wp.empty(len(values), dtype=wp.float32, device=values.device)
    wp.launch(SK.narrow, dim=len(values), inputs=[values, out], device=values.device)
    return out
