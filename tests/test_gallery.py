"""The gallery's pairs: valid, sized as asked, and shaped as their docstrings promise."""
import numpy as np
import pytest
from scipy.spatial.distance import pdist

from gpumorph import gallery
from gpumorph.mesh import MeshPair

NAMES = ["spiral", "ring", "curl", "vortex", "rigid"]
NOT_INVERTED = ["spiral", "ring", "vortex", "rigid"]


def doubled_areas(X, F):
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def rotation_angles(pair):
    """a0 per triangle: the angle of the rotation part of A_T = E_Q E_P^-1, in (-pi, pi]."""
    P, Q, F = pair.source, pair.target, pair.triangles
    EP = np.stack([P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]], axis=2)
    EQ = np.stack([Q[F[:, 1]] - Q[F[:, 0]], Q[F[:, 2]] - Q[F[:, 0]]], axis=2)
    A = EQ @ np.linalg.inv(EP)
    return np.arctan2(A[:, 1, 0] - A[:, 0, 1], A[:, 0, 0] + A[:, 1, 1])


def turning_number(polyline):
    """Total turning of a closed polyline (k, 2), in turns."""
    d = np.roll(polyline, -1, axis=0) - polyline
    e = np.roll(d, -1, axis=0)
    turn = np.arctan2(d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0], (d * e).sum(axis=1))
    return turn.sum() / (2.0 * np.pi)


def closed_length(polyline):
    return np.linalg.norm(np.roll(polyline, -1, axis=0) - polyline, axis=1).sum()


def check_clean(pair):
    """What MeshPair may not catch yet, checked here independently."""
    P, Q, F = pair.source, pair.target, pair.triangles
    n, m = len(P), len(F)
    assert P.shape == Q.shape == (n, 2) and P.dtype == Q.dtype == np.float64
    assert F.shape == (m, 3) and F.dtype == np.int64
    assert np.isfinite(P).all() and np.isfinite(Q).all()
    assert np.array_equal(np.unique(F), np.arange(n)), "unused or out-of-range vertices"
    assert (doubled_areas(P, F) > 0).all(), "source triangles must be counter-clockwise"
    assert len(np.unique(np.sort(F, axis=1), axis=0)) == m, "repeated triangles"
    # Directed edges: each at most once (consistent orientation), undirected at most twice.
    directed = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    assert len(np.unique(directed, axis=0)) == 3 * m
    _, uses = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert uses.max() <= 2


@pytest.mark.parametrize("size", [300, 2500])
@pytest.mark.parametrize("name", NAMES)
def test_builds_a_clean_pair(name, size):
    pair = gallery.EXAMPLES[name](triangles=size)
    assert isinstance(pair, MeshPair)
    assert pair.name == name
    check_clean(pair)


@pytest.mark.parametrize("name", NAMES)
def test_default_is_small(name):
    pair = gallery.example(name)
    assert 1000 <= pair.n_triangles <= 4000


@pytest.mark.parametrize("name", NAMES)
def test_triangle_count_follows_the_size(name):
    for size in (2000, 30000):
        count = gallery.EXAMPLES[name](triangles=size).n_triangles
        assert size / 2 <= count <= 2 * size, (size, count)


@pytest.mark.parametrize("name", NOT_INVERTED)
@pytest.mark.parametrize("size", [1, 300, 5000])
def test_target_not_inverted(name, size):
    pair = gallery.EXAMPLES[name](triangles=size)
    assert pair.inverted.size == 0
    assert (doubled_areas(pair.target, pair.triangles) > 0).all()


@pytest.mark.parametrize("turns", [-2.0, 0.25, 1.5, 4.0])
def test_ring_not_inverted_for_other_turns(turns):
    assert gallery.ring(triangles=500, turns=turns).inverted.size == 0


@pytest.mark.parametrize("twist", [-3 * np.pi, np.pi, 6 * np.pi])
def test_vortex_not_inverted_for_other_twists(twist):
    assert gallery.vortex(triangles=500, twist=twist).inverted.size == 0


@pytest.mark.parametrize("turns", [0.5, 3.0, 5.0])
def test_spiral_not_inverted_for_other_turns(turns):
    assert gallery.spiral(triangles=500, turns=turns).inverted.size == 0


def test_rigid_is_exactly_rigid():
    angle, offset = 2.3, (-4.0, 7.5)
    pair = gallery.rigid(triangles=400, angle=angle, offset=offset)
    P, Q = pair.source, pair.target
    np.testing.assert_allclose(pdist(Q), pdist(P), rtol=0, atol=1e-12)
    c, s = np.cos(angle), np.sin(angle)
    np.testing.assert_allclose(Q, P @ np.array([[c, s], [-s, c]]) + offset, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotation_angles(pair), np.angle(np.exp(1j * angle)), atol=1e-12)


def test_curl_turning_numbers_differ():
    pair = gallery.curl(triangles=1500)
    # Layout from the docstring: vertex (column i, row j) at i * rows + j.
    rows = len(np.unique(np.round(np.hypot(*pair.source.T), 9)))
    columns = pair.n_vertices // rows
    assert columns * rows == pair.n_vertices
    source_line = pair.source.reshape(columns, rows, 2).mean(axis=1)
    target_line = pair.target.reshape(columns, rows, 2).mean(axis=1)
    assert abs(turning_number(source_line)) == pytest.approx(1.0, abs=1e-9)
    assert abs(turning_number(target_line)) == pytest.approx(2.0, abs=1e-9)
    # Same band, same length: the curl is a change of shape, not of size.
    assert closed_length(target_line) == pytest.approx(closed_length(source_line), rel=0.02)
    # The curl stays clean: narrow against its curvature, no triangle inverted.
    assert pair.inverted.size == 0


@pytest.mark.parametrize("turns", [1.5, 3.0])
def test_spiral_angles_spread_over_its_turns(turns):
    pair = gallery.spiral(triangles=1500, turns=turns)
    along = np.argsort(pair.source[pair.triangles].mean(axis=1)[:, 0], kind="stable")
    angle = np.unwrap(rotation_angles(pair)[along])
    spread = angle.max() - angle.min()
    assert spread > 2 * np.pi
    assert spread == pytest.approx(2 * np.pi * turns, abs=0.3)
    # Lengths along the centerline (the mean across the rows) are kept: laid out by arc length.
    rows = len(np.unique(pair.source[:, 1]))
    line_p = pair.source.reshape(-1, rows, 2).mean(axis=1)
    line_q = pair.target.reshape(-1, rows, 2).mean(axis=1)
    length = lambda line: np.linalg.norm(np.diff(line, axis=0), axis=1).sum()  # noqa: E731
    assert length(line_q) == pytest.approx(length(line_p), rel=0.02)


def test_ring_rims():
    turns = 1.5
    pair = gallery.ring(triangles=800, turns=turns)
    P, Q = pair.source, pair.target
    radius = np.hypot(*P.T)
    np.testing.assert_allclose(np.hypot(*Q.T), radius, atol=1e-12)
    turned = np.angle((Q[:, 0] + 1j * Q[:, 1]) / (P[:, 0] + 1j * P[:, 1]))
    inner, outer = np.isclose(radius, radius.min()), np.isclose(radius, radius.max())
    np.testing.assert_allclose(turned[outer], 0.0, atol=1e-9)
    # 2π * 1.5 turns = π modulo 2π: the inner rim is upside down.
    np.testing.assert_allclose(np.abs(turned[inner]), np.pi, atol=1e-9)


@pytest.mark.parametrize("layout", ["polar", "grid"])
def test_vortex_keeps_boundary_and_centre(layout):
    pair = gallery.vortex(triangles=1500, layout=layout)
    P, Q = pair.source, pair.target
    np.testing.assert_allclose(np.abs(P).max(axis=0), 1.0, atol=1e-12)
    boundary = np.isclose(np.abs(P).max(axis=1), 1.0)
    np.testing.assert_allclose(Q[boundary], P[boundary], atol=1e-12)
    # The square's four corners are vertices: the source is the whole square.
    for corner in ([1, 1], [-1, 1], [-1, -1], [1, -1]):
        assert np.isclose(P, corner, atol=1e-12).all(axis=1).any()
    np.testing.assert_allclose(doubled_areas(P, pair.triangles).sum() / 2, 4.0, rtol=1e-12)
    # Each vertex turns about the centre by twist * (1 - smoothstep(r / r_v)), as documented.
    radius = np.hypot(*P.T)
    np.testing.assert_allclose(np.hypot(*Q.T), radius, atol=1e-12)
    x = np.clip(radius / (0.8 if layout == "polar" else 1.0), 0.0, 1.0)
    expected = 3 * np.pi * (1.0 - x * x * (3.0 - 2.0 * x))
    moved = radius > 0
    turned = (Q[moved, 0] + 1j * Q[moved, 1]) / (P[moved, 0] + 1j * P[moved, 1])
    np.testing.assert_allclose(turned, np.exp(1j * expected[moved]), atol=1e-12)
    assert moved.sum() > 100


def test_vortex_grid_layout_is_clean_when_fine():
    pair = gallery.vortex(triangles=140_000, layout="grid")
    assert pair.inverted.size == 0


def test_example_and_registry():
    assert set(gallery.EXAMPLES) == set(NAMES)
    for name in NAMES:
        assert gallery.example(name, triangles=400).name == name
    assert gallery.example("ring", 5000).n_triangles > gallery.example("ring").n_triangles


def test_unknown_example_names_the_valid_ones():
    with pytest.raises(KeyError, match="valid names: curl, rigid, ring, spiral, vortex"):
        gallery.example("spiarl")
    with pytest.raises(ValueError, match="unknown example 'spiarl'"):
        gallery.example("spiarl")


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "100"])
def test_bad_sizes_are_refused(bad):
    with pytest.raises(ValueError, match="triangles must be a positive integer"):
        gallery.spiral(triangles=bad)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="spiral turns must be positive"):
        gallery.spiral(turns=0)
    with pytest.raises(ValueError, match="vortex layout must be 'polar' or 'grid'"):
        gallery.vortex(layout="hex")
    with pytest.raises(ValueError, match="rigid offset must be two numbers"):
        gallery.rigid(offset=(1.0, 2.0, 3.0))


def test_numpy_integer_size_is_accepted():
    size = np.int64(600)
    assert gallery.curl(triangles=size).n_triangles == gallery.curl(triangles=600).n_triangles
