"""The bars, bands and grids: spiral, ring, curl, rigid."""
from __future__ import annotations

import numpy as np

from gpumorph.gallery.grids import DEFAULT_TRIANGLES, SHEAR_MARGIN, count_triangles, grid_quads, outer_rim_first
from gpumorph.gallery.grids import rotate, split_quads
from gpumorph.mesh import MeshPair


def spiral(triangles: int = DEFAULT_TRIANGLES, turns: float = 3.0) -> MeshPair:
    """A straight bar and the same bar rolled into a planar spiral of ``turns`` turns.

    Source: the bar ``[-L/2, L/2] x [-1/2, 1/2]`` (width 1, length ``L = 2π turns (turns + 2)``,
    so that it rolls up exactly), ``nu`` columns along the bar by ``nv`` rows across, vertex
    (column i, row j) at index ``i nv + j``, about ``triangles`` triangles. Target: the bar's
    centerline laid by arc length along the Archimedean spiral ``r = 2 + φ/π`` (pitch 2: a gap
    of one bar width between turns), from the inner end outward, the bar's width across it
    (radially), so lengths along the centerline are kept. The rotation angle along the bar
    grows by ``2π turns`` (6π by default): coherent angles are needed, naive ones fold the
    mesh.

    Returns MeshPair with source/target (nu*nv, 2) float64, triangles (2(nu-1)(nv-1), 3) int64.
    """
    m = count_triangles(triangles)
    turns = float(turns)
    if not turns > 0:
        raise ValueError(f"spiral turns must be positive, got {turns}")
    width, r_start = 1.0, 2.0
    pitch = 2.0 * width
    b = pitch / (2.0 * np.pi)  # r = r_start + b φ
    r_end = r_start + pitch * turns
    # Arc length ~ ∫ r dφ (the spiral's pitch is small against r), so r(s)^2 = r_start^2 + 2 b s.
    length = (r_end**2 - r_start**2) / (2.0 * b)
    # Square-ish cells (cols/rows ~ length/width), but at most π/8 of turn per column at the core.
    rows = max(1, int(round(np.sqrt(m * width / (2.0 * length)))))
    cols = max(int(round(m / (2.0 * rows))), int(np.ceil(length / (r_start * np.pi / 8.0))))
    u = np.linspace(0.0, length, cols + 1)
    v = np.linspace(-width / 2.0, width / 2.0, rows + 1)
    U, V = np.meshgrid(u, v, indexing="ij")
    U, V = U.ravel(), V.ravel()
    P = np.stack([U - length / 2.0, V], axis=1)
    r_center = np.sqrt(r_start**2 + 2.0 * b * U)
    phi = (r_center - r_start) / b
    # Across the bar (+v) points inward: that keeps the map orientation preserving.
    radius = r_center - V
    Q = np.stack([radius * np.cos(phi), radius * np.sin(phi)], axis=1)
    F = split_quads(grid_quads(cols + 1, rows + 1), P, Q)
    return MeshPair(P, Q, F, name="spiral")


def ring(triangles: int = DEFAULT_TRIANGLES, turns: float = 1.5) -> MeshPair:
    """An annulus and the same annulus with its inner rim turned by ``2π turns``.

    Source: the annulus ``1/4 <= r <= 4``, a polar grid of ``nr`` rings (geometrically spaced
    radii, so cells keep their shape) by ``na`` spokes, about ``triangles`` triangles. Target:
    every vertex keeps its radius and turns counter-clockwise by ``2π turns s(r)`` with
    ``s = log(4/r) / log 16`` (1 on the inner rim, 0 on the outer, linear in log r: the
    least shear for the given turn). There are enough rings that the twist between neighbouring
    rings stays within one spoke spacing, so no target triangle inverts at any size.

    Returns MeshPair with source/target (nr*na, 2) float64, triangles (2(nr-1)na, 3) int64.
    """
    m = count_triangles(triangles)
    turns = float(turns)
    # A wide annulus (radii 1:16) spreads the turn over more log-radius: shear r dθ/dr =
    # 2π turns / log 16, about 3.4 at 1.5 turns. At 1:4 (shear 6.8) coherent morphs fold
    # triangles at the inner rim mid-way; at 1:16 none fold up to 3 turns.
    r_inner, r_outer = 0.25, 4.0
    log_ratio = np.log(r_outer / r_inner)
    # Steps (rings - 1) per spoke: the twist per ring step 2π|turns|/steps stays within
    # SHEAR_MARGIN of a spoke step 2π/spokes; and radial steps no longer than the spoke spacing.
    per_spoke = max(abs(turns) / SHEAR_MARGIN, log_ratio / (2.0 * np.pi))
    # Rings so close that r_i > r_(i+1) cos(π/spokes) fold even a slight shear: more spokes
    # for a strong twist on a small mesh.
    spokes = max(8, int(np.ceil(4.5 * per_spoke)), int(round(np.sqrt(m / (2.0 * per_spoke)))))
    steps = max(1, int(np.ceil(per_spoke * spokes - 1e-9)))
    radius = r_inner * np.exp(log_ratio * np.linspace(0.0, 1.0, steps + 1))
    theta = np.linspace(0.0, 2.0 * np.pi, spokes, endpoint=False)
    R, T = np.meshgrid(radius, theta, indexing="ij")
    R, T = R.ravel(), T.ravel()
    s = np.log(r_outer / R) / log_ratio
    P = np.stack([R * np.cos(T), R * np.sin(T)], axis=1)
    Q = rotate(P, 2.0 * np.pi * turns * s)
    # u = radius, v = angle: (e_r, e_θ) is counter-clockwise.
    F = split_quads(grid_quads(steps + 1, spokes, periodic_v=True), P, Q)
    F = outer_rim_first(F)
    return MeshPair(P, Q, F, name="ring")


def _limacon_centerline(samples: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """``samples`` points evenly spaced by arc length on a limaçon with an inner loop.

    The curve ``z(φ) = e^{iφ} + e^{2iφ}`` (turning number 2), scaled to ``length`` and centred
    on its mean. Returns points (samples, 2) and unit tangents (samples, 2).
    """
    fine = max(64 * samples, 4096)
    phi = np.linspace(0.0, 2.0 * np.pi, fine + 1)
    speed = np.abs(1j * np.exp(1j * phi) + 2j * np.exp(2j * phi))
    # Cumulative arc length by the trapezoid rule on the fine grid, then invert it.
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(phi))])
    scale = length / arc[-1]
    phi_even = np.interp(np.linspace(0.0, arc[-1], samples, endpoint=False), arc, phi)
    e = np.exp(1j * phi_even)
    z = scale * (e + e * e)
    dz = 1j * e + 2j * e * e
    z = z - z.mean()
    tangent = dz / np.abs(dz)
    return np.stack([z.real, z.imag], axis=1), np.stack([tangent.real, tangent.imag], axis=1)


def curl(triangles: int = DEFAULT_TRIANGLES) -> MeshPair:
    """A circular band and the same band along a curve with an extra curl (turning number 2).

    Source: the band of width 0.2 around the unit circle, ``nu`` columns around (closed) by
    ``nv`` rows across, vertex (column i, row j) at index ``i nv + j``, about ``triangles``
    triangles. Target: the band laid by arc length along
    the limaçon ``e^{iφ} + e^{2iφ}`` (a loop inside a loop) scaled to the same length 2π, its
    width across it; the band is narrow against the inner loop's curvature, so no target
    triangle is inverted. The dual loop around the band has winding number 1 in the source and
    2 in the target: no morph without degenerate triangles exists, and the coherence check
    must say so.

    Returns MeshPair with source/target (nu*nv, 2) float64, triangles (2 nu (nv-1), 3) int64.
    """
    m = count_triangles(triangles)
    width, length = 0.2, 2.0 * np.pi
    rows = max(1, int(round(np.sqrt(m * width / (2.0 * length)))))
    # At least 48 columns: the inner loop is ~1/8 of the length and needs some of them.
    cols = max(48, int(round(m / (2.0 * rows))))
    h = np.linspace(-width / 2.0, width / 2.0, rows + 1)
    angle = np.linspace(0.0, 2.0 * np.pi, cols, endpoint=False)
    circle = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    circle_tangent = np.stack([-np.sin(angle), np.cos(angle)], axis=1)
    curve, curve_tangent = _limacon_centerline(cols, length)

    def band(center: np.ndarray, tangent: np.ndarray) -> np.ndarray:
        # Offset along the left normal: (tangent, left normal) is counter-clockwise in (u, v).
        left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        return (center[:, None, :] + h[None, :, None] * left[:, None, :]).reshape(-1, 2)

    P = band(circle, circle_tangent)
    Q = band(curve, curve_tangent)
    F = split_quads(grid_quads(cols, rows + 1, periodic_u=True), P, Q)
    return MeshPair(P, Q, F, name="curl")


def rigid(triangles: int = DEFAULT_TRIANGLES, angle: float = 0.7,
          offset: tuple[float, float] = (1.5, -0.5)) -> MeshPair:
    """A rectangular grid and the same grid turned by ``angle`` (radians) and moved by ``offset``.

    Source: ``[0, 2] x [0, 1]``, ``nx x ny`` vertices (``nx - 1 = 2 (ny - 1)``), about
    ``triangles`` triangles. Target: ``R(angle) p + offset``, exactly rigid, so every morph
    frame must be the source turned and moved rigidly.

    Returns MeshPair with source/target (nx*ny, 2) float64, triangles (2(nx-1)(ny-1), 3) int64.
    """
    m = count_triangles(triangles)
    offset = np.asarray(offset, dtype=np.float64)
    if offset.shape != (2,):
        raise ValueError(f"rigid offset must be two numbers (dx, dy), got shape {offset.shape}")
    ny = max(2, int(round(np.sqrt(m / 4.0))) + 1)
    nx = 2 * (ny - 1) + 1
    X, Y = np.meshgrid(np.linspace(0.0, 2.0, nx), np.linspace(0.0, 1.0, ny), indexing="ij")
    P = np.stack([X.ravel(), Y.ravel()], axis=1)
    Q = rotate(P, float(angle)) + offset
    F = split_quads(grid_quads(nx, ny), P, Q)
    return MeshPair(P, Q, F, name="rigid")
