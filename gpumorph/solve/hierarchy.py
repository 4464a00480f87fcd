"""The smoothed-aggregation multigrid hierarchy, built once on the host from pyamg's parts."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

# The strength of connection: the signed form of pyamg's symmetric measure (signed_strength),
# with couplings under 0.1 sqrt(|a_ii a_jj|) dropped. Thin or graded triangles couple weakly
# across; aggregating along those weak couplings (theta = 0) multiplies the iterations on such
# meshes, while even meshes lose nothing. Positive couplings (edges of negative cotangent
# weight, between obtuse triangles) are weak too: the low-energy errors of such regions change
# sign across them, which an aggregate's one value cannot follow (the polar vortex's corners:
# 24 -> 18 CG iterations from zero at 1M triangles, scipy's CG with the same cycle; 21.7 -> 16.4
# in bench_morph.py at 200k; the same levels on the other gallery pairs).
# pyamg's evolution measure does about as well for twice the setup.
# The signed measure also links each lonely row (no strong neighbour, yet a negative coupling)
# to its strongest negative coupling (link_lonely_rows): on coarse levels whole bands of rows
# fell under theta (the ring at 1M triangles: 2,838 of its fourth level's 6,192 rows), and a
# row without a strong neighbour joins no aggregate, so the coarse space lost them (one frame
# from zero: 28 -> 9 CG iterations on the ring at 1M, 22 -> 20 on the polar vortex at 2M; the
# same on the other gallery pairs; scipy's CG with the same cycle).
STRENGTH = ("signed", {"theta": 0.1})
# Galerkin products R A P fill the coarse levels of anisotropic meshes with tiny entries;
# entries under DROP sqrt(a_ii a_jj) are moved onto the diagonal (lump_weak_entries): far
# shorter rows, the same CG iterations on every gallery pair (+-1), less setup.
DROP = 1e-4


class Level(NamedTuple):
    """One level of the hierarchy but the coarsest: its matrix, the prolongation from the next
    coarser level, the restriction R = P^T, and rho(D^-1 A)."""

    A: sp.csr_matrix
    P: sp.csr_matrix
    R: sp.csr_matrix
    rho: float


def lanczos_start(n: int) -> np.ndarray:
    """The unit start vector of the spectral-radius estimates: fixed, so the same in every
    process (and on the host and the device)."""
    q = np.random.default_rng(20031).standard_normal(n)
    return q / np.linalg.norm(q)


def largest_ritz_value(alpha: list[float], beta: list[float]) -> float:
    """The largest eigenvalue of the Lanczos tridiagonal matrix (alpha on the diagonal, the
    first len(alpha) - 1 betas beside it)."""
    k = len(alpha)
    T = np.diag(alpha) + np.diag(beta[: k - 1], 1) + np.diag(beta[: k - 1], -1)
    return float(np.linalg.eigvalsh(T)[-1])


def jacobi_spectral_radius(A: sp.csr_matrix, steps: int = 20) -> float:
    """The largest eigenvalue of D^-1 A (A symmetric positive definite, D its diagonal): the
    largest Ritz value after `steps` of Lanczos on the similar D^-1/2 A D^-1/2, from a fixed
    start (so the same in every process). No reorthogonalisation: lost orthogonality only
    repeats converged Ritz values, and the largest converges first. A slight underestimate
    (BENCHMARKS.md has how slight, on the matrix it was measured on)."""
    n = A.shape[0]
    scale = 1.0 / np.sqrt(A.diagonal())
    steps = max(1, min(steps, n))
    q = lanczos_start(n)
    previous = np.zeros(n)
    alpha, beta = [], []
    for _ in range(steps):
        w = scale * (A @ (scale * q))
        alpha.append(float(q @ w))
        w -= alpha[-1] * q
        if beta:
            w -= beta[-1] * previous
        norm = float(np.linalg.norm(w))
        if norm <= 1e-12 * abs(alpha[-1]):
            break
        beta.append(norm)
        previous, q = q, w / norm
    return largest_ritz_value(alpha, beta)


def improved_candidate(A: sp.csr_matrix) -> np.ndarray:
    """The near-null-space candidate of the finest level: the constant improved by four
    symmetric Gauss-Seidel sweeps on A x = 0 (pyamg's relaxation), (n, 1)."""
    from pyamg.relaxation.utils import relaxation_as_linear_operator

    improve = ("block_gauss_seidel", {"sweep": "symmetric", "iterations": 4})
    return relaxation_as_linear_operator(improve, A, np.zeros((A.shape[0], 1))) @ np.ones((A.shape[0], 1))


def signed_strength(A: sp.csr_matrix, theta: float = 0.0) -> sp.csr_matrix:
    """pyamg's symmetric strength of connection over the negative couplings only: a_ij (j != i)
    strong where -a_ij >= theta sqrt(|a_ii a_jj|), so a positive a_ij is never strong. The
    pattern of the strong entries and the diagonal, values |a_ij| (the pattern is what the
    aggregation reads)."""
    if theta < 0:
        raise ValueError(f"expected a non-negative theta, got {theta!r}")
    A = sp.csr_matrix(A)
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    d = np.abs(A.diagonal())
    keep = (rows == A.indices) | ((A.data < 0) & (A.data * A.data >= theta * theta * d[rows] * d[A.indices]))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[keep], minlength=A.shape[0]))])
    return sp.csr_matrix((np.abs(A.data[keep]), A.indices[keep], indptr), shape=A.shape)


# Keys within this relative distance of a row's largest tie (the lowest column wins): the host-
# and the device-built levels round differently, and on a symmetric mesh many keys are equal
# but for that rounding (the ring at 1M: exact ties picked apart made the two builds' coarsest
# levels differ by 11 % of their largest entry).
LINK_TIE = 1e-9


def link_lonely_rows(A: sp.csr_matrix, S: sp.csr_matrix) -> sp.csr_matrix:
    """The strength pattern S of A (the diagonal and strong entries, values |a_ij|) with each
    lonely row i (no strong off-diagonal, yet some a_ij < 0) linked both ways to the j of its
    largest a_ij^2 / (|a_ii| |a_jj|) over its negative couplings (the lowest j within LINK_TIE):
    S gains (i, j) and (j, i). Positive couplings stay weak. kernels/aggregation_kernels.py's
    link_lonely is its device twin (the same key, the same ties). A and S have sorted indices."""
    A = sp.csr_matrix(A)
    n = A.shape[0]
    # the strong off-diagonals of each row: its entries in S less its diagonal
    lonely = np.flatnonzero(np.diff(S.indptr) - (S.diagonal() != 0) == 0)
    if not len(lonely):
        return S
    # the lonely rows' entries of A only (few rows: no pass over all of A)
    counts = A.indptr[lonely + 1] - A.indptr[lonely]
    rows = np.repeat(lonely, counts)
    q = np.repeat(A.indptr[lonely] - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())
    keep = (A.indices[q] != rows) & (A.data[q] < 0)
    q, rows = q[keep], rows[keep]
    if not len(q):
        return S
    d = np.abs(A.diagonal())
    key = A.data[q] * A.data[q] / (d[rows] * d[A.indices[q]])
    # per row the lowest column whose key is within LINK_TIE of the row's largest (entries come
    # in column order)
    largest = np.zeros(n)
    np.maximum.at(largest, rows, key)
    near = key >= largest[rows] * (1.0 - LINK_TIE)
    q, rows = q[near], rows[near]
    first = np.concatenate([[True], rows[1:] != rows[:-1]])
    q = q[first]
    # both ways, once each where two lonely rows chose each other
    i, j, value = rows[first].astype(np.int64), A.indices[q].astype(np.int64), np.abs(A.data[q])
    pairs, keep = np.unique(np.concatenate([i * n + j, j * n + i]), return_index=True)
    link = sp.csr_matrix((np.concatenate([value, value])[keep], (pairs // n, pairs % n)), shape=A.shape)
    out = (S + link).tocsr()  # a linked (j, i) was weak in S, so no entry is summed twice
    out.sort_indices()
    return out


def strength_matrix(A: sp.csr_matrix, B: np.ndarray, strength):
    """The strength-of-connection matrix for `strength`, a name or (name, options): 'signed'
    (signed_strength, then link_lonely_rows) or one of pyamg's measures ('symmetric',
    'classical', 'evolution')."""
    from pyamg import strength as measures

    name, options = (strength, {}) if isinstance(strength, str) else strength
    if name == "signed":
        return link_lonely_rows(A, signed_strength(A, **options))
    if name == "symmetric":
        return measures.symmetric_strength_of_connection(A, **options)
    if name == "classical":
        return measures.classical_strength_of_connection(A, **options)
    if name == "evolution":
        # its spectral-radius estimate starts from np.random: a fixed seed keeps the
        # hierarchy (and so every frame's bits) the same in every process
        state = np.random.get_state()
        np.random.seed(20031)
        try:
            A.symmetry = "hermitian"
            return measures.evolution_strength_of_connection(A, B, **options)
        finally:
            np.random.set_state(state)
    raise ValueError(f"unknown strength measure {name!r}: expected signed, symmetric, classical or evolution")


def lump_weak_entries(A: sp.csr_matrix, drop: float) -> sp.csr_matrix:
    """A with its off-diagonal entries |a_ij| < drop sqrt(a_ii a_jj) moved onto the diagonal
    (a symmetric criterion, so A stays symmetric; row sums, and so the constants A maps to
    zero, are kept: the change a_ij (e_i - e_j)(e_i - e_j)^T of each entry vanishes on
    constants). A unchanged where that would take a tenth of some row's diagonal."""
    if drop <= 0:
        return A
    M = A.tocoo()
    diagonal = A.diagonal()
    off = M.row != M.col
    weak = off & (np.abs(M.data) < drop * np.sqrt(np.abs(diagonal[M.row] * diagonal[M.col])))
    if not weak.any():
        return A
    lumped = diagonal + np.bincount(M.row[weak], M.data[weak], minlength=A.shape[0])
    if np.any(lumped < 0.9 * diagonal):
        return A  # some row would lose a tenth of its diagonal: keep this level exact
    keep = off & ~weak
    rows = np.concatenate([M.row[keep], np.arange(A.shape[0])])
    cols = np.concatenate([M.col[keep], np.arange(A.shape[0])])
    out = sp.csr_matrix((np.concatenate([M.data[keep], lumped]), (rows, cols)), shape=A.shape)
    out.sort_indices()
    return out


def aggregation_hierarchy(A: sp.csr_matrix, strength=STRENGTH, max_coarse: int = 400, max_levels: int = 10,
                          drop: float = DROP):
    """Smoothed aggregation as pyamg's `smoothed_aggregation_solver` builds it by default
    (standard aggregation of a strength-of-connection graph; the constant candidate improved by
    four symmetric Gauss-Seidel sweeps on the finest level; prolongators
    P = (I - 4/(3 rho) D^-1 A) T from the tentative T), assembled here from pyamg's parts so
    that each level's rho(D^-1 A) is estimated once, for both the prolongation smoother and the
    V-cycle's Jacobi sweeps, and everything stays CSR; each coarse operator R A P then has its
    entries under `drop` lumped onto the diagonal (lump_weak_entries). Several times faster
    than pyamg's own `smoothed_aggregation_solver`, and no random numbers on the default path.

    Returns ([Level(A, P, R = P^T, rho) for every level but the coarsest], A_coarsest)."""
    from pyamg.aggregation import fit_candidates, standard_aggregation

    A = sp.csr_matrix(A, dtype=np.float64)
    B = np.ones((A.shape[0], 1))
    levels = []
    while A.shape[0] > max_coarse and len(levels) < max_levels - 1:
        aggregates, _ = standard_aggregation(sp.csr_matrix(strength_matrix(A, B, strength)))
        if not 0 < aggregates.shape[1] < A.shape[0]:
            break  # nothing left to coarsen
        if not levels:
            B = improved_candidate(A)
        T, B = fit_candidates(aggregates, B)
        T = sp.csr_matrix(T)
        rho = jacobi_spectral_radius(A)
        P = (T - sp.diags((4.0 / (3.0 * rho)) / A.diagonal()) @ (A @ T)).tocsr()
        R = P.T.tocsr()
        levels.append(Level(A, P, R, rho))
        A = lump_weak_entries(R @ (A @ P), drop)
        A.sort_indices()
    return levels, A
