"""Textured and two-image morphs: frames against an independent resampling in numpy, premultiplied
alpha, the dissolve, mipmaps and anisotropy, the tint, OBJ texture coordinates and the CLI."""
import imageio.v3 as iio
import numpy as np
import pytest

from gpumorph import Morph, gallery
from gpumorph.cli import main
from gpumorph.devices import host_device
from gpumorph.errors import MeshError, UsageError
from gpumorph.export import render_animation
from gpumorph.mesh import MeshPair, read_obj_uv
from gpumorph.render import Renderer, Texturing, fit_uv, pixel_uv, premultiply, uv_for

# the CLI tests' device: Warp's CPU device, or cuda:0 where the CPU cannot compile kernels
HOST = host_device()

VIEW = (-1.2, 1.2, -0.9, 0.9)
SIZE = (120, 90)  # 50 pixels per unit: the 64x48 images (32 texels per unit) are magnified 1.5625 times


@pytest.fixture
def ctx(egl_ctx):
    return egl_ctx


def jittered_grid(nx=6, ny=5, extent=(1.0, 0.75), seed=3):
    """A grid over [-ex, ex] x [-ey, ey], interior vertices moved, each cell split on a random
    diagonal: triangles of many shapes, counter-clockwise."""
    rng = np.random.default_rng(seed)
    xs, ys = np.linspace(-extent[0], extent[0], nx + 1), np.linspace(-extent[1], extent[1], ny + 1)
    X, Y = np.meshgrid(xs, ys)
    V = np.stack([X.ravel(), Y.ravel()], axis=1)
    inner = (np.abs(V[:, 0]) < extent[0]) & (np.abs(V[:, 1]) < extent[1])
    V[inner] += rng.uniform(-0.3, 0.3, (inner.sum(), 2)) * [xs[1] - xs[0], ys[1] - ys[0]]
    F = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            b, c, d = a + 1, a + nx + 1, a + nx + 2
            F += [(a, b, d), (a, d, c)] if rng.random() < 0.5 else [(a, b, c), (b, d, c)]
    return V, np.array(F, dtype=np.int64)


def warped(V):
    """A smooth non-linear deformation of the mesh (the 'target')."""
    x, y = V[:, 0], V[:, 1]
    return np.stack([0.9 * x + 0.15 * np.sin(2.0 * y), 0.8 * y + 0.1 * x * x - 0.05], axis=1)


def bumpy_uv(V):
    """Per-vertex UVs that are no linear function of position, so each triangle's own
    interpolation shows, kept inside the image and magnified everywhere."""
    uv = fit_uv(V)
    return np.clip(uv + 0.03 * np.stack([np.sin(5 * V[:, 1]), np.cos(4 * V[:, 0])], axis=1), 0.02, 0.98)


def noise_image(seed, shape=(48, 64), channels=3):
    return np.random.default_rng(seed).integers(0, 256, (*shape, channels), dtype=np.uint8)


# --- the independent reference ----------------------------------------------------------------


def pixel_centres(view, size):
    x0, x1, y0, y1 = view
    width, height = size
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    x = x0 + (cols + 0.5) / width * (x1 - x0)
    y = y1 - (rows + 0.5) / height * (y1 - y0)  # row 0 is the top of the image
    return np.stack([x.ravel(), y.ravel()], axis=1)


def reference(V, F, uv, image, view=VIEW, size=SIZE, margin=1e-3):
    """(expected (h, w, c) float, mask (h, w) of the pixels whose centre lies inside a triangle
    by more than ``margin`` of barycentric coordinate): each pixel centre's triangle and
    barycentric coordinates, the UV interpolated, the image sampled bilinearly (clamped to its
    edge texels, v up: row = (1 - v) * height - 1/2)."""
    points = pixel_centres(view, size)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    d = points[:, None, :] - a[None]
    l1 = (d[..., 0] * (c[:, 1] - a[:, 1]) - d[..., 1] * (c[:, 0] - a[:, 0])) / det
    l2 = ((b[:, 0] - a[:, 0]) * d[..., 1] - (b[:, 1] - a[:, 1]) * d[..., 0]) / det
    l0 = 1.0 - l1 - l2
    lowest = np.minimum(np.minimum(l0, l1), l2)
    tri = np.argmax(lowest, axis=1)
    inside = lowest[np.arange(len(points)), tri] > margin
    k = np.arange(len(points))
    w0, w1, w2 = l0[k, tri], l1[k, tri], l2[k, tri]
    p = w0[:, None] * uv[F[tri, 0]] + w1[:, None] * uv[F[tri, 1]] + w2[:, None] * uv[F[tri, 2]]
    height, width = image.shape[:2]
    fx, fy = p[:, 0] * width - 0.5, (1.0 - p[:, 1]) * height - 0.5
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    ax, ay = (fx - x0)[:, None], (fy - y0)[:, None]
    img = image.astype(np.float64)

    def texel(row, col):
        return img[np.clip(row, 0, height - 1), np.clip(col, 0, width - 1)]

    top = (1 - ax) * texel(y0, x0) + ax * texel(y0, x0 + 1)
    bottom = (1 - ax) * texel(y0 + 1, x0) + ax * texel(y0 + 1, x0 + 1)
    value = (1 - ay) * top + ay * bottom
    w, h = size
    return value.reshape(h, w, -1), inside.reshape(h, w)


def errors(image, expected, mask):
    diff = np.abs(image[..., : expected.shape[2]].astype(np.float64) - expected)[mask]
    return diff.mean(), diff.max()


def render(ctx, V, F, texturing, t, **options):
    options = {"size": SIZE, "samples": 0, "view": VIEW, "highlight_degenerate": False, **options}
    with Renderer(ctx, F, np.zeros(len(F)), texture=texturing, **options) as renderer:
        return renderer.render(V, t)


# Tolerances of a frame against the reference (8-bit levels). Both sample the same 8-bit texels
# bilinearly at the same points; what differs is GL's arithmetic: the rasterizer's fixed-point
# attribute interpolation and llvmpipe's 8-bit fixed-point filter weights (1/256 of a texel),
# plus rounding to 8 bits. On a noise image (neighbouring texels differ by up to 255 levels) an
# error of 1/256 texel in position is 1 level, so a few levels at worst; a wrong UV, a flipped
# image or a half-texel shift is tens of levels on average.
MEAN_LEVELS, MAX_LEVELS = 0.6, 4.0


def test_t0_shows_the_source_image_under_the_source_mesh(ctx):
    V, F = jittered_grid()
    image, uv = noise_image(1), bumpy_uv(V)
    frame = render(ctx, V, F, Texturing(image, uv, anisotropy=1), 0.0)
    expected, mask = reference(V, F, uv, image)
    assert mask.mean() > 0.5
    mean, worst = errors(frame, expected, mask)
    assert mean < MEAN_LEVELS and worst <= MAX_LEVELS, (mean, worst)
    # the test can fail: the same frame against the image upside down is far off
    flipped, _ = reference(V, F, uv, image[::-1])
    assert errors(frame, flipped, mask)[0] > 30
    # outside the mesh: the background (white)
    assert (frame[~reference(V, F, uv, image, margin=-0.05)[1]] == 255).all()


def test_t1_shows_the_target_image_under_the_target_mesh_and_the_source_image_is_carried(ctx):
    V, F = jittered_grid()
    W = warped(V)
    source, target = noise_image(1), noise_image(2)
    uv, target_uv = bumpy_uv(V), fit_uv(W)
    two = Texturing(source, uv, target_image=target, target_uv=target_uv, anisotropy=1)
    expected, mask = reference(W, F, target_uv, target)
    mean, worst = errors(render(ctx, W, F, two, 1.0), expected, mask)
    assert mean < MEAN_LEVELS and worst <= MAX_LEVELS, (mean, worst)
    # one image: at t = 1 the source picture rides on the target mesh
    carried, mask = reference(W, F, uv, source)
    mean, worst = errors(render(ctx, W, F, Texturing(source, uv, anisotropy=1), 1.0), carried, mask)
    assert mean < MEAN_LEVELS and worst <= MAX_LEVELS, (mean, worst)


def test_default_anisotropic_filtering_stays_close_on_a_smooth_image(ctx):
    # llvmpipe's anisotropic filter is elliptically weighted and softens even unstretched
    # footprints: against plain bilinear, a smooth image stays within a few levels.
    V, F = jittered_grid()
    yy, xx = np.mgrid[:48, :64]
    smooth = np.stack([xx * 4, yy * 5, 128 + 100 * np.sin(xx / 5.0) * np.cos(yy / 4.0)], axis=-1)
    smooth = np.clip(smooth, 0, 255).astype(np.uint8)
    uv = bumpy_uv(V)
    expected, mask = reference(V, F, uv, smooth)
    mean, worst = errors(render(ctx, V, F, Texturing(smooth, uv), 0.0), expected, mask)
    assert mean < 1.5 and worst <= 8, (mean, worst)


def test_a_frame_of_a_real_morph_through_render_animation(ctx, tmp_path, host_device):
    pair = gallery.rigid(120, angle=0.9)
    morph = Morph(pair, device=host_device)
    image, target = noise_image(4), noise_image(5)
    texturing = Texturing(image, fit_uv(pair.source), target_image=target, target_uv=fit_uv(pair.target),
                          anisotropy=1)
    # 240x180: the pair covers about 120x90 pixels, the 64x48 images are magnified (bilinear)
    size = (240, 180)
    summary = render_animation(morph, tmp_path / "f_#.png", count=3, size=size, samples=0, ctx=ctx,
                               highlight_degenerate=False, texture=texturing, progress=False)
    assert summary["frames"] == 3
    view = summary["view"]
    for k, V, uv, picture in ((0, pair.source, texturing.uv, image), (2, pair.target, texturing.target_uv, target)):
        frame = iio.imread(tmp_path / f"f_{k}.png")
        expected, mask = reference(V, pair.triangles, uv, picture, view=view, size=size)
        mean, worst = errors(frame, expected, mask)
        assert mask.mean() > 0.2 and mean < MEAN_LEVELS and worst <= MAX_LEVELS, (k, mean, worst)


def test_row_zero_of_the_image_is_the_top_of_the_frame(ctx):
    V, F = jittered_grid()
    image = np.zeros((48, 64, 3), np.uint8)
    image[:24] = (255, 0, 0)  # top half red
    image[24:] = (0, 0, 255)
    frame = render(ctx, V, F, Texturing(image, fit_uv(V)), 0.0)
    assert tuple(frame[20, 60]) == (255, 0, 0) and tuple(frame[70, 60]) == (0, 0, 255)


# --- alpha --------------------------------------------------------------------------------------


def test_a_half_transparent_texel_blends_premultiplied_over_the_background(ctx):
    V, F = jittered_grid()
    colour, alpha = np.array([200.0, 40.0, 100.0]), 128
    image = np.zeros((48, 64, 4), np.uint8)
    image[..., :3], image[..., 3] = colour, alpha
    background = np.array([0.2, 0.4, 1.0])
    frame = render(ctx, V, F, Texturing(image, fit_uv(V)), 0.0, background=tuple(background))
    a = alpha / 255.0
    expected = colour * a + 255.0 * background * (1 - a)
    np.testing.assert_allclose(frame[45, 60].astype(float), expected, atol=1.5)
    # over a transparent background the PNG keeps the colour and the alpha (straight)
    rgba = render(ctx, V, F, Texturing(image, fit_uv(V)), 0.0, background=None)
    assert abs(int(rgba[45, 60, 3]) - alpha) <= 1
    np.testing.assert_allclose(rgba[45, 60, :3].astype(float), colour, atol=2.5)
    assert premultiply(image)[0, 0, :3].tolist() == [100, 20, 50]


def test_transparent_texels_do_not_bleed_their_colour(ctx):
    # Left half: fully transparent texels whose colour is red; right half opaque blue. Filtered
    # straight, the red would show in the blend across the border; premultiplied, it cannot.
    image = np.zeros((48, 64, 4), np.uint8)
    image[:, :32] = (255, 0, 0, 0)
    image[:, 32:] = (0, 0, 255, 255)
    V, F = jittered_grid()
    frame = render(ctx, V, F, Texturing(image, fit_uv(V), anisotropy=1), 0.0,
                   size=(480, 360))  # 6 times magnified: a wide blend
    row = frame[180, 200:280].astype(int)
    assert (row[:, 2] == 255).all()  # white (behind) to blue
    assert np.abs(row[:, 0] - row[:, 1]).max() <= 1  # red and green fall together: no red fringe
    assert row[0, 0] > 240 and row[-1, 0] < 15  # the blend is in this stretch


# --- the dissolve -------------------------------------------------------------------------------


@pytest.mark.parametrize("ease, t, w", [("linear", 0.5, 0.5), ("smoothstep", 0.25, 0.15625),
                                        (lambda s: s * s, 0.6, 0.36)])
def test_the_dissolve_mixes_as_its_ease_says(ctx, ease, t, w):
    V, F = jittered_grid()
    a, b = np.array([250.0, 10.0, 60.0]), np.array([20.0, 200.0, 240.0])
    source = np.broadcast_to(a.astype(np.uint8), (48, 64, 3))
    target = np.broadcast_to(b.astype(np.uint8), (48, 64, 3))
    texturing = Texturing(source, fit_uv(V), target_image=target, target_uv=fit_uv(V), dissolve=ease)
    assert texturing.weight(t) == pytest.approx(w)
    for time, weight in ((0.0, 0.0), (1.0, 1.0), (t, w)):
        frame = render(ctx, V, F, texturing, time)
        np.testing.assert_allclose(frame[45, 60].astype(float), (1 - weight) * a + weight * b, atol=1.0)


# --- filtering ----------------------------------------------------------------------------------


def square(extent_x=1.0, extent_y=1.0):
    V = np.array([[-extent_x, -extent_y], [extent_x, -extent_y], [extent_x, extent_y], [-extent_x, extent_y]])
    return V, np.array([[0, 1, 2], [0, 2, 3]])


def test_minified_images_are_mipmapped(ctx):
    # 128x128 noise drawn on 16x16 pixels: each pixel centre sits on a texel centre of mip level
    # 3, the mean of an 8x8 block (the box filter of glGenerateMipmap, rounded to 8 bits at
    # each of the 3 levels: within 2 levels). Without mipmaps a pixel would be a bilinear blend
    # of 4 texels of the noise, tens of levels off the block means.
    noise = noise_image(8, (128, 128))
    V, F = square()
    frame = render(ctx, V, F, Texturing(noise, fit_uv(V), anisotropy=1), 0.0, size=(16, 16), view=(-1, 1, -1, 1))
    blocks = noise.reshape(16, 8, 16, 8, 3).astype(float).mean(axis=(1, 3))
    assert np.abs(frame - blocks).max() <= 2.5


def test_anisotropic_filtering_keeps_detail_across_a_squashed_footprint(ctx):
    stripes = np.zeros((64, 64, 3), np.uint8)
    stripes[:, (np.arange(64) // 2) % 2 == 0] = 255  # stripes of 2 texels, period 4
    V, F = square(1.0, 1.0 / 8.0)  # full width (1:1 across), 8 times squashed up and down
    view = (-1.0, 1.0, -0.25, 0.25)
    contrast = {}
    for anisotropy in (1, 16):
        frame = render(ctx, V, F, Texturing(stripes, fit_uv(V), anisotropy=anisotropy), 0.0,
                       size=(64, 16), view=view)
        contrast[anisotropy] = frame[8, 8:56, 0].astype(float).std()
    assert contrast[1] < 20 < 50 < contrast[16], contrast  # a square wave 0/255 has 127.5


# --- tint ---------------------------------------------------------------------------------------


def test_a_full_tint_is_the_rotation_angle_colour_and_half_is_between(ctx):
    V, F = jittered_grid()
    angles = np.linspace(-2.0, 3.0, len(F))
    image = noise_image(7)
    options = {"size": SIZE, "samples": 0, "view": VIEW, "highlight_degenerate": False}
    with Renderer(ctx, F, angles, **options) as plain:
        fill = plain.render(V, 0.7).astype(int)
    frames = {}
    for tint in (0.0, 0.5, 1.0):
        with Renderer(ctx, F, angles, texture=Texturing(image, fit_uv(V), tint=tint), **options) as r:
            frames[tint] = r.render(V, 0.7).astype(int)
    mask = reference(V, F, fit_uv(V), image)[1]
    assert np.abs(frames[1.0] - fill)[mask].max() <= 1
    assert np.abs(2 * frames[0.5] - frames[0.0] - frames[1.0])[mask].max() <= 3


def test_wireframe_is_drawn_over_the_texture(ctx):
    V, F = jittered_grid()
    image = np.full((48, 64, 3), 255, np.uint8)
    plain = render(ctx, V, F, Texturing(image, fit_uv(V)), 0.0)
    wire = render(ctx, V, F, Texturing(image, fit_uv(V)), 0.0, wireframe=True)
    assert (plain == 255).all() and (wire < 200).any(axis=-1).mean() > 0.03


def test_flipped_triangles_are_highlighted_over_the_texture(ctx):
    V, F = square()
    flipped = V.copy()
    flipped[3] = [1.1, -0.5]  # triangle 0 (0, 1, 2) stays counter-clockwise; triangle 1 (0, 2, 3) flips
    image = np.full((48, 64, 3), 255, np.uint8)
    frame = render(ctx, flipped, F, Texturing(image, fit_uv(V)), 0.0, highlight_degenerate=True,
                   view=(-1.2, 1.2, -1.2, 1.2), size=(96, 96))
    black = (frame.max(axis=-1) == 0)
    assert black.sum() > 50  # the flipped triangle, in the highlight colour (black) on the white picture


# --- UVs ----------------------------------------------------------------------------------------


def test_uv_fits_and_checks():
    P = np.array([[2.0, 1.0], [6.0, 1.0], [6.0, 3.0], [2.0, 3.0]])
    np.testing.assert_allclose(fit_uv(P), [[0, 0], [1, 0], [1, 1], [0, 1]])
    # pixels, y up: the centre of the image's top-left pixel is its first texel's centre
    np.testing.assert_allclose(pixel_uv([[0.5, 47.5]], (64, 48)), [[0.5 / 64, 1 - 0.5 / 48]])
    np.testing.assert_allclose(uv_for(P, np.zeros((10, 20, 3)), "pixels"), P / [20, 10])
    with pytest.raises(UsageError, match="no area"):
        fit_uv([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(UsageError, match=r"\(4, 2\)"):
        Texturing(np.zeros((4, 4)), fit_uv(P), target_image=np.zeros((4, 4)), target_uv=np.zeros((3, 2)))
    with pytest.raises(UsageError, match="tint"):
        Texturing(np.zeros((4, 4)), fit_uv(P), tint=2)
    with pytest.raises(UsageError, match="ease"):
        Texturing(np.zeros((4, 4)), fit_uv(P), dissolve="bouncy")


def test_renderer_checks_the_uv_count(ctx):
    V, F = jittered_grid()
    with pytest.raises(UsageError, match="UVs for 3 vertices"):
        Renderer(ctx, F, np.zeros(len(F)), texture=Texturing(np.zeros((4, 4)), np.zeros((3, 2))))
    with Renderer(ctx, F, np.zeros(len(F)), texture=Texturing(np.zeros((4, 4)), fit_uv(V)), size=(32, 32)) as r:
        with pytest.raises(UsageError, match="texture has UVs for"):
            r.render(np.concatenate([V, [[0.0, 0.0]]]), 0.0)


def test_an_image_over_the_texture_size_limit_is_a_usage_error(ctx):
    V, F = square()
    limit = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    wide = np.zeros((1, limit + 1, 3), np.uint8)
    with pytest.raises(UsageError, match=rf"the texture is {limit + 1}x1 pixels; .* up to {limit} pixels a side"):
        Renderer(ctx, F, np.zeros(2), texture=Texturing(wide, fit_uv(V)), size=(16, 16))


def test_image_files_are_read_in_rgb_and_upright(tmp_path):
    """load_image reads what viewers show: a CMYK JPEG in RGB (its K channel was taken for
    alpha, and the texture drew nothing), a photo turned by its EXIF orientation, a palette's
    transparent entry as alpha; 16-bit grey scaled to 8 bits; several frames refused."""
    from PIL import Image

    from gpumorph.render import load_image

    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:20, :30] = (220, 40, 30)  # a red top-left quarter on a light blue field
    rgb[20:, :] = rgb[:20, 30:] = (150, 200, 240)
    Image.fromarray(rgb).convert("CMYK").save(tmp_path / "cmyk.jpg", quality=95)
    got = load_image(tmp_path / "cmyk.jpg")
    assert got.shape == (40, 60, 4) and (got[..., 3] == 255).all()
    assert np.abs(got[..., :3].astype(int) - rgb).mean() < 8

    photo = Image.fromarray(rgb)
    exif = photo.getexif()
    exif[0x0112] = 6  # "rotate 90 degrees clockwise to show"
    photo.save(tmp_path / "photo.jpg", exif=exif, quality=95)
    upright = load_image(tmp_path / "photo.jpg")
    assert upright.shape == (60, 40, 4)
    assert np.abs(upright[:20, -15:, :3].astype(int) - (220, 40, 30)).mean() < 20  # red now top right

    palette = Image.fromarray(rgb).convert("P")
    palette.info["transparency"] = palette.getpixel((0, 0))
    palette.save(tmp_path / "palette.png", transparency=palette.getpixel((0, 0)))
    alpha = load_image(tmp_path / "palette.png")[..., 3]
    assert alpha[0, 0] == 0 and alpha[-1, -1] == 255
    Image.fromarray(rgb).save(tmp_path / "keyed.png", transparency=(220, 40, 30))  # an RGB colour key (tRNS)
    alpha = load_image(tmp_path / "keyed.png")[..., 3]
    assert alpha[0, 0] == 0 and alpha[-1, -1] == 255

    Image.fromarray(np.full((4, 5), 65535, np.uint16)).save(tmp_path / "grey16.png")
    assert (load_image(tmp_path / "grey16.png")[..., :3] == 255).all()
    big_endian = Image.frombytes("I;16B", (5, 4), np.full((4, 5), 32896, ">u2").tobytes())  # TIFF's byte order
    big_endian.save(tmp_path / "grey16b.tif")
    assert (load_image(tmp_path / "grey16b.tif")[..., :3] == 128).all()

    Image.fromarray(np.full((4, 5), 200.0, np.float32)).save(tmp_path / "float255.tif")  # mode F, 0-255 data
    with pytest.raises(UsageError, match=r"float255.tif: its floating-point values reach 200, and a float"):
        load_image(tmp_path / "float255.tif")
    Image.fromarray(np.full((4, 5), 0.5, np.float32)).save(tmp_path / "float1.tif")
    assert (load_image(tmp_path / "float1.tif")[..., :3] == 128).all()
    frames = [Image.fromarray(rgb), Image.fromarray(rgb[::-1])]
    frames[0].save(tmp_path / "two.gif", save_all=True, append_images=frames[1:])
    with pytest.raises(UsageError, match="two.gif: holds 2 frames; give a single image"):
        load_image(tmp_path / "two.gif")
    (tmp_path / "cut.png").write_bytes((tmp_path / "palette.png").read_bytes()[:60])
    with pytest.raises(UsageError, match="cut.png: cannot read it as an image"):
        load_image(tmp_path / "cut.png")


# --- OBJ texture coordinates --------------------------------------------------------------------


def obj_text(V, F, uv=None, corner="{v}/{t}"):
    lines = [f"v {float(x)!r} {float(y)!r} 0" for x, y in V]
    if uv is not None:
        lines += [f"vt {float(u)!r} {float(v)!r}" for u, v in uv]
    for face in F + 1:
        lines.append("f " + " ".join(corner.format(v=k, t=k) if uv is not None else str(k) for k in face))
    return "\n".join(lines) + "\n"


def test_obj_vt_are_read_per_vertex():
    V, F = jittered_grid(3, 2)
    uv = np.random.default_rng(0).random((len(V), 2))
    np.testing.assert_array_equal(read_obj_uv("a.obj", obj_text(V, F, uv).encode()), uv)
    np.testing.assert_array_equal(read_obj_uv("a.obj", obj_text(V, F, uv, "{v}/{t}/{t}").encode()), uv)
    assert read_obj_uv("a.obj", obj_text(V, F).encode()) is None
    assert read_obj_uv("a.obj", obj_text(V, F, uv, "{v}//{t}").encode()) is None  # normals only
    # vt listed twice with the same values (another index) still make one per vertex
    text = obj_text(V, F, np.concatenate([uv, uv]))
    np.testing.assert_array_equal(read_obj_uv("a.obj", text.encode()), uv)
    # negative (relative) indices
    rel = "".join(f"v {x} {y} 0\nvt {u} {w}\n" for (x, y), (u, w) in zip(V[:3], uv[:3])) + "f -3/-3 -2/-2 -1/-1\n"
    np.testing.assert_allclose(read_obj_uv("r.obj", rel.encode()), uv[:3])


def test_obj_vt_errors_name_the_line():
    V, F = jittered_grid(2, 1)
    uv = np.zeros((len(V), 2))
    seam = obj_text(V, F, uv) + "vt 0.5 0.5\n" + f"f {F[0, 0] + 1}/{len(V) + 1} {F[0, 1] + 1}/1 {F[0, 2] + 1}/1\n"
    with pytest.raises(MeshError, match=r"s\.obj line \d+: vertex \d+ has more than one texture coordinate"):
        read_obj_uv("s.obj", seam.encode())
    partial = obj_text(V, F, uv) + f"f {F[0, 0] + 1} {F[0, 1] + 1} {F[0, 2] + 1}\n"
    with pytest.raises(MeshError, match="without a texture coordinate"):
        read_obj_uv("p.obj", partial.encode())
    with pytest.raises(MeshError, match=r"refers to texture coordinate 99, but the file has \d+"):
        read_obj_uv("i.obj", (obj_text(V, F, uv) + "f 1/99 2/1 3/1\n").encode())


@pytest.fixture
def obj_pair_with_vt(tmp_path):
    """A pair of OBJ files whose vt put the whole mesh on the left half of the image."""
    V, F = jittered_grid(4, 3)
    uv = fit_uv(V) * [0.5, 1.0]
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    src.write_text(obj_text(V, F, uv))
    dst.write_text(obj_text(warped(V), F, uv))
    image = np.zeros((48, 64, 3), np.uint8)
    image[:, :32] = (255, 0, 0)
    image[:, 32:] = (0, 0, 255)
    iio.imwrite(tmp_path / "halves.png", image)
    MeshPair.load(src, dst)  # a valid pair
    return src, dst, tmp_path / "halves.png"


def render_args(out, *extra):
    return ["render", *map(str, extra), "-o", str(out), "--count", "2", "--size", "96x72", "--samples", "0",
            "--device", HOST, "--gl-backend", "egl", "--no-highlight-degenerate"]


def test_cli_uses_obj_vt(obj_pair_with_vt, tmp_path, capsys):
    src, dst, halves = obj_pair_with_vt
    assert main(render_args(tmp_path / "vt" / "f_#.png", src, dst, "--texture", halves)) == 0
    frame = iio.imread(tmp_path / "vt" / "f_0.png").astype(int)
    covered = (frame != 255).any(axis=-1)
    assert covered.mean() > 0.3
    assert (frame[covered][:, 2] < 30).mean() > 0.97  # red, from the left half only
    assert main(render_args(tmp_path / "fit" / "f_#.png", src, dst, "--texture", halves, "--uv", "fit")) == 0
    fitted = iio.imread(tmp_path / "fit" / "f_0.png").astype(int)
    assert (fitted[covered][:, 2] > 200).mean() > 0.3  # fitted to the whole image: blue too
    capsys.readouterr()
    # --uv obj: both files' vt, for both images
    assert main(render_args(tmp_path / "x" / "f_#.png", src, dst, "--texture", halves, "--uv", "obj",
                            "--target-texture", halves)) == 0
    # --uv obj where the pair has no OBJ files: one line, exit 2
    assert main(render_args(tmp_path / "y" / "f_#.png", "--example", "rigid", "--example-size", "50",
                            "--texture", halves, "--uv", "obj")) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--uv obj reads the vt of OBJ files" in err


def test_cli_pixels_uv_on_a_pair_made_from_png(tmp_path, capsys):
    from gpumorph.shapes import compatible_pair, save_pair

    image = noise_image(9, (48, 64), 4)
    image[..., 3] = 0
    image[8:40, 10:50, 3] = 255  # the silhouette: an opaque rectangle
    target = image.copy()
    target[..., 3] = 0
    target[4:44, 20:44, 3] = 255
    iio.imwrite(tmp_path / "a.png", image)
    iio.imwrite(tmp_path / "b.png", target)
    pair = compatible_pair(tmp_path / "a.png", tmp_path / "b.png", triangles=60)
    save_pair(pair, tmp_path / "pair.npz")
    # the view is the image's rectangle in its pixel coordinates, one output pixel per texel
    args = ["render", str(tmp_path / "pair.npz"), "-o", str(tmp_path / "f_#.png"), "--count", "2", "--size", "64x48",
            "--samples", "0", "--view", "0,64,0,48", "--device", HOST, "--no-highlight-degenerate",
            "--texture", str(tmp_path / "a.png"), "--uv", "pixels", "--anisotropy", "1"]
    assert main(args) == 0
    frame = iio.imread(tmp_path / "f_0.png").astype(int)
    inside = np.zeros((48, 64), bool)
    inside[10:38, 12:48] = True  # 2 pixels inside the silhouette: its traced outline cuts corners
    assert np.abs(frame[inside] - image[inside][:, :3]).max() <= 1


# --- the command line ---------------------------------------------------------------------------


@pytest.fixture
def picture(tmp_path):
    path = tmp_path / "picture.png"
    iio.imwrite(path, noise_image(11))
    return path


def test_cli_writes_textured_png_frames(tmp_path, picture, capsys):
    out = tmp_path / "frames" / "f_#.png"
    args = render_args(out, "--example", "rigid", "--example-size", "100", "--texture", picture, "--tint", "0.3",
                       "--wireframe")
    assert main(args) == 0
    frames = [iio.imread(tmp_path / "frames" / f"f_{k}.png") for k in (0, 1)]
    assert all(f.shape == (72, 96, 3) for f in frames)
    colours = {tuple(c) for c in frames[0].reshape(-1, 3)}
    assert len(colours) > 500  # a picture, not a few flat colours
    assert "rendered 2 frames" in capsys.readouterr().out


def test_cli_writes_a_textured_mp4(tmp_path, picture):
    out = tmp_path / "morph.mp4"
    args = render_args(out, "--example", "rigid", "--example-size", "100", "--texture", picture, "--target-texture",
                       picture, "--dissolve", "ease-in")
    assert main(args) == 0
    frames = np.stack(list(iio.imiter(out, plugin="FFMPEG")))
    assert frames.shape == (2, 72, 96, 3)
    assert frames[0].astype(float).std() > 30  # the noise picture, not a flat fill


@pytest.mark.parametrize("extra, message", [
    (["--texture", "{missing}"], "texture {missing}: no such file"),
    (["--texture", "{text}"], "texture {text}: cannot read it as an image"),
    (["--texture", "{folder}"], "is a folder, not an image"),
    (["--texture", "{picture}", "--target-texture", "{missing}"], "texture {missing}: no such file"),
    (["--target-texture", "{picture}"], "--target-texture applies to a textured morph: give --texture"),
    (["--texture", "{picture}", "--dissolve", "smoothstep"], "--dissolve sets how the source image dissolves"),
    (["--tint", "0.5"], "--tint applies to a textured morph"),
    (["--texture", "{picture}", "--workers", "2"], "the render farm (--workers, --scheduler) does not take it"),
])
def test_cli_texture_errors_are_one_line_exit_2(tmp_path, picture, capsys, extra, message):
    text = tmp_path / "notes.png"
    text.write_text("not an image\n")
    names = {"missing": tmp_path / "nope.png", "text": text, "folder": tmp_path, "picture": picture}
    extra = [part.format(**names) for part in extra]
    out = tmp_path / "out" / "f_#.png"
    assert main(render_args(out, "--example", "rigid", "--example-size", "50", *extra)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert message.format(**names) in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_cli_auto_uv_warns_about_a_seam_and_fits(tmp_path, obj_pair_with_vt, capsys):
    src, dst, halves = obj_pair_with_vt
    text = src.read_text()
    n_vt = text.count("\nvt ")
    seamed = tmp_path / "seam.obj"
    first = next(line for line in text.splitlines() if line.startswith("f "))
    corners = first.split()[1:]
    replaced = f"f {corners[0].split('/')[0]}/{n_vt + 1} {corners[1]} {corners[2]}"
    seamed.write_text(text.replace(first, replaced) + "vt 0.9 0.9\n")
    assert main(render_args(tmp_path / "w" / "f_#.png", seamed, dst, "--texture", halves)) == 0
    err = capsys.readouterr().err
    assert "more than one texture coordinate" in err and "--uv auto fits the source mesh to --texture" in err
    assert main(render_args(tmp_path / "v" / "f_#.png", seamed, dst, "--texture", halves, "--uv", "obj")) == 2
