"""Deterministic dot products and sums of interleaved batches on a Warp device."""
from __future__ import annotations

import warp as wp

from gpumorph.kernels import solver_kernels as K


class DeviceDot:
    """Per-frame, per-channel dot products of interleaved vec2d batches of `rows` rows,
    deterministic (no float atomics): block partial sums then one ordered pass on CUDA, one
    ordered loop per frame on the CPU."""

    # Batches of at least this many frames use chunk_reduce (each warp reads whole rows of
    # frames) instead of block_reduce (each lane one frame, reads `batch` entries apart).
    CHUNKED_BATCH = 4

    def __init__(self, rows: int, device, batch: int = 1):
        self.rows, self.batch = rows, batch
        self.device = wp.get_device(device)
        self._chunked = batch >= self.CHUNKED_BATCH
        if self._chunked:
            # ~16 rows a thread, at most 16384 chunks: enough threads in flight to fill the
            # memory system, few partial sums
            self._chunk_rows = max(16, -(-rows // 16384))
            self._blocks = max(1, -(-rows // self._chunk_rows))
        else:
            self._blocks = int(min(1024, max(1, -(-rows // K.DOT_BLOCK))))
        self._partial = wp.zeros((batch, self._blocks), dtype=wp.vec2d, device=self.device)

    def _reduce(self, a: wp.array, b: wp.array, out: wp.array) -> None:
        d, k = self.device, self.batch
        if not d.is_cuda:
            wp.launch(K.serial_reduce, dim=k, inputs=[a, b, self.rows, k, out], device=d)
            return
        block = int(K.DOT_BLOCK)
        if self._chunked:
            wp.launch(K.chunk_reduce, dim=self._blocks * k,
                      inputs=[a, b, self.rows, k, self._chunk_rows, self._partial], device=d)
        else:
            wp.launch(K.block_reduce, dim=[k, self._blocks, block], inputs=[a, b, self.rows, k, self._partial],
                      block_dim=block, device=d)
        wp.launch(K.sum_partials, dim=[k, block], inputs=[self._partial, out], block_dim=block, device=d)

    def __call__(self, a: wp.array, b: wp.array, out: wp.array) -> None:
        """out[f] = (sum a.x b.x, sum a.y b.y) over frame f, for each frame of the batch."""
        self._reduce(a, b, out)

    def weighted_sum(self, a: wp.array, weights: wp.array, out: wp.array) -> None:
        """out[f] = sum_i weights[i] a[i] over frame f (weights: (rows,) float64), deterministically."""
        self._reduce(a, weights, out)
