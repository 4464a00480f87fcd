"""Numerically hard but valid input morphs and renders correctly, or is refused in one line:
far offsets, tiny and huge scales, slivers, several components, a single triangle."""
import numpy as np
import pytest

from gpumorph import MeshPair, Morph, gallery
from gpumorph.cli import main

TIMES = np.linspace(0.0, 1.0, 5)


def diameter(pair):
    X = np.vstack([pair.source, pair.target])
    return float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))


def transformed(pair, scale=1.0, offset=0.0):
    return MeshPair(pair.source * scale + offset, pair.target * scale + offset, pair.triangles)


@pytest.mark.parametrize("scale, offset", [(1.0, 1e6), (1.0, -3e8), (1e-20, 0.0), (1e20, 0.0), (1e-150, 0.0),
                                           (1e150, 0.0), (1e-6, 1e3)])
def test_far_offsets_and_extreme_scales_morph_as_the_plain_pair(device, scale, offset):
    pair = gallery.example("spiral", 600)
    plain = Morph(pair, device=device).frames(TIMES)
    moved = Morph(transformed(pair, scale, offset), device=device).frames(TIMES)
    # the same morph, moved: errors relative to the pair's own size
    err = np.abs((moved - offset) / scale - plain).max() / diameter(pair)
    assert err < 1e-6, err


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
