"""compatible_pair: two outlines in, one validated MeshPair out.

The steps (docs/shapes.md tells the whole story):
1. read both outlines and resample them to the same number of points (correspond);
2. cut holes open along bridges valid in both shapes (holes);
3. triangulate the two polygons compatibly, new points only where no common chord exists
   (chords);
4. refine, flip and smooth for well-shaped triangles in both shapes (refine);
5. for big meshes, split every triangle in four, level after level (subdivide);
6. check the result in both shapes and raise rather than return anything invalid (verify).
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import os
import pathlib
import time

import numpy as np

from gpumorph.arguments import whole_number
from gpumorph.errors import UsageError
from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES, MeshError, MeshPair
from gpumorph.mesh.files import checked_max_bytes
from gpumorph.mesh.sizes import MAX_EXAMPLE_TRIANGLES, MAX_OUTLINE_POINTS, POINTS_WHY
from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops, refine
from gpumorph.shapes.boundary import BoundaryParams, snap
from gpumorph.shapes.chords import compatible_triangulation
from gpumorph.shapes.correspond import correspond
from gpumorph.shapes.holes import cut_open
from gpumorph.shapes.landmarks import parse_landmarks
from gpumorph.shapes.order import reorder
from gpumorph.shapes.sizing import Sizing
from gpumorph.shapes.outline import Outline, as_outline
from gpumorph.shapes.readers import read_outline
from gpumorph.shapes.subdivide import subdivide
from gpumorph.shapes.verify import check_compatible

DEFAULT_TRIANGLES = 2000
# Outline points when not given: enough for uniform triangles, within these bounds.
MIN_POINTS, MAX_DEFAULT_POINTS = 12, 256
# Triangles built directly; beyond, the mesh is built this size and split in four per level.
COARSE_TRIANGLES = 1000
# Subdivision levels are dropped, one at a time, while the coarse mesh times 4**levels is over
# this many times the triangles asked for (see compatible_pair).
OVERSHOOT = 2.0
# ... and only while the coarse mesh's smallest angle stays at least this share of what it was
# (or of FLOOR_ANGLE, where it was above it).
KEPT_ANGLE = 0.9
# Refinement leaves edges a little shorter than the target length: this brings the triangle
# count near the one asked for.
SIZE_CALIBRATION = 1.07
# Collapses and vertex moves may lower a smallest angle down to this, never below (radians).
FLOOR_ANGLE = math.radians(25.0)
FLOOR = math.sin(FLOOR_ANGLE) ** 2  # the same as a quality (squared sine)
METHOD = "chords+overlay, refine/flip/smooth, 1-to-4 subdivision"


def load_outline(value, which: str, path_id=None, threshold=None, max_bytes: int = DEFAULT_MAX_INPUT_BYTES) -> Outline:
    """An Outline from a file path (of at most ``max_bytes``), an Outline, an (n, 2) array or
    an {"outer", "holes"} dict."""
    if isinstance(value, (str, os.PathLike)):
        return read_outline(value, path_id=path_id, threshold=threshold, max_bytes=max_bytes)
    return as_outline(value, which)


def _unit_sized(outline: Outline) -> tuple[Outline, int]:
    """(the outline times 2**-e, e): the power of two that brings its size (the larger side of
    its bounding box) into [0.5, 1). The build then works at one scale whatever the outline's
    units (its tolerances, relative or not, mean the same), and scaling back is exact."""
    e = int(np.frexp(geo.scale_of(outline.outer))[1])
    scaled = dataclasses.replace(outline, outer=np.ldexp(outline.outer, -e),
                                 holes=[np.ldexp(h, -e) for h in outline.holes])
    return scaled, e


def compatible_pair(
    src,
    dst,
    *,
    points: int | None = None,
    triangles: int | None = None,
    max_area: float | None = None,
    match=None,
    path_id=None,
    threshold: float | None = None,
    name: str | None = None,
    max_bytes: int = DEFAULT_MAX_INPUT_BYTES,
    fill_holes: bool = False,
) -> MeshPair:
    """A compatible pair of triangulations of two outlines, valid in both.

    src, dst: outline files (.csv/.txt/.xy point lists, .json, .svg, .png and other pictures), Outline objects,
        (n, 2) arrays of the outer ring, or {"outer": ..., "holes": [...]} dicts.
    points: points on each resampled outline (default: enough for triangles of even size,
        between 12 and 256). The mesh's first vertices are these points, outline then holes.
    triangles: the approximate triangle count (default 2000); or max_area: the largest
        triangle area in the source (exact bound). Not both.
    match: landmarks, "i:j,..." (node i of the source outline onto node j of the target), a
        file of such pairs, or (k, 2) integers; honoured exactly.
    path_id: the SVG element id to read (one id, or a (source, target) pair).
    threshold: luminance threshold for PNGs (default: their alpha channel).
    max_bytes: the largest outline file read (default 2 GiB).
    fill_holes: morph both shapes as if they had no holes (a letter O into an I); the
        provenance (``holes_filled``) and the summary say how many each had.

    Each outline is built scaled by a power of two to unit size, and the result scaled back
    exactly: the pair does not depend on the outlines' units. Coordinates must be within
    gpumorph.mesh.MAX_COORDINATE and each outline at least MIN_EXTENT across.

    Returns a MeshPair with a ``provenance`` dict attribute and a summary in ``notes``.
    Raises MeshError (bad or unsupported outlines, naming the file) or UsageError (options).
    """
    started = time.perf_counter()
    points, triangles, max_area, threshold = _checked_options(points, triangles, max_area, threshold)
    max_bytes = checked_max_bytes(max_bytes)
    ids = path_id if isinstance(path_id, (tuple, list)) else (path_id, path_id)
    source, source_exponent = _unit_sized(load_outline(src, "source", ids[0], threshold, max_bytes))
    target, target_exponent = _unit_sized(load_outline(dst, "target", ids[1], threshold, max_bytes))
    filled = [len(source.holes), len(target.holes)] if fill_holes else [0, 0]
    if fill_holes:
        source, target = (dataclasses.replace(o, holes=[]) for o in (source, target))
    landmarks = parse_landmarks(match)
    given_area = max_area
    if max_area is not None:
        check_max_area(max_area, math.ldexp(abs(source.area), 2 * source_exponent))
        max_area = math.ldexp(max_area, -2 * source_exponent)

    area_p, area_q = abs(source.area), abs(target.area)
    wanted = triangles or (area_p / max_area if max_area else DEFAULT_TRIANGLES)
    levels = max(0, math.ceil(math.log(wanted / COARSE_TRIANGLES, 4))) if wanted > COARSE_TRIANGLES else 0
    if points is None:
        length_p, length_q = _edge_lengths(area_p, area_q, wanted, levels)
        natural = max(source.perimeter / length_p, target.perimeter / length_q)
        points = int(np.clip(round(natural), MIN_POINTS, MAX_DEFAULT_POINTS))

    clock = _Clock()
    corr = correspond(source, target, points, landmarks)
    clock.lap("correspond")
    chords = _coarse_mesh(corr, source.name + " and " + target.name)
    clock.lap("chords")
    ring_count = sum(corr.counts)
    mesh = _refined(chords, corr, _edge_lengths(area_p, area_q, wanted, levels), levels, max_area)
    # Outline points closer than the interior's edges make the coarse mesh finer near the
    # outline, and each level quarters every triangle: 2000 points and 20,000 triangles asked
    # once made 990,720. Fewer levels (a finer coarse interior) while that brings the count
    # down. Measured, not predicted: refining is far slower than subdividing (4000 points and
    # 1M asked, before the angle rule below: 1.7M triangles in 52 s this way; 0.97M in 263 s
    # with the levels predicted from the outline's spacing, which leaves no level).
    while levels > 0 and (made := len(mesh.F) * 4**levels) > OVERSHOOT * wanted:
        # As many levels fewer as the excess is powers of four, at least one.
        fewer = max(0, levels - max(1, int(math.log(made / wanted, 4))))
        other = _refined(chords, corr, _edge_lengths(area_p, area_q, wanted, fewer), fewer, max_area)
        # Fewer triangles, but not thinner ones: a finer coarse interior can refine worse (blobs
        # of 400 points at 20,000 asked: 8.5 degrees against 16.8).
        thinner = _smallest_angle(other) < KEPT_ANGLE * min(_smallest_angle(mesh), FLOOR_ANGLE)
        if len(other.F) * 4**fewer >= made or thinner:
            break
        mesh, levels = other, fewer
    clock.lap("refine")
    F, shapes, boundary, params, snapped = _refine_boundary(mesh, corr, levels, max_area)
    clock.lap("subdivide")
    angles = check_compatible(shapes[0], shapes[1], F, corr.source, corr.target, params)
    if max_area is not None and (geo.doubled_areas(shapes[0], F) > 2 * max_area).any():
        raise MeshError("internal error: a triangle is over max_area; the pair is not returned")
    clock.lap("verify")
    F, (P, Q), _ = reorder(F, shapes, ring_count)
    P, Q = np.ldexp(P, source_exponent), np.ldexp(Q, target_exponent)
    clock.lap("reorder")
    pair = MeshPair(P, Q, F, name=name or f"{_stem(source)}_to_{_stem(target)}")
    clock.lap("meshpair")
    provenance = {
        "method": METHOD,
        "source": source.name,
        "target": target.name,
        # the drawings' colours where their files say (render --fill auto), else None
        "colours": [None if o.colour is None else [round(c, 6) for c in o.colour] for o in (source, target)],
        # other parts of each drawing not in its outline (a pair morphs one connected shape)
        "pieces_left_out": [source.left_out, target.left_out],
        # other shapes of each SVG drawing, not read (pair --path reads a shape by its id)
        "shapes_passed_over": [source.passed_over, target.passed_over],
        "holes_filled": filled,  # fill_holes: the holes each drawing had
        "outline_points": corr.counts,
        "boundary_vertices": int(boundary.sum()),
        "ring_vertices": int(ring_count),
        "coarse_triangles": int(len(mesh.F)),
        "snapped_boundary_vertices": snapped,
        "subdivision_levels": int(levels),
        "triangles": int(pair.n_triangles),
        "vertices": int(pair.n_vertices),
        **corr.info,
        **angles,
        "seconds": round(time.perf_counter() - started, 3),
        "phase_seconds": clock.laps,
    }
    if given_area is not None:
        provenance["max_area"] = float(given_area)
    pair.provenance = provenance
    pair.notes.append(summary(provenance))
    return pair


def _checked_options(points, triangles, max_area, threshold):
    """(points, triangles, max_area, threshold) checked, each None or: points a whole number of
    3 to MAX_OUTLINE_POINTS, triangles of 1 to MAX_EXAMPLE_TRIANGLES, max_area a finite number
    > 0 (not with triangles), threshold a number in [0, 1]; UsageError naming the option."""
    if triangles is not None and max_area is not None:
        raise UsageError("give either triangles or max_area, not both")
    if points is not None:
        points = whole_number(points, "points", error=UsageError)
        if points < 3:
            raise UsageError(f"points must be at least 3, got {points}")
        if points > MAX_OUTLINE_POINTS:
            raise UsageError(f"points {points:,} must be at most {MAX_OUTLINE_POINTS:,}{POINTS_WHY}")
    if triangles is not None:
        triangles = whole_number(triangles, "triangles", error=UsageError)
        if triangles < 1:
            raise UsageError(f"triangles must be positive, got {triangles}")
        if triangles > MAX_EXAMPLE_TRIANGLES:
            raise UsageError(f"triangles {triangles:,} is more than the largest pair, "
                             f"{MAX_EXAMPLE_TRIANGLES:,} triangles")
    if max_area is not None:
        max_area = _real(max_area, "max_area")
        if not 0 < max_area < math.inf:
            raise UsageError(f"max_area must be a finite number > 0, got {max_area}")
    if threshold is not None:
        threshold = _real(threshold, "threshold")
        if not 0.0 <= threshold <= 1.0:
            raise UsageError(f"threshold must lie in [0, 1], got {threshold}")
    return points, triangles, max_area, threshold


def check_max_area(max_area: float, area: float, option: str = "max_area") -> float:
    """The triangles ``max_area`` asks of a source of ``area`` (about area / max_area); a
    UsageError naming ``option`` where that is more than MAX_EXAMPLE_TRIANGLES."""
    wanted = area / max_area
    if wanted > MAX_EXAMPLE_TRIANGLES:
        raise UsageError(f"{option} {max_area:g}: the source's area, {area:.6g}, makes that about {wanted:,.0f} "
                         f"triangles, more than the largest pair, {MAX_EXAMPLE_TRIANGLES:,}: give {option} "
                         f"{1.01 * area / MAX_EXAMPLE_TRIANGLES:.3g} or more")
    return wanted


def _real(value, name: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    return float(value)


class _Clock:
    """Seconds per phase, for the provenance (and the benchmark)."""

    def __init__(self):
        self.laps: dict = {}
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = round(now - self._last, 4)
        self._last = now


def summary(provenance: dict) -> str:
    """One line: what was made from what."""
    if "landmarks" in provenance:
        how = f"{len(provenance['landmarks'])} landmark(s)"
    else:
        how = f"target start at {provenance['start']['target_fraction']:.3f} of its outline"
    holes = len(provenance["outline_points"]) - 1
    return (
        f"compatible pair of {provenance['source']} and {provenance['target']}: {provenance['vertices']} vertices, "
        f"{provenance['triangles']} triangles, {provenance['outline_points'][0]} outline points"
        + (f" and {holes} hole(s)" if holes else "")
        + f", {how}; smallest angle {provenance['min_angle_source']:.1f} deg in the source, "
        f"{provenance['min_angle_target']:.1f} in the target"
        + "".join(f"; left out {n} other part{'s' if n > 1 else ''} of the {which} drawing (a pair morphs one "
                  "connected shape)"
                  for n, which in zip(provenance.get("pieces_left_out", (0, 0)), ("source", "target")) if n)
        + "".join(f"; passed over {n} other shape{'s' if n > 1 else ''} of the {which} drawing (--path reads "
                  "a shape by its id)"
                  for n, which in zip(provenance.get("shapes_passed_over", (0, 0)), ("source", "target")) if n)
        + "".join(f"; filled the {which}'s {n} hole{'s' if n > 1 else ''}"
                  for n, which in zip(provenance.get("holes_filled", (0, 0)), ("source", "target")) if n)
    )


def _stem(outline: Outline) -> str:
    name = outline.name.split(":", 1)[0]
    return pathlib.Path(name).stem or outline.kind


def _coarse_mesh(corr, name: str) -> refine.DrawnMesh:
    """The chord triangulation of the cut-open rings, with the bridge copies merged."""
    sequence, bridges = cut_open(corr.source, corr.target, name)
    P_all, Q_all = np.concatenate(corr.source), np.concatenate(corr.target)
    F_cut, xp, xq = compatible_triangulation(P_all[sequence], Q_all[sequence], name)
    vertex = np.concatenate([sequence, len(P_all) + np.arange(len(xp))])
    F = vertex[F_cut]
    P, Q = np.concatenate([P_all, xp]), np.concatenate([Q_all, xq])
    boundary = np.zeros(len(P), dtype=bool)
    boundary[: len(P_all)] = True
    corr.info["bridges"] = [list(b) for b in bridges]
    corr.info["chord_steiner_points"] = int(len(xp))
    return refine.DrawnMesh(F, P, Q, boundary)


def _edge_lengths(area_p: float, area_q: float, wanted: float, levels: int) -> tuple[float, float]:
    """The edge lengths, source and target, of equilateral triangles that would tile each shape
    with ``wanted`` triangles after ``levels`` subdivisions: the coarse mesh's interior sizes."""
    length_p = SIZE_CALIBRATION * math.sqrt(4 * area_p / (math.sqrt(3) * wanted)) * 2**levels
    return length_p, length_p * math.sqrt(area_q / area_p)


def _refined(chords: refine.DrawnMesh, corr, lengths: tuple[float, float], levels: int, max_area=None):
    """The chord triangulation refined and improved to the interior edge ``lengths`` (source,
    target), with every source triangle under ``max_area * 4**levels`` where max_area is given."""
    sizes = [_sizing(chords.P, corr.source, lengths[0]), _sizing(chords.Q, corr.target, lengths[1])]
    mesh = refine.improve(chords, sizes, floor_angle=FLOOR_ANGLE)
    return mesh if max_area is None else _cap_area(mesh, max_area * 4**levels)


def _smallest_angle(mesh: refine.DrawnMesh) -> float:
    """The smallest angle of the mesh in either shape, radians."""
    return float(np.arcsin(np.sqrt(max(float(mesh.worst_quality().min()), 0.0))))


def _refine_boundary(mesh: refine.DrawnMesh, corr, levels: int, max_area=None):
    """Subdivide ``levels`` times; after each level, boundary vertices on chords move onto
    the outline where that stays valid. Returns (F, shapes, boundary, params, snapped count
    per shape). max_area: no snap may push a source triangle over it."""
    offsets = np.concatenate([[0], np.cumsum(corr.counts)])
    params = BoundaryParams.from_rings(mesh.F, mesh.P, len(mesh.P), offsets, [corr.params_source, corr.params_target])
    curves = [corr.curves_source, corr.curves_target]
    F, shapes, boundary = mesh.F, [mesh.P, mesh.Q], mesh.boundary
    on_chords = params.ids[params.ids >= offsets[-1]]
    cap = None if max_area is None else max_area * 4**levels
    floor = [min(FLOOR, float(meshops.quality(X, F).min())) for X in shapes]
    shapes, counts = snap(F, shapes, params, curves, on_chords, floor, cap)
    snapped = np.array(counts)
    for _ in range(levels):
        n = len(boundary)
        F, shapes, boundary, tails, heads = subdivide(F, shapes, boundary)
        fresh = n + np.flatnonzero(boundary[n:])
        params = params.extend(fresh, tails[fresh - n], heads[fresh - n])
        cap = None if cap is None else cap / 4
        shapes, counts = snap(F, shapes, params, curves, fresh, floor, cap)
        snapped += counts
    return F, shapes, boundary, params, snapped.tolist()


def _sizing(X: np.ndarray, rings: list, interior: float) -> Sizing:
    spacing = np.concatenate([(geo.ring_lengths(r) + np.roll(geo.ring_lengths(r), 1)) / 2 for r in rings])
    return Sizing(X, np.arange(len(spacing)), spacing, max(interior, float(spacing.min())))


def _cap_area(mesh: refine.DrawnMesh, cap: float) -> refine.DrawnMesh:
    """Split the longest source edge of every triangle whose source area exceeds ``cap``."""
    for _ in range(64):
        area = geo.doubled_areas(mesh.P, mesh.F) / 2
        big = area > cap
        if not big.any():
            return mesh
        E, T, C = meshops.edge_table(mesh.F)
        length = np.hypot(*(mesh.P[E[:, 1]] - mesh.P[E[:, 0]]).T)
        # Each oversized triangle votes for its longest edge.
        p = mesh.P[mesh.F]
        sides = np.hypot(*(np.roll(p, -1, axis=1) - p).transpose(2, 0, 1))
        k = sides.argmax(axis=1)
        a, b = mesh.F[np.arange(len(mesh.F)), k], mesh.F[np.arange(len(mesh.F)), (k + 1) % 3]
        n = len(mesh.P)
        keys = E[:, 0] * n + E[:, 1]
        rows = np.searchsorted(keys, np.minimum(a, b)[big] * n + np.maximum(a, b)[big])
        gain = np.zeros(len(E))
        gain[rows] = length[rows]
        chosen = meshops.independent(gain, [T[:, 0], T[:, 1]], len(mesh.F))
        F, (P, Q), boundary = meshops.split_edges(mesh.F, mesh.shapes, mesh.boundary, E[chosen], T[chosen], C[chosen])
        mesh = refine.DrawnMesh(F, P, Q, boundary)
    raise MeshError("internal error: could not bring every triangle under max_area")
