"""Boundary correspondence: both outlines resampled by arc length to the same number of points.

Without landmarks the target's starting point is the one that minimises the summed squared
distance between corresponding points once each outline is centred on its area centroid and
scaled to unit area (a circular cross-correlation, by FFT). Landmarks ``(i, j)`` put node i of
the source outline and node j of the target at the same resampled point, and each stretch
between two landmarks is resampled by arc length on its own. Holes are matched by the
position of their centroids relative to the outline (an optimal assignment) and each pair is
resampled like an outline without landmarks.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes.outline import Outline

# The starting-point search samples each outline this many times more finely than the result.
_SEARCH_FACTOR = 4
_MIN_SEARCH = 512
# Fewest points on a resampled hole.
MIN_HOLE_POINTS = 6


@dataclass
class Correspondence:
    """Resampled rings (outline first, then holes in the source's order) for each shape.

    landmarks: the vertex index of each landmark, in the order given. info: provenance (points
    per ring, the target's start, landmarks, hole matching).
    """

    source: list
    target: list
    landmarks: list = field(default_factory=list)
    info: dict = field(default_factory=dict)
    # Per ring: the arc-length fraction of each resampled point on its curve, and the curves
    # (the rings as read, matched), for points added on the boundary later.
    params_source: list = field(default_factory=list)
    params_target: list = field(default_factory=list)
    curves_source: list = field(default_factory=list)
    curves_target: list = field(default_factory=list)

    @property
    def counts(self) -> list:
        return [len(r) for r in self.source]


def sample_ring(X: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Points at arc-length ``fractions`` (of the perimeter, from X[0], taken mod 1) of the
    closed ring X."""
    closed = np.concatenate([X, X[:1]])
    s = np.concatenate([[0.0], np.cumsum(geo.ring_lengths(X))])
    at = (np.asarray(fractions, dtype=float) % 1.0) * s[-1]
    return np.stack([np.interp(at, s, closed[:, 0]), np.interp(at, s, closed[:, 1])], axis=1)


def node_fractions(X: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Arc-length fraction of ring points ``nodes`` from X[0]."""
    s = np.concatenate([[0.0], np.cumsum(geo.ring_lengths(X))])
    return s[nodes] / s[-1]


def best_start(X: np.ndarray, Y: np.ndarray, samples: int) -> tuple[float, float]:
    """The arc-length fraction of Y at which to start so that uniform samples of X and Y match
    best after normalising position and scale; returns (fraction, mean squared distance)."""
    t = np.arange(samples) / samples
    a, b = _normalised(sample_ring(X, t), X), _normalised(sample_ring(Y, t), Y)
    za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
    correlation = np.fft.ifft(np.conj(np.fft.fft(za)) * np.fft.fft(zb)).real
    k = int(np.argmax(correlation))
    # A parabola through the peak and its neighbours places the start between samples.
    left, mid, right = correlation[k - 1], correlation[k], correlation[(k + 1) % samples]
    curvature = left - 2 * mid + right
    offset = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    peak = mid - 0.25 * (left - right) * offset
    distance = (np.sum(np.abs(za) ** 2) + np.sum(np.abs(zb) ** 2) - 2 * peak) / samples
    return ((k + offset) / samples) % 1.0, float(max(distance, 0.0))


def _normalised(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    return (points - geo.ring_centroid(ring)) / np.sqrt(abs(geo.ring_area(ring)))


def allocate(weights: np.ndarray, total: int) -> np.ndarray:
    """Split ``total`` points over stretches in proportion to ``weights``, at least 1 each
    (largest remainders)."""
    weights = np.asarray(weights, dtype=float)
    k = len(weights)
    share = weights / weights.sum() * (total - k)
    counts = np.floor(share).astype(np.int64) + 1
    rest = total - counts.sum()
    counts[np.argsort(-(share - np.floor(share)), kind="stable")[:rest]] += 1
    return counts


def correspond(source: Outline, target: Outline, points: int, match=None) -> Correspondence:
    """Resample both outlines to ``points`` points on the outer ring (see the module
    docstring); ``match``: (k, 2) node index pairs (source node, target node), or None."""
    n = int(points)
    if n < 3:
        raise MeshError(f"points must be at least 3, got {n}")
    if len(source.holes) != len(target.holes):
        raise MeshError(
            f"{source.name} has {len(source.holes)} hole(s) but {target.name} has {len(target.holes)}: "
            f"a compatible pair needs the same number (pair --fill-holes morphs both as if they had none)"
        )
    info = {"points": n}
    if match is None or len(match) == 0:
        start, distance = best_start(source.outer, target.outer, max(_MIN_SEARCH, _SEARCH_FACTOR * n))
        t = np.arange(n) / n
        tp, tq = t, (t + start) % 1.0
        P, Q = sample_ring(source.outer, tp), sample_ring(target.outer, tq)
        info["start"] = {"target_fraction": start, "mean_squared_distance": distance}
        landmarks = []
    else:
        P, Q, landmarks, tp, tq = _with_landmarks(source, target, n, np.asarray(match, dtype=np.int64))
        info["landmarks"] = [[int(i), int(j), int(v)] for (i, j), v in zip(np.asarray(match), landmarks)]
    rings_p, rings_q = [P], [Q]
    params_p, params_q = [tp], [tq]
    curves_p, curves_q = [source.outer], [target.outer]
    order = _match_holes(source, target)
    info["holes"] = []
    for i, j in order:
        hp, hq = source.holes[i], target.holes[j]
        share = (geo.ring_lengths(hp).sum() / source.perimeter + geo.ring_lengths(hq).sum() / target.perimeter) / 2
        k = max(MIN_HOLE_POINTS, int(round(n * share)))
        start, _ = best_start(hp, hq, max(_MIN_SEARCH, _SEARCH_FACTOR * k))
        t = np.arange(k) / k
        rings_p.append(sample_ring(hp, t))
        rings_q.append(sample_ring(hq, t + start))
        params_p.append(t)
        params_q.append((t + start) % 1.0)
        curves_p.append(hp)
        curves_q.append(hq)
        info["holes"].append({"source_hole": int(i), "target_hole": int(j), "points": k, "target_fraction": start})
    corr = Correspondence(rings_p, rings_q, landmarks, info, params_p, params_q, curves_p, curves_q)
    for rings, outline in ((rings_p, source), (rings_q, target)):
        _check_resampled(rings, outline.name, n)
    return corr


def _check_resampled(rings: list, name: str, n: int) -> None:
    """Resampling cuts corners: the result must still be simple polygons apart."""
    for k, ring in enumerate(rings):
        if len(geo.ring_self_crossings(ring)):
            what = "the outline" if k == 0 else f"hole {k - 1}"
            raise MeshError(f"{name}: resampled to {n} points, {what} crosses itself; give more points")
        for j in range(k):
            if len(geo.rings_cross(rings[j], ring)):
                raise MeshError(f"{name}: resampled to {n} points, two of its rings touch; give more points")


def _with_landmarks(source: Outline, target: Outline, n: int, match: np.ndarray):
    if match.ndim != 2 or match.shape[1] != 2:
        raise MeshError("landmarks must be pairs i:j (source node i, target node j)")
    for k, (outline, column) in enumerate(((source, 0), (target, 1))):
        nodes = match[:, column]
        count = len(outline.nodes)
        bad = (nodes < 0) | (nodes >= count)
        if bad.any():
            raise MeshError(
                f"{outline.name}: landmark node {int(nodes[np.argmax(bad)])} is out of range (the outline has "
                f"{count} nodes, 0 to {count - 1})"
            )
        if len(np.unique(nodes)) != len(nodes):
            raise MeshError(f"{outline.name}: a node is used by two landmarks")
    if len(match) > n:
        raise MeshError(f"{len(match)} landmarks need at least as many points, got points={n}")
    t = node_fractions(source.outer, source.nodes[match[:, 0]])
    u = node_fractions(target.outer, target.nodes[match[:, 1]])
    # Walk the landmarks in the source's order from the first one given.
    order = np.argsort((t - t[0]) % 1.0, kind="stable")
    ts, us = t[order], u[order]
    du_from_first = (us - us[0]) % 1.0
    if np.any(np.diff(du_from_first) <= 0):
        raise MeshError(
            "the landmarks are not in the same order along both outlines (both run counter-clockwise "
            "once oriented): pins must not cross"
        )
    dt = np.diff(np.append(ts, ts[0] + 1.0)) % 1.0
    du = np.diff(np.append(us, us[0] + 1.0)) % 1.0
    if len(order) == 1:
        dt, du = np.ones(1), np.ones(1)
    dt = np.where(dt == 0, 1.0, dt)
    du = np.where(du == 0, 1.0, du)
    counts = allocate((dt + du) / 2, n)
    steps = np.concatenate([np.arange(c) / c for c in counts])
    stretch = np.repeat(np.arange(len(counts)), counts)
    tp = (ts[stretch] + dt[stretch] * steps) % 1.0
    tq = (us[stretch] + du[stretch] * steps) % 1.0
    P = sample_ring(source.outer, tp)
    Q = sample_ring(target.outer, tq)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    vertex = np.empty(len(order), dtype=np.int64)
    vertex[order] = first
    # Landmarks land on their nodes exactly, not up to interpolation rounding.
    P[vertex] = source.outer[source.nodes[match[:, 0]]]
    Q[vertex] = target.outer[target.nodes[match[:, 1]]]
    return P, Q, vertex.tolist(), tp, tq


def _match_holes(source: Outline, target: Outline) -> list:
    """(source hole, target hole) pairs, by the centroids' positions relative to each outline."""
    if not source.holes:
        return []

    def positions(outline):
        c, s = geo.ring_centroid(outline.outer), np.sqrt(abs(geo.ring_area(outline.outer)))
        return np.array([(geo.ring_centroid(h) - c) / s for h in outline.holes])

    a, b = positions(source), positions(target)
    cost = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j)) for i, j in zip(rows, cols)]
