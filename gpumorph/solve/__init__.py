"""The normal matrix of the ARAP energy, built once, and the solvers of its per-frame systems.

Every solver has one face: `solve(rhs, guess=None, adaptive=True, first_check=None)` takes an
interleaved vec2d right-hand side of n * batch entries on the morph's device and returns
(solution on that device, SolveInfo); `with_batch(k)` gives one for k frames at once sharing
the factorization or hierarchy; `iterative` says whether guesses help.

- `direct`: scipy's SuperLU of the reduced (gauge rows removed) matrix, factored once, float64
  on the host. The CPU reference and the CPU default.
- `cg`: Jacobi-preconditioned conjugate gradients in Warp kernels.
- `amg`: the same CG with a smoothed-aggregation multigrid V-cycle as preconditioner: iterations
  that do not grow with the mesh. The CUDA default.
"""
from __future__ import annotations

import warp as wp

from gpumorph.solve.direct import DIRECT_TOLERANCE, DirectSolver
from gpumorph.solve.hierarchy import (
    DROP,
    STRENGTH,
    Level,
    aggregation_hierarchy,
    jacobi_spectral_radius,
    lump_weak_entries,
    signed_strength,
    strength_matrix,
)
from gpumorph.solve.info import SolveInfo
from gpumorph.solve.multigrid import COARSE_LEVEL, COARSE_SWEEPS, AMGPreconditioner, DeviceLevel
from gpumorph.solve.pcg import DEFAULT_TOLERANCE, JacobiPreconditioner, WarpPCG
from gpumorph.solve.reductions import DeviceDot
from gpumorph.solve.sparse import WIDE_BLOCK, WIDE_ROWS, DeviceCSR
from gpumorph.solve.system import NormalSystem

SOLVERS = ("auto", "direct", "cg", "amg")

__all__ = [
    "COARSE_LEVEL", "COARSE_SWEEPS", "DEFAULT_TOLERANCE", "DIRECT_TOLERANCE", "DROP", "SOLVERS", "STRENGTH",
    "WIDE_BLOCK", "WIDE_ROWS", "AMGPreconditioner", "DeviceCSR", "DeviceDot", "DeviceLevel", "DirectSolver",
    "JacobiPreconditioner", "Level", "NormalSystem", "SolveInfo", "WarpPCG", "aggregation_hierarchy",
    "jacobi_spectral_radius", "lump_weak_entries", "make_solver", "signed_strength", "strength_matrix",
]


def make_solver(name: str, system: NormalSystem, device, **options):
    """The solver `name` for `system` on `device`; `auto`: direct on the CPU, amg on CUDA.
    options: the iterative solvers' keyword arguments (see WarpPCG); the direct solver takes none."""
    device = wp.get_device(device)
    if name == "auto":
        name = "amg" if device.is_cuda else "direct"
    if name == "direct":
        if options:
            raise ValueError(f"the direct solver takes no solver options, got {', '.join(sorted(options))}")
        return DirectSolver(system, device)
    if name == "cg":
        return WarpPCG(system, device, preconditioner="jacobi", **options)
    if name == "amg":
        return WarpPCG(system, device, preconditioner="amg", **options)
    raise ValueError(f"unknown solver {name!r}: expected one of {', '.join(SOLVERS)}")
