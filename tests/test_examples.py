"""Every example runs headless at a small size, and its outputs show what its docstring claims."""
import importlib.util
import pathlib
import re

import imageio.v3 as iio
import numpy as np
import pytest

from gpumorph.errors import RenderError
from gpumorph.render import create_context

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
NAMES = ("coherent_vs_naive", "twisted_ring", "no_morph_exists", "vortex_4k", "texture_morph", "chain",
         "plots")
# The cyclic colormap has lightness 0.75 and grey is 200: only the highlight colour (black) and
# the markers drawn in it are this dark.
DARK = 40

_gl = {}


def load(name):
    spec = importlib.util.spec_from_file_location(f"gpumorph_example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def gl():
    """Skip where no headless OpenGL context can be made (the examples make their own)."""
    if "error" not in _gl:
        try:
            create_context().release()
            _gl["error"] = None
        except RenderError as error:
            _gl["error"] = str(error)
    if _gl["error"]:
        pytest.skip(f"no headless OpenGL: {_gl['error']}")


def dark_pixels(image):
    return int((image[..., :3].max(axis=-1) <= DARK).sum())


@pytest.mark.parametrize("name", NAMES)
def test_example_has_main_docstring_and_help(name, capsys):
    module = load(name)
    assert module.__doc__ and len(module.__doc__.strip().splitlines()) > 3
    with pytest.raises(SystemExit) as exit_info:
        module.main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "--output" in out and "--device" in out


def test_coherent_vs_naive(tmp_path, capsys, device, gl):
    module = load("coherent_vs_naive")
    path = tmp_path / "strip" / "compare.png"
    args = ["-o", str(path), "--tile", "200x150", "--count", "6", "--check-count", "11", "--device", device]
    assert module.main(args) == 0
    out = capsys.readouterr().out
    counts = {mode: int(n) for mode, n in re.findall(r"(coherent|naive): (\d+) degenerate", out)}
    assert counts["coherent"] == 0 and counts["naive"] > 0

    image = iio.imread(path)
    assert image.shape == (2 * 150 + 2, module.BAND_WIDTH + 6 * (200 + 1), 3)
    coherent, naive = image[:150], image[152:]
    assert dark_pixels(coherent) == 0
    assert dark_pixels(naive) > 0
    # The row labels: a green band on top, a red one below.
    np.testing.assert_array_equal(coherent[75, 0], module.BAND_COLORS["coherent"])
    np.testing.assert_array_equal(naive[75, 0], module.BAND_COLORS["naive"])
    # t = 0 is the same bar in both rows, pixel for pixel.
    tile = module.BAND_WIDTH + 1, module.BAND_WIDTH + 1 + 200
    np.testing.assert_array_equal(coherent[:, tile[0] : tile[1]], naive[:, tile[0] : tile[1]])


def test_twisted_ring_gif_and_png_sequence(tmp_path, capsys, device, gl):
    module = load("twisted_ring")
    path = tmp_path / "ring.gif"
    args = ["-o", str(path), "--count", "5", "--size", "96x96", "--triangles", "800", "--wireframe",
            "--device", device]
    assert module.main(args) == 0
    out = capsys.readouterr().out
    assert "0 degenerate triangle-frames in 5 frames" in out
    # Rooted on the outer rim, which stays put: its angles are near 0 (no backward spin), and the
    # inner rim's are 1.5 turns more (up to the shear's tilt of the triangles on either rim).
    low, high = (float(v) for v in re.search(r"rotation angles (\S+) \.\. (\S+) turns", out).groups())
    assert -0.5 < low < 0.5 and high - low == pytest.approx(1.5, abs=0.1)
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (5, 96, 96)
    assert not np.array_equal(frames[0], frames[-1])

    folder = tmp_path / "frames"
    args = ["-o", str(folder / "ring_####.png"), "--count", "3", "--size", "64x48", "--triangles", "800",
            "--device", device, "--samples", "3"]
    assert module.main(args) == 0
    # as `gpumorph render` says it: the samples asked for are not what the frames drew with
    assert "gpumorph: note: the frames drew with 2 MSAA samples, not the 3 asked (MSAA takes powers of two)" \
        in capsys.readouterr().err
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["ring_0000.png", "ring_0001.png", "ring_0002.png"]
    first = iio.imread(folder / names[0])
    assert first.shape == (48, 64, 3)
    # t = 0: every angle times 0 is one colour, so the annulus is a single flat colour.
    pixels = first.reshape(-1, 3)
    mesh = pixels[pixels.min(axis=1) < 250]
    _, counts = np.unique(mesh, axis=0, return_counts=True)
    assert counts.max() > 0.8 * len(mesh)  # the rest: that colour blended with white at the rims


def test_no_morph_exists(tmp_path, capsys, device, gl):
    module = load("no_morph_exists")
    path = tmp_path / "curl.png"
    args = ["-o", str(path), "--size", "320x160", "--triangles", "800", "--device", device]
    assert module.main(args) == 0
    out = capsys.readouterr().out
    assert "no morph without degenerate triangles exists" in out
    source, target = (float(w) for w in re.search(r"winding number (\S+) in the source and (\S+) in the target",
                                                   out).groups())
    assert source != target
    assert (abs(source), abs(target)) == (1.0, 2.0)

    image = iio.imread(path)
    assert image.shape == (160, 320, 3)
    for half in (image[:, :159], image[:, 160:]):
        rgb = half.astype(int)
        # The loop is coloured (neither the grey mesh nor the white background), and the
        # violating edge is circled in black.
        colourful = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 60
        assert colourful.sum() > 50
        assert dark_pixels(half) > 0


def test_vortex_mp4(tmp_path, capsys, device, gl):
    module = load("vortex_4k")
    path = tmp_path / "vortex.mp4"
    args = ["-o", str(path), "--count", "6", "--size", "160x90", "--triangles", "1500", "--device", device]
    assert module.main(args) == 0
    out = capsys.readouterr().out
    assert "rendered 6 frames (160x90)" in out
    assert "0 incoherent dual edges" in out
    frames = np.stack(list(iio.imiter(path, plugin="FFMPEG")))
    assert frames.shape == (6, 90, 160, 3)
    # The boundary is fixed in the target: near the square's corners the first and last frames
    # agree up to video compression, while the twisted centre has turned colour.
    inside = np.argwhere(frames[0].min(axis=-1) < 230)
    (r0, c0), (r1, c1) = inside.min(axis=0), inside.max(axis=0)
    assert r1 - r0 > 40 and c1 - c0 > 40
    first, last = frames[0].astype(int), frames[-1].astype(int)
    for r, c in ((r0 + 3, c0 + 3), (r0 + 3, c1 - 3), (r1 - 3, c0 + 3), (r1 - 3, c1 - 3)):
        assert np.abs(first[r - 2 : r + 3, c - 2 : c + 3] - last[r - 2 : r + 3, c - 2 : c + 3]).max() < 24
    # ... and in every frame between (the boundary wobbles but does not spin round).
    inset = (r1 - r0) // 10
    probes = [(r, c) for r in (r0 + inset, r1 - inset) for c in (c0 + inset, c1 - inset)]
    for frame in frames:
        assert all(frame[r, c].min() < 230 for r, c in probes)
    rm, cm = (r0 + r1) // 2, (c0 + c1) // 2
    assert np.abs(first[rm - 2 : rm + 3, cm - 2 : cm + 3] - last[rm - 2 : rm + 3, cm - 2 : cm + 3]).max() > 40


def test_texture_morph(tmp_path, capsys, device, gl):
    module = load("texture_morph")
    folder = tmp_path / "frames"
    args = ["-o", str(folder / "t_#.png"), "--count", "3", "--size", "96x96", "--triangles", "1500",
            "--device", device]
    assert module.main(args) == 0
    assert "rendered 3 frames (96x96)" in capsys.readouterr().out
    first, middle, last = (iio.imread(folder / f"t_{k}.png").astype(int) for k in range(3))
    # t = 0: the picture fills the square, upright (the letter F's dark cells in its top-left
    # quarter, none in the bottom-right); the view is fitted to every frame, so find the square.
    inside = np.argwhere(first.min(axis=-1) < 250)
    (r0, c0), (r1, c1) = inside.min(axis=0), inside.max(axis=0)
    square = first[r0 : r1 + 1, c0 : c1 + 1]
    half_r, half_c = square.shape[0] // 2, square.shape[1] // 2
    assert dark_pixels(square[:half_r, :half_c]) > 10 and dark_pixels(square[half_r:, half_c:]) == 0
    # t = 1: the boundary is fixed (corners as at t = 0), the centre turned: the picture moved
    for r, c in ((r0 + 2, c0 + 2), (r1 - 2, c1 - 2)):
        assert np.abs(first[r, c] - last[r, c]).max() < 40
    rm, cm = (r0 + r1) // 2, (c0 + c1) // 2
    assert np.abs(first[rm - 8 : rm + 8, cm - 8 : cm + 8] - last[rm - 8 : rm + 8, cm - 8 : cm + 8]).mean() > 20
    assert not np.array_equal(middle, first)

    args = ["-o", str(tmp_path / "two" / "t_#.png"), "--count", "2", "--size", "64x64", "--triangles", "1500",
            "--device", device, "--target-image"]
    assert module.main(args) == 0
    assert "dissolving into rings (linear)" in capsys.readouterr().out
    target = iio.imread(tmp_path / "two" / "t_1.png").astype(int)
    # t = 1 is the rings picture alone: orange and purple, no green (the source's right side)
    covered = target.min(axis=-1) < 250
    assert (target[covered][:, 1] < target[covered][:, 0]).mean() > 0.95

def test_chain_winds_on_across_its_keyframe(tmp_path, capsys, device, gl):
    module = load("chain")
    folder = tmp_path / "frames"
    args = ["-o", str(folder / "chain_####.png"), "--count", "5", "--hold", "1", "--size", "64x64",
            "--triangles", "1500", "--device", device]
    assert module.main(args) == 0
    out = capsys.readouterr().out
    # the second segment's turn adds to the first's: two turns at K2, not one again
    turns = [float(x) for x in re.search(r"largest cumulative turn (\S+), (\S+), (\S+) turns", out).groups()]
    assert turns[0] == 0.0 and turns[1] == pytest.approx(1.0, abs=0.05) and turns[2] == pytest.approx(2.0, abs=0.05)
    assert float(re.search(r"passed within (\S+) of the diameter", out).group(1)) < 1e-6
    assert "0 degenerate triangle-frames in 8 frames" in out and "rendered 8 frames (64x64)" in out
    names = sorted(p.name for p in folder.iterdir())
    assert len(names) == 8
    # a held keyframe is the same picture twice; K2 (two colour cycles) differs from K1 (one)
    frame = [(folder / name).read_bytes() for name in names]
    assert frame[0] == frame[1] and frame[3] == frame[4] and frame[6] == frame[7]
    assert frame[4] != frame[7]

def test_plots_example(tmp_path, capsys, device, gl):
    module = load("plots")
    args = ["-o", str(tmp_path), "--triangles", "400", "--report-samples", "9", "--count", "5", "--size", "96x64",
            "--device", device]
    assert module.main(args) == 0
    out = capsys.readouterr().out
    assert "winding -1 -> -2 (differs); drawn in orange" in out
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.strip().startswith(("coherent", "naive"))}
    assert float(rows["coherent"][1]) > 0 > float(rows["naive"][1])  # the smallest area ratios
    assert "ring.gif (5 frames)" in out and "sheet.png: 5 tiles" in out
    for name in ("check.png", "report.png", "sheet.png"):
        assert iio.imread(tmp_path / name).ndim == 3
