"""The morph on every device: endpoints, rigidity, coherent angles, degeneracy, solvers."""
import json
import pathlib

import numpy as np
import pytest
import scipy.sparse as sp
import warp as wp

from gpumorph import MeshPair, Morph, gallery
from gpumorph.kernels import morph_kernels as MK
from gpumorph.morph import check

DATA = pathlib.Path(__file__).parent / "data" / "reference"


def diameter(pair):
    X = np.concatenate([pair.source, pair.target])
    return float(np.linalg.norm(X.max(0) - X.min(0)))


def test_endpoints_exact_with_direct_solver(device):
    pair = gallery.example("vortex", 800)
    morph = Morph(pair, device=device, solver="direct")
    d = diameter(pair)
    assert np.abs(morph.vertices(0.0) - pair.source).max() <= 1e-9 * d
    assert np.abs(morph.vertices(1.0) - pair.target).max() <= 1e-9 * d


@pytest.mark.parametrize("solver, rtol", [("direct", 1e-9), ("auto", 1e-6), ("amg", 1e-6)])
def test_rigid_pair_stays_rigid(device, solver, rtol):
    pair = gallery.rigid(triangles=400, angle=2.0, offset=(3.0, -1.0))
    morph = Morph(pair, device=device, solver=solver)
    F = pair.triangles
    for t in np.linspace(-0.5, 1.5, 9):
        V = morph.vertices(t)
        for a, b in [(0, 1), (1, 2), (2, 0)]:
            np.testing.assert_allclose(
                np.linalg.norm(V[F[:, a]] - V[F[:, b]], axis=1),
                np.linalg.norm(pair.source[F[:, a]] - pair.source[F[:, b]], axis=1),
                rtol=rtol, atol=1e-12,
            )
    # the centroid moves on the straight line between the two centroids
    np.testing.assert_allclose(morph.vertices(0.25).mean(0), 0.75 * pair.source.mean(0) + 0.25 * pair.target.mean(0),
                               atol=1e-12)


def _polar_svd(A):
    U, s, Vt = np.linalg.svd(A)
    R = U @ Vt
    S = Vt.T @ np.diag(s) @ Vt
    return R, S


def test_polar_decomposition_matches_svd(device):
    rng = np.random.default_rng(7)
    m = 500
    P = rng.normal(size=(m, 3, 2))
    Q = rng.normal(size=(m, 3, 2))
    # keep triangles counter-clockwise in both (det > 0: the rotation of the SVD polar form)
    def ccw(X):
        e = np.stack([X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]], axis=2)
        flip = np.linalg.det(e) < 0
        X[flip] = X[flip][:, [0, 2, 1]]
        return X
    P, Q = ccw(P), ccw(Q)
    F = np.arange(3 * m).reshape(m, 3)
    d = device
    out = [wp.zeros(m, dtype=wp.float64, device=d), wp.zeros(m, dtype=wp.mat22d, device=d),
           wp.zeros((m, 3), dtype=wp.vec2d, device=d), wp.zeros(m, dtype=wp.float64, device=d),
           wp.zeros(m, dtype=wp.float64, device=d)]
    wp.launch(MK.polar_decomposition, dim=m,
              inputs=[wp.array(P.reshape(-1, 2), dtype=wp.vec2d, device=d),
                      wp.array(Q.reshape(-1, 2), dtype=wp.vec2d, device=d),
                      wp.array(F.astype(np.int32), dtype=wp.vec3i, device=d)], outputs=out, device=d)
    a0, S = out[0].numpy(), out[1].numpy()
    EP = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)
    EQ = np.stack([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]], axis=2)
    A = EQ @ np.linalg.inv(EP)
    for i in range(m):
        R_ref, S_ref = _polar_svd(A[i])
        R = np.array([[np.cos(a0[i]), -np.sin(a0[i])], [np.sin(a0[i]), np.cos(a0[i])]])
        np.testing.assert_allclose(R, R_ref, atol=1e-9)
        np.testing.assert_allclose(S[i], S_ref, atol=1e-9 * max(1.0, np.abs(S_ref).max()))
    assert np.all(a0 > -np.pi) and np.all(a0 <= np.pi)
    # gradients: B_T(P) = E_P E_P^-1 = I, so sum_l p_l g_l^T is the identity
    G = out[2].numpy()
    np.testing.assert_allclose(np.einsum("mla,mlb->mab", P, G), np.broadcast_to(np.eye(2), (m, 2, 2)), atol=1e-9)


def test_coherent_angles_do_not_depend_on_root(device):
    pair = gallery.example("ring", 1500)
    base = Morph(pair, device=device, root=0).angles
    for root in [17, pair.n_triangles // 2, pair.n_triangles - 1]:
        other = Morph(pair, device=device, root=root).angles
        shift = other - base
        k = np.rint(shift[0] / (2 * np.pi))
        np.testing.assert_allclose(shift, 2 * np.pi * k, atol=1e-9)


@pytest.mark.parametrize("cap", [0, 1, 7, None])
def test_sums_down_the_bfs_levels_equal_pointer_jumping(monkeypatch, cap):
    """The angles' offsets summed level by level (and, past MAX_LEVEL_STEPS levels, by pointer
    jumping below the summed ones) equal the plain pointer jumping, with one and two components
    and roots other than the lowest triangle."""
    from gpumorph import topology

    if cap is not None:
        monkeypatch.setattr(topology, "MAX_LEVEL_STEPS", cap)
    a, b = gallery.example("spiral", 600), gallery.example("rigid", 300)
    offset = b.source.max(axis=0) - a.source.min(axis=0) + 1.0
    both = MeshPair(np.vstack([a.source + offset, b.source]), np.vstack([a.target + offset, b.target]),
                    np.vstack([a.triangles, b.triangles + a.n_vertices]))
    rng = np.random.default_rng(3)
    for pair in (a, both):
        graph = topology.dual_graph(pair.triangles)
        for roots in (graph.roots, graph.roots + 5):
            order, pred = topology._bfs_tree(graph, roots)
            assert sorted(order.tolist()) == list(range(pair.n_triangles))
            assert np.all(pred[roots] == roots)
            step = rng.integers(-3, 4, pair.n_triangles)
            step[roots] = 0
            levels = topology._sum_down_levels(step, order, pred, len(roots))
            assert np.array_equal(levels, topology._sum_to_root(step, pred))
            assert np.any(levels != 0)


def test_corners_by_vertex_are_a_stable_sort_of_the_triangles(device):
    """The RHS gather's corner order, sorted on the device: numpy's stable argsort."""
    from gpumorph.morph.morph import corners_by_vertex

    F = gallery.example("ring", 3000).triangles
    corners = corners_by_vertex(F, device)
    assert corners.device == wp.get_device(device) and corners.shape == (F.size,)
    assert np.array_equal(corners.numpy(), np.argsort(F.ravel(), kind="stable"))


def _degenerate_frames(morph, frames=101):
    return sum(int((morph.signed_areas(morph.vertices(t)) <= 0).sum()) for t in np.linspace(0, 1, frames))


def test_spiral_coherent_never_degenerates_naive_does(device):
    pair = gallery.example("spiral", 1200)
    coherent = Morph(pair, device=device, angles="coherent")
    assert np.ptp(coherent.angles) > 2 * np.pi
    assert coherent.report["violations"] == 0
    assert _degenerate_frames(coherent) == 0
    naive = Morph(pair, device=device, angles="naive")
    assert naive.report["violations"] > 0
    assert _degenerate_frames(naive) > 0


def test_extra_curl_reports_violation_with_differing_winding(device):
    pair = gallery.example("curl", 1200)
    report = check(pair, device=device)
    assert not report["coherent"] and report["violations"] > 0
    loop = report["loops"][0]
    assert abs(loop["winding_source"]) != abs(loop["winding_target"])
    assert sorted([abs(loop["winding_source"]), abs(loop["winding_target"])]) == [1.0, 2.0]
    # the loop is closed: consecutive triangles (and last/first) share an edge
    tris = pair.triangles[loop["triangles"]]
    for a, b in zip(tris, np.roll(tris, -1, axis=0)):
        assert len(set(a) & set(b)) == 2


def test_shared_edges_of_many_pairs_at_once():
    """The dual graph's edge lookup (what the winding numbers of long loops use) names, for
    every pair of neighbouring triangles, the two vertices they share, and refuses pairs that
    share no edge."""
    from gpumorph.topology import dual_graph

    pair = gallery.example("curl", 1200)
    graph = dual_graph(pair.triangles)
    a, b = graph.pairs[::-1, 1], graph.pairs[::-1, 0]  # both orders, shuffled
    edges = graph.shared_edges(a, b)
    F = pair.triangles
    for i in range(0, len(a), 97):
        assert set(edges[i]) == set(F[a[i]]) & set(F[b[i]])
    assert set(graph.shared_edge(int(a[5]), int(b[5]))) == set(edges[5])
    far = int(np.flatnonzero(~np.isin(np.arange(len(F)), graph.pairs[graph.pairs[:, 0] == 0, 1]))[-1])
    with pytest.raises(KeyError, match=f"triangles 0 and {far} share no edge"):
        graph.shared_edges([0, int(a[0])], [far, int(b[0])])


@pytest.mark.parametrize("solver", ["cg", "amg"])
@pytest.mark.parametrize("triangles", [300, 3000])  # one multigrid level, and several
def test_iterative_solvers_match_direct(device, solver, triangles):
    pair = gallery.vortex(triangles, layout="grid", twist=np.pi)
    direct = Morph(pair, device=device, solver="direct")
    fast = Morph(pair, device=device, solver=solver)
    d = diameter(pair)
    for t in [0.0, 0.3, 0.7, 1.0, 1.2]:
        assert np.abs(fast.vertices(t) - direct.vertices(t)).max() <= 1e-6 * d
    assert fast.solver.iterations > 0


@pytest.mark.parametrize("batch", [4, 8, 5])
def test_chunked_batch_reduction_sums_every_row_of_every_frame(device, batch):
    """The CUDA path's reduction for batches of several frames (chunks of rows, one thread per
    chunk and frame), checked on each device against numpy; then DeviceDot as the solver uses it."""
    from gpumorph.kernels import solver_kernels as SK
    from gpumorph.solve import DeviceDot

    rng = np.random.default_rng(batch)
    rows, chunk_rows = 1003, 16
    a, b, w = rng.standard_normal((rows * batch, 2)), rng.standard_normal((rows * batch, 2)), rng.random(rows)
    A, B = wp.array(a, dtype=wp.vec2d, device=device), wp.array(b, dtype=wp.vec2d, device=device)
    W = wp.array(w, dtype=wp.float64, device=device)
    chunks = -(-rows // chunk_rows)
    partial = wp.zeros((batch, chunks), dtype=wp.vec2d, device=device)
    wp.launch(SK.chunk_reduce, dim=chunks * batch, inputs=[A, B, rows, batch, chunk_rows, partial], device=device)
    want = (a * b).reshape(rows, batch, 2).sum(axis=0)
    np.testing.assert_allclose(partial.numpy().sum(axis=1), want, rtol=1e-12, atol=1e-12)
    wp.launch(SK.chunk_reduce, dim=chunks * batch, inputs=[A, W, rows, batch, chunk_rows, partial], device=device)
    weighted = (w[:, None, None] * a.reshape(rows, batch, 2)).sum(axis=0)
    np.testing.assert_allclose(partial.numpy().sum(axis=1), weighted, rtol=1e-12, atol=1e-12)
    dot, out = DeviceDot(rows, device, batch), wp.zeros(batch, dtype=wp.vec2d, device=device)
    dot(A, B, out)
    np.testing.assert_allclose(out.numpy(), want, rtol=1e-12, atol=1e-12)
    dot.weighted_sum(A, W, out)
    np.testing.assert_allclose(out.numpy(), weighted, rtol=1e-12, atol=1e-12)


def test_cpu_and_cuda_agree(cuda_device):
    if not wp.is_cpu_available():
        pytest.skip("Warp's CPU device cannot compile kernels here (no warp-clang)")
    pair = gallery.example("spiral", 2000)
    cpu = Morph(pair, device="cpu")
    gpu = Morph(pair, device=cuda_device)
    np.testing.assert_allclose(gpu.angles, cpu.angles, atol=1e-9)
    d = diameter(pair)
    for t in np.linspace(0, 1, 7):
        assert np.abs(gpu.vertices(t) - cpu.vertices(t)).max() <= 1e-4 * d


def test_vertex_anchor_follows_its_linear_path():
    pair = gallery.example("vortex", 600)
    k = 5
    centroid = Morph(pair, device="cpu")
    pinned = Morph(pair, device="cpu", anchor=f"vertex:{k}")
    for t in [0.25, 0.5]:
        V = pinned.vertices(t)
        np.testing.assert_allclose(V[k], (1 - t) * pair.source[k] + t * pair.target[k], atol=1e-12)
        # same shape: only a translation differs
        W = centroid.vertices(t)
        np.testing.assert_allclose(V - V.mean(0), W - W.mean(0), atol=1e-9)
    with pytest.raises(ValueError, match="vertex index"):
        Morph(pair, device="cpu", anchor=f"vertex:{pair.n_vertices}")


def test_components_get_their_own_root_and_anchor():
    a = gallery.example("ring", 600)
    b = gallery.example("rigid", 300)
    n = a.n_vertices
    shift = np.array([10.0, 0.0])
    pair = MeshPair(np.concatenate([a.source, b.source + shift]), np.concatenate([a.target, b.target + shift]),
                    np.concatenate([a.triangles, b.triangles + n]))
    morph = Morph(pair, device="cpu")
    assert len(morph.report["components"]) == 2
    assert morph.report["components"][1]["root"] == a.n_triangles
    for t in [0.0, 0.5, 1.0]:
        V = morph.vertices(t)
        # each component's centroid is on its own straight path
        for sl in [slice(0, n), slice(n, None)]:
            np.testing.assert_allclose(V[sl].mean(0), (1 - t) * pair.source[sl].mean(0) + t * pair.target[sl].mean(0),
                                       atol=1e-9)
    ring_alone = Morph(a, device="cpu")
    np.testing.assert_allclose(morph.angles[: a.n_triangles], ring_alone.angles, atol=1e-12)


def test_history_extrapolates_the_last_six_solutions_and_falls_back_when_far(device):
    """Frame by frame, a guess is the polynomial through the last HISTORY_POINTS solutions (one
    of degree 5 is continued exactly); a time far from them, whose weights would magnify the
    solutions' errors, takes the nearest solution alone; a remembered time, its own solution."""
    from gpumorph.morph.guesses import HISTORY_POINTS, History

    assert HISTORY_POINTS == 6
    rng = np.random.default_rng(11)
    coefficients = rng.uniform(-1.0, 1.0, (6, 4, 2))
    poly = lambda t: sum(c * t ** p for p, c in enumerate(coefficients))  # noqa: E731
    history = History(4, wp.zeros(4, dtype=wp.int32, device=device), wp.zeros(1, dtype=wp.vec2d, device=device),
                      device)
    out = wp.zeros(4, dtype=wp.vec2d, device=device)
    assert len(history) == 0 and history.extrapolation(0.0) is None  # nothing remembered yet
    for j in range(8):  # the last two push the oldest out
        t = j / 10
        history.remember(t, wp.array(poly(t), dtype=wp.vec2d, device=device), 0, 1)
    assert [round(t, 6) for t, _ in history._entries] == [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    assert len(history) == 6
    history.guess_into(0.8, out, 0, 1)
    np.testing.assert_allclose(out.numpy(), poly(0.8), rtol=0, atol=1e-9)
    history.guess_into(0.4, out, 0, 1)
    np.testing.assert_array_equal(out.numpy(), poly(0.4))
    coefficients_far = history.extrapolation(5.0)
    assert sorted(coefficients_far) == [0.0] * 5 + [1.0]  # the nearest (t = 0.7) alone
    history.guess_into(5.0, out, 0, 1)
    np.testing.assert_array_equal(out.numpy(), poly(0.7))


def test_extrapolation_outside_unit_interval():
    pair = gallery.example("rigid", 200)
    morph = Morph(pair, device="cpu")
    V = morph.vertices(2.0)
    assert np.all(np.isfinite(V))
    assert np.all(morph.signed_areas(V) > 0)


@pytest.mark.parametrize("name", ["spiral_small", "curl_small", "ring_small"])
def test_matches_independent_reference(name, device):
    """Vertices from an independent float64 implementation of the same conventions."""
    data = np.load(DATA / f"{name}.npz")
    expected = json.loads((DATA / "expected.json").read_text())
    pair = MeshPair(data["source"], data["target"], data["triangles"])
    d = diameter(pair)
    for angles in ["coherent", "naive"]:
        np.testing.assert_allclose(check(pair, angles=angles, device=device)["violations"],
                                   expected[f"{name}/{angles}"]["violations"])
        for weights in ["uniform", "area"]:
            morph = Morph(pair, angles=angles, weights=weights, device=device, solver="direct")
            np.testing.assert_allclose(morph.angles, data[f"angles_{angles}"], atol=1e-9)
            V = morph.frames(data["t"])
            assert np.abs(V - data[f"V_{angles}_{weights}"]).max() <= 1e-9 * d
        assert _degenerate_frames(Morph(pair, angles=angles, device=device)) == \
            expected[f"{name}/{angles}"]["degenerate_triangle_frames_101"]


@pytest.mark.parametrize("solver", ["cg", "amg"])
def test_batched_frames_match_direct(device, solver):
    """Frames solved several at once (interleaved batches, a padded last batch) agree with the
    direct solve, also with two components and a vertex anchor."""
    a = gallery.vortex(1200, layout="grid", twist=np.pi)
    b = gallery.rigid(300)
    n = a.n_vertices
    pair = MeshPair(np.concatenate([a.source, b.source + 5.0]), np.concatenate([a.target, b.target + 5.0]),
                    np.concatenate([a.triangles, b.triangles + n]))
    times = np.linspace(-0.1, 1.1, 11)
    d = diameter(pair)
    for anchor in ["centroid", "vertex:7"]:
        direct = Morph(pair, device=device, solver="direct", anchor=anchor).frames(times)
        fast = Morph(pair, device=device, solver=solver, anchor=anchor)
        for batch in [1, 4, 8]:
            V = fast.frames(times, batch=batch)
            assert V.shape == direct.shape
            assert np.abs(V - direct).max() <= 1e-6 * d


def _with_rigid_pieces(pair, count):
    """pair and `count` small rigid pairs beside it: a mesh of 1 + count components."""
    sources, targets, triangles, n = [pair.source], [pair.target], [pair.triangles], pair.n_vertices
    for i in range(count):
        b = gallery.rigid(300 if count == 1 else 40)
        shift = np.array([4.0 + 3.0 * (i % 5), 3.0 * (i // 5)])
        sources.append(b.source + shift)
        targets.append(b.target + shift)
        triangles.append(b.triangles + n)
        n += b.n_vertices
    return MeshPair(np.concatenate(sources), np.concatenate(targets), np.concatenate(triangles))


@pytest.mark.parametrize("components", [1, 2, 20])  # 20: more than MASKED_COMPONENTS
@pytest.mark.parametrize("solver", ["amg", "cg"])
def test_frame_sequence_bits_do_not_depend_on_which_frames_are_asked(device, solver, components):
    """Aligned blocks from a zero start: a chunk of frames (as a farm worker renders it) gives
    the same bits as the whole sequence in one process, whatever was solved before."""
    pair = _with_rigid_pieces(gallery.vortex(1500, layout="grid", twist=np.pi), components - 1)
    times = np.linspace(0.0, 1.0, 13)
    whole = {k: V.numpy().copy() for k, V in Morph(pair, device=device, solver=solver).frame_sequence(times, batch=4)}
    other = Morph(pair, device=device, solver=solver)
    other.vertices(0.37)  # history that must not leak into the sequence
    for chunk in [[5, 6, 7], [12], [0, 9]]:
        for k, V in other.frame_sequence(times, chunk, batch=4):
            assert np.array_equal(V.numpy(), whole[k]), k
    reference = Morph(pair, device=device, solver="direct").frames(times)
    assert np.abs(np.stack([whole[k] for k in range(13)]) - reference).max() <= 1e-6 * diameter(pair)


def test_component_pieces_cover_each_component_in_order():
    """The pieces of the ordered many-component sums: every vertex once, grouped by component
    in index order, no piece straddling two components or longer than the piece size."""
    from gpumorph.morph import component_pieces

    labels = np.random.default_rng(3).integers(0, 30, 10000)
    labels[labels == 7] = 8  # an empty component
    order, offsets, first = component_pieces(labels, 31)
    assert np.array_equal(np.sort(order), np.arange(len(labels)))
    assert np.array_equal(order, np.argsort(labels, kind="stable"))
    assert offsets[0] == 0 and offsets[-1] == len(labels) and np.all(np.diff(offsets) >= 0)
    assert np.all(np.diff(offsets) <= max(64, int(np.sqrt(len(labels)))))
    assert first[0] == 0 and first[-1] == len(offsets) - 1
    for c in range(31):
        members = order[offsets[first[c]]:offsets[first[c + 1]]]
        assert np.array_equal(members, np.flatnonzero(labels == c))


def test_multigrid_iterations_stay_low_on_a_graded_mesh():
    """The ring's cells shrink 16x towards the inner rim (uniform weights make its matrix
    graded): dropping the weak couplings from the aggregation (the default strength, signed
    with theta 0.1) keeps the multigrid CG at a handful of iterations; aggregating along all of
    them (theta 0) needs several times more."""
    from gpumorph.solve import STRENGTH

    pair = gallery.example("ring", 20000)
    direct = Morph(pair, device="cpu", solver="direct")
    iterations = {}
    for name, strength in (("default", STRENGTH), ("theta 0", "symmetric")):
        morph = Morph(pair, device="cpu", solver="amg", solver_options={"strength": strength})
        assert morph.solver.preconditioner.strength == strength
        iterations[name] = []
        for t in [0.3, 0.6]:
            V = morph.vertices(t)
            iterations[name].append(morph.solver.iterations)
            assert np.abs(V - direct.vertices(t)).max() <= 1e-5 * diameter(pair)
    assert max(iterations["default"]) <= 12
    assert sum(iterations["theta 0"]) >= 2 * sum(iterations["default"]), iterations
    with pytest.raises(ValueError, match="unknown strength measure 'energy'"):
        Morph(pair, device="cpu", solver="amg", solver_options={"strength": "energy"})


def test_the_signed_strength_never_takes_a_positive_coupling_as_strong():
    """The default measure is pyamg's symmetric one less its positive couplings (edges between
    obtuse triangles, as in the polar vortex's corners): the same strong pattern where every
    coupling is negative, and none of the positive ones."""
    from pyamg.strength import symmetric_strength_of_connection

    from gpumorph.solve.hierarchy import STRENGTH, signed_strength

    assert STRENGTH == ("signed", {"theta": 0.1})

    def strong_pairs(S):
        S = sp.coo_matrix(S)
        return set(zip(S.row.tolist(), S.col.tolist()))

    for layout in ("polar", "grid"):
        A = Morph(gallery.vortex(8000, layout=layout), device="cpu", solver="direct").system.pinned_matrix()
        C = A.tocoo()
        positive = {(i, j) for i, j, v in zip(C.row.tolist(), C.col.tolist(), C.data) if i != j and v > 0}
        signed = strong_pairs(signed_strength(A, 0.1))
        symmetric = strong_pairs(symmetric_strength_of_connection(A, 0.1))
        assert signed == symmetric - positive
        if layout == "polar":
            assert symmetric & positive  # the corners' obtuse triangles couple strongly and positively
        else:
            assert not positive
    M = sp.csr_matrix(np.array([[2.0, -1.0, 0.9], [-1.0, 2.0, -0.05], [0.9, -0.05, 2.0]]))
    assert strong_pairs(signed_strength(M, 0.1)) == {(0, 0), (1, 1), (2, 2), (0, 1), (1, 0)}
    with pytest.raises(ValueError, match="non-negative theta"):
        signed_strength(M, -0.1)


def test_a_lonely_row_joins_its_strongest_negative_neighbour():
    """The signed measure links a row without a strong neighbour to its strongest negative
    coupling, both ways (such rows would join no aggregate); positive couplings stay weak, a
    row without negative couplings (a pinned row) stays alone, and near-equal keys go to the
    lowest column."""
    from gpumorph.solve.hierarchy import LINK_TIE, STRENGTH, link_lonely_rows, signed_strength, strength_matrix

    def strong_pairs(S):
        S = sp.coo_matrix(S)
        return {(i, j) for i, j in zip(S.row.tolist(), S.col.tolist()) if i != j}

    # 0-1 strong; both of 2's negative couplings weak, the one to 3 the stronger; 0-2 positive;
    # 4 pinned
    M = sp.csr_matrix(np.array([[2.0, -1.0, 0.9, 0.0, 0.0],
                                [-1.0, 2.0, -0.05, 0.0, 0.0],
                                [0.9, -0.05, 2.0, -0.08, 0.0],
                                [0.0, 0.0, -0.08, 2.0, 0.0],
                                [0.0, 0.0, 0.0, 0.0, 1.0]]))
    assert strong_pairs(signed_strength(M, 0.1)) == {(0, 1), (1, 0)}
    linked = link_lonely_rows(M, signed_strength(M, 0.1))
    assert strong_pairs(linked) == {(0, 1), (1, 0), (2, 3), (3, 2)}
    assert set(linked.diagonal()) == set(np.abs(M.diagonal()))
    assert strong_pairs(strength_matrix(M, None, STRENGTH)) == strong_pairs(linked)
    # a tie within LINK_TIE: the lower column; beyond it: the larger key
    for scale, chosen in ((1.0 + 0.1 * LINK_TIE, 1), (1.0 + 10 * LINK_TIE, 2)):
        T = sp.csr_matrix(np.array([[2.0, -0.05, -0.05 * scale], [-0.05, 2.0, -1.0], [-0.05 * scale, -1.0, 2.0]]))
        assert strong_pairs(link_lonely_rows(T, signed_strength(T, 0.1))) == {(1, 2), (2, 1), (0, chosen), (chosen, 0)}


def test_a_larger_coarsest_level_drops_levels_and_keeps_the_solution(device, monkeypatch):
    """max_coarse sets where coarsening stops: a larger coarsest level (its inverse by Cholesky
    above PINV_ROWS rows) means fewer levels and the same frames to the tolerance."""
    from gpumorph.solve import multigrid

    monkeypatch.setattr(multigrid, "PINV_ROWS", 300)  # the Cholesky inverse, at a test's size
    pair = gallery.vortex(12000)
    direct = Morph(pair, device=device, solver="direct")
    small = Morph(pair, device=device, solver="amg")
    large = Morph(pair, device=device, solver="amg", solver_options={"max_coarse": 1500})
    assert large.solver.preconditioner.levels < small.solver.preconditioner.levels
    assert multigrid.PINV_ROWS < large.solver.preconditioner.sizes[-1] <= 1500
    for morph in (small, large):
        V = morph.vertices(0.4)
        assert np.abs(V - direct.vertices(0.4)).max() <= 1e-6 * diameter(pair)
    C = np.array([[2.0, 1.0], [1.0, 2.0]])
    np.testing.assert_allclose(multigrid.coarse_inverse(C) @ C, np.eye(2), atol=1e-14)
    monkeypatch.setattr(multigrid, "PINV_ROWS", 0)  # LAPACK's Cholesky inverse, and its fallback
    inverse = multigrid.coarse_inverse(C)
    np.testing.assert_allclose(inverse @ C, np.eye(2), atol=1e-14)
    assert np.array_equal(inverse, inverse.T)
    singular = np.ones((2, 2))
    np.testing.assert_allclose(multigrid.coarse_inverse(singular), np.linalg.pinv(singular), atol=1e-15)
    with pytest.raises(ValueError, match="max_coarse must be at least 1"):
        Morph(pair, device=device, solver="amg", solver_options={"max_coarse": 0})


def test_key_frames_cut_iterations_and_keep_accuracy(device):
    """A long multigrid sequence starts each block from the interpolation of key frames:
    fewer iterations than from zero, the same accuracy, t = 0 and 1 keys exact."""
    pair = gallery.vortex(3000, layout="grid")  # 3 pi: K = 16 key intervals
    times = np.linspace(0.0, 1.0, 40)
    direct = Morph(pair, device=device, solver="direct").frames(times)
    iterations = {}
    for keys in (False, True):
        morph = Morph(pair, device=device, solver="amg")
        morph.key_frames = keys
        V, counts = [], []
        for k, v in morph.frame_sequence(times, batch=4):
            V.append(v.numpy().copy())
            if k % 4 == 3:
                counts.append(morph.info["iterations"])
        assert np.abs(np.stack(V) - direct).max() <= 1e-6 * diameter(pair)
        iterations[keys] = np.mean(counts)
        assert (morph.key_seconds > 0) == keys
    assert morph.key_intervals() == 16
    assert iterations[True] <= 0.7 * iterations[False], iterations
    ends = morph.key_frames_for(len(times), 4)
    gauge = morph.system.gauge[morph.system.labels]
    assert ends.keys.dtype == wp.vec2f and ends.keys.shape == (17, pair.n_vertices)
    for j, X in ((0, pair.source), (16, pair.target)):  # the keys are at the morph's unit scale, in float32
        np.testing.assert_allclose(ends.keys.numpy()[j] * morph.scale, X - X[gauge], rtol=0,
                                   atol=1e-7 * diameter(pair))


@pytest.mark.parametrize("K", [4, 16])
def test_a_guess_from_the_keys_is_their_interpolating_polynomial(device, K):
    """KeyFrames interpolates the KEY_POINTS keys nearest t (all K + 1 when fewer): a polynomial
    in t of one degree less is reproduced to the keys' float32 rounding, at interior points, at
    the ends and between; more than one key interval outside [0, 1] the guess is zero."""
    from gpumorph.morph.guesses import KEY_POINTS, KeyFrames, key_weights

    points = min(KEY_POINTS, K + 1)
    rng = np.random.default_rng(5)
    coefficients = rng.uniform(-1.0, 1.0, (points, 3, 2))  # degree points - 1, three vertices
    poly = lambda t: sum(c * t ** p for p, c in enumerate(coefficients))  # noqa: E731
    ts = np.linspace(0.0, 1.0, K + 1)
    keys = KeyFrames(ts, wp.array(np.stack([poly(t) for t in ts]).astype(np.float32), dtype=wp.vec2f, device=device))
    out = wp.zeros(3 * 2, dtype=wp.vec2d, device=device)
    for t in [0.0, 0.013, 0.31, 0.5, 0.77, 0.999, 1.0, 1.0 + 0.5 / K]:
        c, first = key_weights(t, ts)
        assert len(c) == points and 0 <= first <= K + 1 - points
        keys.guess_into(t, out, 1, 2)  # frame 1 of a batch of 2
        np.testing.assert_allclose(out.numpy()[1::2], poly(t), rtol=0, atol=2e-6)
    # t = 0.53 lies in interval 8 of 16: keys 5..12 around it; with K = 4, all five keys
    assert key_weights(0.53, ts)[1] == {16: 5, 4: 0}[K]
    linear, first = key_weights(0.53, ts, points=2)  # the interval's two ends, linearly
    (want, want_first) = {16: ((0.52, 0.48), 8), 4: ((0.88, 0.12), 2)}[K]
    assert first == want_first
    np.testing.assert_allclose(linear, want, rtol=0, atol=1e-12)
    keys.guess_into(1.0 + 1.5 / K, out, 0, 2)
    assert not out.numpy()[0::2].any()
    with pytest.raises(ValueError, match="key times"):
        KeyFrames(ts[:-1], keys.keys)


def test_short_sequences_and_direct_solves_use_no_key_frames():
    pair = gallery.vortex(1200, layout="grid")  # K = 16: key frames pay off from 30 frames
    morph = Morph(pair, device="cpu", solver="amg")
    morph.frames(np.linspace(0.0, 1.0, 29), batch=4)
    assert morph.key_seconds == 0
    morph.frames(np.linspace(0.0, 1.0, 30), batch=4)
    assert morph.key_seconds > 0
    assert Morph(pair, device="cpu", solver="direct").key_frames_for(1000, 4) is None


def test_key_frame_sequences_give_the_same_bits_in_every_process(device):
    """Farm workers each solve the key frames again: a fresh Morph per chunk gives the bits of
    the whole sequence in one process."""
    pair = gallery.vortex(1500, layout="grid")
    times = np.linspace(0.0, 1.0, 36)
    whole = {k: V.numpy().copy() for k, V in Morph(pair, device=device, solver="amg").frame_sequence(times, batch=8)}
    for chunk in [[0, 1], [17, 18, 19, 20], [35]]:
        worker = Morph(pair, device=device, solver="amg")
        for k, V in worker.frame_sequence(times, chunk, batch=8):
            assert np.array_equal(V.numpy(), whole[k]), k
        assert worker.key_seconds > 0


def cg_iterations_to_direct(direct, preconditioner, rhs, device, tol=None):
    """CG iterations with this preconditioner from zero (checked after each), asserting that the
    solution is the direct solver's."""
    from gpumorph.solve import WarpPCG

    pcg = WarpPCG(direct.system, device, preconditioner=preconditioner, tol=tol)
    X, info = pcg.solve(wp.array(rhs, dtype=wp.vec2d, device=device), adaptive=False, first_check=1)
    assert info.converged and info.iterations == pcg.iterations
    np.testing.assert_allclose(X.numpy(), direct.solver.solve_host(rhs)[0], atol=1e-6 * diameter(direct.pair))
    return pcg.iterations


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_two_smoothing_sweeps_match_direct_in_fewer_iterations(device, precision):
    """The V-cycle with two Jacobi sweeps each way (the float32 cycle's fused finest level too)
    stays a symmetric preconditioner: CG converges to the direct solution, in fewer iterations."""
    from gpumorph.solve import AMGPreconditioner

    direct = Morph(gallery.vortex(6000, layout="grid"), device=device, solver="direct")
    A = direct.system.pinned_matrix()
    rhs = direct.rhs_device(0.4).numpy().copy()
    counts = {}
    for sweeps in (1, 2):
        pre = AMGPreconditioner(A, device, precision=precision, sweeps=sweeps)
        assert pre.levels > 2
        counts[sweeps] = cg_iterations_to_direct(direct, pre, rhs, device)
    assert counts[2] < counts[1], counts
    with pytest.raises(ValueError, match="sweeps"):
        AMGPreconditioner(A, device, sweeps=0)


def test_coarse_levels_extra_sweeps_cut_iterations():
    """Four smoothing sweeps from the third level on (a stronger coarse correction for little
    work) take fewer CG iterations than one sweep everywhere, to the same solution."""
    from gpumorph.solve import COARSE_LEVEL, AMGPreconditioner

    direct = Morph(gallery.vortex(60000, layout="grid"), device="cpu", solver="direct")
    A = direct.system.pinned_matrix()
    rhs = direct.rhs_device(0.6).numpy().copy()
    counts = {}
    for coarse_sweeps in (1, 4):
        pre = AMGPreconditioner(A, "cpu")
        assert pre.levels > COARSE_LEVEL + 1 and pre.coarse_sweeps == 4
        pre.coarse_sweeps = coarse_sweeps
        # at 1e-5: at the default 1e-6 both take 11 on this mesh (the extra sweeps still halve
        # the final residual there)
        counts[coarse_sweeps] = cg_iterations_to_direct(direct, pre, rhs, "cpu", tol=1e-5)
    assert counts[4] < counts[1], counts


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_wide_row_kernel_matches_the_thread_per_row_kernels(device, precision):
    """wide_rows (a block of threads per row, for the long rows of coarse multigrid levels)
    computes what csr_matvec, csr_matvec_add, residual, jacobi_sweep and presmooth_residual
    compute, for every frame of a batch, rows from empty to longer than the block."""
    import scipy.sparse as sp

    from gpumorph.kernels import solver_kernels as K
    from gpumorph.solve import WIDE_BLOCK, DeviceCSR

    scalar, vector = (wp.float32, wp.vec2f) if precision == "float32" else (wp.float64, wp.vec2d)
    rng = np.random.default_rng(7)
    n, batch = 120, 3
    lengths = np.concatenate([[0, 1, WIDE_BLOCK - 1, WIDE_BLOCK, WIDE_BLOCK + 1, 3 * WIDE_BLOCK + 5],
                              rng.integers(0, n, n - 6)])
    rows = np.repeat(np.arange(n), lengths)
    cols = np.concatenate([rng.choice(n, k, replace=False) for k in lengths])
    M = sp.csr_matrix((rng.standard_normal(len(rows)), (rows, cols)), shape=(n, n))
    D = DeviceCSR(M, device, scalar)
    w = wp.array(rng.uniform(0.1, 1.0, n), dtype=scalar, device=device)
    x = wp.array(rng.standard_normal((n * batch, 2)), dtype=vector, device=device)
    b = wp.array(rng.standard_normal((n * batch, 2)), dtype=vector, device=device)
    start = rng.standard_normal((n * batch, 2))

    def narrow(mode):
        out = wp.array(start, dtype=vector, device=device)
        out2 = wp.zeros(n * batch, dtype=vector, device=device)
        kernel, inputs = {
            K.WIDE_MATVEC: (K.csr_matvec, [x, out]),
            K.WIDE_ADD: (K.csr_matvec_add, [x, out]),
            K.WIDE_RESIDUAL: (K.residual, [x, b, out]),
            K.WIDE_JACOBI: (K.jacobi_sweep, [w, x, b, out]),
            K.WIDE_PRESMOOTH: (K.presmooth_residual, [w, x, out, out2]),
        }[mode]
        wp.launch(kernel, dim=n * batch, inputs=[*D.args, *inputs, batch], device=device)
        return out.numpy(), out2.numpy()

    def wide(mode):
        out = wp.array(start, dtype=vector, device=device)
        out2 = wp.zeros(n * batch, dtype=vector, device=device)
        wp.launch_tiled(K.wide_rows, dim=[n * batch], inputs=[*D.args, w, x, b, out, out2, batch, mode],
                        block_dim=WIDE_BLOCK, device=device)
        return out.numpy(), out2.numpy()

    tol = 1e-4 if precision == "float32" else 1e-11
    for mode in (K.WIDE_MATVEC, K.WIDE_ADD, K.WIDE_RESIDUAL, K.WIDE_JACOBI, K.WIDE_PRESMOOTH):
        (a, a2), (c, c2) = narrow(mode), wide(mode)
        np.testing.assert_allclose(c, a, atol=tol, err_msg=f"mode {mode}")
        if mode == K.WIDE_PRESMOOTH:
            np.testing.assert_allclose(c2, a2, atol=tol)


def test_vcycle_with_wide_levels_is_the_same_preconditioner(device):
    """The polar vortex's coarse levels have long rows and go through wide_rows in single-frame
    cycles: the V-cycle applied with them equals the one-thread-a-row cycle (float64, so to
    rounding), and CG with it reaches the direct solution."""
    from gpumorph.solve import AMGPreconditioner

    direct = Morph(gallery.vortex(20000), device=device, solver="direct")
    A = direct.system.pinned_matrix()
    pre = AMGPreconditioner(A, device, precision="float64")
    wide = [M.wide for M in pre.matrices()]
    assert any(wide) and not all(wide), wide
    rhs = direct.rhs_device(0.4).numpy().copy()
    r = wp.array(rhs, dtype=wp.vec2d, device=device)
    z_wide = wp.zeros_like(r)
    pre.apply(r, z_wide)
    for M in pre.matrices():
        M.wide = False
    z_narrow = wp.zeros_like(r)
    pre.apply(r, z_narrow)
    scale = np.abs(z_narrow.numpy()).max()
    np.testing.assert_allclose(z_wide.numpy(), z_narrow.numpy(), atol=1e-10 * scale)
    for M in pre.matrices():
        M.wide = any(M is level.A for level in pre.device_levels)  # some of each kind
    assert cg_iterations_to_direct(direct, pre, rhs, device) <= 30


def test_lumping_weak_coarse_entries_keeps_symmetry_and_row_sums():
    """lump_weak_entries moves the off-diagonal entries under drop sqrt(a_ii a_jj) onto the
    diagonal: the matrix stays symmetric, maps constants as before, keeps its strong entries,
    and is left alone where a row would lose a tenth of its diagonal."""
    import scipy.sparse as sp

    from gpumorph.solve import lump_weak_entries

    rng = np.random.default_rng(5)
    n = 200
    M = sp.random(n, n, density=0.1, random_state=6, data_rvs=lambda k: -10.0 ** rng.uniform(-7, 0, k))
    M = sp.triu(M, 1)
    M = (M + M.T).tocsr()
    A = (M - sp.diags(np.asarray(M.sum(axis=1)).ravel() - 1.0)).tocsr()  # row sums 1, diagonal > 0
    L = lump_weak_entries(A, 1e-4)
    d = A.diagonal()
    rel = abs(A).multiply(1.0 / np.sqrt(np.outer(d, d)))
    weak = sp.triu(rel, 1).toarray() < 1e-4
    weak &= sp.triu(A, 1).toarray() != 0
    assert weak.sum() > 0 and L.nnz < A.nnz
    assert abs(L - L.T).max() == 0
    np.testing.assert_allclose(L @ np.ones(n), A @ np.ones(n), rtol=1e-12)
    strong = (sp.triu(A, 1).toarray() != 0) & ~weak
    assert np.array_equal(L.toarray()[strong], A.toarray()[strong])
    assert np.all(L.toarray()[weak] == 0)
    assert lump_weak_entries(A, 0.0) is A
    assert lump_weak_entries(A, 10.0) is A  # would empty whole rows onto their diagonals


@pytest.mark.parametrize("root", [-1, "count"])
def test_a_root_out_of_range_is_refused_before_the_setup(host_device, root):
    pair = gallery.example("spiral", 300)
    root = pair.n_triangles if root == "count" else root
    with pytest.raises(ValueError, match=rf"root triangle {root} is out of range \(0\.\.{pair.n_triangles - 1}\)"):
        Morph(pair, device=host_device, root=root)


def test_the_topology_built_beside_the_system_is_the_sequential_one(host_device):
    """Morph builds the dual graph, the angles and the report in a second thread: the same as
    building them one after the other, for two components and a root other than 0."""
    from gpumorph import topology
    from gpumorph.morph.polar import make_report

    a, b = gallery.example("spiral", 600), gallery.example("rigid", 300)
    offset = b.source.max(axis=0) - a.source.min(axis=0) + 1.0
    both = MeshPair(np.vstack([a.source + offset, b.source]), np.vstack([a.target + offset, b.target]),
                    np.vstack([a.triangles, b.triangles + a.n_vertices]))
    morph = Morph(both, device=host_device, root=7)
    graph = topology.dual_graph(both.triangles)
    angles, pred = topology.assign_angles(morph.angle0, graph, "coherent", 7)
    assert np.array_equal(morph.angles, angles) and np.array_equal(morph.graph.pairs, graph.pairs)
    assert morph.graph.n_components == 2
    # neither pair has a target triangle inverted, so a positive det stands for the Morph's
    assert morph.report == make_report(both, graph, angles, pred, np.ones(both.n_triangles), "coherent", "uniform")


def test_setup_seconds_split_the_setup(host_device):
    import time

    pair = gallery.vortex(3000)
    start = time.perf_counter()
    morph = Morph(pair, device=host_device, solver="amg")
    wall = time.perf_counter() - start
    s = morph.setup_seconds
    main = ("polar", "edges", "L", "solver", "buffers", "topology_wait", "ends")
    assert set(s) == {*main, "pinned", "hier", "upload", "dual", "angles", "report"}
    assert all(v >= 0 for v in s.values())
    assert sum(s[k] for k in main) <= wall  # laps of the main thread's clock
    assert s["pinned"] + s["hier"] + s["upload"] <= s["solver"]
    assert s["dual"] > 0 and s["ends"] > 0


def test_an_anchor_k_that_is_no_whole_number_says_so():
    from gpumorph.morph import parse_anchor

    with pytest.raises(ValueError, match=r"'vertex:1\.5': K must be a whole number, a vertex index in 0\.\.9$"):
        parse_anchor("vertex:1.5", 10)
    with pytest.raises(ValueError, match=r"vertex index must be in 0\.\.9$"):
        parse_anchor("vertex:10", 10)
