"""Numerically hard but valid input morphs and renders correctly, or is refused in one line:
far offsets, tiny and huge scales (to the ends of the supported range and beyond), slivers,
several components, a single triangle."""
import re

import numpy as np
import pytest

from gpumorph import MeshPair, Morph, gallery
from gpumorph.cli import main
from gpumorph.mesh import MAX_COORDINATE, MIN_EXTENT, MeshError
from gpumorph.morph import check
from gpumorph.shapes import compatible_pair

TIMES = np.linspace(0.0, 1.0, 5)


def diameter(pair):
    X = np.vstack([pair.source, pair.target])
    return float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))


def transformed(pair, scale=1.0, offset=0.0):
    return MeshPair(pair.source * scale + offset, pair.target * scale + offset, pair.triangles)


@pytest.mark.parametrize("scale, offset", [(1.0, 1e6), (1.0, -3e8), (1e-20, 0.0), (1e20, 0.0), (1e-98, 0.0),
                                           (1e98, 0.0), (1e-6, 1e3)])
def test_far_offsets_and_extreme_scales_morph_as_the_plain_pair(device, scale, offset):
    pair = gallery.example("spiral", 600)
    plain = Morph(pair, device=device).frames(TIMES)
    moved = Morph(transformed(pair, scale, offset), device=device).frames(TIMES)
    # the same morph, moved: errors relative to the pair's own size
    err = np.abs((moved - offset) / scale - plain).max() / diameter(pair)
    assert err < 1e-6, err


def largest(pair):
    return float(np.abs(np.vstack([pair.source, pair.target])).max())


def smallest_extent(pair):
    return min(float(np.ptp(X, axis=0).max()) for X in (pair.source, pair.target))


@pytest.mark.parametrize("end", ["large", "small"])
def test_a_pair_at_either_end_of_the_supported_range_morphs_correctly(device, end):
    """Coordinates up to 0.9 MAX_COORDINATE, or a mesh 1.1 MIN_EXTENT across: the morph, its
    angles and check's statements are those of the plain pair."""
    plain = gallery.example("spiral", 600)
    scale = 0.9 * MAX_COORDINATE / largest(plain) if end == "large" else 1.1 * MIN_EXTENT / smallest_extent(plain)
    pair = transformed(plain, scale)
    size = diameter(pair)
    morph = Morph(pair, device=device)
    expected = Morph(plain, device=device)
    # V(0) = P and V(1) = Q as closely as for the plain pair: 1e-12 of the diameter with the
    # direct solve (the CPU's), the iterative solve's accuracy (about 1e-9 on CUDA) otherwise
    ends = max(1e-9, 2 * expected.endpoint_error)
    np.testing.assert_allclose(morph.vertices(0.0), pair.source, rtol=0, atol=ends * size)
    np.testing.assert_allclose(morph.vertices(1.0), pair.target, rtol=0, atol=ends * size)
    assert morph.endpoint_error <= 1.01 * expected.endpoint_error + 1e-12
    np.testing.assert_allclose(morph.frames(TIMES) / scale, expected.frames(TIMES), rtol=0, atol=1e-6 * diameter(plain))
    np.testing.assert_allclose(morph.angles, expected.angles, rtol=0, atol=1e-9)
    np.testing.assert_allclose(morph.source_areas / scale**2, expected.source_areas, rtol=1e-9)
    report = check(pair, device=device)  # the pair alone, no morph: what `check --sample-frames 0` says
    assert report["inverted"] == [] and report["coherent"]
    np.testing.assert_allclose(report["angle_range"], expected.report["angle_range"], rtol=1e-9)


@pytest.mark.parametrize("scale, message", [
    (1e155, r"the source reaches the coordinate -?[0-9.]+e\+156 at vertex \d+"),
    (1e-160, r"the source is only [0-9.]+e-159 across \(the larger side of its bounding box\)"),
])
@pytest.mark.parametrize("command", [["check", "--sample-frames", "0"], ["check"], ["report", "--samples", "2"],
                                     ["interpolate", "--times", "0,1", "-o", "{out}.npz"],
                                     ["render", "-o", "{out}.png", "--count", "2", "--size", "32x24"]])
def test_a_pair_beyond_the_range_is_refused_in_one_line_by_every_command(tmp_path, capsys, command, scale, message):
    path = tmp_path / "pair.npz"
    pair = gallery.example("spiral", 300)
    np.savez(path, source=pair.source * scale, target=pair.target * scale, triangles=pair.triangles)
    args = [a.replace("{out}", str(tmp_path / "out")) for a in command]
    code = main([args[0], str(path), *args[1:], "--device", "cpu"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"gpumorph: error: {path}: ") and re.search(message, err), err
    assert err.rstrip().endswith("gpumorph works with coordinates between -1e+100 and 1e+100, "
                                 "on shapes at least 1e-100 across: rescale the mesh"), err
    assert not list(tmp_path.glob("out*"))


@pytest.mark.parametrize("scale, message", [
    (1e200, "the outline reaches the coordinate 1e+200 at point 1"),
    (1e150, "the outline reaches the coordinate 1e+150 at point 1"),
    (1e-200, "the outline is only 1e-200 across (the larger side of its bounding box)"),
])
def test_an_outline_beyond_the_range_is_refused_in_one_line(tmp_path, capsys, scale, message):
    square, circle = tmp_path / "square.csv", tmp_path / "circle.csv"
    square.write_text("".join(f"{x * scale!r},{y * scale!r}\n" for x, y in ((0, 0), (1, 0), (1, 1), (0, 1))))
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    circle.write_text("".join(f"{x!r},{y!r}\n" for x, y in zip(np.cos(t), np.sin(t))))
    code = main(["pair", str(square), str(circle), "-o", str(tmp_path / "p.npz"), "--triangles", "50"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err == (f"gpumorph: error: {square}: {message}; gpumorph works with coordinates between -1e+100 and "
                   f"1e+100, on shapes at least 1e-100 across: rescale the outline\n")
    with pytest.raises(MeshError, match="rescale the outline"):  # arrays as well as files
        compatible_pair(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]) * scale, circle, triangles=50)


def square_and_disc(scale):
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    return np.array([[0, 0], [1, 0], [1, 1], [0, 1]]) * scale, np.stack([np.cos(t), np.sin(t)], 1) * scale


@pytest.mark.parametrize("exponent", [-330, -60, 40, 330])
def test_outlines_make_the_same_pair_at_every_scale_in_the_range(exponent):
    """Each outline is built at unit size: scaled by a power of two, the pair is the unit pair
    scaled exactly (2**-330 is 4.5e-100 across, 2**330 reaches 2.2e+99)."""
    plain = compatible_pair(*square_and_disc(1.0), triangles=60)
    scale = 2.0**exponent
    pair = compatible_pair(*square_and_disc(scale), triangles=60)
    np.testing.assert_array_equal(pair.triangles, plain.triangles)
    np.testing.assert_array_equal(pair.source, plain.source * scale)
    np.testing.assert_array_equal(pair.target, plain.target * scale)


@pytest.mark.parametrize("scale", [9e99, 1.2e-100])
def test_outlines_near_the_ends_of_the_range_make_a_valid_pair(scale):
    square, disc = square_and_disc(scale)
    pair = compatible_pair(square, disc * 0.5, triangles=60)
    assert len(pair.inverted) == 0 and check(pair, device="cpu")["coherent"]
    assert largest(pair) <= MAX_COORDINATE and smallest_extent(pair) >= MIN_EXTENT


@pytest.mark.parametrize("scale, drawable", [(1e-20, True), (1e20, True), (1e-40, False), (1e40, False)])
def test_rendering_draws_what_float32_holds_and_refuses_beyond_in_one_line(tmp_path, capsys, scale, drawable):
    path = tmp_path / "pair.npz"
    transformed(gallery.example("spiral", 600), scale, 1e6 * scale).save(path)
    out = tmp_path / "f.png"
    code = main(["render", str(path), "-o", str(out), "--count", "2", "--size", "48x32", "--device", "cpu"])
    err = capsys.readouterr().err
    if drawable:
        import imageio.v3 as iio

        assert code == 0, err
        image = iio.imread(tmp_path / "f_0001.png")
        assert (image.min(axis=2) < 250).mean() > 0.005  # the mesh is drawn, not a blank frame
    else:
        assert code == 2 and err.count("\n") == 1 and "float32 rendering draws views" in err
        assert not list(tmp_path.glob("f_*.png"))


def test_slivers_of_aspect_1e4_morph_accurately():
    """A strip of triangles 1e4 times longer than high, bent into an arc."""
    n = 40
    s = np.linspace(0.0, 1.0, n)
    h = 1e-4
    P = np.concatenate([np.stack([s, np.zeros(n)], 1), np.stack([s, np.full(n, h)], 1)])
    F = np.concatenate([[[i, i + 1, n + i + 1], [i, n + i + 1, n + i]] for i in range(n - 1)])
    angle = 0.5 * np.pi * s
    radius = 1.0 / (0.5 * np.pi)
    bend = lambda r: np.stack([r * np.sin(angle), radius - r * np.cos(angle)], 1)  # noqa: E731
    Q = np.concatenate([bend(np.full(n, radius)), bend(np.full(n, radius - h))])
    pair = MeshPair(P, Q, F)
    direct = Morph(pair, device="cpu", solver="direct")
    assert direct.endpoint_error < 1e-6
    amg = Morph(pair, device="cpu", solver="amg")
    assert np.abs(amg.frames(TIMES) - direct.frames(TIMES)).max() <= 1e-6 * diameter(pair)
    assert all(np.all(direct.signed_areas(V) > 0) for V in direct.frames(TIMES))


def test_several_components_and_a_single_triangle(device):
    tri = MeshPair([[0, 0], [1, 0], [0, 1]], [[2, 2], [2, 3], [1, 2]], [[0, 1, 2]])
    morph = Morph(tri, device=device)
    np.testing.assert_allclose(morph.vertices(0.0), tri.source, atol=1e-12)
    np.testing.assert_allclose(morph.vertices(1.0), tri.target, atol=1e-12)
    assert morph.report["coherent"]
    a, b = gallery.example("spiral", 300), gallery.example("rigid", 300)
    offset = b.source.max(axis=0) - a.source.min(axis=0) + 1.0
    both = MeshPair(np.vstack([a.source + offset, b.source]), np.vstack([a.target + offset, b.target]),
                    np.vstack([a.triangles, b.triangles + a.n_vertices]))
    morph = Morph(both, device=device)
    assert len(morph.report["components"]) == 2
    V = morph.frames(TIMES)
    alone = Morph(a, device=device).frames(TIMES)
    # direct solves agree to rounding; iterative ones to their promise, 1e-6 of the diameter
    limit = 1e-9 if morph.solver.name == "direct" else 1e-6
    np.testing.assert_allclose(V[:, : a.n_vertices] - offset, alone, rtol=0, atol=limit * diameter(a))
