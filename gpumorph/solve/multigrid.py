"""One V-cycle of a smoothed-aggregation hierarchy, applied with Warp kernels: the multigrid
preconditioner of CG."""
from __future__ import annotations

import copy
import importlib.util
import time

import numpy as np
import scipy.sparse as sp
import warp as wp

from gpumorph.kernels import solver_kernels as K
from gpumorph.solve.device_hierarchy import DeviceLevelData, device_aggregation_hierarchy
from gpumorph.solve.hierarchy import DROP, STRENGTH, Level, aggregation_hierarchy
from gpumorph.solve.sparse import WIDE_BLOCK, DeviceCSR, narrowed

HIERARCHIES = ("auto", "host", "device")
# Levels are coarsened until at most MAX_COARSE rows remain, then solved by a dense inverse;
# on CUDA from LARGE_ROWS rows on, until at most MAX_COARSE_LARGE. On the polar vortex at 1M
# triangles (one H200, 2026-12-20, the tiled dense kernel) 2,500 drops the two smallest of 7
# levels: 1.87 against 2.37 ms a frame in an export, 8.2 against 10.5 ms one frame alone, 7.0
# against 7.6 iterations a block, and the set-up within 0.1 s. Small meshes keep the small
# level, and so does the CPU device, where the gain was not measured and the 2,074-row inverse
# took 0.8 s more set-up (the 2-core CPU machine).
MAX_COARSE, MAX_COARSE_LARGE, LARGE_ROWS = 400, 2500, 250_000


def default_max_coarse(rows: int, cuda: bool) -> int:
    """The coarsest level's bound for a matrix of `rows` rows: MAX_COARSE, or MAX_COARSE_LARGE
    on CUDA from LARGE_ROWS rows on."""
    return MAX_COARSE_LARGE if cuda and rows >= LARGE_ROWS else MAX_COARSE


# What 'auto' builds on CUDA (with the signed or symmetric strength measure): the device build,
# whose tests pass on cuda:0 and which builds the hierarchy 1.5-2.8x faster than the host at 1M
# and 4M triangles, with the same levels and the same frame bits across processes
# (BENCHMARKS.md, eighth session). On the CPU device 'auto' builds on the host.
AUTO_HIERARCHY = "device"

# Levels from COARSE_LEVEL down (a small share of the rows) get COARSE_SWEEPS smoothing sweeps
# each way: a weak coarse correction is what made the iterations grow with the mesh, and those
# levels cost little.
COARSE_LEVEL, COARSE_SWEEPS = 2, 4


def device_strength(strength) -> tuple[float, bool] | None:
    """(theta, signed) of a strength measure the device build takes ('signed' or pyamg's
    'symmetric', with at most a theta option), or None for another measure."""
    name, options = (strength, {}) if isinstance(strength, str) else strength
    if name not in ("signed", "symmetric") or set(options) - {"theta"}:
        return None
    return float(options.get("theta", 0.0)), name == "signed"


# Threads a block of the coarsest level's dense product (one block per row and frame): read
# at each launch, so a benchmark can set it (bench_morph.py --dense-block).
DENSE_BLOCK = WIDE_BLOCK

# Up to this many rows the coarsest level's inverse is the pseudo-inverse (an SVD); above, a
# Cholesky inverse, several times faster (2,074 rows on the CPU machine: 0.46 s against 3.4 s).
PINV_ROWS = 1000


def coarse_inverse(C: np.ndarray) -> np.ndarray:
    """The coarsest level's dense inverse, made exactly symmetric: the pseudo-inverse up to
    PINV_ROWS rows, else by Cholesky (the level is SPD, a Galerkin product of the pinned
    matrix), the pseudo-inverse again where Cholesky fails (a numerically singular level)."""
    if len(C) <= PINV_ROWS:
        inverse = np.linalg.pinv(C)
    else:
        from scipy.linalg import lapack

        # LAPACK's Cholesky factor, then the inverse from it (potri: the upper triangle), about
        # 1.4x faster than solving against the identity (2,074 rows on the CPU machine: 0.53
        # against 0.75 s)
        factor, info = lapack.dpotrf(np.asarray(C, dtype=np.float64), lower=False)
        upper, info_inverse = lapack.dpotri(factor, lower=False) if info == 0 else (None, 1)
        if info_inverse == 0:
            inverse = np.triu(upper) + np.triu(upper, 1).T
        else:  # not positive definite in floating point: a numerically singular level
            inverse = np.linalg.pinv(C)
    return 0.5 * (inverse + inverse.T)


class DeviceLevel:
    """Level l of the cycle on the device: its matrix A, prolongation P and restriction R, the
    damped Jacobi weights 4 / (3 rho(D^-1 A)) / a_ii, its size; shared by every batch size."""

    def __init__(self, level: Level | DeviceLevelData, device, scalar):
        self.size = level.A.shape[0]
        # damping 4/(3 rho) keeps Jacobi a smoother for the high frequencies
        if isinstance(level, DeviceLevelData):
            self.omega_inv_diag = level.weights if scalar == wp.float64 else narrowed(level.weights)
            self.A, self.P, self.R = (DeviceCSR.from_device(M, scalar) for M in (level.A, level.P, level.R))
        else:
            self.omega_inv_diag = wp.array((4.0 / (3.0 * level.rho)) / level.A.diagonal(), dtype=scalar,
                                           device=device)
            self.A = DeviceCSR(level.A, device, scalar)
            self.P = DeviceCSR(level.P, device, scalar)
            self.R = DeviceCSR(level.R, device, scalar)


class _Work:
    """A level's work vectors for one batch size: right-hand side b, iterate x, spare tmp."""

    def __init__(self, size: int, batch: int, vector, device):
        self.b, self.x, self.tmp = (wp.zeros(size * batch, dtype=vector, device=device) for _ in range(3))


class AMGPreconditioner:
    """One V-cycle of a smoothed-aggregation hierarchy (built once on the host, see
    `aggregation_hierarchy`), applied with Warp kernels: damped Jacobi sweeps before and after
    each coarse correction (symmetric, so CG stays valid), a dense inverse on the coarsest level.

    precision: 'float32' (default: the cycle moves half the bytes; CG itself stays float64,
    so the solution's accuracy is unchanged, only the preconditioner is rounded) or 'float64'.
    batch: frames per application (interleaved vectors, see kernels/solver_kernels.py).
    max_coarse: coarsen until at most this many rows remain (default: default_max_coarse of A's
    rows on this device), then apply the dense inverse of that level (coarse_inverse).
    sweeps: damped Jacobi sweeps before and after each coarse correction on the two finest
    levels (default 1); the coarser levels take COARSE_SWEEPS (or `sweeps` if more).
    strength: the strength-of-connection measure, a name ('signed', see
    hierarchy.signed_strength with its lonely rows linked, hierarchy.link_lonely_rows, or one
    of pyamg's: 'symmetric', 'classical', 'evolution') or (name, options); default STRENGTH,
    signed with theta 0.1. drop: the coarse operators'
    entries under drop sqrt(a_ii a_jj) are lumped onto the diagonal (default DROP; 0 keeps them
    exact). hierarchy: where the hierarchy is built: 'host' (`aggregation_hierarchy`, pyamg's
    parts: the reference), 'device' (`device_aggregation_hierarchy`, Warp kernels on `device`;
    the signed and symmetric strength measures only) or 'auto' (default: 'device' on CUDA,
    'host' on the CPU device and for the measures the device build does not take; see
    AUTO_HIERARCHY).
    `self.hierarchy` says which was used. aggregation: how the
    device-built hierarchy aggregates: 'host' (default: pyamg's greedy pass on the strength
    graph, the host build's aggregates) or 'device' (a parallel distance-2 independent set of
    hashed priorities: larger aggregates, more iterations; see device_hierarchy.aggregate).
    """

    def __init__(self, A: sp.csr_matrix, device, max_coarse: int | None = None, precision: str = "float32",
                 batch: int = 1, sweeps: int = 1, strength=STRENGTH, drop: float = DROP, hierarchy: str = "auto",
                 aggregation: str = "host"):
        if importlib.util.find_spec("pyamg") is None:  # pragma: no cover - pyamg is a dependency
            raise ImportError("the 'amg' solver needs pyamg: pip install pyamg")
        if precision not in ("float32", "float64"):
            raise ValueError(f"precision must be 'float32' or 'float64', got {precision!r}")
        if int(sweeps) < 1:
            raise ValueError(f"sweeps must be at least 1, got {sweeps!r}")
        if max_coarse is None:
            max_coarse = default_max_coarse(A.shape[0], wp.get_device(device).is_cuda)
        if int(max_coarse) < 1:
            raise ValueError(f"max_coarse must be at least 1, got {max_coarse!r}")
        max_coarse = int(max_coarse)
        self.sweeps = int(sweeps)
        self.coarse_sweeps = max(self.sweeps, COARSE_SWEEPS)
        self.device = device
        self.strength = strength
        if hierarchy not in HIERARCHIES:
            raise ValueError(f"hierarchy must be one of {', '.join(HIERARCHIES)}, got {hierarchy!r}")
        measure = device_strength(strength)
        if hierarchy == "device" and measure is None:
            raise ValueError("the device-built hierarchy takes the signed or symmetric strength measure only, "
                             f"got {strength!r}")
        if hierarchy == "auto":
            hierarchy = AUTO_HIERARCHY if wp.get_device(device).is_cuda and measure is not None else "host"
        if aggregation not in ("host", "device"):
            raise ValueError(f"aggregation must be 'host' or 'device', got {aggregation!r}")
        if aggregation == "device" and hierarchy != "device":
            raise ValueError("aggregation='device' is the device-built hierarchy's: pass hierarchy='device' too")
        self.hierarchy = hierarchy
        started = time.perf_counter()
        if hierarchy == "device":
            theta, signed = measure
            levels, coarse = device_aggregation_hierarchy(A, device, theta, max_coarse, drop=drop,
                                                          aggregation=aggregation, signed=signed)
        else:
            levels, coarse = aggregation_hierarchy(A, strength, max_coarse, drop=drop)
        built = time.perf_counter()
        if not levels:
            # one level: the preconditioner is the dense inverse itself, and rounding it to float32
            # ruins it for ill-conditioned matrices (slivers), at no saving on a mesh this small
            precision = "float64"
        self.precision = precision
        self._scalar, self._vector = (wp.float32, wp.vec2f) if precision == "float32" else (wp.float64, wp.vec2d)
        self.device_levels = [DeviceLevel(level, device, self._scalar) for level in levels]
        self.levels = len(levels) + 1
        self.sizes = [level.size for level in self.device_levels] + [coarse.shape[0]]
        self._coarse_inverse = wp.array(coarse_inverse(coarse.toarray()), dtype=self._scalar, device=device)
        self._unused = wp.zeros(1, dtype=self._scalar, device=device)  # for the weights wide_rows does not read
        self._convert = precision == "float32"
        self._allocate(batch)
        # seconds (host clock; device work queued by then may finish later)
        self.setup_seconds = {"hier": built - started, "upload": time.perf_counter() - built}

    def matrices(self) -> list[DeviceCSR]:
        """Every device matrix of the cycle (A, R and P of each level but the coarsest)."""
        return [M for level in self.device_levels for M in (level.A, level.R, level.P)]

    def _allocate(self, batch: int) -> None:
        self.batch = batch
        self._work = [_Work(n, batch, self._vector, self.device) for n in self.sizes]

    def with_batch(self, batch: int) -> "AMGPreconditioner":
        """The same hierarchy (shared device matrices) with work vectors for `batch` frames."""
        other = copy.copy(self)
        other._allocate(batch)
        return other

    def _sweeps(self, level: int) -> int:
        return self.sweeps if level < COARSE_LEVEL else self.coarse_sweeps

    def _launch(self, mode: int, M: DeviceCSR, n: int, weights, x, b, out, out2=None) -> None:
        """One CSR kernel of the V-cycle on n entries: `mode` a K.WIDE_* name of what it does,
        through wide_rows for matrices with long rows when the cycle serves one frame (with
        several frames, neighbouring threads of the thread-per-row kernel share a row's reads),
        else the one-thread-a-row kernel."""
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

    def _dense(self, x, y, n: int) -> None:
        """y = C^-1 x on the coarsest level's n entries (rows times frames)."""
        wp.launch_tiled(K.dense_matvec, dim=[n], inputs=[self._coarse_inverse, x, y, self.batch],
                        block_dim=DENSE_BLOCK, device=self.device)

    def apply(self, r: wp.array, z: wp.array) -> None:
        """z = M^-1 r for float64 r, z."""
        d, k = self.device, self.batch
        last = len(self.sizes) - 1
        work, levels = self._work, self.device_levels
        n0 = self.sizes[0] * k
        # float32 cycles of several levels read r and write z at the finest level's first and
        # last sweeps; otherwise r is converted (or copied) first and z last
        fused = self._convert and last > 0
        if not fused:
            if self._convert:
                wp.launch(K.to_float32, dim=n0, inputs=[r, work[0].b], device=d)
            else:
                wp.copy(work[0].b, r)
        if last == 0:  # a mesh small enough for one level: the dense inverse is the preconditioner
            self._dense(work[0].b, work[0].x, n0)
        for lvl in range(last):
            n = self.sizes[lvl] * k
            level, w = levels[lvl], work[lvl]
            if fused and lvl == 0:
                wp.launch(K.presmooth_residual_from64, dim=n,
                          inputs=[*level.A.args, level.omega_inv_diag, r, w.b, w.x, w.tmp, k], device=d)
            else:
                self._launch(K.WIDE_PRESMOOTH, level.A, n, level.omega_inv_diag, w.b, None, w.x, w.tmp)
            for _ in range(self._sweeps(lvl) - 1):
                # the further sweeps land in tmp, which then names the free buffer
                self._launch(K.WIDE_JACOBI, level.A, n, level.omega_inv_diag, w.x, w.b, w.tmp)
                w.x, w.tmp = w.tmp, w.x
            if self._sweeps(lvl) > 1:
                # the last sweep's residual, which the restriction takes (the earlier ones were
                # never read: a jacobi sweep forms its own b - A x)
                self._launch(K.WIDE_RESIDUAL, level.A, n, None, w.x, w.b, w.tmp)
            self._launch(K.WIDE_MATVEC, level.R, self.sizes[lvl + 1] * k, None, w.tmp, None, work[lvl + 1].b)
        if last > 0:
            self._dense(work[last].b, work[last].x, self.sizes[last] * k)
        for lvl in range(last - 1, -1, -1):
            n = self.sizes[lvl] * k
            level, w = levels[lvl], work[lvl]
            self._launch(K.WIDE_ADD, level.P, n, None, work[lvl + 1].x, None, w.x)
            for sweep in range(self._sweeps(lvl)):
                if fused and lvl == 0 and sweep == self._sweeps(lvl) - 1:
                    wp.launch(K.jacobi_sweep_to64, dim=n,
                              inputs=[*level.A.args, level.omega_inv_diag, w.x, w.b, z, k], device=d)
                    return
                # the smoothed result lands in tmp; swap so that x names it for the level above
                self._launch(K.WIDE_JACOBI, level.A, n, level.omega_inv_diag, w.x, w.b, w.tmp)
                w.x, w.tmp = w.tmp, w.x
        if self._convert:
            wp.launch(K.to_float64, dim=n0, inputs=[work[0].x, z], device=d)
        else:
            wp.copy(z, work[0].x)
