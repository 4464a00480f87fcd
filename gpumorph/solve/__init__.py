"""The normal matrix of the ARAP energy, built once, and the solvers of its per-frame systems.

The energy sum_T w_T ||B_T(V) - A_T(t)||_F^2 is quadratic in V with the same n x n matrix
L_ab = sum_T w_T g_{T,a} . g_{T,b} for x and y; only the right-hand side depends on t.
L is singular: each connected component of the mesh can translate freely. The solvers fix one
gauge vertex per component at 0; the caller then translates each component to its anchor.

- `direct`: scipy's SuperLU of the reduced (gauge rows removed) matrix, factored once,
  float64. The CPU reference and the CPU default.
- `cg`: Jacobi-preconditioned conjugate gradients in Warp kernels, both coordinates at once,
  warm-started from the previous solution.
- `amg`: the same CG with a smoothed-aggregation multigrid V-cycle as preconditioner (hierarchy
  from pyamg, built once; cycles in Warp kernels): iterations that do not grow with the mesh.
  The CUDA default.
"""
from __future__ import annotations

import copy
import importlib.util

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import warp as wp
from scipy.sparse import csgraph

from gpumorph.kernels import solver_kernels as K

SOLVERS = ("auto", "direct", "cg", "amg")
# Levels from COARSE_LEVEL down (under 2% of the finest level's rows on the gallery's meshes)
# get COARSE_SWEEPS smoothing sweeps each way: a weak coarse correction is what made the
# iterations grow with the mesh (pyamg's own CG, 1M triangles: 19 with one sweep everywhere,
# 11 with four from the third level on), and those levels cost little.
COARSE_LEVEL, COARSE_SWEEPS = 2, 4
# The multigrid's strength of connection: pyamg's symmetric measure, with couplings under 0.1
# sqrt(|a_ii a_jj|) dropped. Thin or graded triangles (the ring, the polar vortex) couple weakly
# across: aggregating along those couplings (theta = 0) took 37 and 125 iterations a block at
# 100k triangles, 8 and 16 now; even meshes lose nothing (fewer iterations on the spiral, curl
# and grid). pyamg's evolution measure does about as well (8 and 14) for twice the setup.
STRENGTH = ("symmetric", {"theta": 0.1})
# Galerkin products R A P fill the coarse levels of anisotropic meshes with tiny entries (the
# polar vortex at 1M triangles: 210-480 entries a row, 90% of them under 1e-3 of
# sqrt(a_ii a_jj)). Entries under DROP of that are moved onto the diagonal (lump_weak_entries):
# 29-55 entries a row there, the same CG iterations on every gallery pair (+-1), a third less
# setup.
DROP = 1e-4
# Matrices with at least this many entries a row on average are multiplied, in single-frame
# cycles, by blocks of WIDE_BLOCK threads a row (kernel wide_rows) instead of one thread a row.
# The polar vortex's coarse levels at 1M triangles had 68-480 entries a row before DROP (the
# grid's at most 20); one thread walking them made its CG iterations 4.8 ms instead of 1 ms on
# an H100. With DROP its restrictions still have 33-77.
WIDE_ROWS, WIDE_BLOCK = 32, 32


class NormalSystem:
    """L (n x n CSR float64) and the vertex components with their gauge vertices.

    gradients: (m, 3, 2) float64, the rows g_{T,l}; weights: (m,) float64.
    """

    def __init__(self, triangles: np.ndarray, gradients: np.ndarray, weights: np.ndarray, n_vertices: int):
        F = np.asarray(triangles, dtype=np.int64)
        G = np.asarray(gradients, dtype=np.float64)
        w = np.asarray(weights, dtype=np.float64)
        # w_T g_a . g_b for the corners a, b of each triangle: the three off-diagonal pairs (each
        # entered both ways) and the diagonal, summed per vertex first (no 3x3 blocks, and 6.5
        # entries a triangle for the sparse assembly instead of 9: 2.4-4.9 s -> 1.6-1.9 s at 4M
        # triangles on the CPU machine)
        a, b = [0, 1, 2], [1, 2, 0]
        off = (w[:, None] * np.einsum("mkd,mkd->mk", G[:, a], G[:, b])).ravel()
        diagonal = np.bincount(F.ravel(), (w[:, None] * np.einsum("mad,mad->ma", G, G)).ravel(), n_vertices)
        every = np.arange(n_vertices)
        rows = np.concatenate([F[:, a].ravel(), F[:, b].ravel(), every])
        cols = np.concatenate([F[:, b].ravel(), F[:, a].ravel(), every])
        L = sp.csr_matrix((np.concatenate([off, off, diagonal]), (rows, cols)), shape=(n_vertices, n_vertices))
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


class _DeviceCSR:
    """A scipy CSR matrix on a Warp device: int32 offsets/columns, float64 (or float32) values."""

    def __init__(self, matrix: sp.csr_matrix, device, dtype=wp.float64):
        matrix = matrix.tocsr()
        matrix.sort_indices()
        self.shape = matrix.shape
        self.offsets = wp.array(matrix.indptr.astype(np.int32), dtype=wp.int32, device=device)
        self.columns = wp.array(matrix.indices.astype(np.int32), dtype=wp.int32, device=device)
        self.values = wp.array(matrix.data, dtype=dtype, device=device)
        # long rows (coarse multigrid levels of anisotropic meshes) go to the block-per-row kernel
        self.wide = matrix.nnz >= WIDE_ROWS * max(matrix.shape[0], 1)

    @property
    def args(self):
        return [self.offsets, self.columns, self.values]


class JacobiPreconditioner:
    """z = D^-1 r."""

    def __init__(self, A: sp.csr_matrix, device, batch: int = 1):
        self.device = device
        self.batch = batch
        self.inv_diag = wp.array(1.0 / A.diagonal(), dtype=wp.float64, device=device)
        self.levels = 1

    def with_batch(self, batch: int) -> "JacobiPreconditioner":
        other = copy.copy(self)
        other.batch = batch
        return other

    def apply(self, r: wp.array, z: wp.array) -> None:
        wp.launch(K.scale_rows, dim=len(r), inputs=[self.inv_diag, r, z, self.batch], device=self.device)


def jacobi_spectral_radius(A: sp.csr_matrix, steps: int = 20) -> float:
    """The largest eigenvalue of D^-1 A (A symmetric positive definite, D its diagonal): the
    largest Ritz value after `steps` of Lanczos on the similar D^-1/2 A D^-1/2, from a fixed
    start (so the same in every process). No reorthogonalisation: lost orthogonality only
    repeats converged Ritz values, and the largest converges first. A slight underestimate
    (0.06% after 20 steps on the finest level of the 1M-triangle polar vortex)."""
    n = A.shape[0]
    scale = 1.0 / np.sqrt(A.diagonal())
    steps = max(1, min(steps, n))
    q = np.random.default_rng(20031).standard_normal(n)
    q /= np.linalg.norm(q)
    previous = np.zeros(n)
    alpha, beta = [], []
    for _ in range(steps):
        w = scale * (A @ (scale * q))
        alpha.append(float(q @ w))
        w -= alpha[-1] * q
        if beta:
            w -= beta[-1] * previous
        norm = float(np.linalg.norm(w))
        if norm <= 1e-12 * abs(alpha[-1]):
            break
        beta.append(norm)
        previous, q = q, w / norm
    k = len(alpha)
    T = np.diag(alpha) + np.diag(beta[: k - 1], 1) + np.diag(beta[: k - 1], -1)
    return float(np.linalg.eigvalsh(T)[-1])


def _strength(A: sp.csr_matrix, B: np.ndarray, strength):
    """pyamg's strength-of-connection matrix for `strength`: a name or (name, options)."""
    from pyamg import strength as measures

    name, options = (strength, {}) if isinstance(strength, str) else strength
    if name == "symmetric":
        return measures.symmetric_strength_of_connection(A, **options)
    if name == "classical":
        return measures.classical_strength_of_connection(A, **options)
    if name == "evolution":
        # its spectral-radius estimate starts from np.random: a fixed seed keeps the
        # hierarchy (and so every frame's bits) the same in every process
        state = np.random.get_state()
        np.random.seed(20031)
        try:
            A.symmetry = "hermitian"
            return measures.evolution_strength_of_connection(A, B, **options)
        finally:
            np.random.set_state(state)
    raise ValueError(f"unknown strength measure {name!r}: expected symmetric, classical or evolution")


def lump_weak_entries(A: sp.csr_matrix, drop: float) -> sp.csr_matrix:
    """A with its off-diagonal entries |a_ij| < drop sqrt(a_ii a_jj) moved onto the diagonal
    (a symmetric criterion, so A stays symmetric; row sums, and so the constants A maps to
    zero, are kept: the change a_ij (e_i - e_j)(e_i - e_j)^T of each entry vanishes on
    constants). A unchanged where that would take a tenth of some row's diagonal."""
    if drop <= 0:
        return A
    M = A.tocoo()
    diagonal = A.diagonal()
    off = M.row != M.col
    weak = off & (np.abs(M.data) < drop * np.sqrt(np.abs(diagonal[M.row] * diagonal[M.col])))
    if not weak.any():
        return A
    lumped = diagonal + np.bincount(M.row[weak], M.data[weak], minlength=A.shape[0])
    if np.any(lumped < 0.9 * diagonal):
        return A  # some row would lose a tenth of its diagonal: keep this level exact
    keep = off & ~weak
    rows = np.concatenate([M.row[keep], np.arange(A.shape[0])])
    cols = np.concatenate([M.col[keep], np.arange(A.shape[0])])
    out = sp.csr_matrix((np.concatenate([M.data[keep], lumped]), (rows, cols)), shape=A.shape)
    out.sort_indices()
    return out


def aggregation_hierarchy(A: sp.csr_matrix, strength=STRENGTH, max_coarse: int = 400, max_levels: int = 10,
                          drop: float = DROP):
    """Smoothed aggregation as pyamg's `smoothed_aggregation_solver` builds it by default
    (standard aggregation of a strength-of-connection graph; the constant candidate improved by
    four symmetric Gauss-Seidel sweeps on the finest level; prolongators
    P = (I - 4/(3 rho) D^-1 A) T from the tentative T), assembled here from pyamg's parts so
    that each level's rho(D^-1 A) is estimated once, for both the prolongation smoother and the
    V-cycle's Jacobi sweeps, and everything stays CSR; each coarse operator R A P then has its
    entries under `drop` lumped onto the diagonal (lump_weak_entries). The polar vortex's Morph
    setup at 1M triangles on the CPU machine: 3.2 s, against 10-12 s with pyamg's own solver;
    no random numbers on the default path.

    Returns ([(A_l, P_l, R_l = P_l^T, rho_l) for every level but the coarsest], A_coarsest)."""
    from pyamg.aggregation import fit_candidates, standard_aggregation
    from pyamg.relaxation.utils import relaxation_as_linear_operator

    A = sp.csr_matrix(A, dtype=np.float64)
    B = np.ones((A.shape[0], 1))
    levels = []
    while A.shape[0] > max_coarse and len(levels) < max_levels - 1:
        aggregates, _ = standard_aggregation(sp.csr_matrix(_strength(A, B, strength)))
        if not 0 < aggregates.shape[1] < A.shape[0]:
            break  # nothing left to coarsen
        if not levels:
            improve = ("block_gauss_seidel", {"sweep": "symmetric", "iterations": 4})
            B = relaxation_as_linear_operator(improve, A, np.zeros((A.shape[0], 1))) @ B
        T, B = fit_candidates(aggregates, B)
        T = sp.csr_matrix(T)
        rho = jacobi_spectral_radius(A)
        P = (T - sp.diags((4.0 / (3.0 * rho)) / A.diagonal()) @ (A @ T)).tocsr()
        R = P.T.tocsr()
        levels.append((A, P, R, rho))
        A = lump_weak_entries(R @ (A @ P), drop)
        A.sort_indices()
    return levels, A


class AMGPreconditioner:
    """One V-cycle of a smoothed-aggregation hierarchy (built once on the CPU from pyamg's
    parts, see `aggregation_hierarchy`), applied with Warp kernels: damped Jacobi sweeps
    (weight 4 / (3 rho(D^-1 A))) before and after each coarse correction (one on the two finest
    levels, COARSE_SWEEPS below; symmetric, so CG stays valid), a dense inverse on the
    coarsest level.

    precision: 'float32' (default: the cycle moves half the bytes; CG itself stays float64,
    so the solution's accuracy is unchanged, only the preconditioner is rounded) or 'float64'.
    batch: frames per application (interleaved vectors, see kernels/solver_kernels.py).
    sweeps: damped Jacobi sweeps before and after each coarse correction on the two finest
    levels (default 1); the coarser levels take COARSE_SWEEPS (or `sweeps` if more).
    strength: pyamg's strength-of-connection measure, a name ('symmetric', 'classical',
    'evolution') or (name, options); default STRENGTH. drop: the coarse operators' entries under
    drop sqrt(a_ii a_jj) are lumped onto the diagonal (default DROP; 0 keeps them exact).
    """

    def __init__(self, A: sp.csr_matrix, device, max_coarse: int = 400, precision: str = "float32",
                 batch: int = 1, sweeps: int = 1, strength=STRENGTH, drop: float = DROP):
        if importlib.util.find_spec("pyamg") is None:  # pragma: no cover - pyamg is a dependency
            raise ImportError("the 'amg' solver needs pyamg: pip install pyamg")
        if precision not in ("float32", "float64"):
            raise ValueError(f"precision must be 'float32' or 'float64', got {precision!r}")
        if int(sweeps) < 1:
            raise ValueError(f"sweeps must be at least 1, got {sweeps!r}")
        self.sweeps = int(sweeps)
        self.coarse_sweeps = max(self.sweeps, COARSE_SWEEPS)
        self.device = device
        self.precision = precision
        self.strength = strength
        self._scalar, self._vector = (wp.float32, wp.vec2f) if precision == "float32" else (wp.float64, wp.vec2d)
        scalar = self._scalar
        levels, coarse = aggregation_hierarchy(A, strength, max_coarse, drop=drop)
        self.levels = len(levels) + 1
        self.sizes = [level[0].shape[0] for level in levels] + [coarse.shape[0]]
        self._A, self._P, self._R, self._omega_inv_diag = [], [], [], []
        for Al, Pl, Rl, rho in levels:
            # damping 4/(3 rho) keeps Jacobi a smoother for the high frequencies
            self._omega_inv_diag.append(wp.array((4.0 / (3.0 * rho)) / Al.diagonal(), dtype=scalar, device=device))
            self._A.append(_DeviceCSR(Al, device, scalar))
            self._P.append(_DeviceCSR(Pl, device, scalar))
            self._R.append(_DeviceCSR(Rl, device, scalar))
        self._coarse_inverse = wp.array(np.linalg.pinv(coarse.toarray()), dtype=scalar, device=device)
        self._unused = wp.zeros(1, dtype=scalar, device=device)  # for the weights wide_rows does not read
        self._convert = precision == "float32"
        self._allocate(batch)

    def _allocate(self, batch: int) -> None:
        self.batch = batch
        d, v = self.device, self._vector
        self._b = [wp.zeros(n * batch, dtype=v, device=d) for n in self.sizes]
        self._x = [wp.zeros(n * batch, dtype=v, device=d) for n in self.sizes]
        self._tmp = [wp.zeros(n * batch, dtype=v, device=d) for n in self.sizes]

    def with_batch(self, batch: int) -> "AMGPreconditioner":
        """The same hierarchy (shared device matrices) with work vectors for `batch` frames."""
        other = copy.copy(self)
        other._allocate(batch)
        return other

    def _sweeps(self, level: int) -> int:
        return self.sweeps if level < COARSE_LEVEL else self.coarse_sweeps

    def _launch(self, mode: int, M: "_DeviceCSR", n: int, weights, x, b, out, out2=None) -> None:
        """One CSR kernel of the V-cycle on n entries: `mode` a K.WIDE_* name of what it does,
        through wide_rows for matrices with long rows when the cycle serves one frame, else the
        one-thread-a-row kernel. (H100, polar vortex, 1M triangles: one frame at a time 60.9 ->
        21.6 ms with wide_rows, but blocks of 8 frames 12.8 -> 20.0 ms: a block per row and
        frame rereads each row 8 times, where 8 neighbouring threads of the thread-per-row
        kernel share its reads.)"""
        d, k = self.device, self.batch
        if M.wide and k == 1:
            unused = self._unused
            wp.launch_tiled(K.wide_rows, dim=[n], inputs=[*M.args, unused if weights is None else weights, x,
                                                             x if b is None else b, out, out if out2 is None else out2,
                                                             k, mode], block_dim=WIDE_BLOCK, device=d)
        elif mode == K.WIDE_MATVEC:
            wp.launch(K.csr_matvec, dim=n, inputs=[*M.args, x, out, k], device=d)
        elif mode == K.WIDE_ADD:
            wp.launch(K.csr_matvec_add, dim=n, inputs=[*M.args, x, out, k], device=d)
        elif mode == K.WIDE_RESIDUAL:
            wp.launch(K.residual, dim=n, inputs=[*M.args, x, b, out, k], device=d)
        elif mode == K.WIDE_JACOBI:
            wp.launch(K.jacobi_sweep, dim=n, inputs=[*M.args, weights, x, b, out, k], device=d)
        else:
            wp.launch(K.presmooth_residual, dim=n, inputs=[*M.args, weights, x, out, out2, k], device=d)

    def apply(self, r: wp.array, z: wp.array) -> None:
        """z = M^-1 r for float64 r, z."""
        d, k = self.device, self.batch
        last = len(self.sizes) - 1
        n0 = self.sizes[0] * k
        # float32 cycles of several levels read r and write z at the finest level's first and
        # last sweeps; otherwise r is converted (or copied) first and z last
        fused = self._convert and last > 0
        if not fused:
            if self._convert:
                wp.launch(K.to_float32, dim=n0, inputs=[r, self._b[0]], device=d)
            else:
                wp.copy(self._b[0], r)
        if last == 0:  # a mesh small enough for one level: the dense inverse is the preconditioner
            wp.launch(K.dense_matvec, dim=n0, inputs=[self._coarse_inverse, self._b[0], self._x[0], k], device=d)
        for lvl in range(last):
            n = self.sizes[lvl] * k
            A, b, x, tmp = self._A[lvl], self._b[lvl], self._x[lvl], self._tmp[lvl]
            if fused and lvl == 0:
                wp.launch(K.presmooth_residual_from64, dim=n, inputs=[*A.args, self._omega_inv_diag[0], r, b, x, tmp, k],
                          device=d)
            else:
                self._launch(K.WIDE_PRESMOOTH, A, n, self._omega_inv_diag[lvl], b, None, x, tmp)
            for _ in range(self._sweeps(lvl) - 1):
                # the further sweeps land in tmp, which then names the free buffer for the residual
                self._launch(K.WIDE_JACOBI, A, n, self._omega_inv_diag[lvl], x, b, tmp)
                x, tmp = tmp, x
                self._x[lvl], self._tmp[lvl] = x, tmp
                self._launch(K.WIDE_RESIDUAL, A, n, None, x, b, tmp)
            self._launch(K.WIDE_MATVEC, self._R[lvl], self.sizes[lvl + 1] * k, None, tmp, None, self._b[lvl + 1])
        if last > 0:
            wp.launch(K.dense_matvec, dim=self.sizes[last] * k,
                      inputs=[self._coarse_inverse, self._b[last], self._x[last], k], device=d)
        for lvl in range(last - 1, -1, -1):
            n = self.sizes[lvl] * k
            A, b, x, tmp = self._A[lvl], self._b[lvl], self._x[lvl], self._tmp[lvl]
            self._launch(K.WIDE_ADD, self._P[lvl], n, None, self._x[lvl + 1], None, x)
            for sweep in range(self._sweeps(lvl)):
                if fused and lvl == 0 and sweep == self._sweeps(lvl) - 1:
                    wp.launch(K.jacobi_sweep_to64, dim=n, inputs=[*A.args, self._omega_inv_diag[0], x, b, z, k],
                              device=d)
                    return
                # the smoothed result lands in tmp; swap so that x names it for the level above
                self._launch(K.WIDE_JACOBI, A, n, self._omega_inv_diag[lvl], x, b, tmp)
                x, tmp = tmp, x
                self._x[lvl], self._tmp[lvl] = x, tmp
        if self._convert:
            wp.launch(K.to_float64, dim=n0, inputs=[self._x[0], z], device=d)
        else:
            wp.copy(z, self._x[0])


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


class WarpPCG:
    """Preconditioned CG on the pinned matrix, in Warp, both coordinates at once and `batch`
    frames at once (interleaved), warm-started from the previous call's solution (or `guess`).

    preconditioner: 'jacobi' (the plain `cg` solver) or 'amg' (smoothed aggregation), or a
    preconditioner object to share (its `with_batch` gives this batch's work vectors);
    tol: stop when ||r|| <= tol * ||b|| in each coordinate of every frame (default 1e-5 for
    amg, 1e-6 for jacobi); check_every: iterations between residual readbacks (host
    synchronisations) until an iteration count is known; on CUDA each block of iterations is
    captured once as a CUDA graph and replayed; sweeps, strength, drop: the multigrid's
    smoothing sweeps, strength measure and coarse-level lumping (see AMGPreconditioner).
    """

    def __init__(self, system: NormalSystem, device, preconditioner="jacobi", tol: float | None = None,
                 max_iter: int | None = None, check_every: int | None = None, graph: bool = True, batch: int = 1,
                 sweeps: int = 1, strength=STRENGTH, drop: float = DROP):
        self.system = system
        self.device = wp.get_device(device)
        d = self.device
        A = system.pinned_matrix()
        self.n = n = system.n
        self.batch = batch
        self.matrix = _DeviceCSR(A, d)
        if isinstance(preconditioner, str):
            kind = preconditioner
            if kind == "jacobi":
                self.preconditioner = JacobiPreconditioner(A, d, batch)
            else:
                self.preconditioner = AMGPreconditioner(A, d, batch=batch, sweeps=sweeps, strength=strength,
                                                        drop=drop)
        else:
            kind = "jacobi" if isinstance(preconditioner, JacobiPreconditioner) else "amg"
            self.preconditioner = preconditioner.with_batch(batch)
        self.kind = kind
        self.name = "cg" if kind == "jacobi" else kind
        self.free_mask = wp.array(system.free.astype(np.float64), dtype=wp.float64, device=d)
        # ||r|| <= 1e-5 ||b|| leaves vertex errors ~1e-7 of the mesh diameter with multigrid
        # (measured on the gallery pairs), far below a pixel at 8K; Jacobi-PCG gets 1e-6.
        self.tol = tol if tol is not None else (1e-6 if kind == "jacobi" else 1e-5)
        self.max_iter = max_iter or max(100, 10 * n)
        self.check_every = check_every or (16 if kind == "jacobi" else 4)
        self.iterations = 0
        size = n * batch
        self.x = wp.zeros(size, dtype=wp.vec2d, device=d)
        self._r, self._z, self._p, self._ap, self._b = (wp.zeros(size, dtype=wp.vec2d, device=d) for _ in range(5))
        # rz, p.Ap, rz_new, b.b: one vec2d per frame each
        self._scalars = [wp.zeros(batch, dtype=wp.vec2d, device=d) for _ in range(4)]
        self._dot = DeviceDot(n, d, batch)
        self._use_graph = graph and d.is_cuda
        self._graphs = {}
        self._expected = 0  # the previous solve's iteration count: run that many before checking

    def with_batch(self, batch: int) -> "WarpPCG":
        """A solver for `batch` frames at once sharing this one's matrices and hierarchy."""
        return WarpPCG(self.system, self.device, self.preconditioner, self.tol, self.max_iter,
                       self.check_every, self._use_graph, batch)

    def _iterations(self, count: int):
        d, size, k = self.device, self.n * self.batch, self.batch
        r, z, p, ap = self._r, self._z, self._p, self._ap
        rz, pap, rz_new, _ = self._scalars
        for _ in range(count):
            wp.launch(K.csr_matvec, dim=size, inputs=[*self.matrix.args, p, ap, k], device=d)
            self._dot(p, ap, pap)
            wp.launch(K.cg_step_x_r, dim=size, inputs=[rz, pap, p, ap, self.x, r, k], device=d)
            self.preconditioner.apply(r, z)
            self._dot(r, z, rz_new)
            wp.launch(K.cg_step_p, dim=size, inputs=[rz_new, rz, z, p, k], device=d)
            wp.copy(rz, rz_new)
        self._dot(r, r, rz_new)

    def _run_block(self, count: int):
        """`count` CG iterations then the residual norms, as one CUDA graph per count."""
        if not self._use_graph:
            self._iterations(count)
            return
        if count not in self._graphs:
            with wp.ScopedCapture(device=self.device, force_module_load=True) as capture:
                self._iterations(count)
            self._graphs[count] = capture.graph
        wp.capture_launch(self._graphs[count])

    def solve(self, rhs: wp.array, guess: wp.array | None = None, adaptive: bool = True,
              first_check: int | None = None) -> wp.array:
        """rhs: wp.array(dtype=wp.vec2d) of n * batch entries on this device (interleaved;
        gauge entries ignored). Returns the solver's own solution array (overwritten by the
        next call). adaptive=False: check convergence in fixed blocks from the start, so the
        iteration count (and every bit of the result) depends on rhs and guess alone, not on
        earlier solves; first_check: with adaptive=False, the multigrid iterations run before the
        first check (default 8, for a zero start; fewer suit a good guess)."""
        if rhs.device != self.device:
            raise ValueError(f"Incompatible rhs.device: expected {self.device}, got {rhs.device}")
        d, size, k = self.device, self.n * self.batch, self.batch
        b = self._b
        wp.launch(K.scale_rows, dim=size, inputs=[self.free_mask, rhs, b, k], device=d)
        if guess is not None:
            wp.copy(self.x, guess)
        r, z, p = self._r, self._z, self._p
        rz, _, rz_new, bb = self._scalars
        self._dot(b, b, bb)
        # every frame to its own relative tolerance
        threshold = (self.tol * np.maximum(np.sqrt(bb.numpy()), 1e-300)) ** 2
        wp.launch(K.residual, dim=size, inputs=[*self.matrix.args, self.x, b, r, k], device=d)
        self.preconditioner.apply(r, z)
        wp.copy(p, z)
        self._dot(r, z, rz)
        self._dot(r, r, rz_new)
        iterations = 0
        if adaptive:
            # consecutive frames need about as many iterations as the last ones: run most of
            # those without a host check, then check after every single iteration
            ahead = max(0, self._expected - 2)
            step = 1 if ahead else self.check_every
        else:
            # a fixed schedule, so that the count depends on rhs and guess alone: multigrid
            # needs 8-20 iterations from zero on the gallery's meshes, so check after 8, then
            # after each one (a check is one small read back; an iteration at 1M triangles and
            # 8 frames ~1 ms on an H200)
            first = 8 if first_check is None else first_check
            ahead, step = (first, 1) if self.kind == "amg" else (0, self.check_every)
        ahead = min(ahead, self.max_iter)
        if ahead:
            self._run_block(ahead)
            iterations = ahead
        while iterations < self.max_iter and not np.all(rz_new.numpy() <= threshold):
            self._run_block(step)
            iterations += step
        self.iterations = iterations
        if adaptive:
            self._expected = iterations
        return self.x


def make_solver(name: str, system: NormalSystem, device, **options):
    """`auto`: direct on the CPU, amg on CUDA."""
    device = wp.get_device(device)
    if name == "auto":
        name = "amg" if device.is_cuda else "direct"
    if name == "direct":
        return DirectSolver(system)
    if name == "cg":
        return WarpPCG(system, device, preconditioner="jacobi", **options)
    if name == "amg":
        return WarpPCG(system, device, preconditioner="amg", **options)
    raise ValueError(f"unknown solver {name!r}: expected one of {', '.join(SOLVERS)}")
