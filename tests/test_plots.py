"""The pictures: check --plot (loops, inverted triangles, labels), report --plot and its table,
render --contact-sheet (grid, tiles equal to the frames downscaled)."""
import json
import os

import imageio.v3 as iio
import numpy as np
import pytest

from gpumorph import Morph, gallery
from gpumorph.cli import main
from gpumorph.devices import host_device
from gpumorph.export import render_animation
from gpumorph.export.contact_sheet import ContactSheet, downscale
from gpumorph.morph import check, degenerate_frames
from gpumorph.plots import COLORS, check_plot
from gpumorph.plots.curves import morph_curves
from gpumorph.plots.report_plot import MODE_COLORS, report_plot, report_table

HOST = host_device()  # Warp's CPU device where it compiles kernels, else cuda:0
HIGHLIGHTS = [COLORS[key] for key in ("loop", "path", "violation", "inverted")]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def colour_at(image, points):
    """The colours of ``image`` at pixel positions ``points`` (k, 2)."""
    p = np.floor(points).astype(int)
    return image[p[:, 1], p[:, 0]]


def is_one_of(colours, palette):
    return np.any([np.all(colours == np.array(c), axis=-1) for c in palette], axis=0)


@pytest.fixture(scope="module")
def curl():
    pair = gallery.example("curl", 500)
    return pair, check(pair, angles="coherent", device=HOST)


def centroids(pair, X, tris):
    return X[pair.triangles[tris]].mean(axis=1)


def test_the_check_plot_fills_the_loop_and_writes_its_winding_numbers(curl):
    pair, report = curl
    plot = check_plot(pair, report, size=(1000, 560))
    height, width = plot.image.shape[:2]
    assert (height, width) == (560, 1000)
    # two panels: all of the source left of the middle, all of the target right of it
    source, target = (panel.to_pixels(X) for panel, X in zip(plot.panels, (pair.source, pair.target)))
    assert source[:, 0].max() < width / 2 < target[:, 0].min()
    loop = plot.loop
    assert loop == report["loops"][0]["triangles"] and report["loops"][0]["winding_differs"]
    others = np.setdiff1d(np.arange(pair.n_triangles), loop + plot.violations)
    for panel, X in zip(plot.panels, (pair.source, pair.target)):
        inside = is_one_of(colour_at(plot.image, panel.to_pixels(centroids(pair, X, loop))), HIGHLIGHTS)
        assert inside.mean() > 0.9
        # triangles away from the loop (their centroid 8 px from any loop centroid) are not highlighted
        far = panel.to_pixels(centroids(pair, X, others))
        near = panel.to_pixels(centroids(pair, X, loop))
        distance = np.linalg.norm(far[:, None] - near[None], axis=-1).min(axis=1)
        far = far[distance > 8]
        assert len(far) > 50 and not is_one_of(colour_at(plot.image, far), HIGHLIGHTS).any()
    assert any("winding -1 -> -2 (differs); drawn in orange" in line for line in plot.labels)
    assert any("no morph without degenerate triangles exists" in line for line in plot.labels)
    assert plot.labels[-1] == "both panels at the same scale" and plot.panels[0].scale == plot.panels[1].scale
    # the labels are written: the text rows under the panels are not all background
    text_rows = plot.image[int(max(source[:, 1].max(), target[:, 1].max())) + 4:]
    assert (text_rows != 255).any(axis=-1).sum() > 500




def test_inverted_target_triangles_are_red_in_the_target_panel(reflected_patch):
    pair = reflected_patch(gallery.example("rigid", 800))
    report = check(pair, device=HOST)
    assert report["inverted"]
    plot = check_plot(pair, report, size=(900, 500))
    assert plot.inverted == report["inverted"]
    target = plot.panels[1].to_pixels(centroids(pair, pair.target, report["inverted"]))
    # red, or the path of a dual loop drawn through them
    assert is_one_of(colour_at(plot.image, target), [COLORS["inverted"], COLORS["path"]]).mean() > 0.9
    assert is_one_of(colour_at(plot.image, target), [COLORS["inverted"]]).mean() > 0.5
    assert f"{len(report['inverted'])} target triangle(s) inverted relative to the source, in red" in plot.labels


def test_a_clean_pair_has_no_highlight():
    pair = gallery.example("spiral", 400)
    report = check(pair, device=HOST)
    plot = check_plot(pair, report, size=(800, 480))
    assert plot.loop is None and not plot.violations and not plot.inverted
    assert not is_one_of(plot.image, HIGHLIGHTS).any()
    assert plot.labels[:2] == ["coherent: every dual edge has |a(T) - a(T')| < pi", "no inverted target triangle"]
    assert is_one_of(plot.image, [COLORS["mesh"]]).sum() > 1000
    # a bar and the spiral it rolls into: at one scale the spiral would be tiny, so each is fitted
    ratio = plot.panels[1].scale / plot.panels[0].scale
    assert ratio > 2 and plot.labels[-1] == (f"each panel fitted to its mesh (target drawn {ratio:.3g} times the "
                                             "scale of the source)")


def test_check_plot_on_the_command_line(capsys, tmp_path):
    out = tmp_path / "check.png"
    args = ["check", "--example", "curl", "--example-size", "500", "--device", HOST, "--sample-frames", "0"]
    code, stdout, err = run(capsys, *args, "--plot", out, "--plot-size", "900x500")
    assert code == 0 and "NOT coherent" in stdout
    assert err.strip() == (f"wrote {out}: 498 triangles, dual loop of 166 triangles drawn, 6 triangle(s) of "
                           "violating dual edges and 0 inverted target triangle(s) highlighted")
    assert iio.imread(out).shape[:2] == (500, 900)
    # an existing file is kept without --overwrite; bad paths and kinds are one-line usage errors
    for extra, message in [([], "exists: --overwrite replaces it"),
                           (["--plot", tmp_path / "missing" / "x.png"], "x.png"),
                           (["--plot", tmp_path / "x.jpg"], "written as a .png file"),
                           (["--plot-size", "100x100"], "at least 400x300")]:
        given = [*args, "--plot", out, *extra]
        code, stdout, err = run(capsys, *given)
        assert code == 2 and err.startswith("gpumorph: error:") and message in err and err.count("\n") == 1
    code, _, _ = run(capsys, *args, "--plot", out, "--overwrite")
    assert code == 0


@pytest.fixture(scope="module")
def ring_curves():
    pair = gallery.example("ring", 300)
    morphs = {mode: Morph(pair, angles=mode, device=HOST) for mode in ("coherent", "naive")}
    return pair, morphs, {mode: morph_curves(m, 17) for mode, m in morphs.items()}


def test_report_curves_agree_with_the_morphs_own_sampling(ring_curves):
    _, morphs, curves = ring_curves
    for mode, morph in morphs.items():
        own = degenerate_frames(morph, 17)
        assert np.min(curves[mode]["smallest_area_ratio"]) == pytest.approx(own["smallest_area_ratio"], rel=1e-9)
        assert np.count_nonzero(curves[mode]["degenerate"]) == own["frames_with_degenerate"]
        assert curves[mode]["degenerate"].sum() == own["triangle_frames"]
        # the measured rotation: none at t = 0, and at t = 1 that of the assigned angles
        assert curves[mode]["largest_rotation"][0] < 1e-9
        assert curves[mode]["largest_rotation"][-1] == pytest.approx(np.abs(morph.angles).max(), rel=1e-6)
    assert np.count_nonzero(curves["naive"]["degenerate"]) > 0 and not curves["coherent"]["degenerate"].any()


def test_the_report_plot_draws_the_coherent_curve_above_the_naive_one(ring_curves):
    _, _, curves = ring_curves
    image = report_plot(curves, size=(1000, 420))
    left = image[:-60, :500]  # the axes, above the legend
    rows = {}
    for mode, colour in MODE_COLORS.items():
        mask = is_one_of(left, [colour])
        assert mask.sum() > 200, mode
        assert is_one_of(image[:, 500:], [colour]).sum() > 200, mode
        rows[mode] = {c: np.flatnonzero(mask[:, c]).mean() for c in np.flatnonzero(mask.any(axis=0))}
    both = sorted(set(rows["coherent"]) & set(rows["naive"]))
    assert len(both) > 100
    # where the curves part (they meet at t = 0 and t = 1), the coherent one is above: rows grow downwards
    apart = [c for c in both if abs(rows["coherent"][c] - rows["naive"][c]) > 3]
    assert len(apart) > 100
    assert all(rows["coherent"][c] < rows["naive"][c] for c in apart)


def test_report_prints_a_true_table(capsys, tmp_path, ring_curves):
    pair, morphs, curves = ring_curves
    path = tmp_path / "ring.npz"
    pair.save(path)
    out = tmp_path / "report.png"
    code, stdout, err = run(capsys, "report", path, "--device", HOST, "--samples", "17", "--plot", out,
                            "--plot-size", "900x420")
    assert code == 0 and iio.imread(out).shape[:2] == (420, 900)
    lines = stdout.strip().splitlines()
    assert lines[0] == (f"ring.npz: {pair.n_triangles} triangles, 17 sampled frames (t = k/16), uniform weights, "
                        f"{morphs['coherent'].solver.name} solver")
    assert lines[1:] == report_table(curves)
    for line in lines[2:]:
        mode, ratio, t, triangle, frames, _, total = line.split()[:7]
        own = degenerate_frames(morphs[mode], 17)
        assert float(ratio) == pytest.approx(own["smallest_area_ratio"], rel=1e-3)
        assert int(frames) == own["frames_with_degenerate"] and int(total) == 17
        areas = morphs[mode].signed_areas(morphs[mode].vertices(float(t)))
        ratios = areas / np.abs(morphs[mode].source_areas)
        # the ring's triangles come in equal rings: the named one has the smallest ratio (an
        # iterative solve on CUDA may break the tie for another of its ring)
        assert ratios[int(triangle)] == pytest.approx(ratios.min(), rel=1e-3, abs=1e-9)
    assert err.strip() == f"wrote {out}: the curves of 2 morphs over 17 frames"
    code, _, err = run(capsys, "report", path, "--samples", "1")
    assert code == 2 and "at least 2 frames" in err
    code, _, err = run(capsys, "report", path, "--plot", tmp_path / "nowhere" / "r.png")
    assert code == 2 and err.count("\n") == 1


@pytest.fixture(scope="module")
def small_morph():
    return Morph(gallery.example("ring", 200), device=HOST)


def _tile(sheet_image, sheet, frame):
    x, y = sheet.layout[frame]
    t, tile = sheet.tiles[frame]
    return sheet_image[y:y + tile.shape[0], x:x + tile.shape[1]]


def test_contact_sheet_tiles_are_the_png_frames_downscaled(tmp_path, small_morph, gl_context):
    ctx = gl_context("egl")
    sheet = ContactSheet(tmp_path / "sheet.png", tile_width=96)
    summary = render_animation(small_morph, str(tmp_path / "f_##.png"), count=30, frames="3-27", size=(192, 128),
                               samples=0, ctx=ctx, contact_sheet=sheet)
    assert summary["frames"] == 25 and sheet.rendered == sheet.planned == 25
    chosen = [item["frame"] for item in sheet.chosen]
    assert len(chosen) == 16 and chosen[0] == 3 and chosen[-1] == 27 and sorted(sheet.tiles) == chosen
    assert sheet.write()
    image = iio.imread(tmp_path / "sheet.png")
    columns = {x for x, _ in sheet.layout.values()}
    rows = {y for _, y in sheet.layout.values()}
    assert len(columns) == 4 and len(rows) == 4
    for frame in chosen:
        frame_png = iio.imread(tmp_path / f"f_{frame:02d}.png")
        expected = downscale(frame_png, 96)
        assert expected.shape == (64, 96, 3)
        assert np.array_equal(_tile(image, sheet, frame), expected)
    # frames 0-29 where 3-27 are there: those chosen among them are read from their files
    mixed = ContactSheet(tmp_path / "mixed.png", tile_width=96)
    render_animation(small_morph, str(tmp_path / "f_##.png"), count=30, size=(192, 128), samples=0, ctx=ctx,
                     contact_sheet=mixed)
    assert mixed.requested == 30 and mixed.planned == mixed.rendered == 5  # 0-2 and 28-29
    assert mixed.write() and len(mixed.tiles) == 16 and {0, 29} <= set(mixed.tiles)
    assert mixed.read == sum(3 <= frame <= 27 for frame in mixed.tiles) > 10
    image = iio.imread(tmp_path / "mixed.png")
    for frame in mixed.tiles:
        assert np.array_equal(_tile(image, mixed, frame), downscale(iio.imread(tmp_path / f"f_{frame:02d}.png"), 96))
    # a few frames: fewer tiles and columns
    few = ContactSheet(tmp_path / "few.png", tile_width=96)
    render_animation(small_morph, str(tmp_path / "g_##.png"), count=30, frames="0,10,20", size=(192, 128),
                     samples=0, ctx=ctx, contact_sheet=few)
    assert few.write() and sorted(few.tiles) == [0, 10, 20]
    assert iio.imread(tmp_path / "few.png").shape[1] == 8 + 3 * (96 + 8)


@pytest.mark.parametrize("kind", ["mp4", "gif"])
def test_contact_sheet_of_a_video(tmp_path, small_morph, gl_context, kind):
    ctx = gl_context("egl")
    render_animation(small_morph, str(tmp_path / "f_##.png"), count=6, size=(192, 128), samples=0, ctx=ctx)
    sheet = ContactSheet(tmp_path / "sheet.png", tile_width=96)
    render_animation(small_morph, str(tmp_path / f"out.{kind}"), count=6, size=(192, 128), samples=0, ctx=ctx,
                     contact_sheet=sheet)
    assert sheet.write() and sorted(sheet.tiles) == list(range(6))
    image = iio.imread(tmp_path / "sheet.png")
    for frame in range(6):
        expected = downscale(iio.imread(tmp_path / f"f_{frame:02d}.png"), 96).astype(int)
        difference = np.abs(_tile(image, sheet, frame).astype(int) - expected)
        # the MP4's tiles come from its YUV 4:2:0 bytes: within rounding and chroma blur
        assert difference.mean() < (3 if kind == "mp4" else 0.5), frame


def test_contact_sheet_on_the_command_line(capsys, tmp_path, gl_context):
    gl_context("egl")
    base = ["render", "--example", "ring", "--example-size", "200", "--device", HOST, "--size", "160x96",
            "--samples", "0", "--gl-backend", "egl", "--count", "5"]
    sheet = tmp_path / "sheet.png"
    code, _, err = run(capsys, *base, "-o", tmp_path / "f_#.png", "--contact-sheet", sheet)
    assert code == 0 and f"wrote {sheet}: contact sheet, 5 tile(s) of the 5 frame(s) requested (5 from frames rendered in this run)" in err
    # a re-run renders nothing (the frames are there): the sheet is made from the frame files
    again = tmp_path / "again.png"
    code, _, err = run(capsys, *base, "-o", tmp_path / "f_#.png", "--contact-sheet", again)
    assert code == 0 and (f"wrote {again}: contact sheet, 5 tile(s) of the 5 frame(s) requested (0 from frames rendered in this run, "
                          "5 read from the frame files there)") in err
    assert np.array_equal(iio.imread(again), iio.imread(sheet))
    code, _, err = run(capsys, *base, "-o", tmp_path / "j.gif", "--contact-sheet", tmp_path / "j.png",
                       "--log-format", "json")
    records = [json.loads(line) for line in err.splitlines()]  # a JSON log stays JSON lines
    assert {"event": "contact_sheet", "path": str(tmp_path / "j.png"), "tiles": 5, "requested": 5, "rendered": 5,
            "read": 0} in records
    code, out, _ = run(capsys, *base, "-o", tmp_path / "d.gif", "--contact-sheet", tmp_path / "d.png", "--dry-run")
    assert code == 0 and json.loads(out)["render"] == 5 and not os.path.exists(tmp_path / "d.png")
    for extra, message in [(["--contact-sheet", sheet], "exists: --overwrite replaces it"),
                           (["--contact-sheet", tmp_path / "s.jpg"], "written as a .png file"),
                           (["--contact-sheet", tmp_path / "f_0.png" / "s.png"], "is a file, not a folder"),
                           (["--contact-sheet", tmp_path / "w.png", "--workers", "2"], "not with --workers")]:
        code, _, err = run(capsys, *base, "-o", tmp_path / "v.gif", *extra)
        assert code == 2 and message in err and err.count("\n") == 1, err


def test_labels_say_how_many_violations_are_drawn_and_write_windings_plainly():
    from gpumorph.plots import check_labels, winding

    assert [winding(v) for v in (1.0, -2.0, -0.0, 0.0, 1e-9)] == ["+1", "-2", "0", "0", "0"]
    report = {"coherent": False, "angles": "coherent", "violations": 1500, "violating_edges": [[0, 1]] * 1000,
              "loops": [], "inverted": []}
    assert "the triangles of the first 1000 in purple" in check_labels(report)[0]
    report["violations"] = 1000
    assert "; their triangles in purple" in check_labels(report)[0]


class _FakeRenderer:
    """Returns, for each frame submitted, an image filled with round(100 t) (what collect reads back)."""

    size = (8, 4)

    def __init__(self):
        self.queue = []

    def submit(self, V, t, yuv420=False):
        self.queue.append(np.full((4, 8, 3), round(100 * t), dtype=np.uint8))

    def collect(self):
        return self.queue.pop(0)


def test_contact_sheet_tiles_keep_their_frames_when_a_frame_fails_before_drawing(tmp_path):
    items = [{"frame": k, "t": k / 4} for k in range(5)]
    sheet = ContactSheet(tmp_path / "s.png", tile_width=4)
    sheet.choose(items)
    renderer = sheet.watch(_FakeRenderer())
    assert renderer.size == (8, 4)  # the rest of the renderer shows through
    for k in (0, 2, 3):  # frames 1 and 4 fail before they are submitted
        renderer.submit(None, items[k]["t"])
        assert renderer.collect()[0, 0, 0] == round(25 * k)
    assert sorted(sheet.tiles) == [0, 2, 3] and sheet.rendered == 3 and sheet.planned == 5
    for k in (0, 2, 3):
        t, tile = sheet.tiles[k]
        assert t == k / 4 and tile.shape == (2, 4, 3) and np.all(tile == round(25 * k))


def test_the_contact_sheets_folder_is_made_as_the_frames_folder_is(capsys, tmp_path, gl_context):
    gl_context("egl")
    base = ["render", "--example", "ring", "--example-size", "200", "--device", HOST, "--size", "64x48",
            "--samples", "0", "--gl-backend", "egl", "--count", "4"]
    code, out, _ = run(capsys, *base, "-o", tmp_path / "new" / "f_####.png", "--contact-sheet",
                       tmp_path / "new" / "cs.png", "--dry-run")
    assert code == 0 and json.loads(out)["render"] == 4 and os.listdir(tmp_path) == []  # a dry run makes nothing
    code, _, err = run(capsys, *base, "-o", tmp_path / "new" / "f_####.png", "--contact-sheet",
                       tmp_path / "new" / "cs.png")
    assert code == 0 and f"wrote {tmp_path / 'new' / 'cs.png'}: contact sheet, 4 tile(s)" in err
    assert sorted(os.listdir(tmp_path / "new")) == ["cs.png", "f_0000.png", "f_0001.png", "f_0002.png", "f_0003.png"]
    code, _, err = run(capsys, *base, "-o", tmp_path / "v.gif", "--contact-sheet", tmp_path / "a" / "b" / "cs.png")
    assert code == 0 and os.path.isfile(tmp_path / "a" / "b" / "cs.png")


@pytest.mark.parametrize("samples", ["0", "1"])
def test_report_says_the_real_least_number_of_samples(capsys, samples):
    code, _, err = run(capsys, "report", "--example", "ring", "--device", HOST, "--samples", samples)
    assert code == 2 and err.strip() == (f"gpumorph: error: argument --samples: {samples} must be at least 2 frames "
                                         "(t = 0 and t = 1)")
