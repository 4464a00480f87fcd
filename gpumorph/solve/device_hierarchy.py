"""The smoothed-aggregation hierarchy built on a Warp device: strength of connection,
tentative and smoothed prolongators, Galerkin products, lumping and the spectral radii, in Warp
kernels (kernels/hierarchy_kernels.py), from the finest matrix to the coarsest.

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

from gpumorph.kernels import hierarchy_kernels as K
from gpumorph.solve.hierarchy import DROP

# Products a_ik b_kj expanded at once by a sparse product; more rows are done in chunks.
PRODUCT_CHUNK = 1 << 25
# Rounds of the independent-set search between checks for its end.
CHECK_ROUNDS = 8


class DeviceMatrix:
    """A CSR matrix on a Warp device: int32 offsets and columns (sorted within rows), float64
    values."""

    def __init__(self, offsets: wp.array, columns: wp.array, values: wp.array, shape: tuple[int, int]):
        self.offsets, self.columns, self.values = offsets, columns, values
        self.shape = (int(shape[0]), int(shape[1]))
        self.device = offsets.device

    @classmethod
    def from_scipy(cls, matrix: sp.csr_matrix, device) -> "DeviceMatrix":
        matrix = sp.csr_matrix(matrix, dtype=np.float64)
        matrix.sort_indices()
        return cls(wp.array(matrix.indptr.astype(np.int32), dtype=wp.int32, device=device),
                   wp.array(matrix.indices.astype(np.int32), dtype=wp.int32, device=device),
                   wp.array(matrix.data, dtype=wp.float64, device=device), matrix.shape)

    @property
    def nnz(self) -> int:
        return len(self.columns)

    @property
    def args(self):
        return [self.offsets, self.columns, self.values]

    def to_scipy(self) -> sp.csr_matrix:
        return sp.csr_matrix((self.values.numpy(), self.columns.numpy(), self.offsets.numpy()), shape=self.shape)


class DeviceLevelData(NamedTuple):
    """One level but the coarsest, on the device: A, P, R = P^T and rho(D^-1 A)."""

    A: DeviceMatrix
    P: DeviceMatrix
    R: DeviceMatrix
    rho: float


def _offsets(counts: wp.array) -> tuple[wp.array, int]:
    """[0, cumulative counts...] (int32) and the total."""
    device = counts.device
    offsets = wp.zeros(len(counts) + 1, dtype=wp.int32, device=device)
    if len(counts):
        wp.utils.array_scan(counts, offsets[1:], inclusive=True)
    return offsets, int(offsets[len(counts):].numpy()[0])


def sort_within_rows(keys: wp.array, order: wp.array, starts: wp.array, count: int) -> None:
    """Sort keys[:count] (with order) stably within the rows starts[i]:starts[i + 1]: cub's
    segmented sort on CUDA; numpy on the CPU, where the arrays are host memory (Warp's CPU
    segmented sort takes seconds for a million entries)."""
    if not count:
        return
    rows = len(starts) - 1
    if keys.device.is_cuda:
        wp.utils.segmented_sort_pairs(keys, order, count, starts[:rows], starts[1:])
        return
    k, o = keys.numpy()[:count], order.numpy()[:count]
    row = np.repeat(np.arange(rows, dtype=np.int64), np.diff(starts.numpy()))
    permutation = np.lexsort((k, row))  # stable: equal keys keep their order
    k[:], o[:] = k[permutation], o[permutation]


def diagonal(A: DeviceMatrix) -> wp.array:
    out = wp.empty(A.shape[0], dtype=wp.float64, device=A.device)
    wp.launch(K.diagonal_of, dim=A.shape[0], inputs=[*A.args, out], device=A.device)
    return out


def multiply(A: DeviceMatrix, B: DeviceMatrix, chunk: int = PRODUCT_CHUNK) -> DeviceMatrix:
    """A B: each row's products expanded, sorted by column (stably, within the row) and summed
    in the order scipy sums them; explicit zeros kept. Rows in chunks of about `chunk` products."""
    d = A.device
    n = A.shape[0]
    counts = wp.empty(n, dtype=wp.int32, device=d)
    wp.launch(K.product_counts, dim=n, inputs=[A.offsets, A.columns, B.offsets, counts], device=d)
    cumulative = np.concatenate([[0], np.cumsum(counts.numpy(), dtype=np.int64)])
    row_counts = wp.empty(n, dtype=wp.int32, device=d)
    pieces = []
    row0 = 0
    while row0 < n:
        # the rows whose products fit the chunk (at least one row)
        row1 = int(np.searchsorted(cumulative, cumulative[row0] + chunk, side="right")) - 1
        row1 = min(n, max(row1, row0 + 1))
        rows, total = row1 - row0, int(cumulative[row1] - cumulative[row0])
        starts = wp.array((cumulative[row0:row1 + 1] - cumulative[row0]).astype(np.int32), dtype=wp.int32, device=d)
        keys = wp.empty(2 * max(total, 1), dtype=wp.int32, device=d)
        order = wp.empty(2 * max(total, 1), dtype=wp.int32, device=d)
        products = wp.empty(max(total, 1), dtype=wp.float64, device=d)
        wp.launch(K.product_expand, dim=rows, inputs=[*A.args, *B.args, row0, starts, keys, order, products], device=d)
        sort_within_rows(keys, order, starts, total)
        local = row_counts[row0:row1]
        wp.launch(K.product_unique, dim=rows, inputs=[starts, keys, local], device=d)
        offsets, size = _offsets(local)
        columns = wp.empty(max(size, 1), dtype=wp.int32, device=d)
        values = wp.empty(max(size, 1), dtype=wp.float64, device=d)
        wp.launch(K.product_sum, dim=rows, inputs=[starts, keys, order, products, offsets, columns, values], device=d)
        pieces.append((columns, values, size))
        del keys, order, products
        row0 = row1
    offsets, nnz = _offsets(row_counts)
    if len(pieces) == 1:
        columns, values, _ = pieces[0]
        return DeviceMatrix(offsets, columns[:nnz] if nnz else columns[:0], values[:nnz] if nnz else values[:0],
                            (n, B.shape[1]))
    columns = wp.empty(nnz, dtype=wp.int32, device=d)
    values = wp.empty(nnz, dtype=wp.float64, device=d)
    at = 0
    for c, v, size in pieces:
        if size:
            wp.copy(columns, c, at, 0, size)
            wp.copy(values, v, at, 0, size)
        at += size
    return DeviceMatrix(offsets, columns, values, (n, B.shape[1]))


def transpose(A: DeviceMatrix) -> DeviceMatrix:
    """A^T, its rows sorted (a row's entries come from distinct rows of A: the sort fixes the
    order the atomic placement left)."""
    d = A.device
    n, m = A.shape
    nnz = A.nnz
    counts = wp.zeros(m, dtype=wp.int32, device=d)
    rows = wp.empty(max(nnz, 1), dtype=wp.int32, device=d)
    wp.launch(K.row_of_entries, dim=n, inputs=[A.offsets, rows], device=d)
    wp.launch(K.count_columns, dim=nnz, inputs=[A.columns, counts], device=d)
    offsets, _ = _offsets(counts)
    cursor = wp.zeros(m, dtype=wp.int32, device=d)
    keys = wp.empty(2 * max(nnz, 1), dtype=wp.int32, device=d)
    order = wp.empty(2 * max(nnz, 1), dtype=wp.int32, device=d)
    wp.launch(K.transpose_scatter, dim=nnz, inputs=[A.columns, rows, offsets, cursor, keys, order], device=d)
    sort_within_rows(keys, order, offsets, nnz)
    values = wp.empty(nnz, dtype=wp.float64, device=d)
    wp.launch(K.gather, dim=nnz, inputs=[A.values, order, values], device=d)
    columns = wp.empty(nnz, dtype=wp.int32, device=d)
    if nnz:
        wp.copy(columns, keys, 0, 0, nnz)
    return DeviceMatrix(offsets, columns, values, (m, n))


def strength(A: DeviceMatrix, diag: wp.array, theta: float) -> tuple[wp.array, wp.array]:
    """pyamg's symmetric strength of connection as a flag per entry, and each row's strong
    off-diagonal count."""
    d = A.device
    strong = wp.empty(max(A.nnz, 1), dtype=wp.int32, device=d)
    degree = wp.empty(A.shape[0], dtype=wp.int32, device=d)
    wp.launch(K.strong_entries, dim=A.shape[0], inputs=[*A.args, diag, float(theta) ** 2, strong, degree], device=d)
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
    offsets, nnz = _offsets(degree)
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
    starts, _ = _offsets(members[:n_aggregates])
    norms = wp.empty(n_aggregates, dtype=wp.float64, device=d)
    wp.launch(K.aggregate_norms, dim=n_aggregates, inputs=[starts, nodes, candidate, norms], device=d)
    has_entry = wp.empty(n, dtype=wp.int32, device=d)
    t = wp.empty(n, dtype=wp.float64, device=d)
    wp.launch(K.tentative_rows, dim=n, inputs=[aggregates, candidate, norms, has_entry, t], device=d)
    offsets, nnz = _offsets(has_entry)
    columns = wp.empty(max(nnz, 1), dtype=wp.int32, device=d)
    values = wp.empty(max(nnz, 1), dtype=wp.float64, device=d)
    wp.launch(K.tentative_fill, dim=n, inputs=[aggregates, t, offsets, columns, values], device=d)
    return DeviceMatrix(offsets, columns[:nnz], values[:nnz], (n, n_aggregates)), norms, t


def lump_weak_entries(A: DeviceMatrix, diag: wp.array, drop: float) -> DeviceMatrix:
    """hierarchy.lump_weak_entries on the device: the same criterion, sums and guard."""
    if drop <= 0:
        return A
    d = A.device
    n = A.shape[0]
    kept = wp.empty(n, dtype=wp.int32, device=d)
    lumped = wp.empty(n, dtype=wp.float64, device=d)
    refused = wp.zeros(1, dtype=wp.int32, device=d)
    wp.launch(K.lump_count, dim=n, inputs=[*A.args, diag, float(drop), kept, lumped, refused], device=d)
    if int(refused.numpy()[0]):
        return A  # some row would lose a tenth of its diagonal: keep this level exact
    offsets, nnz = _offsets(kept)
    if nnz == A.nnz:
        return A
    columns = wp.empty(nnz, dtype=wp.int32, device=d)
    values = wp.empty(nnz, dtype=wp.float64, device=d)
    wp.launch(K.lump_write, dim=n, inputs=[*A.args, diag, float(drop), lumped, offsets, columns, values], device=d)
    return DeviceMatrix(offsets, columns, values, A.shape)


def _dot(a: wp.array, b: wp.array, partial: wp.array, chunk: int, out: wp.array) -> float:
    d = a.device
    wp.launch(K.chunk_dots, dim=len(partial), inputs=[a, b, len(a), chunk, partial], device=d)
    wp.launch(K.ordered_sum, dim=1, inputs=[partial, len(partial), out], device=d)
    return float(out.numpy()[0])


def spectral_radius(A: DeviceMatrix, diag: wp.array, steps: int = 20) -> float:
    """hierarchy.jacobi_spectral_radius on the device: the same Lanczos from the same start."""
    d = A.device
    n = A.shape[0]
    scale = wp.array(1.0 / np.sqrt(diag.numpy()), dtype=wp.float64, device=d)
    steps = max(1, min(steps, n))
    start = np.random.default_rng(20031).standard_normal(n)
    q = wp.array(start / np.linalg.norm(start), dtype=wp.float64, device=d)
    previous = wp.zeros(n, dtype=wp.float64, device=d)
    w = wp.empty(n, dtype=wp.float64, device=d)
    chunk = max(256, -(-n // 4096))
    partial = wp.empty(-(-n // chunk), dtype=wp.float64, device=d)
    out = wp.empty(1, dtype=wp.float64, device=d)
    alpha, beta = [], []
    for _ in range(steps):
        wp.launch(K.scaled_matvec, dim=n, inputs=[*A.args, scale, q, w], device=d)
        alpha.append(_dot(q, w, partial, chunk, out))
        wp.launch(K.lanczos_step, dim=n, inputs=[w, q, previous, alpha[-1], beta[-1] if beta else 0.0], device=d)
        norm = float(np.sqrt(_dot(w, w, partial, chunk, out)))
        if norm <= 1e-12 * abs(alpha[-1]):
            break
        beta.append(norm)
        wp.launch(K.lanczos_next, dim=n, inputs=[w, norm, q, previous], device=d)
    k = len(alpha)
    T = np.diag(alpha) + np.diag(beta[: k - 1], 1) + np.diag(beta[: k - 1], -1)
    return float(np.linalg.eigvalsh(T)[-1])


def improved_candidate(A: sp.csr_matrix) -> np.ndarray:
    """The constant improved by four symmetric Gauss-Seidel sweeps on A x = 0 (pyamg's, on the
    host), as aggregation_hierarchy does on the finest level."""
    from pyamg.relaxation.utils import relaxation_as_linear_operator

    improve = ("block_gauss_seidel", {"sweep": "symmetric", "iterations": 4})
    B = np.ones((A.shape[0], 1))
    return np.asarray(relaxation_as_linear_operator(improve, A, np.zeros((A.shape[0], 1))) @ B).ravel()


def device_aggregation_hierarchy(A: sp.csr_matrix, device, theta: float = 0.1, max_coarse: int = 400,
                                 max_levels: int = 10, drop: float = DROP, aggregation: str = "host"):
    """aggregation_hierarchy's smoothed aggregation, built on `device` (see the module's note),
    with the aggregates of `aggregate(..., where=aggregation)`.

    Returns ([DeviceLevelData(A, P, R = P^T, rho) for every level but the coarsest], the
    coarsest A as a host CSR matrix)."""
    A = sp.csr_matrix(A, dtype=np.float64)
    candidate = wp.array(improved_candidate(A) if A.shape[0] > max_coarse else np.ones(A.shape[0]),
                         dtype=wp.float64, device=device)
    M = DeviceMatrix.from_scipy(A, device)
    levels = []
    while M.shape[0] > max_coarse and len(levels) < max_levels - 1:
        diag = diagonal(M)
        strong, degree = strength(M, diag, theta)
        aggregates, n_aggregates = aggregate(M, strong, degree, len(levels), aggregation)
        if not 0 < n_aggregates < M.shape[0]:
            break  # nothing left to coarsen
        T, candidate, t = tentative(aggregates, n_aggregates, candidate)
        rho = spectral_radius(M, diag)
        weights = wp.empty(M.shape[0], dtype=wp.float64, device=device)
        wp.launch(K.jacobi_weights, dim=M.shape[0], inputs=[diag, 4.0 / (3.0 * rho), weights], device=device)
        AT = multiply(M, T)
        P_values = wp.empty(AT.nnz, dtype=wp.float64, device=device)
        wp.launch(K.smooth_prolongator, dim=M.shape[0], inputs=[*AT.args, aggregates, t, weights, P_values],
                  device=device)
        P = DeviceMatrix(AT.offsets, AT.columns, P_values, AT.shape)
        R = transpose(P)
        levels.append(DeviceLevelData(M, P, R, rho))
        coarse = multiply(R, multiply(M, P))
        M = lump_weak_entries(coarse, diagonal(coarse), drop)
    return levels, M.to_scipy()
