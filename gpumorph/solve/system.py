"""The normal matrix of the ARAP energy, built once.

The energy sum_T w_T ||B_T(V) - A_T(t)||_F^2 is quadratic in V with the same n x n matrix
L_ab = sum_T w_T g_{T,a} . g_{T,b} for x and y; only the right-hand side depends on t.
L is singular: each connected component of the mesh can translate freely. The solvers fix one
gauge vertex per component at 0; the caller then translates each component to its anchor.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph


def _assemble_by_edges(n: int, edges: np.ndarray, edge_of: np.ndarray, off: np.ndarray,
                       diagonal: np.ndarray) -> sp.csr_matrix:
    """L from its per-edge sums (at most two triangles an edge: a sum in either order has the
    same bits) and its diagonal: the strict upper triangle is CSR as the sorted edges stand, and
    L = U + D + U^T, each step linear in the entries."""
    values = np.bincount(edge_of, off, len(edges))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(edges[:, 0], minlength=n))])
    upper = sp.csr_matrix((values, edges[:, 1], indptr), shape=(n, n))
    return (upper + sp.diags(diagonal, format="csr") + upper.T.tocsr()).tocsr()


class NormalSystem:
    """L (n x n CSR float64, no explicit zeros) and the vertex components with their gauge
    vertices.

    triangles: (m, 3) int; gradients: (m, 3, 2) float64, the rows g_{T,l}; weights: (m,) float64;
    edges, edge_of: the mesh's edges (E, 2), i < j, sorted, and the edge of each half-edge
    h = 3 t + k from corner k to k + 1 (topology.DualGraph has both), or None: with them L is
    assembled without a sort (the same matrix, bit for bit).
    """

    def __init__(self, triangles: np.ndarray, gradients: np.ndarray, weights: np.ndarray, n_vertices: int,
                 edges: np.ndarray | None = None, edge_of: np.ndarray | None = None):
        F = np.asarray(triangles, dtype=np.int64)
        G = np.asarray(gradients, dtype=np.float64)
        w = np.asarray(weights, dtype=np.float64)
        # w_T g_a . g_b for the corners a, b of each triangle: the three off-diagonal pairs (each
        # entered both ways) and the diagonal, summed per vertex first (no 3x3 blocks: fewer
        # entries for the sparse assembly to sort)
        a, b = [0, 1, 2], [1, 2, 0]
        # g_k . g_(k+1) and g_k . g_k from the x and y columns (no gathered copies of G)
        gx, gy = G[:, :, 0], G[:, :, 1]
        off = (w[:, None] * (gx * np.roll(gx, -1, axis=1) + gy * np.roll(gy, -1, axis=1))).ravel()
        diagonal = np.bincount(F.ravel(), (w[:, None] * (gx * gx + gy * gy)).ravel(), n_vertices)
        if edges is not None:
            L = _assemble_by_edges(n_vertices, edges, edge_of, off, diagonal)
        else:
            every = np.arange(n_vertices)
            rows = np.concatenate([F[:, a].ravel(), F[:, b].ravel(), every])
            cols = np.concatenate([F[:, b].ravel(), F[:, a].ravel(), every])
            L = sp.csr_matrix((np.concatenate([off, off, diagonal]), (rows, cols)), shape=(n_vertices, n_vertices))
            L.sum_duplicates()
        # Where an edge's cotangent weights cancel (the diagonals of a regular grid) the sum is
        # an explicit 0.0; SuperLU and the CSR kernels would carry it as fill and work.
        L.eliminate_zeros()
        L.sort_indices()
        self.L = L
        self.n = n_vertices
        # one breadth-first search shows a mesh in one piece, at a tenth of a components pass
        # (L is symmetric: the directed search is the undirected one)
        if n_vertices and len(csgraph.breadth_first_order(L, 0, directed=True, return_predecessors=False)) == n_vertices:
            n_comp, labels = 1, np.zeros(n_vertices, dtype=np.int64)
        else:
            n_comp, labels = csgraph.connected_components(L, directed=False)
        self.labels = labels.astype(np.int64)
        self.n_components = int(n_comp)
        # connected_components labels by first appearance: the gauge is each component's lowest vertex
        gauge = np.full(n_comp, -1, dtype=np.int64)
        gauge[self.labels[::-1]] = np.arange(n_vertices - 1, -1, -1)
        self.gauge = gauge
        self.free = np.ones(n_vertices, dtype=bool)
        self.free[gauge] = False

    def pinned_matrix(self) -> sp.csr_matrix:
        """L with gauge rows and columns replaced by the identity: SPD, same solution."""
        L, free = self.L, self.free
        # L's entries where row and column are free, 1 on the gauge diagonals, the rest dropped:
        # D L D + (I - D) bit for bit, in one pass over the entries instead of two products
        rows = np.repeat(np.arange(self.n), np.diff(L.indptr))
        gauge_diagonal = (rows == L.indices) & ~free[rows]
        if np.count_nonzero(gauge_diagonal) < len(self.gauge):  # a gauge row without a diagonal entry
            D = sp.diags(free.astype(np.float64))
            A = (D @ L @ D + sp.diags((~free).astype(np.float64))).tocsr()
        else:
            data = np.where(free[rows] & free[L.indices], L.data, 0.0)
            data[gauge_diagonal] = 1.0
            A = sp.csr_matrix((data, L.indices.copy(), L.indptr.copy()), shape=L.shape)
        A.eliminate_zeros()
        A.sort_indices()
        return A

    def reduced_matrix(self) -> sp.csc_matrix:
        """L without the gauge rows and columns: SPD, (n - components) square, CSC."""
        free = np.flatnonzero(self.free)
        return self.L[free][:, free].tocsc()
