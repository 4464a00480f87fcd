"""Half-edges grouped by undirected edge: the manifold and orientation checks, and the
edge-triangle adjacency that the dual graph is built from."""
from __future__ import annotations

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.arrays import as_triangles

_INT64_MAX = int(np.iinfo(np.int64).max)
# Vertex counts n whose edge keys i * n + j (i, j < n) fit an int64.
_KEY_VERTICES = 3_037_000_499


# A mesh whose nearby half-edges have nearby smallest vertices: the sampled half-edges' median
# jump in it is below this fraction of the vertices.
_LOCAL_JUMP = 0.01
_SAMPLE_STRIDE = 97


def is_local(lo: np.ndarray, n: int) -> bool:
    """Whether the half-edges' smallest vertices ``lo`` change little from one half-edge to a
    nearby one: meshes from grids, generators and most files, whose keys come in long sorted
    runs, against a shuffled order of the triangles or of the vertices (a millisecond at 1M)."""
    sample = lo[::_SAMPLE_STRIDE]
    return len(sample) < 2 or float(np.median(np.abs(np.diff(sample)))) < _LOCAL_JUMP * n


def stable_edge_order(key: np.ndarray, n: int, local: bool) -> tuple[np.ndarray, np.ndarray]:
    """(order, key[order]): the stable sort of the edge keys ``key`` (< n * n).

    Two routes to the same order. numpy's stable argsort (timsort) takes long sorted runs
    fast: at 1M triangles on the 2-core CPU machine 0.04 s (the grid vortex) and 0.11 s (the
    polar one) against 0.26-0.29 s for the other route. In a shuffled order it takes 0.30-0.46
    s: there, where (key, h) fit one int64, a plain sort of the packed values (key * 3m + h)
    gives the same order in 0.26-0.29 s."""
    count = len(key)
    if local or n * n * count > _INT64_MAX:
        order = np.argsort(key, kind="stable")
        return order, key[order]
    packed = np.sort(key * count + np.arange(count, dtype=np.int64))
    return packed % count, packed // count


class HalfEdges:
    """The 3m half-edges of F (m, 3) grouped by undirected edge (a stable sort by key).

    Half-edge h = 3 t + k runs from F[t, k] to F[t, (k + 1) % 3]. Within a group the half-edges
    keep increasing h, hence increasing triangle index.
    """

    def __init__(self, F: np.ndarray, n: int | None = None):
        self.tail = F.ravel()
        self.head = F[:, [1, 2, 0]].ravel()
        lo = np.minimum(self.tail, self.head)
        hi = np.maximum(self.tail, self.head)
        if n is None:
            n = int(F.max()) + 1 if F.size else 1
        if n > _KEY_VERTICES:
            # Indices so large that lo * n + hi would overflow: rank them first (same order).
            ranks = np.unique(np.concatenate([lo, hi]), return_inverse=True)[1]
            key_lo, key_hi, n = ranks[: len(lo)], ranks[len(lo) :], int(ranks.max()) + 1
        else:
            key_lo, key_hi = lo, hi
        key = key_lo * n + key_hi
        self.order, key = stable_edge_order(key, n, local=is_local(key_lo, n))
        first = np.ones(len(key), dtype=bool)
        first[1:] = key[1:] != key[:-1]
        self.starts = np.flatnonzero(first)
        self.counts = np.diff(np.append(self.starts, len(key)))
        h0 = self.order[self.starts]
        self.edges = np.stack([lo[h0], hi[h0]], axis=1)

    def check_manifold(self) -> None:
        """MeshError naming the first edge shared by more than two triangles."""
        crowded = self.counts > 2
        if crowded.any():
            e = int(np.argmax(crowded))
            s, c = int(self.starts[e]), int(self.counts[e])
            tris = (self.order[s : s + c] // 3).tolist()
            i, j = self.edges[e].tolist()
            raise MeshError(
                f"edge ({i}, {j}) is shared by {c} triangles ({', '.join(map(str, tris))}); "
                f"at most 2 may share an edge ({int(crowded.sum())} such edges)"
            )

    def adjacency(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(edges, tri_a, tri_b) as :func:`edge_triangle_adjacency` returns them."""
        inner = self.counts == 2
        tri_a = self.order[self.starts] // 3
        tri_b = np.full(len(self.starts), -1, dtype=np.int64)
        tri_b[inner] = self.order[self.starts[inner] + 1] // 3
        return self.edges.astype(np.int64, copy=False), tri_a.astype(np.int64, copy=False), tri_b

    def edge_ids(self) -> np.ndarray:
        """(3m,) int64: the edge (a row of ``edges``) of each half-edge h = 3 t + k."""
        ids = np.empty(len(self.order), dtype=np.int64)
        ids[self.order] = np.repeat(np.arange(len(self.starts), dtype=np.int64), self.counts)
        return ids

    def check_directions(self, reversed_: bool = False) -> None:
        """MeshError naming two triangles that traverse their shared edge the same way.

        ``reversed_``: the triangles were flipped after this object was built, so the edge is
        named in the flipped direction.
        """
        inner = self.starts[self.counts == 2]
        ha, hb = self.order[inner], self.order[inner + 1]
        same = self.tail[ha] == self.tail[hb]
        if same.any():
            k = int(np.argmax(same))
            a, b = int(ha[k] // 3), int(hb[k] // 3)
            i, j = int(self.tail[ha[k]]), int(self.head[ha[k]])
            if reversed_:
                i, j = j, i
            raise MeshError(
                f"inconsistent orientation: triangles {a} and {b} both traverse edge "
                f"({min(i, j)}, {max(i, j)}) from {i} to {j}, so they overlap in the source "
                f"({int(same.sum())} such edges)"
            )


def edge_triangle_adjacency(triangles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The undirected edges of a triangulation and the one or two triangles on each.

    Computed without Python loops: the 3m half-edges are sorted by the key ``i * n + j`` of
    their sorted vertex pair (i < j) and grouped.

    Args:
        triangles: (m, 3) integer vertex indices (any orientation).

    Returns:
        edges: (e, 2) int64, each row a vertex pair (i, j) with i < j; rows sorted
            lexicographically.
        tri_a: (e,) int64, the lower-numbered triangle on each edge.
        tri_b: (e,) int64, the higher-numbered triangle on each edge, or -1 for a boundary edge.
        The interior edges (``tri_b >= 0``) are exactly the edges of the dual graph.

    Raises:
        MeshError: triangles not (m, 3) integer, negative indices, or an edge shared by more
            than two triangles (named with its triangles). Nothing else is checked: a triangle
            that repeats a vertex gives an edge (i, i), or one edge with tri_a == tri_b; a
            validated ``MeshPair.triangles`` has neither.
    """
    return edge_structure(triangles).adjacency()


def edge_structure(triangles) -> HalfEdges:
    """The HalfEdges of a triangulation, checked as :func:`edge_triangle_adjacency` checks it
    (whose result is their ``adjacency()``; ``edge_ids()`` maps half-edges to those edges)."""
    F = as_triangles(triangles)
    if (F < 0).any():
        t, corner = divmod(int(np.argmax(F < 0)), 3)
        raise MeshError(f"triangle {t} has vertex index {int(F[t, corner])}, which is negative")
    halves = HalfEdges(np.array(F, dtype=np.int64, order="C"))
    halves.check_manifold()
    return halves
