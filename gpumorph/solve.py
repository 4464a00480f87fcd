"""The normal matrix of the ARAP energy, built once, and the solvers of its per-frame systems.

The energy sum_T w_T ||B_T(V) - A_T(t)||_F^2 is quadratic in V with the same n x n matrix
L_ab = sum_T w_T g_{T,a} . g_{T,b} for x and y; only the right-hand side depends on t.
L is singular: each connected component of the mesh can translate freely. The solvers fix one
gauge vertex per component at 0; the caller then translates each component to its anchor.

- `direct`: scipy's SuperLU of the reduced (gauge rows removed) matrix, factored once,
  float64. The CPU reference and the CPU default.
- `cg`: Jacobi-preconditioned conjugate gradients in Warp kernels, both coordinates at once,
  warm-started from the previous solution.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import warp as wp
from scipy.sparse import csgraph

from gpumorph.kernels import solver_kernels as K

SOLVERS = ("auto", "direct", "cg")


class NormalSystem:
    """L (n x n CSR float64) and the vertex components with their gauge vertices.

    gradients: (m, 3, 2) float64, the rows g_{T,l}; weights: (m,) float64.
    """

    def __init__(self, triangles: np.ndarray, gradients: np.ndarray, weights: np.ndarray, n_vertices: int):
        F = np.asarray(triangles, dtype=np.int64)
        G = np.asarray(gradients, dtype=np.float64)
        w = np.asarray(weights, dtype=np.float64)
        # 9 entries per triangle: w_T g_a . g_b for a, b in the triangle's corners
        block = w[:, None, None] * np.einsum("mad,mbd->mab", G, G)
        rows = np.repeat(F, 3, axis=1).ravel()
        cols = np.tile(F, (1, 3)).ravel()
        L = sp.coo_matrix((block.ravel(), (rows, cols)), shape=(n_vertices, n_vertices)).tocsr()
        L.sum_duplicates()
        L.sort_indices()
        self.L = L
        self.n = n_vertices
        n_comp, labels = csgraph.connected_components(L, directed=False)
        self.labels = labels.astype(np.int64)
        self.n_components = int(n_comp)
        # connected_components labels by first appearance: the gauge is each component's lowest vertex
        gauge = np.full(n_comp, -1, dtype=np.int64)
        gauge[self.labels[::-1]] = np.arange(n_vertices - 1, -1, -1)
        self.gauge = gauge
        self.free = np.ones(n_vertices, dtype=bool)
        self.free[gauge] = False

    def pinned_matrix(self) -> sp.csr_matrix:
        """L with gauge rows and columns replaced by the identity: SPD, same solution."""
        D = sp.diags(self.free.astype(np.float64))
        A = (D @ self.L @ D + sp.diags((~self.free).astype(np.float64))).tocsr()
        A.eliminate_zeros()
        A.sort_indices()
        return A


class DirectSolver:
    """Prefactored sparse LU (SuperLU in symmetric mode) of the reduced matrix, float64, CPU."""

    name = "direct"

    def __init__(self, system: NormalSystem):
        self.system = system
        free = np.flatnonzero(system.free)
        self._free = free
        reduced = system.L[free][:, free].tocsc()
        # symmetric mode with an AMD ordering of A^T + A: about 2x faster than the default
        # COLAMD for these Laplacian-like matrices (measured at 1M triangles).
        self._lu = spla.splu(
            reduced, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """rhs: (n, 2) float64 -> X: (n, 2) float64 with X = 0 at the gauge vertices."""
        X = np.zeros((self.system.n, 2))
        X[self._free] = self._lu.solve(np.ascontiguousarray(rhs[self._free]))
        return X


class WarpCG:
    """Jacobi-preconditioned CG on the pinned matrix, in Warp, both coordinates at once,
    warm-started from the previous call's solution.

    tol: stop when ||r|| <= tol * ||b|| in each coordinate; check_every: residual readbacks
    (host synchronisations) happen only every that many iterations.
    """

    name = "cg"

    def __init__(self, system: NormalSystem, device, tol: float = 1e-10, max_iter: int | None = None, check_every: int = 16):
        self.system = system
        self.device = wp.get_device(device)
        A = system.pinned_matrix()
        d = self.device
        self.n = system.n
        self.offsets = wp.array(A.indptr.astype(np.int32), dtype=wp.int32, device=d)
        self.columns = wp.array(A.indices.astype(np.int32), dtype=wp.int32, device=d)
        self.values = wp.array(A.data, dtype=wp.float64, device=d)
        self.inv_diag = wp.array(1.0 / A.diagonal(), dtype=wp.float64, device=d)
        self.free_mask = wp.array(system.free.astype(np.float64), dtype=wp.float64, device=d)
        self.tol = tol
        self.max_iter = max_iter or max(100, 10 * self.n)
        self.check_every = check_every
        self.iterations = 0
        n = self.n
        self.x = wp.zeros(n, dtype=wp.vec2d, device=d)
        self._r, self._z, self._p, self._ap, self._b = (wp.zeros(n, dtype=wp.vec2d, device=d) for _ in range(5))
        self._scalars = wp.zeros(4, dtype=wp.vec2d, device=d)
        self._stride = min(n, 1 << 16) if d.is_cuda else min(n, 64)

    def _dot(self, a, b, out):
        out.zero_()
        wp.launch(K.strided_dot, dim=self._stride, inputs=[a, b, self.n, self._stride, out], device=self.device)

    def solve(self, rhs: wp.array) -> wp.array:
        """rhs: wp.array(dtype=wp.vec2d) of length n on this device (gauge entries ignored).
        Returns the solver's own solution array (overwritten by the next call)."""
        if rhs.device != self.device:
            raise ValueError(f"Incompatible rhs.device: expected {self.device}, got {rhs.device}")
        d, n = self.device, self.n
        b = self._b
        wp.launch(K.jacobi_apply, dim=n, inputs=[self.free_mask, rhs, b], device=d)
        r, z, p, ap = self._r, self._z, self._p, self._ap
        rz, pap, rz_new, bb = (self._scalars[i : i + 1] for i in range(4))
        csr = [self.offsets, self.columns, self.values]
        self._dot(b, b, bb)
        b_norm = np.sqrt(bb.numpy()[0])
        threshold = (self.tol * np.maximum(b_norm, 1e-300)) ** 2
        wp.launch(K.residual, dim=n, inputs=[*csr, self.x, b, r], device=d)
        wp.launch(K.jacobi_apply, dim=n, inputs=[self.inv_diag, r, z], device=d)
        wp.copy(p, z)
        self._dot(r, z, rz)
        iterations = 0
        while iterations < self.max_iter:
            self._dot(r, r, rz_new)
            if np.all(rz_new.numpy()[0] <= threshold):
                break
            for _ in range(self.check_every):
                wp.launch(K.csr_matvec, dim=n, inputs=[*csr, p, ap], device=d)
                self._dot(p, ap, pap)
                wp.launch(K.cg_step_x_r, dim=n, inputs=[rz, pap, p, ap, self.x, r], device=d)
                wp.launch(K.jacobi_apply, dim=n, inputs=[self.inv_diag, r, z], device=d)
                self._dot(r, z, rz_new)
                wp.launch(K.cg_step_p, dim=n, inputs=[rz_new, rz, z, p], device=d)
                wp.copy(rz, rz_new)
                iterations += 1
        self.iterations = iterations
        return self.x


def make_solver(name: str, system: NormalSystem, device, **options):
    """`auto`: direct on the CPU, cg on CUDA."""
    device = wp.get_device(device)
    if name == "auto":
        name = "cg" if device.is_cuda else "direct"
    if name == "direct":
        return DirectSolver(system)
    if name == "cg":
        return WarpCG(system, device, **options)
    raise ValueError(f"unknown solver {name!r}: expected one of {', '.join(SOLVERS)}")
