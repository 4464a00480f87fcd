"""The smoothed-aggregation hierarchy built on a Warp device: strength of connection,
tentative and smoothed prolongators, Galerkin products, lumping and the spectral radii, in Warp
kernels (kernels/aggregation_kernels.py; the sparse steps are device_sparse.py's), from the
finest matrix to the coarsest.

It follows `hierarchy.aggregation_hierarchy` (the host build from pyamg's parts, kept as the
reference and the fallback) step for step, in the same arithmetic order where it can: the
same aggregates give the same matrices to rounding. Three steps stay on the host:

- the aggregation itself by default: pyamg's standard aggregation is a greedy pass in index
  order, milliseconds at 1M triangles once the strength graph is on the host. The GPU route
  (a distance-2 maximal independent set from hashed priorities, Bell, Dalton and Olson, "Exposing
  fine-grained parallelism in algebraic multigrid methods", SIAM J. Sci. Comput. 2012) is
  `aggregation='device'`: its aggregates are larger and less regular, and the CG takes more
  iterations (BENCHMARKS.md);
- the candidate's four symmetric Gauss-Seidel sweeps on the finest level (pyamg's, sequential);
- the dense inverse of the coarsest level.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
import warp as wp

from gpumorph.kernels import aggregation_kernels as K
from gpumorph.kernels import sparse_kernels as SK
from gpumorph.solve.device_sparse import DeviceMatrix, diagonal, lump_weak_entries, multiply, offsets_of, \
    spectral_radius, transpose
from gpumorph.solve.hierarchy import DROP, LINK_TIE, improved_candidate

# Rounds of the independent-set search between checks for its end.
CHECK_ROUNDS = 8


class DeviceLevelData(NamedTuple):
    """One level but the coarsest, on the device: A, P, R = P^T, rho(D^-1 A) and the damped
    Jacobi weights 4 / (3 rho) / a_ii (float64), which smoothed P and then smooth the cycle."""

    A: DeviceMatrix
    P: DeviceMatrix
    R: DeviceMatrix
    rho: float
    weights: wp.array


def strength(A: DeviceMatrix, diag: wp.array, theta: float, signed: bool = True) -> tuple[wp.array, wp.array]:
    """The strength of connection as a flag per entry, and each row's strong off-diagonal
    count: hierarchy.strength_matrix's signed measure (signed_strength, then link_lonely_rows)
    or pyamg's symmetric one."""
    d = A.device
    strong = wp.empty(max(A.nnz, 1), dtype=wp.int32, device=d)
    degree = wp.empty(A.shape[0], dtype=wp.int32, device=d)
    wp.launch(K.strong_entries, dim=A.shape[0],
              inputs=[*A.args, diag, float(theta) * float(theta), int(bool(signed)), strong, degree], device=d)
    if signed:
        lonely = wp.empty(A.shape[0], dtype=wp.int32, device=d)
        wp.launch(K.lonely_rows, dim=A.shape[0], inputs=[degree, lonely], device=d)
        wp.launch(K.link_lonely, dim=A.shape[0], inputs=[*A.args, diag, lonely, LINK_TIE, strong, degree], device=d)
    return strong, degree


def independent_set(A: DeviceMatrix, strong: wp.array, degree: wp.array, seed: int,
                    ordered_rounds: int = 0) -> tuple[wp.array, int]:
    """A distance-2 maximal independent set of the strength graph (nodes with strong
    neighbours only): each round, an undecided node whose key is the largest within two steps
    joins, and nodes within two steps of a member leave. Priorities are hashed from `seed`
    (a few dozen rounds); for the first `ordered_rounds` rounds the lowest index wins instead,
    which, run to the end, is the set of pyamg's greedy pass (but takes rounds in proportion to
    the mesh's dependency chains: thousands at 1M triangles). The state of each node (K.IN,
    K.OUT) and the rounds run."""
    d = A.device
    n = A.shape[0]
    state = wp.empty(n, dtype=wp.int32, device=d)
    keys = wp.empty(n, dtype=wp.int64, device=d)
    reach1 = wp.empty(n, dtype=wp.int64, device=d)
    reach2 = wp.empty(n, dtype=wp.int64, device=d)
    undecided = wp.zeros(1, dtype=wp.int32, device=d)
    wp.launch(K.mis_start, dim=n, inputs=[degree, -1 if ordered_rounds > 0 else seed, state, keys], device=d)

    def block(seed_now: int) -> None:
        for _ in range(CHECK_ROUNDS):
            wp.launch(K.neighbour_max, dim=n, inputs=[A.offsets, A.columns, strong, keys, reach1], device=d)
            wp.launch(K.neighbour_max, dim=n, inputs=[A.offsets, A.columns, strong, reach1, reach2], device=d)
            undecided.zero_()
            wp.launch(K.mis_update, dim=n, inputs=[reach2, seed_now, state, keys, undecided], device=d)

    graphs = {}
    rounds = 0
    while True:
        # a round changes nothing once every node is decided: check every CHECK_ROUNDS rounds;
        # on CUDA each block of rounds is one graph launch
        seed_now = -1 if rounds < ordered_rounds else seed
        if d.is_cuda:
            if seed_now not in graphs:
                with wp.ScopedCapture(device=d, force_module_load=True) as capture:
                    block(seed_now)
                graphs[seed_now] = capture.graph
            wp.capture_launch(graphs[seed_now])
        else:
            block(seed_now)
        rounds += CHECK_ROUNDS
        if int(undecided.numpy()[0]) == 0:
            return state, rounds


def strength_graph(A: DeviceMatrix, strong: wp.array, degree: wp.array) -> sp.csr_matrix:
    """The strength graph (strong off-diagonal entries, values 1) on the host."""
    offsets, nnz = offsets_of(degree)
    columns = wp.empty(max(nnz, 1), dtype=wp.int32, device=A.device)
    wp.launch(K.strong_fill, dim=A.shape[0], inputs=[A.offsets, A.columns, strong, offsets, columns], device=A.device)
    return sp.csr_matrix((np.ones(nnz), columns.numpy()[:nnz], offsets.numpy()), shape=A.shape)


def aggregate(A: DeviceMatrix, strong: wp.array, degree: wp.array, seed: int = 0,
              where: str = "host") -> tuple[wp.array, int]:
    """Each node's aggregate (-1: none, for nodes without strong neighbours) and their number.

    where: 'host' (pyamg's standard aggregation, a greedy pass in index order, on the strength
    graph brought to the host: milliseconds at 1M triangles) or 'device' (a distance-2
    independent set of hashed priorities, `independent_set`, and the same two joining passes).
    """
    d = A.device
    n = A.shape[0]
    if where == "host":
        from pyamg.aggregation import standard_aggregation

        operator, _ = standard_aggregation(strength_graph(A, strong, degree))
        operator = operator.tocsr()
        out = np.full(n, -1, dtype=np.int32)
        out[np.repeat(np.arange(n), np.diff(operator.indptr))] = operator.indices
        return wp.array(out, dtype=wp.int32, device=d), int(operator.shape[1])
    if where != "device":
        raise ValueError(f"aggregation must be 'host' or 'device', got {where!r}")
    state, _ = independent_set(A, strong, degree, seed, ordered_rounds=0)
    return join_aggregates(A, strong, state)


def join_aggregates(A: DeviceMatrix, strong: wp.array, state: wp.array) -> tuple[wp.array, int]:
    """Aggregates around the roots (state K.IN): a root's strong neighbours join it, nodes two
    steps away join their first strong neighbour's (in column order), as pyamg's passes do."""
    d = A.device
    n = A.shape[0]
    is_root = wp.array((state.numpy() == int(K.IN)).astype(np.int32), dtype=wp.int32, device=d)
    rank = wp.empty(n, dtype=wp.int32, device=d)
    wp.utils.array_scan(is_root, rank, inclusive=False)
    n_aggregates = int(rank[n - 1:].numpy()[0] + is_root[n - 1:].numpy()[0]) if n else 0
    first = wp.empty(n, dtype=wp.int32, device=d)
    wp.launch(K.join_root, dim=n, inputs=[A.offsets, A.columns, strong, state, rank, first], device=d)
    out = wp.empty(n, dtype=wp.int32, device=d)
    wp.launch(K.join_neighbour, dim=n, inputs=[A.offsets, A.columns, strong, first, out], device=d)
    return out, n_aggregates


def tentative(aggregates: wp.array, n_aggregates: int, candidate: wp.array) -> tuple[DeviceMatrix, wp.array, wp.array]:
    """T (n x aggregates, one entry a row: B_i / ||B||_aggregate, none for the unaggregated),
    the coarse candidate (the aggregates' norms) and T's value of each row."""
    d = aggregates.device
    n = len(aggregates)
    keys = wp.empty(2 * n, dtype=wp.int32, device=d)
    nodes = wp.empty(2 * n, dtype=wp.int32, device=d)
    members = wp.zeros(n_aggregates + 1, dtype=wp.int32, device=d)
    wp.launch(K.sort_keys_of, dim=n, inputs=[aggregates, n_aggregates, keys, nodes, members], device=d)
    wp.utils.radix_sort_pairs(keys, nodes, n)  # stable: members in index order
    starts, _ = offsets_of(members[:n_aggregates])
    norms = wp.empty(n_aggregates, dtype=wp.float64, device=d)
    wp.launch(K.aggregate_norms, dim=n_aggregates, inputs=[starts, nodes, candidate, norms], device=d)
    has_entry = wp.empty(n, dtype=wp.int32, device=d)
    t = wp.empty(n, dtype=wp.float64, device=d)
    wp.launch(K.tentative_rows, dim=n, inputs=[aggregates, candidate, norms, has_entry, t], device=d)
    offsets, nnz = offsets_of(has_entry)
    columns = wp.empty(max(nnz, 1), dtype=wp.int32, device=d)
    values = wp.empty(max(nnz, 1), dtype=wp.float64, device=d)
    wp.launch(K.tentative_fill, dim=n, inputs=[aggregates, t, offsets, columns, values], device=d)
    return DeviceMatrix(offsets, columns[:nnz], values[:nnz], (n, n_aggregates)), norms, t


def device_aggregation_hierarchy(A: sp.csr_matrix, device, theta: float = 0.1, max_coarse: int = 400,
                                 max_levels: int = 10, drop: float = DROP, aggregation: str = "host",
                                 signed: bool = True):
    """aggregation_hierarchy's smoothed aggregation, built on `device` (see the module's note),
    with the strength measure ('signed' or pyamg's 'symmetric', threshold theta) of
    `strength(..., signed)` and the aggregates of `aggregate(..., where=aggregation)`.

    Returns ([DeviceLevelData(A, P, R = P^T, rho) for every level but the coarsest], the
    coarsest A as a host CSR matrix)."""
    A = sp.csr_matrix(A, dtype=np.float64)
    candidate = wp.array(improved_candidate(A).ravel() if A.shape[0] > max_coarse else np.ones(A.shape[0]),
                         dtype=wp.float64, device=device)
    M = DeviceMatrix.from_scipy(A, device)
    levels = []
    while M.shape[0] > max_coarse and len(levels) < max_levels - 1:
        diag = diagonal(M)
        strong, degree = strength(M, diag, theta, signed)
        aggregates, n_aggregates = aggregate(M, strong, degree, len(levels), aggregation)
        if not 0 < n_aggregates < M.shape[0]:
            break  # nothing left to coarsen
        T, candidate, t = tentative(aggregates, n_aggregates, candidate)
        rho = spectral_radius(M, diag)
        weights = wp.empty(M.shape[0], dtype=wp.float64, device=device)
        wp.launch(SK.jacobi_weights, dim=M.shape[0], inputs=[diag, 4.0 / (3.0 * rho), weights], device=device)
        AT = multiply(M, T)
        P_values = wp.empty(AT.nnz, dtype=wp.float64, device=device)
        wp.launch(K.smooth_prolongator, dim=M.shape[0], inputs=[*AT.args, aggregates, t, weights, P_values],
                  device=device)
        P = DeviceMatrix(AT.offsets, AT.columns, P_values, AT.shape)
        R = transpose(P)
        levels.append(DeviceLevelData(M, P, R, rho, weights))
        coarse = multiply(R, multiply(M, P))
        M = lump_weak_entries(coarse, diagonal(coarse), drop)
    return levels, M.to_scipy()
