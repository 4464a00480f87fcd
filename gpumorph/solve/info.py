"""What every solver returns with its solution: the verdict of the solve."""
from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class SolveInfo:
    """iterations: CG iterations (1 for a direct solve); residual: the largest relative residual
    ||b - A x|| / ||b|| over the coordinates and frames solved; tolerance: the residual the
    solver promises; converged: residual <= tolerance."""

    iterations: int
    residual: float
    tolerance: float
    converged: bool

    def as_dict(self) -> dict:
        return asdict(self)
