"""The multigrid hierarchy built on the device against the one built on the host from pyamg's
parts: each step (products, transposes, strength, aggregation, lumping, spectral radius), the
whole hierarchy, and the CG iterations and accuracy it gives."""
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse import csgraph

from gpumorph import Morph, gallery
from gpumorph.devices import host_device
from gpumorph.solve import AMGPreconditioner, aggregation_hierarchy, jacobi_spectral_radius
from gpumorph.solve import device_hierarchy as H
from gpumorph.solve import device_sparse as DS
from gpumorph.solve.hierarchy import STRENGTH, lump_weak_entries, strength_matrix

PAIRS = [("vortex", 4000), ("ring", 4000), ("spiral", 4000), ("curl", 4000)]


def pinned_matrix(name, triangles):
    """The pinned normal matrix of a gallery pair: the matrix the multigrid sees."""
    return Morph(gallery.example(name, triangles), device=host_device(), solver="direct").system.pinned_matrix()


def exact(matrix):
    """A CSR copy without explicit zeros, indices sorted."""
    out = sp.csr_matrix(matrix, copy=True)
    out.eliminate_zeros()
    out.sort_indices()
    return out


def assert_same_matrix(device_matrix, host_matrix, rtol=1e-12):
    got, want = exact(device_matrix.to_scipy()), exact(host_matrix)
    assert got.shape == want.shape
    np.testing.assert_array_equal(got.indptr, want.indptr)
    np.testing.assert_array_equal(got.indices, want.indices)
    np.testing.assert_allclose(got.data, want.data, rtol=rtol, atol=rtol * np.abs(want.data).max())


def test_products_and_transposes_equal_scipys(device):
    rng = np.random.default_rng(7)
    A = sp.random(300, 200, density=0.04, random_state=rng, format="csr")
    B = sp.random(200, 150, density=0.05, random_state=rng, format="csr")
    keep = np.ones(300)
    keep[5] = 0
    A = (sp.diags(keep) @ A).tocsr()  # row 5 empty
    A.eliminate_zeros()
    dA, dB = DS.DeviceMatrix.from_scipy(A, device), DS.DeviceMatrix.from_scipy(B, device)
    for chunk in (DS.PRODUCT_CHUNK, 40):  # one piece, and rows in many chunks
        assert_same_matrix(DS.multiply(dA, dB, chunk=chunk), A @ B, rtol=1e-14)
    transposed = DS.transpose(dA)
    assert_same_matrix(transposed, A.T.tocsr(), rtol=0)
    assert transposed.shape == (200, 300)


def graph_distances(S, sources):
    return csgraph.shortest_path(S, unweighted=True, indices=sources, directed=False)


@pytest.mark.parametrize("measure", [STRENGTH, ("symmetric", {"theta": 0.1})], ids=lambda m: m[0])
@pytest.mark.parametrize("name,triangles", PAIRS)
def test_aggregates_are_pyamgs_standard_aggregation(device, name, triangles, measure):
    A = pinned_matrix(name, triangles)
    M = DS.DeviceMatrix.from_scipy(A, device)
    strong, degree = H.strength(M, DS.diagonal(M), measure[1]["theta"], signed=measure[0] == "signed")
    S = strength_matrix(A, None, measure).tocsr()
    S.setdiag(0)
    S.eliminate_zeros()
    np.testing.assert_array_equal(degree.numpy(), np.diff(S.indptr))
    from pyamg.aggregation import standard_aggregation

    reference, _ = standard_aggregation(sp.csr_matrix(strength_matrix(A, None, measure)))
    reference = reference.tocsr()
    expected = np.full(A.shape[0], -1)
    rows = np.repeat(np.arange(A.shape[0]), np.diff(reference.indptr))
    expected[rows] = reference.indices
    aggregates, count = H.aggregate(M, strong, degree, where="host")
    assert count == reference.shape[1]
    np.testing.assert_array_equal(aggregates.numpy(), expected)
    # the device's independent set in index order, run to the end, is pyamg's greedy pass
    state, _ = H.independent_set(M, strong, degree, seed=0, ordered_rounds=1 << 30)
    aggregates, count = H.join_aggregates(M, strong, state)
    assert count == reference.shape[1]
    np.testing.assert_array_equal(aggregates.numpy(), expected)


def test_the_device_strength_drops_the_positive_couplings_the_host_drops(device):
    """The polar vortex at 8k triangles has positive couplings the symmetric measure takes as
    strong (its corners' obtuse triangles): the device's signed flags are the host's, and differ
    from the symmetric ones exactly there."""
    A = pinned_matrix("vortex", 8000)
    M = DS.DeviceMatrix.from_scipy(A, device)
    degrees = {}
    for name in ("signed", "symmetric"):
        strong, degree = H.strength(M, DS.diagonal(M), 0.1, signed=name == "signed")
        S = strength_matrix(A, None, (name, {"theta": 0.1})).tocsr()
        S.setdiag(0)
        S.eliminate_zeros()
        np.testing.assert_array_equal(degree.numpy(), np.diff(S.indptr))
        flags = strong.numpy()[: A.nnz].astype(bool)
        rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
        assert set(zip(rows[flags].tolist(), A.indices[flags].tolist())) == set(zip(*S.nonzero()))
        degrees[name] = degree.numpy()
    assert np.all(degrees["signed"] <= degrees["symmetric"]) and degrees["signed"].sum() < degrees["symmetric"].sum()


def test_the_device_links_the_lonely_rows_the_host_links(device):
    """The ring's coarse levels have rows with no strong neighbour under the signed threshold
    (at 20k triangles, 65 of the 170 rows of its coarsest level): the device's flags and
    degrees, lonely rows linked, are the host's strength_matrix."""
    from gpumorph.solve.hierarchy import signed_strength

    _, C = aggregation_hierarchy(pinned_matrix("ring", 20000), max_coarse=400)
    raw = signed_strength(C, 0.1).tocsr()
    raw.setdiag(0)
    raw.eliminate_zeros()
    assert np.count_nonzero(np.diff(raw.indptr) == 0) > 10
    M = DS.DeviceMatrix.from_scipy(C, device)
    strong, degree = H.strength(M, DS.diagonal(M), 0.1, signed=True)
    S = strength_matrix(C, None, STRENGTH).tocsr()
    S.setdiag(0)
    S.eliminate_zeros()
    assert S.nnz > raw.nnz
    np.testing.assert_array_equal(degree.numpy(), np.diff(S.indptr))
    flags = strong.numpy()[: C.nnz].astype(bool)
    rows = np.repeat(np.arange(C.shape[0]), np.diff(C.indptr))
    assert set(zip(rows[flags].tolist(), C.indices[flags].tolist())) == set(zip(*S.nonzero()))


@pytest.mark.parametrize("name,triangles", [("spiral", 4000), ("vortex", 4000)])
def test_hashed_priorities_still_give_distance_2_aggregates(device, name, triangles):
    """With the ordered rounds cut short, the set is still a maximal distance-2 independent set
    and every aggregated node is within two steps of its aggregate's root."""
    A = pinned_matrix(name, triangles)
    M = DS.DeviceMatrix.from_scipy(A, device)
    strong, degree = H.strength(M, DS.diagonal(M), 0.1)
    state, _ = H.independent_set(M, strong, degree, seed=3, ordered_rounds=2)
    state = state.numpy()
    S = strength_matrix(A, None, STRENGTH).tocsr()
    S.setdiag(0)
    S.eliminate_zeros()
    roots = np.flatnonzero(state == 2)
    isolated = np.diff(S.indptr) == 0
    distances = graph_distances(S, roots)
    others = distances[:, roots]
    np.fill_diagonal(others, np.inf)
    assert others.min() >= 3  # independent at distance 2
    nearest = distances.min(axis=0)
    assert np.all(nearest[~isolated] <= 2)  # maximal
    assert not np.any(state[isolated] == 2)
    aggregates, count = H.aggregate(M, strong, degree, seed=3, where="device")
    a = aggregates.numpy()
    assert np.all(a[isolated] == -1) and np.all(a[~isolated] >= 0) and a.max() == count - 1


def test_lumping_and_spectral_radius_equal_the_hosts(device):
    levels, _ = aggregation_hierarchy(pinned_matrix("spiral", 6000), drop=0)
    for level in levels[1:]:  # coarse operators, exact (drop 0): the lumping has work to do
        M = DS.DeviceMatrix.from_scipy(level.A, device)
        for drop in (1e-4, 1e-2):
            assert_same_matrix(DS.lump_weak_entries(M, DS.diagonal(M), drop), lump_weak_entries(level.A, drop),
                               rtol=1e-15)
        rho = DS.spectral_radius(M, DS.diagonal(M))
        assert rho == pytest.approx(jacobi_spectral_radius(level.A), rel=1e-12)


@pytest.mark.parametrize("name,triangles", PAIRS)
def test_the_device_hierarchy_is_the_hosts(device, name, triangles):
    A = pinned_matrix(name, triangles)
    host, host_coarse = aggregation_hierarchy(A)
    built, coarse = H.device_aggregation_hierarchy(A, device)
    assert [level.A.shape for level in built] == [level.A.shape for level in host]
    for mine, theirs in zip(built, host):
        assert mine.rho == pytest.approx(theirs.rho, rel=1e-12)
        for a, b in ((mine.A, theirs.A), (mine.P, theirs.P), (mine.R, theirs.R)):
            assert_same_matrix(a, b, rtol=1e-10)
    assert_same_matrix(DS.DeviceMatrix.from_scipy(coarse, "cpu"), host_coarse, rtol=1e-10)
    again, _ = H.device_aggregation_hierarchy(A, device)
    for first, second in zip(built, again):  # deterministic, bit for bit
        np.testing.assert_array_equal(first.P.values.numpy(), second.P.values.numpy())
        np.testing.assert_array_equal(first.A.values.numpy(), second.A.values.numpy())


def diameter(pair):
    X = np.vstack([pair.source, pair.target])
    return float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))


@pytest.mark.parametrize("name,triangles", PAIRS)
def test_iterations_and_accuracy_match_the_host_built_hierarchy(device, name, triangles):
    pair = gallery.example(name, triangles)
    direct = Morph(pair, device=device, solver="direct")
    runs = {}
    for where in ("host", "device"):
        morph = Morph(pair, device=device, solver="amg", solver_options={"hierarchy": where})
        assert morph.solver.preconditioner.hierarchy == where
        iterations, frames = [], []
        for t in np.linspace(0, 1, 6):
            frames.append(morph.vertices(t))
            iterations.append(morph.info["iterations"])
        runs[where] = (np.array(iterations), frames)
    assert np.all(np.abs(runs["device"][0] - runs["host"][0]) <= 1), runs
    for t, frame in zip(np.linspace(0, 1, 6), runs["device"][1]):
        assert np.abs(frame - direct.vertices(t)).max() <= 1e-6 * diameter(pair)


def test_auto_builds_where_it_says_and_only_the_signed_or_symmetric_measure_on_the_device(device):
    from gpumorph.solve.multigrid import AUTO_HIERARCHY

    A = pinned_matrix("ring", 3000)
    auto = AMGPreconditioner(A, device)
    assert auto.hierarchy == (AUTO_HIERARCHY if device.startswith("cuda") else "host")
    assert AMGPreconditioner(A, device, strength="evolution").hierarchy == "host"
    with pytest.raises(ValueError, match="signed or symmetric strength measure only"):
        AMGPreconditioner(A, device, strength="evolution", hierarchy="device")
    with pytest.raises(ValueError, match="hierarchy must be one of"):
        AMGPreconditioner(A, device, hierarchy="gpu")
    with pytest.raises(ValueError, match="pass hierarchy='device' too"):  # not silently ignored
        AMGPreconditioner(A, device, hierarchy="host", aggregation="device")
    with pytest.raises(ValueError, match="aggregation must be 'host' or 'device'"):
        AMGPreconditioner(A, device, hierarchy="device", aggregation="gpu")
