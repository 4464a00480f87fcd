"""Structured building blocks of the example pairs: vertex grids, quads split into the better
shaped triangles, small transforms."""
from __future__ import annotations

import numpy as np

from gpumorph.mesh.sizes import MAX_EXAMPLE_TRIANGLES
from gpumorph.mesh.validate import doubled_signed_areas

DEFAULT_TRIANGLES = 2000
# Fraction of one spoke step that the twist may turn a ring against its neighbour: below 1 for
# a margin, and off 1 so the sheared spokes do not line up again into a moiré.
SHEAR_MARGIN = 0.8


def count_triangles(triangles) -> int:
    """The requested triangle count as a positive int of at most MAX_EXAMPLE_TRIANGLES, with a
    message naming the argument."""
    if isinstance(triangles, bool) or not isinstance(triangles, (int, np.integer)):
        raise ValueError(f"triangles must be a positive integer, got {triangles!r}")
    if triangles < 1:
        raise ValueError(f"triangles must be a positive integer, got {triangles}")
    if triangles > MAX_EXAMPLE_TRIANGLES:
        raise ValueError(f"triangles {int(triangles):,} is more than the largest example, "
                         f"{MAX_EXAMPLE_TRIANGLES:,} triangles")
    return int(triangles)


def grid_quads(nu: int, nv: int, *, periodic_u: bool = False, periodic_v: bool = False,
                first: int = 0) -> np.ndarray:
    """Quads of an ``nu x nv`` vertex grid with vertex ``(iu, iv)`` at index ``first + iu*nv + iv``.

    Returns (k, 4) int64: ``(iu, iv), (iu+1, iv), (iu+1, iv+1), (iu, iv+1)``, counter-clockwise
    wherever the vertex map is orientation preserving in (u, v). A periodic direction wraps
    around (its last vertex connects to its first).
    """
    cu = nu if periodic_u else nu - 1
    cv = nv if periodic_v else nv - 1
    iu, iv = np.meshgrid(np.arange(cu, dtype=np.int64), np.arange(cv, dtype=np.int64),
                         indexing="ij")
    iu, iv = iu.ravel(), iv.ravel()
    iu1 = (iu + 1) % nu
    iv1 = (iv + 1) % nv
    return first + np.stack([iu * nv + iv, iu1 * nv + iv, iu1 * nv + iv1, iu * nv + iv1], axis=1)


def split_quads(quads: np.ndarray, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Split each counter-clockwise quad (k, 4) into two triangles; returns (2k, 3) int64.

    Of the two diagonals, take the one whose worse triangle has the larger target/source area
    ratio (det A_T), among those whose triangles are both positive in the source. For sheared
    targets this picks the diagonal that runs with the shear, the difference between a clean
    target and a folded one.
    """
    a, b, c, d = quads.T
    # Doubled signed areas of abc, acd (diagonal ac) and abd, bcd (diagonal bd).
    corners = [np.stack(t, axis=1) for t in ((a, b, c), (a, c, d), (a, b, d), (b, c, d))]
    p_abc, p_acd, p_abd, p_bcd = (doubled_signed_areas(P, T) for T in corners)
    q_abc, q_acd, q_abd, q_bcd = (doubled_signed_areas(Q, T) for T in corners)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio_ac = np.minimum(q_abc / p_abc, q_acd / p_acd)
        ratio_bd = np.minimum(q_abd / p_abd, q_bcd / p_bcd)
    score_ac = np.where((p_abc > 0) & (p_acd > 0), ratio_ac, -np.inf)
    score_bd = np.where((p_abd > 0) & (p_bcd > 0), ratio_bd, -np.inf)
    # Ties (a rigid target, a flat shear) keep diagonal ac, not whichever rounding favours.
    bd = score_bd > score_ac + 1e-9
    F = np.empty((len(quads), 2, 3), dtype=np.int64)
    # Interleaved, so the two halves of a quad (and neighbouring quads) stay neighbours in order.
    F[:, 0, 0], F[:, 0, 1], F[:, 0, 2] = a, b, np.where(bd, d, c)
    F[:, 1, 0], F[:, 1, 1], F[:, 1, 2] = np.where(bd, b, a), c, d
    return F.reshape(-1, 3)


def outer_rim_first(F: np.ndarray) -> np.ndarray:
    """The triangles of a polar grid built from the centre out, in reverse order.

    Triangle 0 is the default BFS root, whose angle is taken in (-pi, pi]: with the fixed outer
    rim first, the part that does not move keeps angle ~0 instead of spinning a full turn.
    """
    return np.ascontiguousarray(F[::-1])


def rotate(X: np.ndarray, angle) -> np.ndarray:
    """Rotate points (n, 2) counter-clockwise about the origin by ``angle`` (scalar or (n,))."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * X[:, 0] - s * X[:, 1], s * X[:, 0] + c * X[:, 1]], axis=1)


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)
