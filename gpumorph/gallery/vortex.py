"""The vortex: a square whose interior is twisted about its centre, on a graded polar mesh or
an even grid (the benchmark case)."""
from __future__ import annotations

import numpy as np

from gpumorph.gallery.grids import (
    DEFAULT_TRIANGLES,
    SHEAR_MARGIN,
    count_triangles,
    grid_quads,
    outer_rim_first,
    rotate,
    smoothstep,
    split_quads,
)
from gpumorph.mesh import MeshPair

def _vortex_falloff(r: np.ndarray, radius: float) -> np.ndarray:
    """f(r): 1 at the centre, 0 from ``radius`` on, C1 (flat at both ends)."""
    return 1.0 - smoothstep(r / radius)


def _vortex_rings_per_spoke(twist: float) -> float:
    """Rings needed inside the twist zone per spoke: the turn between neighbouring rings,
    twist * max|f'| * spacing (max|f'| = 1.5 / r_v), stays within a spoke step 2π/spokes;
    and rings no sparser than the spokes at r_v (spokes / 2π)."""
    return max(abs(twist) * 1.5 / (2.0 * np.pi * SHEAR_MARGIN), 1.0 / (2.0 * np.pi))


def _vortex_radii(spokes: int, twist: float, r_v: float) -> np.ndarray:
    """Ring parameters rho in (0, 1] for the polar vortex: (rings,) float64.

    Evenly spaced inside the twist zone rho <= r_v; outside it (no twist, rings blending into
    the square) the spacing grows by 1.2 per ring up to the spokes' spacing at r_v, so the
    corners do not take a share of thin rings.
    """
    inner = max(1, int(np.ceil(_vortex_rings_per_spoke(twist) * spokes - 1e-9)))
    h = r_v / inner
    cap = r_v * 2.0 * np.pi / spokes
    growth = 1.2
    growing = int(np.ceil(np.log(max(cap / h, 1.0)) / np.log(growth)))
    most = growing + int(np.ceil((1.0 - r_v) / cap)) + 2
    spacing = np.minimum(h * growth ** np.arange(1, most + 1), cap)
    outer = int(np.searchsorted(np.cumsum(spacing), 1.0 - r_v)) + 1
    spacing = spacing[:outer] * ((1.0 - r_v) / spacing[:outer].sum())
    rho = np.concatenate([np.linspace(0.0, r_v, inner + 1)[1:], r_v + np.cumsum(spacing)])
    rho[-1] = 1.0  # exactly on the square
    return rho


def vortex(triangles: int = DEFAULT_TRIANGLES, twist: float = 3.0 * np.pi, *,
           layout: str = "polar") -> MeshPair:
    """The square ``[-1, 1]^2`` and the same square with its interior twisted by ``twist``.

    Each target vertex is the source vertex turned about the centre by ``twist f(r)``, with
    ``f = 1 - smoothstep(r / r_v)``: 1 at the centre, 0 at and beyond ``r_v``, the boundary
    fixed.

    ``layout="polar"`` (default): ``nr`` rings of ``na`` vertices (``na`` a multiple of 8, so
    spokes hit the corners) around a centre vertex; evenly spaced circles inside ``r_v = 0.8``,
    then fewer, wider rings blending into the square's boundary. The twist slides the circles
    along themselves, and there are enough of them that it turns neighbours by less than one
    spoke step, so the target has no inverted triangle at any size. Vertices ``1 + nr na``,
    triangles ``na (2 nr - 1)``.

    ``layout="grid"``: the Cartesian ``k x k`` vertex grid of the square, ``r_v = 1`` (the
    inscribed circle). Simple and regular, but the twist shears its cells: at ``twist = 3π`` the
    target is free of inverted triangles only from about 130k triangles on (``pair.inverted``
    lists them below that). Vertices ``k^2``, triangles ``2 (k-1)^2``.

    Returns MeshPair with source/target (n, 2) float64, triangles (m, 3) int64.
    """
    m = count_triangles(triangles)
    twist = float(twist)
    if layout == "grid":
        k = max(2, int(round(np.sqrt(m / 2.0))) + 1)
        x = np.linspace(-1.0, 1.0, k)
        X, Y = np.meshgrid(x, x, indexing="ij")
        P = np.stack([X.ravel(), Y.ravel()], axis=1)
        Q = rotate(P, twist * _vortex_falloff(np.hypot(P[:, 0], P[:, 1]), 1.0))
        F = split_quads(grid_quads(k, k), P, Q)
        return MeshPair(P, Q, F, name="vortex")
    if layout != "polar":
        raise ValueError(f"vortex layout must be 'polar' or 'grid', got {layout!r}")

    r_v = 0.8
    per_spoke = _vortex_rings_per_spoke(twist)
    # Spokes a multiple of 8 (on the corners): the one giving the size nearest the request.
    guess = int(round(np.sqrt(m / (2.0 * per_spoke)) / 8.0))
    # Rings closer than r_i > r_(i+1) cos(π/spokes) fold under even a slight shear, so a strong
    # twist on a small mesh needs more spokes than the size alone asks for: folds start below
    # 4.3 spokes per ring-per-spoke (measured), 5.5 keeps det A_T >= 0.25.
    fewest = max(1, int(np.ceil(5.5 * per_spoke / 8.0)))
    candidates = sorted({max(fewest, e) for e in (guess - 1, guess, guess + 1)})
    sizes = [8 * e * (2 * len(_vortex_radii(8 * e, twist, r_v)) - 1) for e in candidates]
    spokes = 8 * candidates[int(np.argmin([abs(np.log(size / m)) for size in sizes]))]
    rho = _vortex_radii(spokes, twist, r_v)
    rings = len(rho)
    theta = np.linspace(0.0, 2.0 * np.pi, spokes, endpoint=False)
    Rho, T = np.meshgrid(rho, theta, indexing="ij")
    Rho, T = Rho.ravel(), T.ravel()
    # Rings: circles up to r_v, then blended into the square (radius 1 / max(|cos|, |sin|)).
    # Spokes at multiples of 45° land on the corners, so the boundary ring is the square itself.
    to_square = 1.0 / np.maximum(np.abs(np.cos(T)), np.abs(np.sin(T)))
    blend = smoothstep((Rho - r_v) / (1.0 - r_v))
    radius = Rho * (1.0 + blend * (to_square - 1.0))
    ring_points = np.stack([radius * np.cos(T), radius * np.sin(T)], axis=1)
    P = np.concatenate([np.zeros((1, 2)), ring_points])
    Q = rotate(P, twist * _vortex_falloff(np.concatenate([[0.0], Rho]), r_v))
    j = np.arange(spokes, dtype=np.int64)
    fan = np.stack([np.zeros(spokes, dtype=np.int64), 1 + j, 1 + (j + 1) % spokes], axis=1)
    # u = ring, v = spoke angle: (e_r, e_θ) is counter-clockwise.
    quads = grid_quads(rings, spokes, periodic_v=True, first=1)
    F = np.concatenate([fan, split_quads(quads, P, Q)])
    F = outer_rim_first(F)
    return MeshPair(P, Q, F, name="vortex")
