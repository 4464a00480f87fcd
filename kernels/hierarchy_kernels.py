"""Warp kernels that build the smoothed-aggregation hierarchy on the device (see
gpumorph/solve/device_hierarchy.py): the strength of connection, a distance-2 maximal
independent set and the aggregates around it, the tentative prolongator, sparse products
(expand, sort within rows, sum), transposes, the lumping of weak entries and the dot products
of the spectral-radius estimate.

Everything is deterministic: integer atomics only count, every floating-point sum runs in one
thread in a fixed order, so the same matrix gives the same hierarchy, bit for bit, on every run.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

# The states of the independent-set search, the top byte of each node's key: a node is in the
# set, out of it (within distance 2 of a node in it, or without strong neighbours), or undecided.
OUT = wp.constant(0)
UNDECIDED = wp.constant(1)
IN = wp.constant(2)
MIX1 = wp.constant(wp.uint32(0x7FEB352D))
MIX2 = wp.constant(wp.uint32(0x846CA68B))


@wp.func
def mix(x: wp.uint32) -> wp.uint32:
    """An integer hash (the 'lowbias32' finaliser): the nodes' random priorities."""
    x = x ^ (x >> wp.uint32(16))
    x = x * MIX1
    x = x ^ (x >> wp.uint32(15))
    x = x * MIX2
    x = x ^ (x >> wp.uint32(16))
    return x


@wp.func
def node_key(state: int, node: int, seed: int) -> wp.int64:
    """(state, priority, -index) packed so that integer order is their lexicographic order:
    priority 0 (seed < 0: the lowest index wins, pyamg's greedy order) or a hash of the node
    and seed."""
    priority = wp.int64(0)
    if seed >= 0:
        priority = wp.int64(mix(wp.uint32(node) ^ mix(wp.uint32(seed))) >> wp.uint32(8))
    return (wp.int64(state) << wp.int64(56)) | (priority << wp.int64(32)) | wp.int64(2147483647 - node)


@wp.kernel
def diagonal_of(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64)):
    i = wp.tid()
    d = wp.float64(0.0)
    for q in range(offsets[i], offsets[i + 1]):
        if columns[q] == i:
            d += values[q]
    diagonal[i] = d


@wp.kernel
def strong_entries(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                   values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64),
                   theta2: wp.float64, strong: wp.array(dtype=wp.int32), degree: wp.array(dtype=wp.int32)):
    """pyamg's symmetric measure: a_ij strong where a_ij^2 >= theta^2 |a_ii a_jj| (j != i)."""
    i = wp.tid()
    count = int(0)
    threshold = theta2 * wp.abs(diagonal[i])
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        s = int(0)
        if j != i and values[q] * values[q] >= threshold * wp.abs(diagonal[j]):
            s = 1
        strong[q] = s
        count += s
    degree[i] = count


@wp.kernel
def mis_start(degree: wp.array(dtype=wp.int32), seed: int, state: wp.array(dtype=wp.int32),
              keys: wp.array(dtype=wp.int64)):
    i = wp.tid()
    s = UNDECIDED
    if degree[i] == 0:
        s = OUT  # no strong neighbours: left out of every aggregate, as pyamg does
    state[i] = s
    keys[i] = node_key(s, i, seed)


@wp.kernel
def neighbour_max(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                  strong: wp.array(dtype=wp.int32), source: wp.array(dtype=wp.int64),
                  out: wp.array(dtype=wp.int64)):
    """out[i] = the largest source key over i and its strong neighbours."""
    i = wp.tid()
    m = source[i]
    for q in range(offsets[i], offsets[i + 1]):
        if strong[q] != 0:
            m = wp.max(m, source[columns[q]])
    out[i] = m


@wp.kernel
def mis_update(reach2: wp.array(dtype=wp.int64), seed: int, state: wp.array(dtype=wp.int32),
               keys: wp.array(dtype=wp.int64), undecided: wp.array(dtype=wp.int32)):
    """An undecided node with the largest key within distance 2 joins the set; one within
    distance 2 of a node in the set leaves. seed: the priorities from here on (node_key)."""
    i = wp.tid()
    if state[i] == UNDECIDED:
        top = reach2[i]
        s = UNDECIDED
        if top == keys[i]:
            s = IN
        elif int(top >> wp.int64(56)) == IN:
            s = OUT
        state[i] = s
        keys[i] = node_key(s, i, seed)
        if s == UNDECIDED:
            wp.atomic_add(undecided, 0, 1)


@wp.kernel
def join_root(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
              strong: wp.array(dtype=wp.int32), state: wp.array(dtype=wp.int32),
              root_rank: wp.array(dtype=wp.int32), aggregate: wp.array(dtype=wp.int32)):
    """A root's aggregate is its rank among the roots; its strong neighbours join it (roots are
    at least 3 apart, so each node has at most one root among its neighbours)."""
    i = wp.tid()
    a = int(-1)
    if state[i] == IN:
        a = root_rank[i]
    else:
        for q in range(offsets[i], offsets[i + 1]):
            j = columns[q]
            if strong[q] != 0 and state[j] == IN:
                a = root_rank[j]
                break
    aggregate[i] = a


@wp.kernel
def join_neighbour(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                   strong: wp.array(dtype=wp.int32), first: wp.array(dtype=wp.int32),
                   aggregate: wp.array(dtype=wp.int32)):
    """Nodes two steps from a root join the aggregate of their first strong neighbour (in
    column order) that joined one in the first pass (pyamg's second pass)."""
    i = wp.tid()
    a = first[i]
    if a < 0:
        for q in range(offsets[i], offsets[i + 1]):
            j = columns[q]
            if strong[q] != 0 and first[j] >= 0:
                a = first[j]
                break
    aggregate[i] = a


@wp.kernel
def sort_keys_of(aggregate: wp.array(dtype=wp.int32), n_aggregates: int, keys: wp.array(dtype=wp.int32),
                 nodes: wp.array(dtype=wp.int32), members: wp.array(dtype=wp.int32)):
    i = wp.tid()
    a = aggregate[i]
    if a < 0:
        a = n_aggregates  # the unaggregated sort last
    else:
        wp.atomic_add(members, a, 1)
    keys[i] = a
    nodes[i] = i


@wp.kernel
def aggregate_norms(starts: wp.array(dtype=wp.int32), nodes: wp.array(dtype=wp.int32),
                    candidate: wp.array(dtype=wp.float64), norms: wp.array(dtype=wp.float64)):
    """||B|| over each aggregate, its members summed in index order."""
    a = wp.tid()
    s = wp.float64(0.0)
    for q in range(starts[a], starts[a + 1]):
        b = candidate[nodes[q]]
        s += b * b
    norms[a] = wp.sqrt(s)


@wp.kernel
def tentative_rows(aggregate: wp.array(dtype=wp.int32), candidate: wp.array(dtype=wp.float64),
                   norms: wp.array(dtype=wp.float64), has_entry: wp.array(dtype=wp.int32),
                   values: wp.array(dtype=wp.float64)):
    i = wp.tid()
    a = aggregate[i]
    if a >= 0:
        has_entry[i] = 1
        values[i] = candidate[i] / norms[a]
    else:
        has_entry[i] = 0
        values[i] = wp.float64(0.0)


@wp.kernel
def tentative_fill(aggregate: wp.array(dtype=wp.int32), row_values: wp.array(dtype=wp.float64),
                   offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                   values: wp.array(dtype=wp.float64)):
    i = wp.tid()
    if aggregate[i] >= 0:
        q = offsets[i]
        columns[q] = aggregate[i]
        values[q] = row_values[i]


@wp.kernel
def smooth_prolongator(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                       at_values: wp.array(dtype=wp.float64), aggregate: wp.array(dtype=wp.int32),
                       t: wp.array(dtype=wp.float64), weights: wp.array(dtype=wp.float64),
                       values: wp.array(dtype=wp.float64)):
    """P = T - w D^-1 A T on the pattern of A T (which holds T's: the diagonal of A is stored)."""
    i = wp.tid()
    for q in range(offsets[i], offsets[i + 1]):
        v = -(weights[i] * at_values[q])
        if columns[q] == aggregate[i]:
            v = t[i] - weights[i] * at_values[q]
        values[q] = v


@wp.kernel
def product_counts(a_offsets: wp.array(dtype=wp.int32), a_columns: wp.array(dtype=wp.int32),
                   b_offsets: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32)):
    """The products a_ik b_kj of each row of A B."""
    i = wp.tid()
    c = int(0)
    for p in range(a_offsets[i], a_offsets[i + 1]):
        k = a_columns[p]
        c += b_offsets[k + 1] - b_offsets[k]
    counts[i] = c


@wp.kernel
def product_expand(a_offsets: wp.array(dtype=wp.int32), a_columns: wp.array(dtype=wp.int32),
                   a_values: wp.array(dtype=wp.float64), b_offsets: wp.array(dtype=wp.int32),
                   b_columns: wp.array(dtype=wp.int32), b_values: wp.array(dtype=wp.float64), row0: int,
                   starts: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.int32),
                   order: wp.array(dtype=wp.int32), products: wp.array(dtype=wp.float64)):
    """Row row0 + i's products, in the order of A's row and then B's rows (scipy's order)."""
    i = wp.tid()
    r = row0 + i
    o = starts[i]
    for p in range(a_offsets[r], a_offsets[r + 1]):
        k = a_columns[p]
        a = a_values[p]
        for s in range(b_offsets[k], b_offsets[k + 1]):
            keys[o] = b_columns[s]
            order[o] = o
            products[o] = a * b_values[s]
            o += 1


@wp.kernel
def product_unique(starts: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.int32),
                   counts: wp.array(dtype=wp.int32)):
    """The distinct columns of each row, its products sorted by column (stable)."""
    i = wp.tid()
    c = int(0)
    previous = int(-1)
    for q in range(starts[i], starts[i + 1]):
        if keys[q] != previous:
            c += 1
            previous = keys[q]
    counts[i] = c


@wp.kernel
def product_sum(starts: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.int32),
                order: wp.array(dtype=wp.int32), products: wp.array(dtype=wp.float64),
                offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                values: wp.array(dtype=wp.float64)):
    """Each column's products summed in their expansion order; exact zeros kept."""
    i = wp.tid()
    o = offsets[i] - 1
    previous = int(-1)
    for q in range(starts[i], starts[i + 1]):
        v = products[order[q]]
        if keys[q] != previous:
            o += 1
            previous = keys[q]
            columns[o] = previous
            values[o] = v
        else:
            values[o] = values[o] + v


@wp.kernel
def row_of_entries(offsets: wp.array(dtype=wp.int32), rows: wp.array(dtype=wp.int32)):
    i = wp.tid()
    for q in range(offsets[i], offsets[i + 1]):
        rows[q] = i


@wp.kernel
def count_columns(columns: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32)):
    q = wp.tid()
    wp.atomic_add(counts, columns[q], 1)


@wp.kernel
def transpose_scatter(columns: wp.array(dtype=wp.int32), rows: wp.array(dtype=wp.int32),
                      offsets: wp.array(dtype=wp.int32), cursor: wp.array(dtype=wp.int32),
                      keys: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32)):
    """Entry q into its column's row of the transpose, at a place the sort then fixes."""
    q = wp.tid()
    c = columns[q]
    place = offsets[c] + wp.atomic_add(cursor, c, 1)
    keys[place] = rows[q]
    order[place] = q


@wp.kernel
def gather(source: wp.array(dtype=wp.float64), order: wp.array(dtype=wp.int32),
           out: wp.array(dtype=wp.float64)):
    q = wp.tid()
    out[q] = source[order[q]]


@wp.kernel
def lump_count(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
               values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64), drop: wp.float64,
               kept: wp.array(dtype=wp.int32), lumped: wp.array(dtype=wp.float64),
               refused: wp.array(dtype=wp.int32)):
    """Off-diagonal |a_ij| < drop sqrt(|a_ii a_jj|) are weak: their sum (in row order) moves
    onto the diagonal. refused: some row would lose a tenth of its diagonal."""
    i = wp.tid()
    d = diagonal[i]
    weak_sum = wp.float64(0.0)
    c = int(0)
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        if j != i and wp.abs(values[q]) < drop * wp.sqrt(wp.abs(d * diagonal[j])):
            weak_sum += values[q]
        else:
            c += 1
    total = d + weak_sum
    kept[i] = c
    lumped[i] = total
    if total < wp.float64(0.9) * d:
        wp.atomic_max(refused, 0, 1)


@wp.kernel
def lump_write(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
               values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64), drop: wp.float64,
               lumped: wp.array(dtype=wp.float64), new_offsets: wp.array(dtype=wp.int32),
               new_columns: wp.array(dtype=wp.int32), new_values: wp.array(dtype=wp.float64)):
    i = wp.tid()
    d = diagonal[i]
    o = new_offsets[i]
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        if j == i:
            new_columns[o] = j
            new_values[o] = lumped[i]
            o += 1
        elif wp.abs(values[q]) >= drop * wp.sqrt(wp.abs(d * diagonal[j])):
            new_columns[o] = j
            new_values[o] = values[q]
            o += 1


@wp.kernel
def scaled_matvec(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                  values: wp.array(dtype=wp.float64), scale: wp.array(dtype=wp.float64),
                  x: wp.array(dtype=wp.float64), y: wp.array(dtype=wp.float64)):
    """y = S A S x, S = diag(scale)."""
    i = wp.tid()
    acc = wp.float64(0.0)
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        acc += values[q] * (scale[j] * x[j])
    y[i] = scale[i] * acc


@wp.kernel
def chunk_dots(a: wp.array(dtype=wp.float64), b: wp.array(dtype=wp.float64), n: int, chunk: int,
               partial: wp.array(dtype=wp.float64)):
    c = wp.tid()
    s = wp.float64(0.0)
    for i in range(c * chunk, wp.min(n, (c + 1) * chunk)):
        s += a[i] * b[i]
    partial[c] = s


@wp.kernel
def ordered_sum(partial: wp.array(dtype=wp.float64), count: int, out: wp.array(dtype=wp.float64)):
    s = wp.float64(0.0)
    for c in range(count):
        s += partial[c]
    out[0] = s


@wp.kernel
def lanczos_step(w: wp.array(dtype=wp.float64), q: wp.array(dtype=wp.float64),
                 previous: wp.array(dtype=wp.float64), alpha: wp.float64, beta: wp.float64):
    """w -= alpha q + beta previous."""
    i = wp.tid()
    w[i] = (w[i] - alpha * q[i]) - beta * previous[i]


@wp.kernel
def lanczos_next(w: wp.array(dtype=wp.float64), norm: wp.float64, q: wp.array(dtype=wp.float64),
                 previous: wp.array(dtype=wp.float64)):
    """previous, q = q, w / norm."""
    i = wp.tid()
    previous[i] = q[i]
    q[i] = w[i] / norm


@wp.kernel
def jacobi_weights(diagonal: wp.array(dtype=wp.float64), factor: wp.float64, out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = factor / diagonal[i]


@wp.kernel
def narrow(source: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    out[i] = wp.float32(source[i])


@wp.kernel
def strong_fill(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                strong: wp.array(dtype=wp.int32), graph_offsets: wp.array(dtype=wp.int32),
                graph_columns: wp.array(dtype=wp.int32)):
    """The strength graph's CSR pattern (off-diagonal strong entries, in row order)."""
    i = wp.tid()
    o = graph_offsets[i]
    for q in range(offsets[i], offsets[i + 1]):
        if strong[q] != 0:
            graph_columns[o] = columns[q]
            o += 1
