"""Renderer tests on Mesa llvmpipe, through EGL and through OSMesa (and on CUDA where present)."""
import importlib.resources
import math
import re

import moderngl
import numpy as np
import pytest

from gpumorph import render, shaders
from gpumorph.cli.values import parse_color, parse_size, parse_view
from gpumorph.errors import RenderError, UsageError
from gpumorph.render import (
    PROGRAMS,
    Renderer,
    check_view,
    colormap_colors,
    colormap_range,
    create_context,
    fit_view,
    get_colormap,
)

@pytest.fixture(params=["egl", "osmesa"])
def ctx(request, gl_context):
    """One context per backend for the whole run; each test must leave it error-free."""
    context = gl_context(request.param)
    yield context
    with context:
        assert context.error == "GL_NO_ERROR"


def grid(k, extent=1.0):
    """A k x k grid of squares over [-extent, extent]^2, two CCW triangles each."""
    xs = np.linspace(-extent, extent, k + 1)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel()], axis=1)
    F = []
    for j in range(k):
        for i in range(k):
            a = j * (k + 1) + i
            b, c, d = a + 1, a + k + 1, a + k + 2
            F += [(a, b, d), (a, d, c)]
    return V, np.array(F, dtype=np.int64)


def signed_areas(V, F):
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def world_to_pixel(points, view, size):
    """(x, y) world -> (row, col) of the returned image (row 0 at the top)."""
    x0, x1, y0, y1 = view
    width, height = size
    col = (points[:, 0] - x0) / (x1 - x0) * width
    row = (y1 - points[:, 1]) / (y1 - y0) * height
    return np.floor(row).astype(int), np.floor(col).astype(int)


def rotate(V, angle):
    c, s = math.cos(angle), math.sin(angle)
    return V @ np.array([[c, s], [-s, c]])


# --- shaders -----------------------------------------------------------------------------------


def test_every_shader_compiles_from_the_installed_package(ctx):
    package = importlib.resources.files("gpumorph.shaders")
    shipped = {entry.name for entry in package.iterdir() if entry.name.endswith(".glsl")}
    used = {name for stages in PROGRAMS.values() for name in stages.values()}
    parts = {part for name in shipped for part in re.findall(r'^#include "(.+)"', package.joinpath(name).read_text(), re.M)}
    assert used | parts == shipped, "every shipped .glsl file is a program's stage or a part they include"
    assert not parts & used and parts  # colormap_lookup.glsl, shared by the colouring stages
    for name in used:
        assert "#include" not in shaders.load_shader(name)
    assert shaders.load_shader("fill_fragment.glsl").count("vec3 lookup(") == shaders.load_shader(
        "texture_fragment.glsl").count(
        "vec3 lookup(") == 1
    with ctx:
        for name in PROGRAMS:
            program = render.compile_program(ctx, name)
            program.release()


def test_a_compile_error_names_the_file(ctx, monkeypatch):
    original = shaders.load_shader

    def broken(name):
        source = original(name)
        return source.replace("void main() {", "void main() { this is not glsl;") if name == "fill_fragment.glsl" else source

    monkeypatch.setattr(shaders, "load_shader", broken)
    with pytest.raises(RenderError, match=r"shaders/fill_fragment\.glsl"):
        Renderer(ctx, *grid(2)[1:], np.zeros(8), size=(32, 32))


# --- pixels ------------------------------------------------------------------------------------


@pytest.mark.parametrize("samples", [0, 4])
def test_covered_pixels_match_the_mesh_area(ctx, samples):
    V, F = grid(12, extent=0.7)
    V = rotate(V, 0.3) + [0.1, -0.05]
    size, view = (320, 240), (-1.6, 1.6, -1.2, 1.2)
    pixel_area = (3.2 / 320) * (2.4 / 240)
    expected = signed_areas(V, F).sum() / pixel_area
    with Renderer(ctx, F, np.linspace(-5, 5, len(F)), size=size, samples=samples, view=view, background=None) as r:
        image = r.render(V, 0.6)
    assert image.shape == (240, 320, 4) and image.dtype == np.uint8
    covered = image[..., 3].astype(np.float64).sum() / 255.0  # MSAA: alpha is the coverage
    assert covered == pytest.approx(expected, rel=0.01)
    if samples == 0:
        assert set(np.unique(image[..., 3])) <= {0, 255}


def test_covered_pixels_on_an_opaque_background(ctx):
    V, F = grid(10, extent=0.65)
    size, view = (200, 200), (-1.0, 1.0, -1.0, 1.0)
    with Renderer(ctx, F, np.full(len(F), 1.0), size=size, samples=0, view=view) as r:
        image = r.render(rotate(V, 0.5), 1.0)
    assert image.shape == (200, 200, 3)
    covered = np.any(image != 255, axis=-1).sum()
    assert covered == pytest.approx(1.3 * 1.3 / (2.0 / 200) ** 2, rel=0.01)


@pytest.mark.parametrize("colormap", ["cyclic", "sequential", "sequential-frame", "solid"])
def test_centroid_colours_match_the_colormap_of_t_times_a(ctx, colormap):
    from gpumorph.render import solid_colormap

    if colormap == "solid":  # render --fill: one colour whatever the angle
        colormap = solid_colormap((0.8, 0.2, 0.6))
        np.testing.assert_allclose(colormap_colors(colormap, [-40.0, 0.0, 3.0], 0.7), [[0.8, 0.2, 0.6]] * 3,
                                   atol=1e-6)
    rng = np.random.default_rng(7)
    V, F = grid(8)
    angles = rng.uniform(-3 * math.pi, 4 * math.pi, len(F))
    size, view, t = (256, 256), (-1.0, 1.0, -1.0, 1.0), 0.7
    with Renderer(ctx, F, angles, size=size, samples=0, view=view, colormap=colormap) as r:
        image = r.render(V, t)
    centroids = V[F].mean(axis=1)
    rows, cols = world_to_pixel(centroids, view, size)
    expected = np.round(colormap_colors(colormap, angles, t) * 255.0)
    np.testing.assert_allclose(image[rows, cols].astype(float), expected, atol=2.0)


def test_cyclic_map_has_period_two_pi_and_sequential_maps_their_range():
    angles = np.array([0.3, 0.3 + 2 * math.pi, 0.3 - 6 * math.pi])
    colors = colormap_colors("cyclic", angles, 1.0)
    np.testing.assert_allclose(colors[1], colors[0], atol=1e-5)
    np.testing.assert_allclose(colors[2], colors[0], atol=1e-5)
    angles = np.array([-2.0, 1.0, 4.0])
    assert colormap_range("sequential", angles, 0.25) == (-2.0, 4.0)
    assert colormap_range("sequential-frame", angles, 0.5) == (-1.0, 2.0)
    table = get_colormap("sequential").table
    np.testing.assert_allclose(colormap_colors("sequential-frame", angles, 0.5)[[0, 2]], table[[0, -1]], atol=1e-6)
    with pytest.raises(UsageError, match="colormap 'jet'"):
        get_colormap("jet")


def test_cyclic_map_is_perceptually_even():
    # Equal steps of angle are equal steps in Oklab.
    table = get_colormap("cyclic").table.astype(np.float64)
    linear = np.where(table <= 0.04045, table / 12.92, ((table + 0.055) / 1.055) ** 2.4)
    M1 = np.array([[0.4122214708, 0.5363325363, 0.0514459929],
                   [0.2119034982, 0.6806995451, 0.1073969566],
                   [0.0883024619, 0.2817188376, 0.6299787005]])  # fmt: skip
    M2 = np.array([[0.2104542553, 0.7936177850, -0.0040720468],
                   [1.9779984951, -2.4285922050, 0.4505937099],
                   [0.0259040371, 0.7827717662, -0.8086757660]])  # fmt: skip
    lab = np.cbrt(linear @ M1.T) @ M2.T
    steps = np.linalg.norm(np.diff(np.concatenate([lab, lab[:1]]), axis=0), axis=1)
    assert steps.std() / steps.mean() < 0.05
    np.testing.assert_allclose(lab[:, 0], lab[0, 0], atol=0.01)


def test_a_flipped_triangle_shows_the_highlight_colour(ctx):
    V, F = grid(8)
    folded = V.copy()
    centre = 4 * 9 + 4  # the middle vertex, pushed past its neighbours
    folded[centre] += [0.45, 0.4]
    flipped = np.flatnonzero(signed_areas(folded, F) <= 0)
    assert len(flipped) > 0
    size, view = (256, 256), (-1.0, 1.0, -1.0, 1.0)
    with Renderer(ctx, F, np.full(len(F), 1.0), size=size, samples=0, view=view) as r:
        image = r.render(folded, 1.0)
    with Renderer(ctx, F, np.full(len(F), 1.0), size=size, samples=0, view=view, highlight_degenerate=False) as r:
        plain = r.render(folded, 1.0)
    # The incentre of each flipped triangle, where it is widest.
    for index in flipped:
        a, b, c = folded[F[index]]
        la, lb, lc = np.linalg.norm(b - c), np.linalg.norm(c - a), np.linalg.norm(a - b)
        incentre = (la * a + lb * b + lc * c) / (la + lb + lc)
        row, col = world_to_pixel(incentre[None], view, size)
        assert tuple(image[row[0], col[0]]) == (0, 0, 0), f"triangle {index}"
        assert tuple(plain[row[0], col[0]]) != (0, 0, 0)
    corner = world_to_pixel(np.array([[-0.9, -0.9]]), view, size)
    assert tuple(image[corner[0][0], corner[1][0]]) != (0, 0, 0)


def back_faces(W, F, view, size):
    """render.may_have_back_faces (what the CUDA route runs) on the host device (see conftest)."""
    import warp as wp

    from gpumorph.devices import host_device

    d = host_device()
    return render.may_have_back_faces(wp.array(W, dtype=wp.vec2d, device=d),
                                      wp.array(F.astype(np.int32), dtype=wp.vec3i, device=d), view, size,
                                      wp.zeros(1, dtype=wp.int32, device=d))


def test_back_face_test_is_conservative():
    """True for flipped triangles and for slivers thinner than the rasterizer's rounding,
    false for a clean mesh."""
    V, F = grid(8)
    size, view = (256, 256), (-1.0, 1.0, -1.0, 1.0)

    def thin(height):  # triangle 60's last corner moved to `height` above its opposite edge
        a, b, c = F[60]
        W = V.copy()
        edge = V[b] - V[a]
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        W[c] = 0.5 * (V[a] + V[b]) + height * normal
        assert (signed_areas(W, F) > 0).all()
        return W

    flipped = V.copy()
    flipped[40] += [0.45, 0.4]
    for W, expected in ((V, False), (thin(1e-5), True), (flipped, True), (V * [1, -1], True)):
        assert back_faces(W, F, view, size) is expected
    # the margin is the rasterizer's rounding: a slightly thicker sliver is clear at 256 px
    # across the view, and not at a view 1000 times as wide
    assert not back_faces(thin(1e-2), F, view, size)
    assert back_faces(thin(1e-2), F, (-1e3, 1e3, -1e3, 1e3), size)


def test_skipping_the_highlight_pass_keeps_the_pixels(ctx):
    """A frame in which no triangle can be a back face, drawn without the highlight pass (what
    the CUDA route does), has the pixels of the two-pass drawing."""
    V, F = grid(8)
    size, view = (128, 128), (-1.0, 1.0, -1.0, 1.0)
    assert not back_faces(V, F, view, size)
    with Renderer(ctx, F, np.linspace(0.0, 3.0, len(F)), size=size, samples=4, view=view) as r:
        image = r.render(V, 0.5)
        assert r.back_face_pass  # host frames always get the pass
        without = r.render(V, 0.5, back_faces=False)
        assert not r.back_face_pass
        assert np.array_equal(without, image)


def test_row_zero_is_the_top_of_the_image(ctx):
    F = np.array([[0, 1, 2]])
    V = np.array([[-0.5, 0.2], [0.5, 0.2], [0.0, 0.9]])  # in the upper half of the view
    with Renderer(ctx, F, [0.0], size=(64, 64), samples=0, view=(-1, 1, -1, 1), background=None) as r:
        image = r.render(V, 0.0)
    rows = np.flatnonzero(image[..., 3].any(axis=1))
    assert rows.min() > 0 and rows.max() < 32


def test_wireframe_and_transparent_background(ctx):
    V, F = grid(6, extent=0.9)
    size, view = (128, 128), (-1.0, 1.0, -1.0, 1.0)
    with Renderer(ctx, F, np.zeros(len(F)), size=size, view=view, background=None) as r:
        fill = r.render(V, 0.0)
    with Renderer(ctx, F, np.zeros(len(F)), size=size, view=view, background=None, wireframe=True) as r:
        wire = r.render(V, 0.0)
    assert fill[0, 0, 3] == 0 and fill[64, 70, 3] == 255
    darker = wire[..., :3].astype(int).sum(-1) < fill[..., :3].astype(int).sum(-1) - 60
    assert darker.mean() > 0.05  # the edges show
    np.testing.assert_array_equal(wire[..., 3] > 0, fill[..., 3] > 0)


def test_far_off_meshes_keep_their_precision(ctx):
    V, F = grid(6, extent=0.5)
    size, view = (96, 96), (-1.0, 1.0, -1.0, 1.0)
    offset = np.array([3.0e6, -7.0e6])
    with Renderer(ctx, F, np.linspace(0, 6, len(F)), size=size, view=view) as r:
        near = r.render(V, 0.5)
    far_view = (view[0] + offset[0], view[1] + offset[0], view[2] + offset[1], view[3] + offset[1])
    with Renderer(ctx, F, np.linspace(0, 6, len(F)), size=size, view=far_view) as r:
        far = r.render(V + offset, 0.5)
    assert np.mean(np.any(near != far, axis=-1)) < 0.002


def test_a_fitted_view_follows_each_frame_when_none_is_given(ctx):
    V, F = grid(4)
    with Renderer(ctx, F, np.zeros(len(F)), size=(100, 50), samples=0, background=None) as r:
        small = r.render(V, 0.0)
        large = r.render(V * 10 + 100, 0.0)
    np.testing.assert_array_equal(small, large)


def test_samples_are_clamped_and_gl_stays_error_free(ctx):
    V, F = grid(4)
    with Renderer(ctx, F, np.ones(len(F)), size=(64, 64), samples=64, wireframe=True) as r:
        assert r.samples == ctx.max_samples
        for t in np.linspace(0, 1, 4):
            r.render(rotate(V, t), t)
        with ctx:
            assert ctx.error == "GL_NO_ERROR"
    with Renderer(ctx, F, np.ones(len(F)), size=(64, 64), samples=1) as r:
        assert r.samples == 0


def test_samples_round_down_to_a_power_of_two(ctx):
    """Multisampled targets take power-of-two counts: 3 samples draw with 2, not a GL failure."""
    most = render.msaa_samples(ctx, 1 << 20)
    assert most >= 2 and most & (most - 1) == 0 and most <= ctx.max_samples
    assert [render.msaa_samples(ctx, k) for k in (0, 1, 2, 3)] == [0, 0, 2, 2]
    assert render.msaa_samples(ctx, most + 1) == most
    V, F = grid(4)
    with Renderer(ctx, F, np.ones(len(F)), size=(64, 64), samples=3, view=(-1, 1, -1, 1)) as r:
        assert r.samples == 2
        image = r.render(V, 0.5)
    with Renderer(ctx, F, np.ones(len(F)), size=(64, 64), samples=2, view=(-1, 1, -1, 1)) as r:
        np.testing.assert_array_equal(r.render(V, 0.5), image)
    with pytest.raises(UsageError, match="samples -1 must be >= 0"):
        Renderer(ctx, F, np.ones(len(F)), size=(64, 64), samples=-1)


def test_cli_render_with_three_samples_draws_with_two(tmp_path, capsys, host_device):
    from gpumorph.cli import main

    code = main(["render", "--example", "spiral", "-o", str(tmp_path / "f_####.png"), "--count", "2",
                 "--samples", "3", "--size", "64x64", "--device", host_device])
    assert code == 0, capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f_0000.png", "f_0001.png"]


def test_an_image_the_driver_cannot_allocate_is_a_usage_error(ctx):
    """Within every GL limit and yet too much memory (llvmpipe: 16384 x 16384 with 4 samples):
    UsageError naming size and samples, and the context stays error-free."""
    limit, samples = render.max_image_size(ctx), render.msaa_samples(ctx, 64)
    try:
        renderer = Renderer(ctx, *grid(1)[1:], np.zeros(2), size=(limit, limit), samples=samples)
    except UsageError as error:
        assert f"size {limit}x{limit} with {samples} samples" in str(error)
        assert "can allocate" in str(error) and "fewer samples or a smaller size" in str(error)
    else:
        renderer.release()
        pytest.skip(f"this device allocates {limit}x{limit} with {samples} samples")


def test_size_beyond_the_context_limit_is_a_clear_error(ctx):
    limit = render.max_image_size(ctx)
    assert limit == min(render.image_size_limits(ctx).values())
    with pytest.raises(UsageError, match=f"exceeds the largest image .* \\({limit} px per side: .*GL_MAX_"):
        Renderer(ctx, *grid(1)[1:], np.zeros(2), size=(limit + 1, 16))


def test_a_yuv_target_beyond_the_limit_falls_back_to_rgb(ctx):
    # The YUV target has 1.5 times the frame's rows: a frame of the largest height has no YUV pass.
    limit = render.max_image_size(ctx)
    height = limit - limit % 2
    with Renderer(ctx, *grid(1)[1:], np.zeros(2), size=(16, height), samples=0) as r:
        with pytest.warns(RuntimeWarning, match=f"no GPU YUV conversion .*16x{3 * height // 2} target exceeds"):
            assert not r.supports_yuv420


def test_bad_arrays_are_named(ctx):
    V, F = grid(2)
    with pytest.raises(UsageError, match="angles must have shape \\(8,\\)"):
        Renderer(ctx, F, np.zeros(7), size=(16, 16))
    with pytest.raises(UsageError, match="triangles must be an \\(m, 3\\) integer array"):
        Renderer(ctx, F.astype(float), np.zeros(8), size=(16, 16))
    with Renderer(ctx, F, np.zeros(8), size=(16, 16)) as r:
        with pytest.raises(UsageError, match="V has 4 vertices but the triangles use vertex 8"):
            r.render(V[:4], 0.0)


def test_two_contexts_take_turns(gl_context):
    egl, osmesa = gl_context("egl"), gl_context("osmesa")
    V, F = grid(5)
    renderers = [Renderer(c, F, np.linspace(0, 3, len(F)), size=(64, 48)) for c in (egl, osmesa)]
    images = [[r.render(rotate(V, k * 0.2), 0.5) for r in renderers] for k in range(3)]
    for first, second in images:
        assert np.mean(np.any(first != second, axis=-1)) < 0.01
    for r in renderers:
        r.release()
    for c in (egl, osmesa):
        with c:
            assert c.error == "GL_NO_ERROR"


# --- Warp arrays -------------------------------------------------------------------------------


def test_render_device_takes_warp_arrays(ctx, device):
    import warp as wp

    V, F = grid(6)
    V = rotate(V, 0.4)
    with ctx:
        ctx_renderer = ctx.info["GL_RENDERER"]
    if device.startswith("cuda") and "llvmpipe" in ctx_renderer:
        pytest.skip("CUDA-GL interop needs the GL context on the GPU")
    folded = V.copy()
    folded[24] += [0.4, 0.35]  # flips triangles: on CUDA the highlight pass runs for this frame only
    with Renderer(ctx, F, np.linspace(-2, 2, len(F)), size=(96, 64), view=fit_view((-1.5, 1.5, -1.5, 1.5), (96, 64))) as r:
        for W, back_faces in ((V, False), (folded, True), (V, False)):
            host = r.render(W, 0.3)
            W_wp = wp.array(W, dtype=wp.vec2d, device=device)
            on_device = r.render_device(W_wp, 0.3)
            if device.startswith("cuda"):
                assert r.back_face_pass is back_faces
            again = r.render_device(W_wp, 0.3)
            assert not r.interop_failed
            np.testing.assert_array_equal(on_device, host)
            np.testing.assert_array_equal(again, host)


def test_submitted_frames_come_back_in_order_and_match_render(ctx):
    V, F = grid(6)
    angles = np.linspace(-3, 3, len(F))
    frames = [rotate(V, a) for a in (0.0, 0.3, 0.6)]
    view = fit_view((-1.5, 1.5, -1.5, 1.5), (96, 64))
    with Renderer(ctx, F, angles, size=(96, 64), view=view) as r:
        one_by_one = [r.render(X, t) for X, t in zip(frames, (0.0, 0.5, 1.0))]
        yuv = r.render(frames[1], 0.5, yuv420=True)
        r.submit(frames[0], 0.0)
        r.submit(frames[1], 0.5, yuv420=True)
        assert r.pending == 2
        with pytest.raises(UsageError, match="in flight"):
            r.submit(frames[2], 1.0)
        with pytest.raises(UsageError, match="collect"):
            r.render(frames[2], 1.0)
        first = r.collect()
        r.submit(frames[2], 1.0)
        second, third = r.collect(), r.collect()
        assert r.pending == 0
        with pytest.raises(UsageError, match="submit"):
            r.collect()
    assert len({image.tobytes() for image in one_by_one}) == 3
    np.testing.assert_array_equal(first, one_by_one[0])
    np.testing.assert_array_equal(second, yuv)
    np.testing.assert_array_equal(third, one_by_one[2])


def test_profile_records_every_stage(ctx):
    V, F = grid(4)
    with Renderer(ctx, F, np.zeros(len(F)), size=(64, 64), view=(-1, 1, -1, 1)) as r:
        r.profile = True
        r.render(V, 0.0)
        assert list(r.last_stages) == ["upload", "draw", "resolve", "read"]
        r.render(V, 0.0, yuv420=True)
        assert list(r.last_stages) == ["upload", "draw", "resolve+yuv", "read"]
        assert all(v >= 0 for v in r.last_stages.values())


# --- contexts ----------------------------------------------------------------------------------


def test_create_context_rejects_unknown_backends():
    with pytest.raises(UsageError, match="GL backend 'glx' is not one of auto, egl, osmesa"):
        create_context("glx")
    with pytest.raises(UsageError, match="EGL backend only"):
        create_context("osmesa", device_index=0)


def test_a_gl_device_past_those_egl_lists_is_a_usage_error_not_a_missing_package():
    try:
        create_context("egl").release()
    except RenderError:
        pytest.skip("no EGL here")
    with pytest.raises(UsageError, match=r"GL device index 99 is not there: EGL lists \d+ device\(s\), 0 to \d+$"):
        create_context("egl", device_index=99)


def test_no_context_names_the_debian_packages(monkeypatch):
    def fail(*args):
        raise RenderError("nothing here")

    monkeypatch.setattr(render.context, "create_egl_context", fail)
    monkeypatch.setattr(render.context, "create_osmesa_context", fail)
    with pytest.raises(RenderError, match="libegl1 libgl1.*libosmesa6"):
        create_context("auto")


def test_osmesa_loader_reports_a_missing_library():
    with pytest.raises(RenderError, match="OSMesa library not found"):
        render.OSMesaLoader(library="libOSMesa-does-not-exist.so")


def test_contexts_are_gl_4_3_or_newer(ctx):
    assert ctx.version_code >= 430
    assert isinstance(ctx, moderngl.Context)


# --- views and parsing -------------------------------------------------------------------------


def test_explicit_view_with_the_wrong_aspect_is_a_usage_error(ctx):
    with pytest.raises(UsageError, match="aspect 2 .* image 100x100 has 1"):
        Renderer(ctx, *grid(1)[1:], np.zeros(2), size=(100, 100), view=(-2, 2, -1, 1))
    assert check_view((-2, 2, -1, 1), (200, 100)) == (-2.0, 2.0, -1.0, 1.0)
    assert check_view((-2, 2, -1, 1), (2001, 1000))  # within 1e-3


def test_fit_view_keeps_the_bounds_and_the_image_aspect():
    for bounds, size in [((0, 10, 0, 1), (100, 100)), ((-1, 1, -5, 5), (1920, 1080)), ((2, 2, 3, 3), (64, 32))]:
        x0, x1, y0, y1 = fit_view(bounds, size)
        assert (x1 - x0) / (y1 - y0) == pytest.approx(size[0] / size[1])
        assert x0 < bounds[0] and x1 > bounds[1] and y0 < bounds[2] and y1 > bounds[3]
    x0, x1, y0, y1 = fit_view((0, 10, 0, 10), (100, 100), margin=0.1)
    assert (x0, x1, y0, y1) == pytest.approx((-1, 11, -1, 11))


def test_parse_size():
    assert parse_size("3840x2160") == (3840, 2160)
    assert parse_size("1080p") == (1920, 1080)
    assert parse_size("4K") == (3840, 2160)
    assert parse_size("8k") == (7680, 4320)
    assert parse_size((64, 32)) == (64, 32)
    for bad in ["", "1080", "0x10", "12xx3", "big"]:
        with pytest.raises(UsageError, match="size"):
            parse_size(bad)


def test_parse_view():
    assert parse_view("-2,2,-1,1") == (-2.0, 2.0, -1.0, 1.0)
    assert parse_view("-2 2 -1 1") == (-2.0, 2.0, -1.0, 1.0)
    with pytest.raises(UsageError, match="four numbers"):
        parse_view("1,2,3")
    with pytest.raises(UsageError, match="x0 < x1 and y0 < y1"):
        parse_view("2,-2,-1,1")
    with pytest.raises(UsageError, match="finite"):
        parse_view("0,inf,0,1")


def test_parse_color():
    assert parse_color("white") == (1.0, 1.0, 1.0)
    assert parse_color("#ff8000") == pytest.approx((1.0, 128 / 255, 0.0))
    assert parse_color("ff8000") == pytest.approx((1.0, 128 / 255, 0.0))
    assert parse_color("#0f0") == (0.0, 1.0, 0.0)
    assert parse_color("0.5,0.25,1") == (0.5, 0.25, 1.0)
    assert parse_color("none") is None and parse_color(None) is None
    assert parse_color((0.1, 0.2, 0.3)) == (0.1, 0.2, 0.3)
    for bad in ["mauve-ish", "#12345", "2,0,0"]:
        with pytest.raises(UsageError, match="colour"):
            parse_color(bad)


def test_transparent_edges_have_straight_alpha(ctx):
    # MSAA edge pixels come out of the resolve premultiplied; PNG wants the colour undarkened.
    F = np.array([[0, 1, 2]])
    V = np.array([[-0.83, -0.71], [0.77, -0.52], [0.11, 0.87]])
    with Renderer(ctx, F, [1.0], size=(64, 64), samples=4, view=(-1, 1, -1, 1), background=None) as r:
        image = r.render(V, 1.0)
    colour = np.round(colormap_colors("cyclic", [1.0], 1.0)[0] * 255)
    alpha = image[..., 3]
    edge = (alpha > 64) & (alpha < 255)
    assert edge.sum() > 20
    np.testing.assert_allclose(image[edge][:, :3].astype(float), np.broadcast_to(colour, (edge.sum(), 3)), atol=6)


def test_shader_includes_that_loop_or_are_missing_are_named(tmp_path, monkeypatch):
    import importlib

    folder = tmp_path / "fake"
    folder.mkdir()
    (folder / "a.glsl").write_text('#version 430 core\n#include "b.glsl"\nvoid main() {}\n')
    (folder / "b.glsl").write_text('#include "a.glsl"\n')
    (folder / "c.glsl").write_text('#include "gone.glsl"\n')
    monkeypatch.setattr(importlib.resources, "files", lambda package: folder)
    shaders.load_shader.cache_clear()
    try:
        with pytest.raises(RenderError, match=r"a\.glsl includes itself \(through a\.glsl -> b\.glsl\)"):
            shaders.load_shader("a.glsl")
        with pytest.raises(RenderError, match=r"gone\.glsl \(included by c\.glsl\) is missing"):
            shaders.load_shader("c.glsl")
    finally:
        shaders.load_shader.cache_clear()


@pytest.mark.parametrize("background", [(1.0, 1.0, 1.0), None], ids=["rgb", "rgba"])
def test_the_gil_free_host_copy_reads_the_same_frames(ctx, monkeypatch, background):
    """readback.HOST_COPY "ctypes" (glMapBufferRange through ctypes) and "persistent" (buffers
    mapped for good, a fence a frame) give the frames that moderngl's read_into gives, RGB and
    RGBA, one frame and several in flight."""
    from gpumorph.render import readback

    V, F = grid(6)
    angles = np.linspace(0.0, 5.0, len(F))
    frames = {}
    for route in readback.HOST_COPIES:
        monkeypatch.setattr(readback, "HOST_COPY", route)
        with Renderer(ctx, F, angles, size=(96, 64), samples=4, view=(-1.5, 1.5, -1.0, 1.0),
                      background=background) as r:
            assert r._readback.host_copy == route
            images = [r.render(rotate(V, 0.1), 0.5)]
            for t in (0.2, 0.4):
                r.submit(rotate(V, t), t)
            images += [r.collect() for _ in range(2)]
        frames[route] = images
    for route in ("ctypes", "persistent"):
        for ours, theirs in zip(frames[route], frames["moderngl"]):
            assert ours.shape == theirs.shape and ours.any()
            np.testing.assert_array_equal(ours, theirs)


def test_an_unknown_host_copy_is_refused(ctx):
    from gpumorph.render.readback import FrameReadback

    with pytest.raises(ValueError, match="host_copy must be one of moderngl, ctypes"):
        FrameReadback(ctx, (8, 8), lambda obj: obj, host_copy="pbo")
