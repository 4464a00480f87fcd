"""The dual graph of a triangulation, coherent rotation angles (Choi & Szymczak 2003,
Algorithm 1) and the dual loops whose winding numbers show why a coherent choice can fail.

Everything here is vectorised numpy/scipy: the breadth-first order comes from
scipy.sparse.csgraph and the angle offsets are summed down the BFS tree one level at a time
(pointer jumping for what lies below MAX_LEVEL_STEPS levels), so a million triangles take a
fraction of a second, with no recursion and no Python loop over triangles.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from gpumorph.mesh import edge_structure

TWO_PI = 2.0 * np.pi


@dataclass
class DualGraph:
    """Triangles that share an edge.

    pairs: (e, 2) int64, the two triangles of each interior edge (pairs[:, 0] < pairs[:, 1]);
    shared: (e, 2) int64, the edge's two vertex indices; labels: (m,) int64 component of each
    triangle; roots: (c,) int64 the BFS root of each component (its lowest triangle index).
    edges: (E, 2) int64, every edge of the mesh (i < j, sorted), interior and boundary;
    edge_of: (3m,) int64, the edge of each half-edge h = 3 t + k, from corner k to k + 1.
    """

    n_triangles: int
    pairs: np.ndarray
    shared: np.ndarray
    labels: np.ndarray
    roots: np.ndarray
    _matrix: sp.csr_matrix = field(repr=False, default=None)
    edges: np.ndarray = field(repr=False, default=None)
    edge_of: np.ndarray = field(repr=False, default=None)
    _keys: np.ndarray = field(repr=False, default=None)
    _tree0: tuple = field(repr=False, default=None)  # (order, pred) of the BFS from triangle 0, until used

    @property
    def n_components(self) -> int:
        return len(self.roots)

    def shared_edge(self, a: int, b: int) -> np.ndarray:
        """The two vertices of the edge that triangles a and b share."""
        return self.shared_edges([a], [b])[0]

    def shared_edges(self, a, b) -> np.ndarray:
        """(k, 2) the vertices of the edges that triangles a[i] and b[i] share (KeyError if
        some pair shares none)."""
        a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
        if self._keys is None:  # pairs are sorted, so their keys are too
            self._keys = self.pairs[:, 0] * self.n_triangles + self.pairs[:, 1]
        want = np.minimum(a, b) * self.n_triangles + np.maximum(a, b)
        if len(self._keys) == 0:
            k, missing = np.zeros(len(want), dtype=np.int64), np.ones(len(want), dtype=bool)
        else:
            k = np.minimum(np.searchsorted(self._keys, want), len(self._keys) - 1)
            missing = self._keys[k] != want
        if np.any(missing):
            i = int(np.flatnonzero(missing)[0])
            raise KeyError(f"triangles {int(a[i])} and {int(b[i])} share no edge")
        return self.shared[k]


def dual_graph(triangles: np.ndarray, halves=None, edge_of: np.ndarray | None = None) -> DualGraph:
    """Build the dual graph of (m, 3) triangles (edges shared by more than two triangles
    raise MeshError). halves: their HalfEdges where already sorted (MeshPair.take_halfedges);
    edge_of: their ``edge_ids()`` where already computed."""
    F = np.asarray(triangles, dtype=np.int64)
    m = len(F)
    if halves is None:
        halves = edge_structure(F)
    edges, tri_a, tri_b = halves.adjacency()
    interior = tri_b >= 0
    pairs = np.stack([tri_a[interior], tri_b[interior]], axis=1)
    shared = edges[interior]
    # by (a, b) with a < b: one sort of the packed keys a * m + b (m^2 fits an int64)
    sort = np.argsort(pairs[:, 0] * m + pairs[:, 1], kind="stable")
    pairs, shared = pairs[sort], shared[sort]
    # the upper triangle is CSR as it stands (rows a ascending, columns b ascending within)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(pairs[:, 0], minlength=m))])
    upper = sp.csr_matrix((np.ones(len(pairs), dtype=np.int8), pairs[:, 1], indptr), shape=(m, m))
    matrix = (upper + upper.T.tocsr()).tocsr()
    # most meshes are one piece: one breadth-first search from triangle 0 shows it (and is the
    # angles' tree for the default root), at a third of a components pass's cost. The matrix is
    # symmetric, so the directed search is the undirected one, bit for bit.
    tree = _search(matrix, 0) if m else None
    if tree is not None and len(tree[0]) == m:
        labels, roots = np.zeros(m, dtype=np.int64), np.zeros(1, dtype=np.int64)
    else:
        tree = None
        _, labels = csgraph.connected_components(matrix, directed=False)
        labels = labels.astype(np.int64)
        # connected_components numbers components by first appearance, so each root is the
        # lowest triangle index of its component.
        roots = np.full(labels.max() + 1 if m else 0, -1, dtype=np.int64)
        roots[labels[::-1]] = np.arange(m - 1, -1, -1)
    edge_of = halves.edge_ids() if edge_of is None else edge_of
    return DualGraph(m, pairs, shared, labels, roots, matrix, edges=edges, edge_of=edge_of, _tree0=tree)


def _search(matrix: sp.csr_matrix, root: int) -> tuple[np.ndarray, np.ndarray]:
    """(order, pred): a breadth-first search from `root` in a symmetric matrix's graph, the
    nodes reached in the order visited and every node's predecessor (int64; the root points to
    itself, unreached nodes are negative)."""
    order, pred = csgraph.breadth_first_order(matrix, root, directed=True, return_predecessors=True)
    pred = pred.astype(np.int64)
    pred[root] = root
    return order.astype(np.int64), pred


def _bfs_tree(graph: DualGraph, roots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(order, pred): a breadth-first forest from `roots`, every triangle in the order visited
    (the roots first, then level by level) and its predecessor (roots point to themselves).
    One BFS from a virtual node joined to every root covers all components."""
    m = graph.n_triangles
    if len(roots) == 1:  # one component: a plain BFS from its root (the same tree)
        if roots[0] == 0 and graph._tree0 is not None:
            tree, graph._tree0 = graph._tree0, None  # dual_graph's search, taken (not kept twice)
            return tree
        order, pred = _search(graph._matrix, int(roots[0]))
    else:
        hub = sp.coo_matrix(
            (np.ones(len(roots), dtype=np.int8), (np.full(len(roots), m), roots)), shape=(m + 1, m + 1)
        )
        base = graph._matrix
        big = sp.bmat([[base, None], [None, sp.csr_matrix((1, 1), dtype=np.int8)]], format="csr")
        big = (big + hub + hub.T).tocsr()
        order, pred = csgraph.breadth_first_order(big, m, directed=True, return_predecessors=True)  # symmetric
        order, pred = order[1:].astype(np.int64), pred[:m].astype(np.int64)  # the hub left out
        pred[roots] = roots
    if len(order) != m or np.any(pred < 0):
        raise RuntimeError("BFS did not reach every triangle")
    return order, pred


def _sum_to_root(values: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """For each node, the sum of `values` over its path to its root, by pointer jumping:
    O(m log depth) vectorised work instead of a sequential walk. Roots must hold 0."""
    acc = values.copy()
    anc = pred.copy()
    # invariant: acc[v] is the sum over the path from v (inclusive) to anc[v] (exclusive)
    while True:
        nxt = anc[anc]
        if np.array_equal(nxt, anc):
            return acc
        acc = acc + acc[anc]
        anc = nxt


# breadth-first levels summed one numpy step each, up to this many; deeper trees (long strips)
# finish by pointer jumping
MAX_LEVEL_STEPS = 20_000


def _sum_down_levels(values: np.ndarray, order: np.ndarray, pred: np.ndarray, n_roots: int) -> np.ndarray:
    """_sum_to_root of integer `values` for a breadth-first forest, level by level.

    In visiting order the nodes come level by level and a node's predecessor comes before it,
    at non-decreasing positions. So each next level ends where the predecessors' positions
    leave the current one, and one vectorised step adds the predecessors' sums to it: O(m)
    work in all and one step a level, against log2(depth) passes over every node. Integer
    sums: the same values as pointer jumping, in any order."""
    m = len(order)
    position = np.empty(m, dtype=np.int64)
    position[order] = np.arange(m, dtype=np.int64)
    before = position[pred[order]]  # the predecessor's position, for each position
    before[:n_roots] = -1
    acc = values[order].astype(np.int64)
    high, steps = n_roots, 0
    while high < m and steps < MAX_LEVEL_STEPS:
        nxt = int(np.searchsorted(before, high, side="left"))  # the first node of a later level
        acc[high:nxt] += acc[before[high:nxt]]
        high, steps = nxt, steps + 1
    if high < m:
        # a deep tree: the rest by pointer jumping below one root of value 0, each node whose
        # predecessor is summed already starting from that sum
        parent = before[high:]
        attached = parent < high
        rest = acc[high:]
        rest[attached] += acc[parent[attached]]
        below = np.where(attached, 0, parent - high + 1)
        acc[high:] = _sum_to_root(np.concatenate([[0], rest]), np.concatenate([[0], below]))[1:]
    out = np.empty(m, dtype=np.int64)
    out[order] = acc
    return out


def assign_angles(
    angle0: np.ndarray, graph: DualGraph, mode: str = "coherent", root: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Rotation angles (m,) and the BFS predecessors (m,) used to pick them.

    naive: a = a0 in (-pi, pi]. coherent: from each component's root (a = a0 there), each
    triangle reached from a neighbour takes a0 + 2 pi k within pi of that neighbour.
    `root` replaces the root of the component that contains it.
    """
    a0 = np.asarray(angle0, dtype=np.float64)
    roots = graph.roots.copy()
    if not 0 <= root < graph.n_triangles:
        raise ValueError(f"root triangle {root} is out of range (0..{graph.n_triangles - 1})")
    roots[graph.labels[root]] = root
    order, pred = _bfs_tree(graph, roots)
    if mode == "naive":
        return a0.copy(), pred
    if mode != "coherent":
        raise ValueError(f"unknown angle mode {mode!r}: expected 'coherent' or 'naive'")
    # k[v] = k[pred v] + round((a0[pred v] - a0[v]) / 2 pi): integers, so no rounding drift.
    step = np.rint((a0[pred] - a0) / TWO_PI).astype(np.int64)
    step[roots] = 0
    k = _sum_down_levels(step, order, pred, len(roots))
    return a0 + TWO_PI * k, pred


def find_violations(angles: np.ndarray, graph: DualGraph) -> np.ndarray:
    """Indices into graph.pairs of dual edges with |a(T) - a(T')| >= pi."""
    a = np.asarray(angles)
    diff = np.abs(a[graph.pairs[:, 0]] - a[graph.pairs[:, 1]])
    return np.flatnonzero(diff >= np.pi)


def tree_loop(pred: np.ndarray, a: int, b: int) -> list[int]:
    """The dual loop a -> ... -> lca -> ... -> b (closed by the dual edge b-a) in the BFS tree."""
    path_a = [a]
    while pred[path_a[-1]] != path_a[-1]:
        path_a.append(int(pred[path_a[-1]]))
    depth_of = {t: i for i, t in enumerate(path_a)}
    path_b = [b]
    while path_b[-1] not in depth_of:
        nxt = int(pred[path_b[-1]])
        if nxt == path_b[-1]:
            raise ValueError(f"triangles {a} and {b} lie in different components")
        path_b.append(nxt)
    lca = path_b[-1]
    return path_a[: depth_of[lca] + 1] + path_b[-2::-1]


def winding_number(X: np.ndarray, graph: DualGraph, loop: list[int]) -> float:
    """Turning number of the closed polyline through the midpoints of the edges shared by
    consecutive triangles of `loop` (the last triangle shares an edge with the first)."""
    loop = np.asarray(loop, dtype=np.int64)
    e = graph.shared_edges(loop, np.roll(loop, -1))
    mids = 0.5 * (X[e[:, 0]] + X[e[:, 1]])
    seg = np.roll(mids, -1, axis=0) - mids
    nxt = np.roll(seg, -1, axis=0)
    cross = seg[:, 0] * nxt[:, 1] - seg[:, 1] * nxt[:, 0]
    dot = np.einsum("ij,ij->i", seg, nxt)
    return float(np.arctan2(cross, dot).sum() / TWO_PI)


def loop_report(
    source: np.ndarray, target: np.ndarray, graph: DualGraph, pred: np.ndarray, edge: int
) -> dict:
    """The dual loop through violating dual edge `edge` and its winding numbers."""
    a, b = (int(x) for x in graph.pairs[edge])
    loop = tree_loop(pred, a, b)
    return {
        "edge": [a, b],
        "triangles": loop,
        "winding_source": round(winding_number(source, graph, loop), 6),
        "winding_target": round(winding_number(target, graph, loop), 6),
    }
