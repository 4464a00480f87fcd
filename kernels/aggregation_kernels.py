"""Warp kernels of the device-built multigrid hierarchy's aggregation (see
gpumorph/solve/device_hierarchy.py): the strength of connection, a distance-2 maximal
independent set and the aggregates around it, and the tentative and smoothed prolongators.

Deterministic: integer atomics only count, every floating-point sum runs in one thread in a
fixed order.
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
def strong_entries(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                   values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64),
                   theta2: wp.float64, negative_only: int, strong: wp.array(dtype=wp.int32),
                   degree: wp.array(dtype=wp.int32)):
    """pyamg's symmetric measure: a_ij strong where a_ij^2 >= theta^2 |a_ii a_jj| (j != i);
    with negative_only, a_ij < 0 too (hierarchy.signed_strength)."""
    i = wp.tid()
    count = int(0)
    threshold = theta2 * wp.abs(diagonal[i])
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        s = int(0)
        sign_ok = negative_only == 0 or values[q] < wp.float64(0.0)
        if j != i and sign_ok and values[q] * values[q] >= threshold * wp.abs(diagonal[j]):
            s = 1
        strong[q] = s
        count += s
    degree[i] = count


@wp.kernel
def link_lonely(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                values: wp.array(dtype=wp.float64), diagonal: wp.array(dtype=wp.float64),
                lonely: wp.array(dtype=wp.int32), tie: wp.float64, strong: wp.array(dtype=wp.int32),
                degree: wp.array(dtype=wp.int32)):
    """hierarchy.link_lonely_rows: a row i with lonely[i] (no strong off-diagonal) and some
    a_ij < 0 marks its largest a_ij^2 / (|a_ii| |a_jj|) strong both ways (the lowest j within
    the relative tie of the largest); the degrees count what it marked, an entry that two rows
    marked once."""
    i = wp.tid()
    if lonely[i] == 0:
        return
    best = wp.float64(-1.0)
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        if j != i and values[q] < wp.float64(0.0):
            best = wp.max(best, values[q] * values[q] / (wp.abs(diagonal[i]) * wp.abs(diagonal[j])))
    if best < wp.float64(0.0):
        return
    chosen = int(-1)
    for q in range(offsets[i], offsets[i + 1]):
        j = columns[q]
        if chosen < 0 and j != i and values[q] < wp.float64(0.0):
            if values[q] * values[q] / (wp.abs(diagonal[i]) * wp.abs(diagonal[j])) >= best * (wp.float64(1.0) - tie):
                chosen = q
    if wp.atomic_max(strong, chosen, 1) == 0:
        wp.atomic_add(degree, i, 1)
    j = columns[chosen]
    for q in range(offsets[j], offsets[j + 1]):
        if columns[q] == i:
            if wp.atomic_max(strong, q, 1) == 0:
                wp.atomic_add(degree, j, 1)


@wp.kernel
def lonely_rows(degree: wp.array(dtype=wp.int32), lonely: wp.array(dtype=wp.int32)):
    i = wp.tid()
    flag = int(0)
    if degree[i] == 0:
        flag = 1
    lonely[i] = flag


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
