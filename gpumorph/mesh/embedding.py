"""Is the source a valid triangulation of a part of the plane: no bowtie vertex, and no two
triangles that overlap.

For a manifold, consistently counter-clockwise mesh the checks are, cheapest first:
1. each vertex's triangles form one fan (a boundary vertex has one outgoing boundary edge);
2. the fan around an interior vertex turns once (its angles sum to 2 pi), and at a boundary
   vertex the angles sum to at most 2 pi: the mesh is then locally one layer everywhere;
3. no two boundary edges cross, and where boundaries touch (a vertex on another boundary), the
   two sides' triangles lie apart: each connected part is then one layer;
4. no connected part lies on another (one point inside each part, tested against the others).
Only the boundary and one point per part are tested globally, through grids (see spatial).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from gpumorph.errors import MeshError
from gpumorph.mesh.halfedges import HalfEdges
from gpumorph.mesh.spatial import points_in_boxes, segment_pairs

# A source triangle whose height is below this fraction of its longest edge is degenerate:
# collinear up to rounding, its edge matrix E_P cannot be inverted reliably. A point this close
# to a line (relatively) counts as on it.
DEGENERATE_RATIO = 1e-12

TWO_PI = 2.0 * np.pi

# A boundary vertex may reach 2 pi (a slit: its two boundary edges touch) up to rounding.
_ANGLE_TOLERANCE = 1e-7

# Where boundaries touch, the triangles on the two sides may share directions up to rounding.
_WEDGE_TOLERANCE = 1e-9


def check_embedding(P: np.ndarray, F: np.ndarray, halves: HalfEdges, flipped: bool, area2: np.ndarray) -> None:
    """MeshError unless the source is a valid triangulation (see the module docstring).

    P: (n, 2) float64 source vertices, every one used (scaled to at most 1: no overflow);
    F: (m, 3) int64, counter-clockwise; halves: the HalfEdges of F, or of F with columns 1 and 2
    swapped when ``flipped``; area2: (m,) the triangles' doubled areas, > 0.
    """
    n = len(P)
    tail, head = _boundary(halves, flipped)
    out_degree = np.bincount(tail, minlength=n)
    if (out_degree > 1).any():
        _raise_bowtie(F, int(np.argmax(out_degree > 1)), int((out_degree > 1).sum()))
    on_boundary = out_degree > 0
    turns = _fan_turns(P, F)
    _refuse_vertices(F, (turns != 1) & ~on_boundary,
                     lambda v: f"the source overlaps itself at vertex {v}: its triangles wind {int(turns[v])} times "
                               "around it")
    # Angle sums where the fan is open: at most 2 pi, and the sectors of the boundary contacts.
    corner_on_boundary = on_boundary[F]
    near = np.flatnonzero(corner_on_boundary[:, 0] | corner_on_boundary[:, 1] | corner_on_boundary[:, 2])
    sums = np.bincount(F[near].ravel(), _corner_angles(P, F[near], area2[near]).ravel(), minlength=n)
    _refuse_vertices(F, on_boundary & (sums > TWO_PI + _ANGLE_TOLERANCE),
                     lambda v: f"the source overlaps itself at boundary vertex {v}: the angles of its triangles "
                               f"there sum to {sums[v] / np.pi:.6g} pi, more than 2 pi")
    _check_boundary(P, tail, head, sums)
    _check_parts(P, F, halves, tail, head)


def _refuse_vertices(F: np.ndarray, bad: np.ndarray, describe) -> None:
    """MeshError for the first vertex of ``bad`` (a bowtie's own message where it is one):
    ``describe(v)`` and the count of such vertices."""
    if bad.any():
        v, count = int(np.argmax(bad)), int(bad.sum())
        _raise_if_bowtie(F, v, count)
        raise MeshError(f"{describe(v)} ({count} such vertices)")


def _boundary(halves: HalfEdges, flipped: bool) -> tuple[np.ndarray, np.ndarray]:
    """(tail, head) of the boundary edges, directed with the triangles on their left."""
    h = halves.order[halves.starts[halves.counts == 1]]
    tail, head = halves.tail[h], halves.head[h]
    return (head, tail) if flipped else (tail, head)


def _fan_turns(P: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(n,) how many of each vertex's corner sectors hold the direction +x: at an interior
    vertex, the number of turns its fan makes (1 where the mesh is one layer).

    Corner (v, a, b) is counter-clockwise with an angle below pi, so its half-open sector
    [a - v, b - v) holds +x exactly when y_a <= y_v < y_b: comparisons only, no rounding.
    """
    y = P[:, 1][F]
    hits = [F[:, k][(y[:, (k + 1) % 3] <= y[:, k]) & (y[:, k] < y[:, (k + 2) % 3])] for k in range(3)]
    return np.bincount(np.concatenate(hits), minlength=len(P))


def _corner_angles(P: np.ndarray, F: np.ndarray, area2: np.ndarray) -> np.ndarray:
    """(m, 3) the angle of each triangle at each corner, in (0, pi)."""
    a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    ab, bc, ca = b - a, c - b, a - c
    # At corner a the edges a->b and a->c: cross = area2 (as at every corner), dot = -ab.ca.
    dots = -np.stack([_dot(ab, ca), _dot(bc, ab), _dot(ca, bc)], axis=1)
    return np.arctan2(area2[:, None], dots)


def _dot(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1]


def _raise_if_bowtie(F: np.ndarray, v: int, count: int) -> None:
    fans = _fans(F, v)
    if len(fans) > 1:
        _raise_bowtie(F, v, count, fans)


def _fans(F: np.ndarray, v: int) -> list[list[int]]:
    """The triangles at vertex v grouped into fans (joined through edges at v), each sorted."""
    triangles = np.flatnonzero((F == v).any(axis=1))
    parent = {int(t): int(t) for t in triangles}

    def root(t):
        while parent[t] != t:
            parent[t] = parent[parent[t]]
            t = parent[t]
        return t

    first_at: dict[int, int] = {}
    for t in triangles.tolist():
        for w in F[t].tolist():
            if w != v:
                other = first_at.setdefault(w, t)
                parent[root(t)] = root(other)
    fans: dict[int, list[int]] = {}
    for t in triangles.tolist():
        fans.setdefault(root(t), []).append(t)
    return sorted(fans.values())


def _raise_bowtie(F: np.ndarray, v: int, count: int, fans: list | None = None) -> None:
    fans = fans or _fans(F, v)
    raise MeshError(
        f"vertex {v} is a bowtie: its triangles form {len(fans)} fans that meet only at it "
        f"(e.g. triangles {fans[0][0]} and {fans[1][0]}); split it into one vertex per fan "
        f"({count} such vertices)"
    )


def _check_boundary(P: np.ndarray, tail: np.ndarray, head: np.ndarray, sums: np.ndarray) -> None:
    """No two boundary edges cross, nor touch with triangles of both on one side."""
    a, b = P[tail], P[head]
    # Where the triangles lie: at a boundary vertex, counter-clockwise from its outgoing edge
    # through its angle sum; beside an edge, the half-plane on its left.
    direction = np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0])
    start = np.zeros(len(P))
    start[tail] = direction
    for i, j in segment_pairs(a, b):
        adjacent = (tail[i] == head[j]) | (head[i] == tail[j])
        i, j = i[~adjacent], j[~adjacent]
        o_c, o_d = _side(a[i], b[i], a[j]), _side(a[i], b[i], b[j])
        o_a, o_b = _side(a[j], b[j], a[i]), _side(a[j], b[j], b[i])
        cross = (o_c * o_d < 0) & (o_a * o_b < 0)
        if cross.any():
            k = int(np.argmax(cross))
            e, f = (int(tail[i[k]]), int(head[i[k]])), (int(tail[j[k]]), int(head[j[k]]))
            raise MeshError(f"the source overlaps itself: its boundary edges {e} and {f} cross")
        # Touching: a vertex q of one edge lies on the other edge (s, t), at an end or between.
        for q, o_q, e in ((tail[j], o_c, i), (head[j], o_d, i), (tail[i], o_a, j), (head[i], o_b, j)):
            on_line = o_q == 0
            if on_line.any():
                e = e[on_line]
                _check_contacts(P, q[on_line], tail[e], head[e], direction[e], start, sums)


def _check_contacts(P, q, s, t, edge_direction, start, sums) -> None:
    """Boundary vertices q on the lines of boundary edges s -> t: where q lies on the edge, the
    triangles at q and those beside the edge (or at its end) must not overlap."""
    Q, S, T = P[q], P[s], P[t]
    on = (np.minimum(S, T) <= Q).all(axis=1) & (Q <= np.maximum(S, T)).all(axis=1)
    if not on.any():
        return
    q, s, t, edge_direction, Q, S, T = (x[on] for x in (q, s, t, edge_direction, Q, S, T))
    at_s, at_t = (Q == S).all(axis=1), (Q == T).all(axis=1)
    other = np.where(at_s, s, np.where(at_t, t, -1))
    other_start = np.where(other >= 0, start[other], edge_direction)
    other_angle = np.where(other >= 0, sums[other], np.pi)
    overlap = _wedges_overlap(start[q], sums[q], other_start, other_angle)
    if overlap.any():
        k = int(np.argmax(overlap))
        v = int(q[k])
        if other[k] >= 0:
            what = f"boundary vertex {int(other[k])}, at the same point"
        else:
            what = f"boundary edge ({int(s[k])}, {int(t[k])}), which passes through it"
        raise MeshError(f"the source overlaps itself at boundary vertex {v}: its triangles overlap those at {what}")


def _wedges_overlap(s1, t1, s2, t2) -> np.ndarray:
    """Whether the angular sectors (s1, s1 + t1) and (s2, s2 + t2) share more than rounding."""
    d = np.mod(s2 - s1, TWO_PI)
    e = np.mod(s1 - s2, TWO_PI)
    return np.maximum(np.minimum(t1 - d, t2), np.minimum(t2 - e, t1)) > _WEDGE_TOLERANCE


def _side(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(k,) on which side of the line a -> b each point c lies: 1 left, -1 right, 0 on it up
    to the relative tolerance of a degenerate triangle (what rounding could have put there)."""
    u, w = b - a, c - a
    twice_area = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    # The sine of the angle at a, up to the factor between the 1-norms and the 2-norms.
    tolerance = DEGENERATE_RATIO * np.abs(u).sum(axis=1) * np.abs(w).sum(axis=1)
    return np.where(twice_area > tolerance, 1, np.where(twice_area < -tolerance, -1, 0))


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(k,) twice the signed area of (a, b, c): > 0 counter-clockwise, 0 collinear."""
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _check_parts(P, F, halves: HalfEdges, tail, head) -> None:
    """No connected part of the mesh lies on another.

    Each part is a planar domain here (checks 1-3 passed), so Euler's formula counts them:
    V - E + F = sum over parts of (2 - boundary loops). Only with several parts are they found.
    """
    n, m = len(P), len(F)
    loops = _count_cycles(tail, head)
    twice_parts = n - len(halves.starts) + m + loops
    if twice_parts == 2:
        return
    graph = sp.coo_matrix((np.ones(2 * m, dtype=np.int8), (F[:, :2].ravel(), F[:, 1:].ravel())), shape=(n, n))
    parts, labels = csgraph.connected_components(graph, directed=False)
    if twice_parts != 2 * parts:
        raise MeshError(
            f"the source overlaps itself: its {parts} connected part(s) have {loops} boundary loops, "
            f"{n} vertices, {len(halves.starts)} edges and {m} triangles, which no planar mesh has"
        )
    # One point inside each part: the centre of its first triangle.
    triangle_part = labels[F[:, 0]]
    first = np.empty(parts, dtype=np.int64)
    first[triangle_part[::-1]] = np.arange(m - 1, -1, -1)  # the last write, the lowest index, wins
    centre = P[F[first]].mean(axis=1)
    # First the parts' boxes: only a part whose box holds another part's centre can hold it.
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], np.arange(parts))
    part_lo = np.minimum.reduceat(P[order], starts)
    part_hi = np.maximum.reduceat(P[order], starts)
    guest = np.zeros(parts, dtype=bool)
    host = np.zeros(parts, dtype=bool)
    for p, q in points_in_boxes(centre, part_lo, part_hi):
        inside = (p != q) & (part_lo[q] <= centre[p]).all(axis=1) & (centre[p] <= part_hi[q]).all(axis=1)
        guest[p[inside]] = host[q[inside]] = True
    if not host.any():
        return
    guests = np.flatnonzero(guest)
    near = np.flatnonzero(host[triangle_part])
    a, b, c = P[F[near, 0]], P[F[near, 1]], P[F[near, 2]]
    for g, t in points_in_boxes(centre[guests], np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)):
        p = guests[g]
        keep = triangle_part[near[t]] != p
        p, t = p[keep], t[keep]
        X = centre[p]
        inside = (_orient(a[t], b[t], X) >= 0) & (_orient(b[t], c[t], X) >= 0) & (_orient(c[t], a[t], X) >= 0)
        if inside.any():
            k = int(np.argmax(inside))
            raise MeshError(
                f"the source overlaps itself: triangle {int(first[p[k]])} lies on triangle {int(near[t[k]])} "
                f"of another connected part"
            )


def _count_cycles(tail: np.ndarray, head: np.ndarray) -> int:
    """The number of boundary loops: cycles of the edges tail -> head (one out, one in at each)."""
    if len(tail) == 0:
        return 0
    nodes = np.sort(tail)  # tail and head hold the same vertices, each once
    edges = (np.searchsorted(nodes, tail), np.searchsorted(nodes, head))
    graph = sp.coo_matrix((np.ones(len(nodes), dtype=np.int8), edges), shape=(len(nodes), len(nodes)))
    return int(csgraph.connected_components(graph, directed=False)[0])
