"""The CPU baseline a competent user would write without gpumorph: numpy on flat per-triangle
arrays and scipy's `factorized`, everything but the per-frame work counted as setup.

Same conventions as gpumorph (README "Conventions"): right polar decomposition per triangle,
coherent angles (taken from the caller: the breadth-first walk is not what is being timed),
R(t a) ((1 - t) I + t S), uniform weights, the vertex mean of one component on its straight
line. Written independently of gpumorph's kernels, so its results also check gpumorph's.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class PlainScipyMorph:
    """setup_s: seconds of polar decompositions, gradients, matrix assembly and factorization.
    vertices(t) -> (n, 2). One connected mesh; the last vertex is the gauge."""

    def __init__(self, source: np.ndarray, target: np.ndarray, triangles: np.ndarray, angles: np.ndarray,
                 symmetric: bool = False):
        start = time.perf_counter()
        P, Q, F = (np.asarray(x, dtype=np.float64) for x in (source, target, triangles))
        F = F.astype(np.int64)
        self.n, self.F = len(P), F
        i, j, k = F[:, 0], F[:, 1], F[:, 2]
        # E = [x_j - x_i, x_k - x_i] as flat entries e00 e01 / e10 e11
        p00, p10 = P[j, 0] - P[i, 0], P[j, 1] - P[i, 1]
        p01, p11 = P[k, 0] - P[i, 0], P[k, 1] - P[i, 1]
        q00, q10 = Q[j, 0] - Q[i, 0], Q[j, 1] - Q[i, 1]
        q01, q11 = Q[k, 0] - Q[i, 0], Q[k, 1] - Q[i, 1]
        det = p00 * p11 - p01 * p10
        # E_P^-1
        n00, n01, n10, n11 = p11 / det, -p01 / det, -p10 / det, p00 / det
        # A = E_Q E_P^-1
        a00, a01 = q00 * n00 + q01 * n10, q00 * n01 + q01 * n11
        a10, a11 = q10 * n00 + q11 * n10, q10 * n01 + q11 * n11
        a0 = np.arctan2(a10 - a01, a00 + a11)
        c, s = np.cos(a0), np.sin(a0)
        # S = R(a0)^T A
        self.s00, self.s01 = c * a00 + s * a10, c * a01 + s * a11
        self.s10, self.s11 = -s * a00 + c * a10, -s * a01 + c * a11
        self.angles = np.asarray(angles, dtype=np.float64)
        # gradient rows g_l of the barycentric coordinates: D E_P^-1, D = [[-1, -1], [1, 0], [0, 1]]
        gx = np.stack([-n00 - n10, n00, n10], 1)
        gy = np.stack([-n01 - n11, n01, n11], 1)
        self.gx, self.gy = gx, gy
        rows = np.repeat(F, 3, axis=1).ravel()
        cols = np.tile(F, (1, 3)).ravel()
        values = (gx[:, :, None] * gx[:, None, :] + gy[:, :, None] * gy[:, None, :]).ravel()
        L = sp.csr_matrix((values, (rows, cols)), shape=(self.n, self.n))
        L.eliminate_zeros()
        self.free = np.arange(self.n - 1)
        reduced = L[: self.n - 1][:, : self.n - 1].tocsc()
        if symmetric:
            lu = spla.splu(reduced, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            self._solve = lu.solve
        else:
            self._solve = spla.factorized(reduced)
        self.mean_P, self.mean_Q = P.mean(axis=0), Q.mean(axis=0)
        self.setup_s = time.perf_counter() - start

    def vertices(self, t: float) -> np.ndarray:
        c, s = np.cos(t * self.angles), np.sin(t * self.angles)
        u = 1.0 - t
        m00, m01 = u + t * self.s00, t * self.s01
        m10, m11 = t * self.s10, u + t * self.s11
        # A(t) = R(t a) M
        b00, b01 = c * m00 - s * m10, c * m01 - s * m11
        b10, b11 = s * m00 + c * m10, s * m01 + c * m11
        F, n = self.F.ravel(), self.n
        bx = np.bincount(F, (b00[:, None] * self.gx + b01[:, None] * self.gy).ravel(), n)
        by = np.bincount(F, (b10[:, None] * self.gx + b11[:, None] * self.gy).ravel(), n)
        X = np.zeros((n, 2))
        X[:-1] = self._solve(np.stack([bx[:-1], by[:-1]], 1))
        return X + ((1.0 - t) * self.mean_P + t * self.mean_Q - X.mean(axis=0))
