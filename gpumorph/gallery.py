"""Synthetic compatible mesh pairs: the paper's test cases at any size.

Every generator returns a :class:`gpumorph.mesh.MeshPair` whose ``source`` and ``target`` are
``(n, 2) float64`` and whose ``triangles`` are ``(m, 3) int64``, counter-clockwise in the source,
with the same vertex order in both. The meshes are structured (rows x columns of vertices, each
quad split into two triangles), built with vectorised numpy only. ``triangles=`` is the
approximate triangle count; each generator raises it to the smallest mesh that still resolves
its shape.

==========  ===============================================================  ==================
name        pair                                                             what it exercises
==========  ===============================================================  ==================
``spiral``  a straight bar and the same bar rolled into a planar spiral      angles far over 2π
``ring``    an annulus and the same annulus with the inner rim turned        angles vs. radius
``curl``    a circular band and a band along a curve of turning number 2     no morph exists
``vortex``  a square and the same square with its interior twisted           the benchmark case
``rigid``   a rectangular grid and the same grid rotated and translated      exactness
==========  ===============================================================  ==================

Quads are split along whichever diagonal keeps the target triangles better shaped (both are
valid in the source), which is what keeps the strongly sheared pairs free of inverted triangles
at small sizes.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from gpumorph.mesh import MeshPair
from gpumorph.mesh.validate import doubled_signed_areas

__all__ = ["EXAMPLES", "UnknownExampleError", "curl", "example", "ring", "rigid", "spiral", "vortex"]

DEFAULT_TRIANGLES = 2000

# Fraction of one spoke step that the twist may turn a ring against its neighbour: below 1 for
# a margin, and off 1 so the sheared spokes do not line up again into a moiré.
_SHEAR_MARGIN = 0.8


class UnknownExampleError(KeyError, ValueError):
    """An example name that is not in :data:`EXAMPLES`; the message lists the valid names."""

    def __str__(self) -> str:
        # KeyError would print the repr of its argument (quotes and escapes).
        return str(self.args[0]) if self.args else ""


# ---------------------------------------------------------------------------------------------
# structured building blocks


def _count(triangles) -> int:
    """The requested triangle count as a positive int, with a message naming the argument."""
    if isinstance(triangles, bool) or not isinstance(triangles, (int, np.integer)):
        raise ValueError(f"triangles must be a positive integer, got {triangles!r}")
    if triangles < 1:
        raise ValueError(f"triangles must be a positive integer, got {triangles}")
    return int(triangles)


def _grid_quads(nu: int, nv: int, *, periodic_u: bool = False, periodic_v: bool = False,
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


def _split_quads(quads: np.ndarray, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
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


def _outer_rim_first(F: np.ndarray) -> np.ndarray:
    """The triangles of a polar grid built from the centre out, in reverse order.

    Triangle 0 is the default BFS root, whose angle is taken in (-pi, pi]: with the fixed outer
    rim first, the part that does not move keeps angle ~0 instead of spinning a full turn.
    """
    return np.ascontiguousarray(F[::-1])


def _rotate(X: np.ndarray, angle) -> np.ndarray:
    """Rotate points (n, 2) counter-clockwise about the origin by ``angle`` (scalar or (n,))."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * X[:, 0] - s * X[:, 1], s * X[:, 0] + c * X[:, 1]], axis=1)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


# ---------------------------------------------------------------------------------------------
# the pairs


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
    m = _count(triangles)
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
    F = _split_quads(_grid_quads(cols + 1, rows + 1), P, Q)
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
    m = _count(triangles)
    turns = float(turns)
    # A wide annulus (radii 1:16) spreads the turn over more log-radius: shear r dθ/dr =
    # 2π turns / log 16, about 3.4 at 1.5 turns. At 1:4 (shear 6.8) coherent morphs fold
    # triangles at the inner rim mid-way; at 1:16 none fold up to 3 turns.
    r_inner, r_outer = 0.25, 4.0
    log_ratio = np.log(r_outer / r_inner)
    # Steps (rings - 1) per spoke: the twist per ring step 2π|turns|/steps stays within
    # _SHEAR_MARGIN of a spoke step 2π/spokes; and radial steps no longer than the spoke spacing.
    per_spoke = max(abs(turns) / _SHEAR_MARGIN, log_ratio / (2.0 * np.pi))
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
    Q = _rotate(P, 2.0 * np.pi * turns * s)
    # u = radius, v = angle: (e_r, e_θ) is counter-clockwise.
    F = _split_quads(_grid_quads(steps + 1, spokes, periodic_v=True), P, Q)
    F = _outer_rim_first(F)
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
    m = _count(triangles)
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
    F = _split_quads(_grid_quads(cols, rows + 1, periodic_u=True), P, Q)
    return MeshPair(P, Q, F, name="curl")


def _vortex_falloff(r: np.ndarray, radius: float) -> np.ndarray:
    """f(r): 1 at the centre, 0 from ``radius`` on, C1 (flat at both ends)."""
    return 1.0 - _smoothstep(r / radius)


def _vortex_rings_per_spoke(twist: float) -> float:
    """Rings needed inside the twist zone per spoke: the turn between neighbouring rings,
    twist * max|f'| * spacing (max|f'| = 1.5 / r_v), stays within a spoke step 2π/spokes;
    and rings no sparser than the spokes at r_v (spokes / 2π)."""
    return max(abs(twist) * 1.5 / (2.0 * np.pi * _SHEAR_MARGIN), 1.0 / (2.0 * np.pi))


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
    m = _count(triangles)
    twist = float(twist)
    if layout == "grid":
        k = max(2, int(round(np.sqrt(m / 2.0))) + 1)
        x = np.linspace(-1.0, 1.0, k)
        X, Y = np.meshgrid(x, x, indexing="ij")
        P = np.stack([X.ravel(), Y.ravel()], axis=1)
        Q = _rotate(P, twist * _vortex_falloff(np.hypot(P[:, 0], P[:, 1]), 1.0))
        F = _split_quads(_grid_quads(k, k), P, Q)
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
    blend = _smoothstep((Rho - r_v) / (1.0 - r_v))
    radius = Rho * (1.0 + blend * (to_square - 1.0))
    ring_points = np.stack([radius * np.cos(T), radius * np.sin(T)], axis=1)
    P = np.concatenate([np.zeros((1, 2)), ring_points])
    Q = _rotate(P, twist * _vortex_falloff(np.concatenate([[0.0], Rho]), r_v))
    j = np.arange(spokes, dtype=np.int64)
    fan = np.stack([np.zeros(spokes, dtype=np.int64), 1 + j, 1 + (j + 1) % spokes], axis=1)
    # u = ring, v = spoke angle: (e_r, e_θ) is counter-clockwise.
    quads = _grid_quads(rings, spokes, periodic_v=True, first=1)
    F = np.concatenate([fan, _split_quads(quads, P, Q)])
    F = _outer_rim_first(F)
    return MeshPair(P, Q, F, name="vortex")


def rigid(triangles: int = DEFAULT_TRIANGLES, angle: float = 0.7,
          offset: tuple[float, float] = (1.5, -0.5)) -> MeshPair:
    """A rectangular grid and the same grid turned by ``angle`` (radians) and moved by ``offset``.

    Source: ``[0, 2] x [0, 1]``, ``nx x ny`` vertices (``nx - 1 = 2 (ny - 1)``), about
    ``triangles`` triangles. Target: ``R(angle) p + offset``, exactly rigid, so every morph
    frame must be the source turned and moved rigidly.

    Returns MeshPair with source/target (nx*ny, 2) float64, triangles (2(nx-1)(ny-1), 3) int64.
    """
    m = _count(triangles)
    offset = np.asarray(offset, dtype=np.float64)
    if offset.shape != (2,):
        raise ValueError(f"rigid offset must be two numbers (dx, dy), got shape {offset.shape}")
    ny = max(2, int(round(np.sqrt(m / 4.0))) + 1)
    nx = 2 * (ny - 1) + 1
    X, Y = np.meshgrid(np.linspace(0.0, 2.0, nx), np.linspace(0.0, 1.0, ny), indexing="ij")
    P = np.stack([X.ravel(), Y.ravel()], axis=1)
    Q = _rotate(P, float(angle)) + offset
    F = _split_quads(_grid_quads(nx, ny), P, Q)
    return MeshPair(P, Q, F, name="rigid")


EXAMPLES: dict[str, Callable[..., MeshPair]] = {
    "spiral": spiral,
    "ring": ring,
    "curl": curl,
    "vortex": vortex,
    "rigid": rigid,
}
"""The built-in pairs by name; each takes ``triangles=`` (approximate triangle count)."""


def example(name: str, triangles: int | None = None) -> MeshPair:
    """The built-in pair ``name`` (a key of :data:`EXAMPLES`) with its default parameters.

    ``triangles``: approximate triangle count; ``None`` takes the generator's default
    (about 2,000). Raises :class:`UnknownExampleError` (a ``KeyError`` and a ``ValueError``)
    naming the valid names when ``name`` is not one of them.
    """
    try:
        make = EXAMPLES[name]
    except (KeyError, TypeError):
        valid = ", ".join(sorted(EXAMPLES))
        raise UnknownExampleError(f"unknown example {name!r}; valid names: {valid}") from None
    return make() if triangles is None else make(triangles=triangles)
