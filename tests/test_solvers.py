"""The solver seam: every solver returns its verdict, a missed tolerance is never silent, and
the default tolerances keep the promised accuracy."""
import warnings

import numpy as np
import scipy.sparse as sp
import pytest
import warp as wp

import gpumorph
from gpumorph import Morph, gallery
from gpumorph.solve import DirectSolver, NormalSystem, SolveInfo, make_solver


def diameter(pair):
    X = np.vstack([pair.source, pair.target])
    return float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))


@pytest.mark.parametrize("solver", ["direct", "cg", "amg"])
def test_every_solver_returns_a_solution_on_the_device_and_its_info(device, solver):
    morph = Morph(gallery.example("spiral", 600), device=device, solver=solver)
    rhs = morph.rhs_device(0.4)
    X, info = morph.solver.solve(rhs)
    assert isinstance(info, SolveInfo) and info.converged
    assert X.device == rhs.device and X.shape == rhs.shape
    assert 0 <= info.residual <= info.tolerance and info.iterations >= 1
    assert morph.info is None  # no Morph solve yet
    morph.vertices(0.4)
    assert set(morph.info) == {"iterations", "residual", "tolerance", "converged"}
    assert morph.info["converged"] and morph.info["residual"] <= morph.info["tolerance"] == info.tolerance


@pytest.mark.parametrize("solver", ["cg", "amg"])
def test_a_missed_tolerance_warns_once_and_says_so_in_info(device, solver):
    with pytest.warns(gpumorph.SolverWarning) as caught:  # already in the endpoint check
        morph = Morph(gallery.example("spiral", 600), device=device, solver=solver, solver_options={"max_iter": 1})
    messages = [str(w.message) for w in caught]
    assert any("did not converge" in m for m in messages) and any("V(0) and V(1)" in m for m in messages)
    assert morph.info is None and morph.endpoint_error > 1e-4
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per Morph: no second warning
        morph.vertices(0.5)
    assert morph.info["converged"] is False and morph.info["iterations"] == 1
    assert morph.info["residual"] > morph.info["tolerance"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per Morph: no second warning
        morph.frames([0.2, 0.7])
    assert morph.info["converged"] is False
    assert issubclass(gpumorph.SolverWarning, UserWarning)


def test_the_direct_solver_checks_its_residual():
    pair = gallery.example("spiral", 600)
    morph = Morph(pair, device="cpu", solver="direct")
    morph.vertices(0.3)
    assert morph.info["converged"] and morph.info["residual"] < 1e-12
    # a wrong factorization (of twice the matrix) is caught by the residual, not returned silently
    wrong = DirectSolver(morph.system, "cpu", factor=_scaled_factor(morph.system, 2.0))
    _, info = wrong.solve(morph.rhs_device(0.3))
    assert not info.converged and info.residual > 0.1


def _scaled_factor(system, scale):
    import scipy.sparse.linalg as spla

    return spla.splu((system.reduced_matrix() * scale).tocsc())


def test_no_explicit_zeros_reach_a_factorization():
    """On a regular grid the cotangent weights of the diagonals cancel: those entries are
    dropped, not carried as 0.0 into SuperLU and the CSR kernels."""
    morph = Morph(gallery.vortex(2000, layout="grid"), device="cpu", solver="direct")
    L = morph.system.L
    assert L.nnz > 0 and np.count_nonzero(L.data == 0.0) == 0
    assert np.count_nonzero(morph.system.reduced_matrix().data == 0.0) == 0


def test_the_pinned_matrix_is_identity_on_the_gauge_and_l_elsewhere(host_device):
    """The pinned matrix, built by editing L's gauge rows and columns, is D L D + (I - D) bit
    for bit, with one gauge vertex per component (two components here)."""
    a, b = gallery.example("spiral", 300), gallery.example("rigid", 300)
    offset = b.source.max(axis=0) - a.source.min(axis=0) + 1.0
    both = gpumorph.MeshPair(np.vstack([a.source + offset, b.source]), np.vstack([a.target + offset, b.target]),
                             np.vstack([a.triangles, b.triangles + a.n_vertices]))
    system = Morph(both, device=host_device, solver="direct").system
    assert system.n_components == 2
    A, D = system.pinned_matrix(), sp.diags(system.free.astype(np.float64))
    expected = (D @ system.L @ D + sp.diags((~system.free).astype(np.float64))).tocsr()
    expected.eliminate_zeros()
    expected.sort_indices()
    assert A.has_sorted_indices and np.count_nonzero(A.data == 0.0) == 0
    for part in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(A, part), getattr(expected, part))
    gauge = system.gauge
    assert np.all(A[gauge].toarray() == np.eye(A.shape[0])[gauge])


def test_direct_solver_takes_no_iterative_options():
    pair = gallery.example("spiral", 300)
    with pytest.raises(ValueError, match="takes no solver options"):
        Morph(pair, device="cpu", solver="direct", solver_options={"tol": 1e-3})


@pytest.mark.parametrize("name", sorted(gallery.EXAMPLES))
def test_default_iterative_solves_are_within_1e_6_of_the_diameter(device, name):
    """The promise of the defaults: every frame of every gallery pair, in a sequence and one at
    a time, within 1e-6 of the diameter of the direct solution on the same device (measured
    margins in BENCHMARKS.md)."""
    pair = gallery.example(name, 1500)
    times = np.linspace(-0.1, 1.1, 7)
    reference = Morph(pair, device=device, solver="direct").frames(times)
    limit = 1e-6 * diameter(pair)
    for solver in ("amg", "cg"):
        morph = Morph(pair, device=device, solver=solver)
        assert np.abs(morph.frames(times) - reference).max() <= limit, solver
        for k in (1, 4):
            assert np.abs(morph.vertices(times[k]) - reference[k]).max() <= limit, solver


def test_make_solver_auto_follows_the_device():
    pair = gallery.example("spiral", 300)
    morph = Morph(pair, device="cpu")
    assert morph.solver.name == "direct"
    system = NormalSystem(pair.triangles, _gradients(morph), np.ones(pair.n_triangles), pair.n_vertices)
    assert make_solver("auto", system, "cpu").name == "direct"
    if wp.is_cuda_available():
        assert make_solver("auto", system, "cuda:0").name == "amg"


def _gradients(morph):
    from gpumorph.morph import Polar

    return Polar(morph.pair, "cpu").G.numpy()


def _with_boundary_sliver(pair, height):
    """The pair with one more triangle on a boundary edge, its apex `height` (relative to the
    edge) outside it, in the source and the target alike."""
    P, Q, F = pair.source, pair.target, pair.triangles
    directed = {(int(a), int(b)) for t in F for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    a, b = next((a, b) for a, b in sorted(directed) if (b, a) not in directed)

    def apex(X):
        e = X[b] - X[a]
        return (X[a] + X[b]) / 2 + height * np.array([e[1], -e[0]])  # right of a -> b: outside

    return gpumorph.MeshPair(np.vstack([P, apex(P)]), np.vstack([Q, apex(Q)]),
                             np.vstack([F, [b, a, len(P)]]))


@pytest.mark.parametrize("solver", ["direct", "amg"])
def test_a_sliver_the_solve_cannot_bear_is_named_not_silently_wrong(solver):
    pair = _with_boundary_sliver(gallery.example("spiral", 600), 1e-9)
    with pytest.warns(gpumorph.SolverWarning, match=rf"triangle {pair.n_triangles - 1} is a sliver"):
        morph = Morph(pair, device="cpu", solver=solver)
    assert morph.endpoint_error > 1e-4


@pytest.mark.parametrize("solver", ["direct", "amg"])
def test_a_thin_but_bearable_sliver_morphs_accurately_without_a_word(solver):
    pair = _with_boundary_sliver(gallery.example("spiral", 600), 1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", gpumorph.SolverWarning)
        morph = Morph(pair, device="cpu", solver=solver)
        morph.frames(np.linspace(0, 1, 5))
    assert morph.endpoint_error <= 1e-6


def test_gallery_endpoints_are_the_source_and_target():
    for name in sorted(gallery.EXAMPLES):
        assert Morph(gallery.example(name, 800), device="cpu").endpoint_error < 1e-9, name


def test_large_matrices_keep_a_larger_coarsest_level(host_device, monkeypatch):
    from gpumorph.solve import multigrid

    assert multigrid.default_max_coarse(multigrid.LARGE_ROWS - 1, cuda=True) == multigrid.MAX_COARSE
    assert multigrid.default_max_coarse(multigrid.LARGE_ROWS, cuda=True) == multigrid.MAX_COARSE_LARGE
    assert multigrid.default_max_coarse(multigrid.LARGE_ROWS, cuda=False) == multigrid.MAX_COARSE
    pair = gallery.vortex(20000, layout="polar")  # levels of about 9,500, 3,000, 900 and 220 rows
    small = Morph(pair, device=host_device, solver="amg").solver.preconditioner.sizes
    monkeypatch.setattr(multigrid, "LARGE_ROWS", 1)
    monkeypatch.setattr(multigrid, "MAX_COARSE_LARGE", 1000)
    large = Morph(pair, device=host_device, solver="amg").solver.preconditioner.sizes
    if wp.get_device(host_device).is_cuda:
        assert small[-1] <= multigrid.MAX_COARSE < large[-1] <= 1000 and len(large) < len(small)
    else:  # the CPU device keeps the small coarsest level
        assert large == small and small[-1] <= multigrid.MAX_COARSE


@pytest.mark.parametrize("block", [32, 64, 128])
def test_the_dense_coarse_product_is_the_same_for_any_block(device, block, monkeypatch):
    """The coarsest level's dense product, one block of DENSE_BLOCK threads per row and frame:
    z = C^-1 r whatever the block, for one frame and for several (a one-level hierarchy, whose
    preconditioner is the product alone, in float64)."""
    from gpumorph.solve import AMGPreconditioner, multigrid

    monkeypatch.setattr(multigrid, "DENSE_BLOCK", block)
    from gpumorph.devices import host_device

    # built where the machine has kernels (a GPU host's Warp may have no CPU compiler)
    A = Morph(gallery.vortex(600), device=host_device(), solver="direct").system.pinned_matrix()
    for batch in (1, 3):
        M = AMGPreconditioner(A, device, max_coarse=A.shape[0], batch=batch)
        assert M.levels == 1 and M.precision == "float64"
        r = np.random.default_rng(batch).standard_normal((A.shape[0], batch, 2))
        z = wp.zeros(A.shape[0] * batch, dtype=wp.vec2d, device=device)
        M.apply(wp.array(r.reshape(-1, 2), dtype=wp.vec2d, device=device), z)
        want = np.einsum("ij,jfc->ifc", multigrid.coarse_inverse(A.toarray()), r)
        np.testing.assert_allclose(z.numpy().reshape(want.shape), want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
