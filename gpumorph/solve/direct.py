"""The direct solver: a sparse LU of the reduced normal matrix, factored once, float64 on the
host. The CPU reference and the CPU default."""
from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla
import warp as wp

from gpumorph.solve.info import SolveInfo
from gpumorph.solve.system import NormalSystem

# A backward-stable LU of an SPD matrix leaves residuals near machine precision times the
# condition number; the iterative solvers' default (the same vertex accuracy) is the bar: more
# means the factorization is numerically singular for this mesh.
DIRECT_TOLERANCE = 1e-6


class DirectSolver:
    """SuperLU (symmetric mode, an AMD ordering of A^T + A) of L without its gauge rows.

    Takes and returns interleaved vec2d arrays of n * batch entries on `device`, like the
    iterative solvers; the factorization itself lives on the host.
    """

    name = "direct"
    iterative = False  # initial guesses are of no use to it

    def __init__(self, system: NormalSystem, device="cpu", batch: int = 1, factor=None, reduced=None):
        self.system = system
        self.device = wp.get_device(device)
        self.batch = int(batch)
        self._free = np.flatnonzero(system.free)
        self._reduced = reduced if reduced is not None else system.reduced_matrix()
        # symmetric mode with an AMD ordering: these matrices are SPD, no pivoting needed
        self._lu = factor if factor is not None else spla.splu(
            self._reduced, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
        self.tol = DIRECT_TOLERANCE
        self._x = wp.zeros(system.n * self.batch, dtype=wp.vec2d, device=self.device)

    def with_batch(self, batch: int) -> "DirectSolver":
        """A solver for `batch` frames at once sharing this one's factorization."""
        return DirectSolver(self.system, self.device, batch, self._lu, self._reduced)

    def solve_host(self, rhs: np.ndarray) -> tuple[np.ndarray, SolveInfo]:
        """rhs: (n, c) float64 -> (X (n, c) with X = 0 at the gauge vertices, info)."""
        b = np.ascontiguousarray(rhs[self._free])
        x = self._lu.solve(b)
        r = b - self._reduced @ x
        norms = np.linalg.norm(b, axis=0)
        relative = np.linalg.norm(r, axis=0) / np.where(norms > 0, norms, 1.0)
        residual = float(relative.max()) if relative.size else 0.0
        if not np.all(np.isfinite(x)):
            residual = float("inf")
        X = np.zeros((self.system.n, rhs.shape[1]))
        X[self._free] = x
        return X, SolveInfo(1, residual, self.tol, bool(residual <= self.tol))

    def solve(self, rhs: wp.array, guess=None, adaptive: bool = True, first_check=None):
        """rhs: wp.array(dtype=wp.vec2d), n * batch entries interleaved on this device (gauge
        entries ignored) -> (the solver's own solution array, overwritten by the next call;
        SolveInfo). guess, adaptive and first_check are the iterative solvers' and unused."""
        if rhs.device != self.device:
            raise ValueError(f"Incompatible rhs.device: expected {self.device}, got {rhs.device}")
        n, k = self.system.n, self.batch
        b = rhs.numpy().reshape(n, k * 2)  # columns: frame 0 x, frame 0 y, frame 1 x, ...
        X, info = self.solve_host(b)
        wp.copy(self._x, wp.array(X.reshape(n * k, 2), dtype=wp.vec2d, device=self.device))
        return self._x, info
