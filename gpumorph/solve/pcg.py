"""Preconditioned conjugate gradients in Warp kernels: both coordinates and a batch of frames
at once, on the pinned normal matrix."""
from __future__ import annotations

import copy
import math
import numbers
import time

import numpy as np
import scipy.sparse as sp
import warp as wp

from gpumorph.arguments import is_whole
from gpumorph.kernels import solver_kernels as K
from gpumorph.solve.hierarchy import DROP, STRENGTH
from gpumorph.solve.info import SolveInfo
from gpumorph.solve.multigrid import AMGPreconditioner
from gpumorph.solve.reductions import DeviceDot
from gpumorph.solve.sparse import DeviceCSR
from gpumorph.solve.system import NormalSystem

# ||r|| <= tol ||b|| in every coordinate of every frame, by preconditioner
DEFAULT_TOLERANCE = {"jacobi": 1e-7, "amg": 1e-6}


def _check_options(tol, max_iter, check_every) -> None:
    """ValueError naming the option unless tol is None or a finite number > 0, and max_iter and
    check_every None or whole numbers >= 1 (0 would silently mean the default)."""
    if tol is not None and (isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not 0 < tol < math.inf):
        raise ValueError(f"solver option tol must be a finite number > 0, got {tol!r}")
    for name, value in (("max_iter", max_iter), ("check_every", check_every)):
        if value is not None and (not is_whole(value) or value < 1):
            raise ValueError(f"solver option {name} must be a whole number >= 1, got {value!r}")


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



class WarpPCG:
    """Preconditioned CG on the pinned matrix, in Warp, both coordinates at once and `batch`
    frames at once (interleaved), warm-started from the previous call's solution (or `guess`).

    preconditioner: 'jacobi' (the plain `cg` solver) or 'amg' (smoothed aggregation), or a
    preconditioner object to share (its `with_batch` gives this batch's work vectors);
    tol: stop when ||r|| <= tol * ||b|| in each coordinate of every frame (default
    DEFAULT_TOLERANCE); max_iter: the iterations after which a solve stops, converged or not
    (its SolveInfo says which); check_every: iterations between residual readbacks (host
    synchronisations) until an iteration count is known; on CUDA each block of iterations is
    captured once as a CUDA graph and replayed; sweeps, strength, drop, hierarchy,
    aggregation, max_coarse: the multigrid's smoothing sweeps, strength measure and coarse-level
    lumping, where its hierarchy is built and how it aggregates there, and the size of its
    coarsest level (see AMGPreconditioner).
    """

    iterative = True  # starts from a guess: earlier frames or key frames help

    def __init__(self, system: NormalSystem, device, preconditioner="jacobi", tol: float | None = None,
                 max_iter: int | None = None, check_every: int | None = None, graph: bool = True, batch: int = 1,
                 sweeps: int = 1, strength=STRENGTH, drop: float = DROP, hierarchy: str = "auto",
                 aggregation: str = "host", max_coarse: int | None = None):
        _check_options(tol, max_iter, check_every)
        self.system = system
        self.device = wp.get_device(device)
        d = self.device
        started = time.perf_counter()
        A = system.pinned_matrix()
        self.setup_seconds = {"pinned": time.perf_counter() - started}
        self.n = n = system.n
        self.batch = batch
        self.matrix = DeviceCSR(A, d)
        if isinstance(preconditioner, str):
            kind = preconditioner
            if kind == "jacobi":
                self.preconditioner = JacobiPreconditioner(A, d, batch)
            else:
                self.preconditioner = AMGPreconditioner(A, d, batch=batch, sweeps=sweeps, strength=strength,
                                                        drop=drop, hierarchy=hierarchy, aggregation=aggregation,
                                                        max_coarse=max_coarse)
        else:
            kind = "jacobi" if isinstance(preconditioner, JacobiPreconditioner) else "amg"
            self.preconditioner = preconditioner.with_batch(batch)
        self.kind = kind
        self.setup_seconds.update(getattr(self.preconditioner, "setup_seconds", {}))
        self.name = "cg" if kind == "jacobi" else kind
        self.free_mask = wp.array(system.free.astype(np.float64), dtype=wp.float64, device=d)
        # the defaults keep the vertices within 1e-6 of the mesh diameter of the direct solution
        # on every gallery pair (tests/test_morph.py checks it; BENCHMARKS.md has the margins)
        self.tol = tol if tol is not None else DEFAULT_TOLERANCE[kind]
        self.max_iter = max_iter or max(100, 10 * n)
        self.check_every = check_every or (16 if kind == "jacobi" else 4)
        self._use_graph = graph and d.is_cuda
        self._allocate(batch)

    def _allocate(self, batch: int) -> None:
        """The vectors, scalars and reductions of `batch` frames (the matrices are shared)."""
        d, self.batch = self.device, batch
        self.iterations = 0
        size = self.n * batch
        self.x = wp.zeros(size, dtype=wp.vec2d, device=d)
        self._r, self._z, self._p = (wp.zeros(size, dtype=wp.vec2d, device=d) for _ in range(3))
        # one buffer holds b (dead once the first residual is formed), z = M^-1 r (dead once p
        # is updated) and A p (written next, dead once x and r are): two vectors fewer
        self._ap = self._b = self._z
        # rz, p.Ap, rz_new, b.b: one vec2d per frame each
        self._scalars = [wp.zeros(batch, dtype=wp.vec2d, device=d) for _ in range(4)]
        self._dot = DeviceDot(self.n, d, batch)
        self._graphs = {}
        self._expected = 0  # the previous solve's iteration count: run that many before checking

    def with_batch(self, batch: int) -> "WarpPCG":
        """A solver for `batch` frames at once sharing this one's matrices and hierarchy (the
        normal matrix is not copied: one device copy serves every batch size)."""
        other = copy.copy(self)
        other.preconditioner = self.preconditioner.with_batch(batch)
        other._allocate(batch)
        return other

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
              first_check: int | None = None) -> tuple[wp.array, SolveInfo]:
        """rhs: wp.array(dtype=wp.vec2d) of n * batch entries on this device (interleaved;
        gauge entries ignored). Returns the solver's own solution array (overwritten by the
        next call) and the SolveInfo of this solve. adaptive=False: check convergence in fixed
        blocks from the start, so the iteration count (and every bit of the result) depends on rhs
        and guess alone, not on earlier solves; first_check: with adaptive=False, the multigrid
        iterations run before the first check (default 8, for a zero start; fewer suit a good
        guess)."""
        if rhs.device != self.device:
            raise ValueError(f"Incompatible rhs.device: expected {self.device}, got {rhs.device}")
        d, size, k = self.device, self.n * self.batch, self.batch
        b = self._b
        wp.launch(K.scale_rows, dim=size, inputs=[self.free_mask, rhs, b, k], device=d)
        if guess is not None and guess is not self.x:  # FrameBatch writes its guesses into x itself
            wp.copy(self.x, guess)
        r, z, p = self._r, self._z, self._p
        rz, _, rz_new, bb = self._scalars
        self._dot(b, b, bb)
        # every frame to its own relative tolerance
        norms = np.maximum(np.sqrt(bb.numpy()), 1e-300)
        threshold = (self.tol * norms) ** 2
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
            # needs at least 8 iterations from zero on the gallery's meshes, so check after 8,
            # then after each one (a check is one small read back)
            first = 8 if first_check is None else first_check
            ahead, step = (first, 1) if self.kind == "amg" else (0, self.check_every)
        ahead = min(ahead, self.max_iter)
        if ahead:
            self._run_block(ahead)
            iterations = ahead
        rr = rz_new.numpy()
        while iterations < self.max_iter and not np.all(rr <= threshold):
            count = min(step, self.max_iter - iterations)
            self._run_block(count)
            iterations += count
            rr = rz_new.numpy()
        self.iterations = iterations
        if adaptive:
            self._expected = iterations
        residual = float(np.max(np.sqrt(rr) / norms)) if rr.size else 0.0
        return self.x, SolveInfo(iterations, residual, self.tol, bool(np.all(rr <= threshold)))
